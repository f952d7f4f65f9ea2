#pragma once
/// \file
/// PLY and OBJ writers (binary little-endian PLY), written atomically. Positions are given in
/// the frame the caller wants in the file (usually the scene file's frame: add `origin_m`).

#include <sweepmap/core/types.hpp>
#include <sweepmap/scene/mesh.hpp>

#include <array>
#include <cstdint>
#include <filesystem>
#include <vector>

namespace sweepmap::io {

using Rgb = std::array<std::uint8_t, 3>;

/// A point cloud: positions (double, written as float after subtracting nothing — callers pass
/// file-frame values; precision is float's), optional normals and colours (same length or empty).
struct PointCloud {
  std::vector<Vec3d> positions;
  std::vector<Vec3f> normals;
  std::vector<Rgb> colors;
};

/// Writes a binary PLY point cloud. Throws InputError on size mismatch or an unwritable path.
void write_ply(const std::filesystem::path& path, const PointCloud& cloud);

/// Writes a triangle mesh as binary PLY (vertices in the file frame: local + origin_m), with
/// optional per-vertex normals.
void write_ply(const std::filesystem::path& path, const scene::TriangleMesh& mesh,
               const std::vector<Vec3f>& vertex_normals = {});

/// Writes a triangle mesh as Wavefront OBJ (vertices in the file frame), with a comment header.
void write_obj(const std::filesystem::path& path, const scene::TriangleMesh& mesh,
               const std::string& comment = "");

}  // namespace sweepmap::io
