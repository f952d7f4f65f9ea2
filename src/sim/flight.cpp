#include <sweepmap/core/error.hpp>
#include <sweepmap/sim/flight.hpp>

#include <algorithm>
#include <cmath>

namespace sweepmap::sim {
namespace {

double wrap_deg(double a) {
  a = std::fmod(a + 180.0, 360.0);
  if (a < 0) a += 360.0;
  return a - 180.0;
}

FlightSample lerp(const FlightSample& a, const FlightSample& b, double t) {
  const double span = b.t_s - a.t_s;
  const double w = span > 0 ? std::clamp((t - a.t_s) / span, 0.0, 1.0) : 0.0;
  FlightSample s = a;
  s.t_s = t;
  s.p = a.p + w * (b.p - a.p);
  s.v = a.v + w * (b.v - a.v);
  s.a = a.a + w * (b.a - a.a);
  s.yaw_deg = a.yaw_deg + w * wrap_deg(b.yaw_deg - a.yaw_deg);
  s.gimbal_pitch_deg = a.gimbal_pitch_deg + w * (b.gimbal_pitch_deg - a.gimbal_pitch_deg);
  s.gimbal_yaw_deg = a.gimbal_yaw_deg + w * wrap_deg(b.gimbal_yaw_deg - a.gimbal_yaw_deg);
  s.capture = a.capture && b.capture;
  return s;
}

Capture capture_at(const FlightSample& s) {
  Capture c;
  c.t_s = s.t_s;
  c.pose.position_m = s.p;
  c.pose.body_yaw_deg = s.yaw_deg;
  c.pose.gimbal_yaw_deg = s.gimbal_yaw_deg;
  c.pose.gimbal_pitch_deg = s.gimbal_pitch_deg;
  return c;
}

}  // namespace

FlightSample Flight::at(double t) const {
  if (samples.empty()) return {};
  if (t <= samples.front().t_s) return samples.front();
  if (t >= samples.back().t_s) return samples.back();
  const auto it = std::upper_bound(samples.begin(), samples.end(), t,
                                   [](double x, const FlightSample& s) { return x < s.t_s; });
  return lerp(*(it - 1), *it, t);
}

std::vector<Capture> trigger_by_distance(const Flight& flight, double spacing_m) {
  if (!(spacing_m > 0.0)) throw InputError("camera trigger spacing must be positive");
  std::vector<Capture> out;
  double next = 0.0, travelled = 0.0;
  bool capturing = false;
  for (std::size_t i = 0; i < flight.samples.size(); ++i) {
    const FlightSample& s = flight.samples[i];
    if (!s.capture) {
      capturing = false;
      continue;
    }
    if (!capturing) {  // a new capture stretch: photo at its first sample
      capturing = true;
      travelled = 0.0;
      next = spacing_m;
      out.push_back(capture_at(s));
      continue;
    }
    const FlightSample& prev = flight.samples[i - 1];
    const double step = (s.p - prev.p).norm();
    // Place photos exactly at the spacing along the segment (interpolated in time).
    while (travelled + step >= next && step > 0.0) {
      const double w = (next - travelled) / step;
      out.push_back(capture_at(lerp(prev, s, prev.t_s + w * (s.t_s - prev.t_s))));
      next += spacing_m;
    }
    travelled += step;
  }
  return out;
}

std::vector<Capture> trigger_by_time(const Flight& flight, double period_s) {
  if (!(period_s > 0.0)) throw InputError("camera trigger period must be positive");
  std::vector<Capture> out;
  if (flight.samples.empty()) return out;
  for (double t = flight.samples.front().t_s; t <= flight.duration_s() + 1e-9; t += period_s) {
    const FlightSample s = flight.at(t);
    if (s.capture) out.push_back(capture_at(s));
  }
  return out;
}

Flight follow(const Flight& reference, double tau_s) {
  if (tau_s <= 0.0 || reference.samples.size() < 2) return reference;
  Flight out = reference;
  for (std::size_t i = 1; i < out.samples.size(); ++i) {
    const double dt = out.samples[i].t_s - out.samples[i - 1].t_s;
    const double k = 1.0 - std::exp(-dt / tau_s);
    FlightSample& s = out.samples[i];
    const FlightSample& prev = out.samples[i - 1];
    s.p = prev.p + k * (reference.samples[i].p - prev.p);
    s.yaw_deg = prev.yaw_deg + k * wrap_deg(reference.samples[i].yaw_deg - prev.yaw_deg);
    s.v = dt > 0 ? Vec3d((s.p - prev.p) / dt) : prev.v;
  }
  for (std::size_t i = 1; i < out.samples.size(); ++i) {
    const double dt = out.samples[i].t_s - out.samples[i - 1].t_s;
    out.samples[i].a =
        dt > 0 ? Vec3d((out.samples[i].v - out.samples[i - 1].v) / dt) : Vec3d::Zero();
  }
  return out;
}

double leg_time_s(double length_m, double v_max, double a_max) {
  if (length_m <= 0.0) return 0.0;
  const double d_ramp = v_max * v_max / a_max;  // accelerate + brake
  if (length_m >= d_ramp) return 2.0 * v_max / a_max + (length_m - d_ramp) / v_max;
  return 2.0 * std::sqrt(length_m / a_max);  // triangular profile
}

Flight fly_straight_legs(const std::vector<Waypoint>& wps, const LegLimits& lim) {
  if (!(lim.v_max_mps > 0 && lim.a_max_mps2 > 0 && lim.yaw_rate_dps > 0 && lim.sample_hz > 0)) {
    throw InputError("flight limits (speed, acceleration, yaw rate, sample rate) must be positive");
  }
  Flight f;
  if (wps.empty()) return f;
  const double dt = 1.0 / lim.sample_hz;
  double t = 0.0;
  double yaw = 0.0;
  // Initial heading: along the first leg.
  for (std::size_t i = 1; i < wps.size(); ++i) {
    const Vec3d d = wps[i].p_m - wps[0].p_m;
    if (d.head<2>().norm() > 1e-6) {
      yaw = rad2deg(std::atan2(d.y(), d.x()));
      break;
    }
  }
  auto push = [&](double time, const Vec3d& p, const Vec3d& v, const Vec3d& a, double yaw_deg,
                  double pitch, bool capture) {
    FlightSample s;
    s.t_s = time;
    s.p = p;
    s.v = v;
    s.a = a;
    s.yaw_deg = yaw_deg;
    s.gimbal_pitch_deg = pitch;
    s.capture = capture;
    f.samples.push_back(s);
  };
  push(0.0, wps[0].p_m, Vec3d::Zero(), Vec3d::Zero(), yaw, wps[0].gimbal_pitch_deg, false);
  for (std::size_t i = 1; i < wps.size(); ++i) {
    const Vec3d a = wps[i - 1].p_m, b = wps[i].p_m;
    const double len = (b - a).norm();
    if (len < 1e-9) continue;
    const Vec3d dir = (b - a) / len;
    const double pitch = wps[i].gimbal_pitch_deg;
    // Turn in place towards the leg's heading (horizontal legs only; vertical ones keep yaw).
    if (dir.head<2>().norm() > 1e-6) {
      const double target = rad2deg(std::atan2(dir.y(), dir.x()));
      const double turn = wrap_deg(target - yaw);
      const double turn_s = std::abs(turn) / lim.yaw_rate_dps;
      const int steps = static_cast<int>(std::ceil(turn_s / dt));
      for (int k = 1; k <= steps; ++k) {
        push(t + turn_s * k / steps, a, Vec3d::Zero(), Vec3d::Zero(), yaw + turn * k / steps, pitch,
             false);
      }
      t += turn_s;
      yaw = target;
    }
    // Rest-to-rest trapezoid along the leg.
    const double vm = std::min(lim.v_max_mps, std::sqrt(len * lim.a_max_mps2));
    const double t_acc = vm / lim.a_max_mps2, d_acc = 0.5 * vm * t_acc;
    const double t_cruise = (len - 2.0 * d_acc) / vm;
    const double total = 2.0 * t_acc + t_cruise;
    const int steps = std::max(1, static_cast<int>(std::ceil(total / dt)));
    for (int k = 1; k <= steps; ++k) {
      const double tau = total * k / steps;
      double s, v, acc;
      if (tau < t_acc) {
        s = 0.5 * lim.a_max_mps2 * tau * tau;
        v = lim.a_max_mps2 * tau;
        acc = lim.a_max_mps2;
      } else if (tau < t_acc + t_cruise) {
        s = d_acc + vm * (tau - t_acc);
        v = vm;
        acc = 0.0;
      } else {
        const double r = total - tau;
        s = len - 0.5 * lim.a_max_mps2 * r * r;
        v = lim.a_max_mps2 * r;
        acc = -lim.a_max_mps2;
      }
      push(t + tau, a + dir * s, dir * v, dir * acc, yaw, pitch, wps[i].capture);
    }
    t += total;
  }
  return f;
}

}  // namespace sweepmap::sim
