#pragma once
/// \file
/// An exact distance field for scenes made of axis-aligned boxes over an optional ground plane,
/// for tests and benchmarks of the planners before (or instead of) a voxel ESDF. Distances are
/// signed (negative inside a box or below the ground) and the gradient is exact.

#include <sweepmap/map/distance_field.hpp>

#include <cmath>
#include <limits>
#include <optional>
#include <vector>

namespace sweepmap::traj {

class BoxField : public map::DistanceField {
 public:
  std::vector<Aabb> boxes;
  std::optional<double> ground_z_m;  ///< the half-space z < ground_z_m is solid
  Aabb known;                        ///< outside this box the field is unknown (empty: all known)
  double horizon_m = 1e9;            ///< distances are capped at this

  /// Signed distance to one box and its gradient.
  static map::DistanceSample box_distance(const Aabb& b, const Vec3d& p) {
    const Vec3d c = b.center(), h = 0.5 * b.size();
    const Vec3d q = (p - c).cwiseAbs() - h;  // per-axis excess over the half size
    const Vec3d sign = (p - c).unaryExpr([](double x) { return x < 0.0 ? -1.0 : 1.0; });
    map::DistanceSample s;
    const Vec3d out = q.cwiseMax(0.0);
    const double out_norm = out.norm();
    if (out_norm > 0.0) {
      s.distance_m = out_norm;
      s.gradient = (out / out_norm).cwiseProduct(sign);
    } else {  // inside: the nearest face
      int axis = 0;
      q.maxCoeff(&axis);
      s.distance_m = q[axis];
      s.gradient = Vec3d::Zero();
      s.gradient[axis] = sign[axis];
    }
    return s;
  }

  std::optional<map::DistanceSample> query(const Vec3d& p) const override {
    if (!known.empty() && !known.contains(p)) return std::nullopt;
    map::DistanceSample best;
    best.distance_m = std::numeric_limits<double>::infinity();
    if (ground_z_m) {
      best.distance_m = p.z() - *ground_z_m;
      best.gradient = Vec3d::UnitZ();
    }
    for (const Aabb& b : boxes) {
      const map::DistanceSample s = box_distance(b, p);
      if (s.distance_m < best.distance_m) best = s;
    }
    if (best.distance_m > horizon_m) {
      best.distance_m = horizon_m;
      if (!std::isfinite(best.distance_m)) best.gradient = Vec3d::Zero();
    }
    return best;
  }
  double max_distance_m() const override { return horizon_m; }
};

}  // namespace sweepmap::traj
