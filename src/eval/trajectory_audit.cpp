// Ground-truth audit of trajectories: clearance, limits, efficiency.
#include <sweepmap/eval/trajectory_audit.hpp>
#include <sweepmap/traj/speed_profile.hpp>

#include <tbb/blocked_range.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <cmath>
#include <limits>

namespace sweepmap::eval {
using namespace sweepmap::traj;

double time_optimal_bound_s(const DroneTrajectory& traj, double v_max_mps, double a_max_mps2) {
  const auto& s = traj.samples;
  if (s.size() < 2) return 0.0;
  std::vector<Vec3d> pts;
  std::vector<double> cap;
  pts.reserve(s.size());
  cap.reserve(s.size());
  for (const TrajSample& x : s) {
    pts.push_back(x.p);
    cap.push_back(x.sweep >= 0 ? std::min(x.v.norm(), v_max_mps) : v_max_mps);
  }
  const SpeedProfile prof =
      time_optimal_profile(pts, cap, a_max_mps2, s.front().v.norm(), s.back().v.norm());
  return prof.duration_s();
}

namespace {
struct Partial {
  double min_clear = std::numeric_limits<double>::infinity();
  int violations = 0, crossings = 0;
};
}  // namespace

Validation validate(const DroneTrajectory& traj, const sim::RayCaster& mesh,
                    const ValidationParams& params) {
  Validation v;
  const auto& s = traj.samples;
  v.samples = s.size();
  v.duration_s = traj.duration_s;
  const Partial total = tbb::parallel_reduce(
      tbb::blocked_range<std::size_t>(0, s.size(), 64), Partial{},
      [&](const tbb::blocked_range<std::size_t>& r, Partial acc) {
        for (std::size_t i = r.begin(); i != r.end(); ++i) {
          const Vec3f p = (s[i].p + params.mesh_offset_m).cast<float>();
          const sim::ClosestPoint c = mesh.closest_point(p);
          acc.min_clear = std::min<double>(acc.min_clear, c.distance_m);
          if (c.distance_m < params.safety_radius_m) ++acc.violations;
          if (i + 1 < s.size()) {
            const Vec3f q = (s[i + 1].p + params.mesh_offset_m).cast<float>();
            if ((q - p).norm() > 0.f && mesh.occluded(p, q - p, 0.f, 1.f)) ++acc.crossings;
          }
        }
        return acc;
      },
      [](Partial a, const Partial& b) {
        a.min_clear = std::min(a.min_clear, b.min_clear);
        a.violations += b.violations;
        a.crossings += b.crossings;
        return a;
      });
  v.min_clearance_m = total.min_clear;
  v.clearance_violations = total.violations;
  v.crossings = total.crossings;
  for (const TrajSample& x : s) {
    const double sp = x.v.norm(), ac = x.a.norm();
    v.max_speed_mps = std::max(v.max_speed_mps, sp);
    v.max_accel_mps2 = std::max(v.max_accel_mps2, ac);
    if (sp > params.limit_tolerance * params.v_max_mps) ++v.speed_violations;
    if (ac > params.limit_tolerance * params.a_max_mps2) ++v.accel_violations;
  }
  v.time_bound_s = time_optimal_bound_s(traj, params.v_max_mps, params.a_max_mps2);
  v.efficiency = v.time_bound_s > 0.0 ? v.duration_s / v.time_bound_s : 1.0;
  for (std::size_t i = 1; i < s.size(); ++i)
    if (s[i].sweep >= 0 && s[i].sweep == s[i - 1].sweep) v.sweep_s += s[i].t_s - s[i - 1].t_s;
  const double transit_bound = v.time_bound_s - v.sweep_s;
  v.transit_efficiency = transit_bound > 1e-6 ? (v.duration_s - v.sweep_s) / transit_bound : 1.0;
  return v;
}

}  // namespace sweepmap::eval
