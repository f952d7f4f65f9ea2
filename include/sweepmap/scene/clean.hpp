#pragma once
/// \file
/// Mesh clean-up shared by the loader and the procedural scenes: join identical vertices, drop
/// degenerate triangles (repeated corners or zero area), recompute face normals.

#include <sweepmap/scene/mesh.hpp>

namespace sweepmap::scene {

struct CleanStats {
  std::size_t vertices_merged = 0;
  std::size_t degenerate_dropped = 0;
};

/// Cleans `mesh` in place. Vertices are joined when bit-identical; a triangle is degenerate when
/// two corners coincide or its area is below `min_area_m2`.
CleanStats clean_mesh(TriangleMesh& mesh, double min_area_m2 = 1e-12);

}  // namespace sweepmap::scene
