#pragma once
/// \file
/// Marching-cubes extraction of the TSDF zero level and a PLY writer. The case table is built
/// by our own code at start-up, not copied: per cube face the crossing edges are joined into
/// segments (an ambiguous face always separates its negative corners, so the two cubes sharing
/// it agree), segments are chained into loops and each loop is fanned into triangles. Meshes
/// are closed wherever the TSDF is observed, vertices are shared between cubes, triangles are
/// counter-clockwise seen from outside (the positive side).

#include <sweepmap/map/tsdf.hpp>

#include <array>
#include <cstdint>
#include <filesystem>
#include <vector>

namespace sweepmap::map {

/// A triangle mesh with per-vertex normals, in the map's frame.
struct SurfaceMesh {
  std::vector<Vec3f> vertices;
  std::vector<Vec3f> normals;  ///< unit, pointing to the free (positive) side
  std::vector<Vec3i> triangles;

  double area_m2() const;
  /// True when every edge is shared by exactly two triangles, with opposite directions.
  bool closed() const;
};

struct MeshParams {
  /// Cubes with a corner weight below this are skipped (0: any observed corner counts).
  float min_weight = 0.f;
};

/// Extracts the zero level of the TSDF (cubes whose eight corners are all observed).
SurfaceMesh extract_mesh(const TsdfMap& tsdf, const MeshParams& params = {});

/// Writes binary little-endian PLY (x y z nx ny nz float, faces as uchar count + int indices),
/// adding `offset_m` to every vertex (e.g. TsdfMap::origin_m for the scene file's frame).
/// Writes to a temporary file and renames it; throws InputError when the path is not writable.
void write_ply(const SurfaceMesh& mesh, const std::filesystem::path& path,
               const Vec3d& offset_m = Vec3d::Zero());

/// The generated case table: for each of the 256 sign patterns (bit i set when corner i is
/// negative; corner i at (i & 1, (i >> 1) & 1, (i >> 2) & 1)) the triangles as triples of cube
/// edge ids (0..11), terminated by −1. Exposed for tests.
const std::array<std::array<std::int8_t, 16>, 256>& marching_cubes_table();
/// Corner pair of each of the 12 cube edges.
const std::array<std::array<int, 2>, 12>& marching_cubes_edges();

}  // namespace sweepmap::map
