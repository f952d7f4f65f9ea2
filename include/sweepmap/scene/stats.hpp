#pragma once
/// \file
/// Scene statistics for `sweepmap info` and for defaults that an operator would read off a map
/// (flight altitude, area of interest).

#include <sweepmap/scene/mesh.hpp>

namespace sweepmap::scene {

struct SceneStats {
  std::size_t triangles = 0;
  std::size_t vertices = 0;
  Aabb bounds_local;     ///< in the mesh's local frame
  Aabb bounds_file_m;    ///< in the scene file's frame (after axis, unit and scale)
  double area_m2 = 0.0;  ///< total surface area
  /// Ground height (file frame): the lowest height at which a large share of the upward-facing
  /// area lies; the lowest point when nothing faces up.
  double ground_height_m = 0.0;
};

SceneStats compute_stats(const TriangleMesh& mesh);

}  // namespace sweepmap::scene
