#pragma once
// A strict Wavefront OBJ geometry reader in double precision. assimp reads coordinates as float,
// which smears national-grid coordinates (446 000 m has a float spacing of 3 cm), so OBJ files
// go through this reader instead; it also names the line of every error.
#include <sweepmap/core/types.hpp>

#include <filesystem>
#include <vector>

namespace sweepmap::scene::detail {

struct RawGeometry {
  std::vector<Vec3d> points;
  std::vector<Vec3i> triangles;
  std::size_t non_triangles_dropped = 0;  // point and line elements
};

/// Reads `v` and `f` records (polygons fan-triangulated, negative indices allowed, `v/vt/vn`
/// forms accepted; materials, groups and texture data ignored). Throws InputError naming the
/// file and line on malformed numbers, out-of-range indices and non-finite coordinates.
RawGeometry read_obj(const std::filesystem::path& path);

}  // namespace sweepmap::scene::detail
