// Flight pieces and prior-map transits shared by the baselines.
#include "flight_builder.hpp"

#include <algorithm>
#include <cmath>

namespace sweepmap::baselines::detail {
namespace {

double wrap_deg(double a) {
  a = std::fmod(a + 180.0, 360.0);
  if (a < 0) a += 360.0;
  return a - 180.0;
}

/// `points` without entries that repeat the previous point (or `start`).
std::vector<Vec3d> dedupe(const Vec3d& start, const std::vector<Vec3d>& points) {
  std::vector<Vec3d> out;
  Vec3d last = start;
  for (const auto& p : points) {
    if ((p - last).norm() < 1e-6) continue;
    out.push_back(p);
    last = p;
  }
  return out;
}

}  // namespace

bool segment_free(const map::DistanceField& field, const Vec3d& a, const Vec3d& b, double clearance,
                  double step, double free_above_z) {
  const double len = (b - a).norm();
  const int n = std::max(1, static_cast<int>(std::ceil(len / step)));
  for (int i = 0; i <= n; ++i) {
    const Vec3d p = a + (b - a) * (static_cast<double>(i) / n);
    if (p.z() >= free_above_z) continue;
    const auto s = field.query(p);
    if (!s || s->distance_m < clearance) return false;
  }
  return true;
}

void Aim::apply(sim::FlightSample& s) const {
  double yaw = yaw_deg, pitch = pitch_deg;
  if (look_at) {
    const Vec3d d = target - s.p;
    if (d.head<2>().norm() > 1e-6)
      yaw = rad2deg(std::atan2(d.y(), d.x()));
    else
      yaw = s.yaw_deg + s.gimbal_yaw_deg;
    pitch = rad2deg(std::atan2(d.z(), d.head<2>().norm()));
  }
  s.gimbal_pitch_deg = std::clamp(pitch, min_pitch_deg, max_pitch_deg);
  s.gimbal_yaw_deg = wrap_deg(yaw - s.yaw_deg);
}

FlightBuilder::FlightBuilder(const Vec3d& start, const sim::LegLimits& limits)
    : limits_(limits), position_(start) {}

void FlightBuilder::append(const sim::Flight& piece, const Aim& aim) {
  const double t0 = flight_.duration_s();
  for (auto s : piece.samples) {
    s.t_s += t0;
    if (!flight_.samples.empty() && s.t_s <= flight_.samples.back().t_s + 1e-9) continue;
    aim.apply(s);
    flight_.samples.push_back(s);
  }
  if (!flight_.samples.empty()) position_ = flight_.samples.back().p;
}

void FlightBuilder::legs(const std::vector<Vec3d>& points, const Aim& aim) {
  const auto pts = dedupe(position_, points);
  if (pts.empty()) return;
  std::vector<sim::Waypoint> w;
  w.push_back({position_, true, -90.0});
  for (const auto& p : pts) w.push_back({p, true, -90.0});
  sim::Flight piece = sim::fly_straight_legs(w, limits_);
  // The legs keep the heading of the previous piece at their start.
  append(piece, aim);
}

void FlightBuilder::smooth(const std::vector<Vec3d>& points, const Aim& aim, double radius_m) {
  const auto pts = dedupe(position_, points);
  if (pts.empty()) return;
  std::vector<sim::Waypoint> w;
  w.push_back({position_, true, -90.0});
  for (const auto& p : pts) w.push_back({p, true, -90.0});
  append(sim::fly_smooth_path(w, limits_, radius_m), aim);
}

void FlightBuilder::hover(double seconds, const Aim& aim) {
  if (!(seconds > 0.0)) return;
  sim::FlightSample s;
  s.p = position_;
  s.capture = true;
  s.yaw_deg = flight_.samples.empty() ? 0.0 : flight_.samples.back().yaw_deg;
  sim::Flight piece;
  const int n = std::max(1, static_cast<int>(std::ceil(seconds * limits_.sample_hz)));
  for (int i = 0; i <= n; ++i) {
    s.t_s = seconds * i / n;
    piece.samples.push_back(s);
  }
  if (flight_.samples.empty()) {
    append(piece, aim);
    return;
  }
  // Starts at the end of the flight so far: its first sample is the last one, re-aimed.
  aim.apply(flight_.samples.back());
  append(piece, aim);
}

Transits::Transits(const map::DistanceField& field, double clearance_m, double step_m,
                   double transit_z_m, double v_max_mps, double a_max_mps2, double free_above_z)
    : field_(field),
      clearance_(clearance_m),
      step_(step_m),
      transit_z_(transit_z_m),
      v_(v_max_mps),
      a_(a_max_mps2),
      free_z_(free_above_z) {}

std::optional<std::vector<Vec3d>> Transits::path(const Vec3d& a, const Vec3d& b) const {
  if (segment_free(field_, a, b, clearance_, step_, free_z_)) return std::vector<Vec3d>{b};
  // A few heights from the higher end point up to the transit altitude: 2 m steps near the
  // end points, then thirds of the remaining climb (the checks stay cheap on large scenes).
  const double z0 = std::max(a.z(), b.z());
  std::vector<double> heights;
  for (double dz : {0.0, 2.0, 4.0}) {
    if (z0 + dz < transit_z_) heights.push_back(z0 + dz);
  }
  const double z1 = z0 + 4.0;
  for (double f : {1.0 / 3.0, 2.0 / 3.0}) {
    if (z1 < transit_z_) heights.push_back(z1 + f * (transit_z_ - z1));
  }
  heights.push_back(std::max(transit_z_, z0));
  for (const double z : heights) {
    const Vec3d up(a.x(), a.y(), z), over(b.x(), b.y(), z);
    if (segment_free(field_, a, up, clearance_, step_, free_z_) &&
        segment_free(field_, up, over, clearance_, step_, free_z_) &&
        segment_free(field_, over, b, clearance_, step_, free_z_)) {
      return std::vector<Vec3d>{up, over, b};
    }
  }
  return std::nullopt;
}

double Transits::time_s(const Vec3d& a, const Vec3d& b) const {
  const auto p = path(a, b);
  return p ? legs_time_s(a, *p, v_, a_) : unreachable_s;
}

double legs_time_s(const Vec3d& start, const std::vector<Vec3d>& points, double v_max,
                   double a_max) {
  double t = 0.0;
  Vec3d last = start;
  for (const auto& p : points) {
    t += sim::leg_time_s((p - last).norm(), v_max, a_max);
    last = p;
  }
  return t;
}

int prior_violations(const map::DistanceField& field, const sim::Flight& flight,
                     double clearance_m) {
  int n = 0;
  for (const auto& s : flight.samples) {
    const auto q = field.query(s.p);
    if (!q || q->distance_m < clearance_m) ++n;
  }
  return n;
}

}  // namespace sweepmap::baselines::detail
