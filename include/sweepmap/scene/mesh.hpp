#pragma once
/// \file
/// The triangle soup every stage that needs geometry works on: shared vertices, triangles, one
/// unit normal per face. Coordinates are float in a recentred frame; `origin_m` (double) is the
/// offset back to the scene file's own frame, so `world = local + origin_m` without loss of
/// precision even for national-grid coordinates.

#include <sweepmap/core/types.hpp>

#include <cstddef>
#include <vector>

namespace sweepmap::scene {

struct TriangleMesh {
  std::vector<Vec3f> vertices;      ///< local frame, metres
  std::vector<Vec3i> triangles;     ///< indices into vertices, counter-clockwise
  std::vector<Vec3f> face_normals;  ///< unit normal per triangle (right-hand rule)
  Vec3d origin_m = Vec3d::Zero();   ///< local → file frame: add this

  std::size_t num_triangles() const { return triangles.size(); }
  std::size_t num_vertices() const { return vertices.size(); }

  /// Corner `k` (0..2) of triangle `t`.
  const Vec3f& corner(std::size_t t, int k) const { return vertices[triangles[t][k]]; }
  /// Area of triangle `t` in m².
  double area(std::size_t t) const {
    const Vec3d a = corner(t, 0).cast<double>();
    return 0.5 * (corner(t, 1).cast<double>() - a).cross(corner(t, 2).cast<double>() - a).norm();
  }
  /// Bounding box in the local frame.
  Aabb bounds() const {
    Aabb box;
    for (const auto& v : vertices) box.extend(v.cast<double>());
    return box;
  }
  Vec3d to_file_frame(const Vec3f& local) const { return local.cast<double>() + origin_m; }
  Vec3f to_local(const Vec3d& file) const { return (file - origin_m).cast<float>(); }

  /// Recomputes face_normals from the vertices (zero vector for a degenerate face).
  void compute_face_normals() {
    face_normals.resize(triangles.size());
    for (std::size_t t = 0; t < triangles.size(); ++t) {
      const Vec3f n = (corner(t, 1) - corner(t, 0)).cross(corner(t, 2) - corner(t, 0));
      const float len = n.norm();
      face_normals[t] = len > 0.f ? Vec3f(n / len) : Vec3f::Zero();
    }
  }
  /// Appends another mesh given in the same local frame.
  void append(const TriangleMesh& other) {
    const int base = static_cast<int>(vertices.size());
    vertices.insert(vertices.end(), other.vertices.begin(), other.vertices.end());
    for (const auto& t : other.triangles) triangles.push_back(t + Vec3i::Constant(base));
    face_normals.insert(face_normals.end(), other.face_normals.begin(), other.face_normals.end());
  }
};

}  // namespace sweepmap::scene
