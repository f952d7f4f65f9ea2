#pragma once
/// \file
/// Small value types shared by every stage. Frames are right-handed, Z up, metres (DESIGN §1).

#include <algorithm>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <limits>

namespace sweepmap {

using Vec3f = Eigen::Vector3f;
using Vec3d = Eigen::Vector3d;
using Vec3i = Eigen::Vector3i;
using Vec2d = Eigen::Vector2d;

/// Axis-aligned box in metres. Empty when min > max on any axis.
struct Aabb {
  Vec3d min = Vec3d::Constant(std::numeric_limits<double>::infinity());
  Vec3d max = Vec3d::Constant(-std::numeric_limits<double>::infinity());

  bool empty() const { return (min.array() > max.array()).any(); }
  void extend(const Vec3d& p) {
    min = min.cwiseMin(p);
    max = max.cwiseMax(p);
  }
  Vec3d size() const { return empty() ? Vec3d::Zero() : Vec3d(max - min); }
  Vec3d center() const { return 0.5 * (min + max); }
  bool contains(const Vec3d& p) const {
    return (p.array() >= min.array()).all() && (p.array() <= max.array()).all();
  }
};

inline constexpr double kPi = 3.14159265358979323846;
inline constexpr double deg2rad(double deg) {
  return deg * kPi / 180.0;
}
/// Distance from `p` to the segment [a, b] (to `a` when the segment is a point).
inline double point_segment_distance(const Vec3d& p, const Vec3d& a, const Vec3d& b) {
  const Vec3d ab = b - a;
  const double len2 = ab.squaredNorm();
  const double t = len2 > 0.0 ? std::clamp((p - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
  return (p - (a + t * ab)).norm();
}
inline constexpr double rad2deg(double rad) {
  return rad * 180.0 / kPi;
}

}  // namespace sweepmap
