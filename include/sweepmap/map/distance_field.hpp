#pragma once
/// \file
/// The query interface the planners use on a map: distance to the nearest surface and its
/// gradient at any point. The ESDF implements it; tests may implement it analytically.

#include <sweepmap/core/types.hpp>

#include <optional>

namespace sweepmap::map {

/// Result of a distance query. `distance_m` is signed (negative inside obstacles) in metres;
/// `gradient` points away from the nearest surface (unit length where defined).
struct DistanceSample {
  double distance_m = 0.0;
  Vec3d gradient = Vec3d::Zero();
};

class DistanceField {
 public:
  virtual ~DistanceField() = default;
  /// Distance and gradient at `p` (trilinear where the field is voxelised), or nullopt where the
  /// field is unknown (unobserved space: planners treat it as occupied).
  virtual std::optional<DistanceSample> query(const Vec3d& p) const = 0;
  /// Distances beyond this are reported as this value (the field's horizon).
  virtual double max_distance_m() const = 0;
};

}  // namespace sweepmap::map
