#pragma once
/// \file
/// Loading scene meshes through assimp: OBJ, PLY, STL, glTF/GLB, Collada (DAE), FBX, AC3D and the
/// other formats assimp reads, into one Z-up, metric TriangleMesh.
///
/// Axes: formats that declare their own convention are converted by it (glTF/GLB are Y-up by
/// specification, Collada declares `up_axis` and a unit, FBX carries axis and unit metadata).
/// Formats without one (OBJ, PLY, STL, AC3D, FBX without metadata) are taken as Z-up unless
/// `up = UpAxis::Y`. `scale` multiplies after that. Every error names the file and the problem.

#include <sweepmap/scene/mesh.hpp>

#include <filesystem>
#include <string>

namespace sweepmap::scene {

/// Which axis of a file points up, for files that do not say (`Auto`: the file's own convention
/// where it has one, else Z).
enum class UpAxis { Auto, Z, Y };

struct LoadOptions {
  UpAxis up = UpAxis::Auto;
  double scale = 1.0;         ///< applied after the axis and unit conversion
  bool recenter = true;       ///< recentre (in double) on the bounding-box centre of XY, min Z
  double max_extent_m = 1e5;  ///< larger scenes are rejected as absurd (100 km)
};

/// What the loader did, for logs and `sweepmap info`.
struct LoadReport {
  std::string format;                  ///< file extension, lower case, without the dot
  std::string up_rule;                 ///< how the up axis was decided, e.g. "collada up_axis Z_UP"
  double unit_scale_m = 1.0;           ///< metres per file unit applied (before `scale`)
  std::size_t meshes = 0;              ///< assimp meshes instanced (after node transforms)
  std::size_t degenerate_dropped = 0;  ///< zero-area or repeated-index triangles removed
  std::size_t non_triangles_dropped = 0;  ///< points and lines in the file, ignored
  std::size_t vertices_merged = 0;        ///< duplicates joined
};

struct LoadedScene {
  TriangleMesh mesh;
  LoadReport report;
  std::filesystem::path path;
};

/// Loads `path`. Throws InputError naming the file on a missing, unreadable, malformed or empty
/// file, NaN/Inf coordinates, or an extent above `max_extent_m`.
LoadedScene load_scene(const std::filesystem::path& path, const LoadOptions& options = {});

/// Parses the `--up` value of the CLI ("auto", "z", "y"); throws InputError otherwise.
UpAxis parse_up_axis(const std::string& text);

}  // namespace sweepmap::scene
