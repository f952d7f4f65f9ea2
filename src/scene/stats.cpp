#include <sweepmap/scene/stats.hpp>

#include <algorithm>
#include <cmath>
#include <map>

namespace sweepmap::scene {

SceneStats compute_stats(const TriangleMesh& mesh) {
  SceneStats s;
  s.triangles = mesh.num_triangles();
  s.vertices = mesh.num_vertices();
  s.bounds_local = mesh.bounds();
  if (!s.bounds_local.empty()) {
    s.bounds_file_m.min = s.bounds_local.min + mesh.origin_m;
    s.bounds_file_m.max = s.bounds_local.max + mesh.origin_m;
  }
  // Up-facing area per 0.5 m height bin; the ground candidate is the lowest bin holding at least a
  // quarter of the largest bin's area (a big roof must not win over a smaller, lower ground).
  constexpr double kBin = 0.5;
  struct Bin {
    double area = 0.0, area_z = 0.0;
  };
  std::map<long, Bin> up;
  double best = 0.0;
  for (std::size_t t = 0; t < mesh.num_triangles(); ++t) {
    const double a = mesh.area(t);
    s.area_m2 += a;
    if (mesh.face_normals[t].z() < 0.9f) continue;
    const double z = (mesh.corner(t, 0).z() + mesh.corner(t, 1).z() + mesh.corner(t, 2).z()) / 3.0;
    Bin& bin = up[static_cast<long>(std::floor(z / kBin))];
    bin.area += a;
    bin.area_z += a * z;
    best = std::max(best, bin.area);
  }
  double ground_local = s.bounds_local.empty() ? 0.0 : s.bounds_local.min.z();
  const Vec3d extent = s.bounds_local.size();
  const double footprint = extent.x() * extent.y();
  for (const auto& [key, bin] : up) {
    if (bin.area >= 0.25 * best) {
      // The lowest large up-facing plane, when it lies near the bottom of the scene; a structure
      // without a ground plane (a tower, a bridge model) stands at its lowest point.
      const double z = bin.area_z / bin.area;
      if (bin.area >= 0.02 * footprint && z <= ground_local + std::max(1.0, 0.1 * extent.z())) {
        ground_local = z;
      }
      break;
    }
  }
  s.ground_height_m = ground_local + mesh.origin_m.z();
  return s;
}

}  // namespace sweepmap::scene
