#pragma once
// Analytic scenes for the map tests: a wall, a finely tessellated sphere, a box; cameras that
// look at them; and maps integrated from their rendered frames.
#include <sweepmap/map/tsdf.hpp>
#include <sweepmap/scene/procedural.hpp>
#include <sweepmap/sim/camera.hpp>
#include <sweepmap/sim/raycaster.hpp>

#include <cmath>
#include <map>
#include <utility>
#include <vector>

namespace sweepmap::map::test {

/// A square wall in the plane x = x0, ±half in y and z, facing −x.
inline scene::TriangleMesh make_wall(double x0, double half) {
  scene::TriangleMesh m;
  m.vertices = {Vec3f(x0, -half, -half), Vec3f(x0, half, -half), Vec3f(x0, half, half),
                Vec3f(x0, -half, half)};
  m.triangles = {Vec3i(0, 2, 1), Vec3i(0, 3, 2)};
  m.compute_face_normals();
  return m;
}

/// An icosphere: the icosahedron subdivided `levels` times, vertices pushed onto the sphere.
inline scene::TriangleMesh make_sphere(const Vec3d& c, double r, int levels = 5) {
  const double t = (1.0 + std::sqrt(5.0)) / 2.0;
  std::vector<Vec3d> v = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0},
                          {0, -1, t}, {0, 1, t}, {0, -1, -t}, {0, 1, -t},
                          {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
  for (auto& p : v) p.normalize();
  std::vector<Vec3i> f = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
                          {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                          {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
                          {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
  for (int l = 0; l < levels; ++l) {
    std::map<std::pair<int, int>, int> mid;
    auto midpoint = [&](int a, int b) {
      const auto key = std::minmax(a, b);
      const auto it = mid.find(key);
      if (it != mid.end()) return it->second;
      v.push_back((v[a] + v[b]).normalized());
      return mid[key] = static_cast<int>(v.size()) - 1;
    };
    std::vector<Vec3i> next;
    for (const auto& tri : f) {
      const int a = midpoint(tri[0], tri[1]), b = midpoint(tri[1], tri[2]),
                cc = midpoint(tri[2], tri[0]);
      next.push_back({tri[0], a, cc});
      next.push_back({tri[1], b, a});
      next.push_back({tri[2], cc, b});
      next.push_back({a, b, cc});
    }
    f = std::move(next);
  }
  scene::TriangleMesh m;
  for (const auto& p : v) m.vertices.push_back((c + r * p).cast<float>());
  m.triangles = f;
  m.compute_face_normals();
  return m;
}

inline sim::CameraPose look_from(const Vec3d& position, const Vec3d& target) {
  const Vec3d d = (target - position).normalized();
  sim::CameraPose pose;
  pose.position_m = position;
  pose.body_yaw_deg = rad2deg(std::atan2(d.y(), d.x()));
  pose.gimbal_pitch_deg = rad2deg(std::asin(std::clamp(d.z(), -1.0, 1.0)));
  return pose;
}

/// Six cameras around `c` at distance `dist` (±x, ±y, ±z, the vertical ones slightly tilted).
inline std::vector<sim::CameraPose> six_views(const Vec3d& c, double dist) {
  std::vector<sim::CameraPose> poses;
  for (const Vec3d& dir : {Vec3d(1, 0, 0), Vec3d(-1, 0, 0), Vec3d(0, 1, 0), Vec3d(0, -1, 0),
                           Vec3d(0.05, 0, 1).normalized(), Vec3d(-0.05, 0, -1).normalized()}) {
    poses.push_back(look_from(c + dist * dir, c));
  }
  return poses;
}

inline void integrate_views(TsdfMap& map, const scene::TriangleMesh& mesh,
                            const std::vector<sim::CameraPose>& poses) {
  const sim::RayCaster caster(mesh);
  const sim::CameraIntrinsics k;
  for (const auto& pose : poses) map.integrate(sim::render(caster, k, pose));
}

/// Calls f(x, d) with the interpolated zero crossing x between every pair of observed
/// neighbouring voxels (along x, y, z) whose distances change sign.
template <typename F>
void for_each_crossing(const TsdfMap& map, F&& f) {
  const auto& layer = map.layer();
  for (const auto& [b, block] : layer.blocks()) {
    for (int li = 0; li < kBlockVoxels; ++li) {
      const TsdfVoxel& a = block->at(li);
      if (!a.observed()) continue;
      const Vec3i g = TsdfLayer::global_voxel(b, li);
      for (int axis = 0; axis < 3; ++axis) {
        const TsdfVoxel* n = layer.find_voxel(g + Vec3i::Unit(axis));
        if (!n || !n->observed() || (a.distance_m < 0.f) == (n->distance_m < 0.f)) continue;
        const double t = a.distance_m / (a.distance_m - n->distance_m);
        Vec3d x = layer.voxel_center(g);
        x[axis] += t * layer.voxel_size();
        f(x, axis);
      }
    }
  }
}

}  // namespace sweepmap::map::test
