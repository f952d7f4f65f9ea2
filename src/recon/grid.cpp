#include <sweepmap/core/error.hpp>
#include <sweepmap/recon/grid.hpp>

#include <algorithm>
#include <cmath>
#include <string>

namespace sweepmap::recon {
namespace {

/// The lanes end to end, parameterised by the distance flown on them (turns excluded): a drone's
/// share is an interval of it.
struct LaneChain {
  std::vector<Lane> lanes;
  double lane_length = 0.0;
  double run_on = 0.0;  ///< non-capture straight flown before and after every captured stretch
  double length() const { return lane_length * static_cast<double>(lanes.size()); }
};

/// The waypoints of a drone flying the chain between s0 and s1, from and back to the depot:
/// per lane touched, a run-in of `run_on` on the lane's line, the captured stretch, a run-out.
/// At a lane's end the run-in/out lies outside the area (the turn is flown there); at a cut
/// inside a lane it overlaps the neighbour's stretch without photos.
std::vector<sim::Waypoint> piece_waypoints(const LaneChain& chain, const Vec3d& depot, double s0,
                                           double s1) {
  std::vector<sim::Waypoint> w;
  w.push_back({depot, false});
  const double len = chain.lane_length;
  for (std::size_t i = 0; i < chain.lanes.size(); ++i) {
    const double lane_s = len * static_cast<double>(i);
    const double a = std::max(s0, lane_s) - lane_s, b = std::min(s1, lane_s + len) - lane_s;
    if (b - a < 1e-6) continue;
    const Lane& lane = chain.lanes[i];
    const Vec3d dir = (lane.end - lane.start) / len;
    const Vec3d pa = lane.start + a * dir, pb = lane.start + b * dir;
    w.push_back({pa - chain.run_on * dir, false});
    w.push_back({pa, false});
    w.push_back({pb, true});
    w.push_back({pb + chain.run_on * dir, false});
  }
  w.push_back({depot, false});
  return w;
}

double wrap_deg(double a) {
  a = std::fmod(a + 180.0, 360.0);
  if (a < 0) a += 360.0;
  return a - 180.0;
}

void validate(const Area& area, int drones, const ReconParams& p) {
  if (drones < 1 || drones > 1000) {
    throw InputError("recon: " + std::to_string(drones) +
                     " drones: the number of drones must be between 1 and 1000");
  }
  const Vec2d ext = area.max_xy - area.min_xy;
  if (!(ext.x() > 0.0 && ext.y() > 0.0) || !ext.allFinite()) {
    throw InputError("recon area: its x and y extents must be positive");
  }
  auto in = [](double v, double lo, double hi) { return v >= lo && v <= hi; };
  if (!in(p.side_overlap, 0.0, 0.95) || !in(p.front_overlap, 0.0, 0.95)) {
    throw InputError("recon overlaps must be within [0, 0.95]");
  }
  if (!(p.max_turn_radius_m >= 0.0) || !(p.area_margin_m >= 0.0)) {
    throw InputError("recon max_turn_radius_m and area_margin_m must be ≥ 0 (0: stop-and-go)");
  }
  if (!(p.gsd_m > 0.0) || !(p.speed_mps > 0.0) || !(p.accel_mps2 > 0.0) ||
      !(p.yaw_rate_dps > 0.0) || !(p.sample_hz > 0.0)) {
    throw InputError("recon gsd_m, speed, acceleration, yaw rate and sample rate must be positive");
  }
}

}  // namespace

double stop_and_go_time_s(const std::vector<sim::Waypoint>& w, const ReconParams& p) {
  double t = 0.0;
  double yaw = std::numeric_limits<double>::quiet_NaN();
  for (std::size_t i = 1; i < w.size(); ++i) {
    const Vec3d d = w[i].p_m - w[i - 1].p_m;
    const double len = d.norm();
    if (len < 1e-9) continue;
    if (d.head<2>().norm() > 1e-6) {
      const double heading = rad2deg(std::atan2(d.y(), d.x()));
      if (!std::isnan(yaw)) t += std::abs(wrap_deg(heading - yaw)) / p.yaw_rate_dps;
      yaw = heading;
    }
    t += sim::leg_time_s(len, p.speed_mps, p.accel_mps2);
  }
  return t;
}

double default_altitude_m(const Area& area, const ReconParams& p) {
  const double range = p.gsd_m * p.camera.fx();
  return std::max(area.ground_z_m + 0.8 * range, area.top_z_m + p.safety_margin_m);
}

ReconPlan plan_recon(const Area& area, int drones, const ReconParams& p) {
  validate(area, drones, p);
  ReconPlan plan;
  plan.range_m = p.gsd_m * p.camera.fx();
  plan.altitude_m = p.altitude_m > 0.0 ? p.altitude_m : default_altitude_m(area, p);
  if (plan.altitude_m <= area.top_z_m) {
    throw InputError("recon altitude " + std::to_string(plan.altitude_m) +
                     " m is not above the area's highest point (" + std::to_string(area.top_z_m) +
                     " m): raise it");
  }
  const double h = plan.altitude_m - area.ground_z_m;
  plan.footprint_across_m = 2.0 * h * std::tan(0.5 * deg2rad(p.camera.hfov_deg));
  plan.footprint_along_m = 2.0 * h * std::tan(0.5 * deg2rad(p.camera.vfov_deg));
  // Photos and lanes are spaced for the ground, unless it lies deeper than R below: then no
  // ground is seen at resolution from this altitude (the descent layers go down for it), and what
  // this grid is for is the high terrain within R of it, whose footprints are those at depth R.
  const double spaced_h = p.lanes_for_resolution ? std::min(h, plan.range_m) : h;
  plan.trigger_spacing_m =
      2.0 * spaced_h * std::tan(0.5 * deg2rad(p.camera.vfov_deg)) * (1.0 - p.front_overlap);

  // Lanes along the longer side; u = along the lanes, w = across.
  const Vec2d ext = area.max_xy - area.min_xy;
  plan.lanes_along_x = ext.x() >= ext.y();
  const int u = plan.lanes_along_x ? 0 : 1, w = 1 - u;
  plan.resolved_across_m = 2.0 * spaced_h * std::tan(0.5 * deg2rad(p.camera.hfov_deg));
  if (plan.range_m > h) {
    const double half =
        std::min({0.5 * plan.footprint_across_m, std::sqrt(plan.range_m * plan.range_m - h * h),
                  h * std::tan(deg2rad(p.theta_t_deg))});
    plan.resolved_across_m = 2.0 * half;
  }
  const double fp = p.lanes_for_resolution ? plan.resolved_across_m : plan.footprint_across_m;
  const double width = ext[w], spacing = fp * (1.0 - p.side_overlap);
  int n = 1;
  if (width > fp) n = static_cast<int>(std::ceil((width - fp) / spacing - 1e-9)) + 1;
  plan.lane_spacing_m = n > 1 ? (width - fp) / (n - 1) : 0.0;
  for (int i = 0; i < n; ++i) {
    const double wc =
        n > 1 ? area.min_xy[w] + 0.5 * fp + i * plan.lane_spacing_m : area.min_xy[w] + 0.5 * width;
    Vec3d a, b;
    a[u] = area.min_xy[u];
    b[u] = area.max_xy[u];
    a[w] = b[w] = wc;
    a.z() = b.z() = plan.altitude_m;
    if (i % 2) std::swap(a, b);
    plan.lanes.push_back({a, b});
  }

  Vec2d depot_xy = area.depot_xy;
  if (!depot_xy.allFinite())
    depot_xy = Vec2d(0.5 * (area.min_xy.x() + area.max_xy.x()), area.min_xy.y());
  plan.depot = Vec3d(depot_xy.x(), depot_xy.y(), plan.altitude_m);

  // Rounded turns, flown outside the area: every lane runs on by the radius past the area's edge
  // (so it is straight over the whole area), which the operator's margin must allow.
  plan.turn_radius_m = std::min(p.max_turn_radius_m, p.area_margin_m);
  if (n > 1) plan.turn_radius_m = std::min(plan.turn_radius_m, 0.5 * plan.lane_spacing_m);
  const LaneChain chain{plan.lanes, ext[u], plan.turn_radius_m};
  const double total = chain.length();
  const sim::LegLimits lim{p.speed_mps, p.accel_mps2, p.yaw_rate_dps, p.sample_hz};
  const bool smooth = plan.turn_radius_m > 0.0;
  // The split estimates each drone's time with the model of the flight it flies.
  auto piece_time = [&](double s0, double s1) {
    const auto wps = piece_waypoints(chain, plan.depot, s0, s1);
    return smooth ? sim::smooth_path_time_s(wps, lim, plan.turn_radius_m)
                  : stop_and_go_time_s(wps, p);
  };

  // Min-max split into contiguous pieces: bisection on the makespan T; for a given T each drone
  // takes the longest piece it can fly within T (found by bisection on its end).
  auto split = [&](double limit, std::vector<double>& cuts) {
    cuts.assign(1, 0.0);
    double s0 = 0.0;
    for (int d = 0; d < drones && s0 < total; ++d) {
      if (piece_time(s0, total) <= limit) {
        s0 = total;
      } else {
        double lo = s0, hi = total;
        for (int it = 0; it < 60 && hi - lo > 1e-3; ++it) {
          const double mid = 0.5 * (lo + hi);
          (piece_time(s0, mid) <= limit ? lo : hi) = mid;
        }
        if (lo <= s0 + 1e-6) return false;  // cannot even start
        s0 = lo;
      }
      cuts.push_back(s0);
    }
    return s0 >= total - 1e-6;
  };
  std::vector<double> cuts;
  double lo = 0.0, hi = piece_time(0.0, total);
  for (int it = 0; it < 60 && hi - lo > 1e-3; ++it) {
    const double mid = 0.5 * (lo + hi);
    (split(mid, cuts) ? hi : lo) = mid;
  }
  if (!split(hi, cuts)) split(piece_time(0.0, total), cuts);
  cuts.back() = total;
  // A piece's time jumps where its end crosses into the next lane (one more turn), so the greedy
  // split can leave one drone short: move each inner cut to even out its two neighbours.
  for (int pass = 0; pass < 8 && cuts.size() > 2; ++pass) {
    for (std::size_t c = 1; c + 1 < cuts.size(); ++c) {
      double lo_s = cuts[c - 1], hi_s = cuts[c + 1];
      for (int it = 0; it < 60 && hi_s - lo_s > 1e-3; ++it) {
        const double mid = 0.5 * (lo_s + hi_s);
        (piece_time(cuts[c - 1], mid) < piece_time(mid, cuts[c + 1]) ? lo_s : hi_s) = mid;
      }
      const double cand = 0.5 * (lo_s + hi_s);
      const double before =
          std::max(piece_time(cuts[c - 1], cuts[c]), piece_time(cuts[c], cuts[c + 1]));
      const double after = std::max(piece_time(cuts[c - 1], cand), piece_time(cand, cuts[c + 1]));
      if (after <= before + 1e-9) cuts[c] = cand;
    }
  }

  for (int d = 0; d < drones; ++d) {
    DroneRecon dr;
    dr.id = d;
    if (d + 1 < static_cast<int>(cuts.size())) {
      dr.waypoints = piece_waypoints(chain, plan.depot, cuts[d], cuts[d + 1]);
      for (const auto& wp : dr.waypoints) dr.lanes += wp.capture ? 1 : 0;
      dr.flight = smooth ? sim::fly_smooth_path(dr.waypoints, lim, plan.turn_radius_m)
                         : sim::fly_straight_legs(dr.waypoints, lim);
      dr.captures = sim::trigger_by_distance(dr.flight, plan.trigger_spacing_m);
      dr.length_m = dr.flight.length_m();
      dr.time_s = dr.flight.duration_s();
    }
    plan.recon_time_s = std::max(plan.recon_time_s, dr.time_s);
    plan.drones.push_back(std::move(dr));
  }
  return plan;
}

}  // namespace sweepmap::recon
