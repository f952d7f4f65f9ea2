// The whole recon on a small scene: the prior sees roofs well and facades poorly (the reason
// for the sweeps), free space is carved, and prior depth modes differ as they should.
#include <sweepmap/recon/run.hpp>
#include <sweepmap/scene/procedural.hpp>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

namespace sweepmap::recon {
namespace {

struct Observation {
  int voxels = 0, well = 0;
};

/// Voxels of the prior near the given surface points, and how many have a view within R at
/// incidence below 45° in the best-view layer.
Observation observe(const map::TsdfMap& m, const std::vector<Vec3d>& points) {
  Observation o;
  const double cos45 = std::cos(deg2rad(45.0));
  for (const Vec3d& p : points) {
    const auto* v = m.observed_voxel_at(p);
    if (!v || std::abs(v->distance_m) > m.voxel_size()) continue;
    ++o.voxels;
    o.well += v->has_best_view() && v->best_cos() > cos45 ? 1 : 0;
  }
  return o;
}

TEST(ReconRun, RoofsWellObservedFacadesPoorly) {
  // A block 20 × 12 × 8 m in a 60 m square.
  scene::TriangleMesh world_mesh;
  scene::add_ground(world_mesh, {-30, -30, 0}, {30, 30, 0});
  scene::add_box(world_mesh, {-10, -6, 0}, {10, 6, 8});
  const sim::RayCaster world(world_mesh);
  Area area;
  area.min_xy = Vec2d(-30, -30);
  area.max_xy = Vec2d(30, 30);
  area.top_z_m = 8.0;
  ReconRunParams p;
  p.tsdf.voxel_size_m = 0.25;
  const ReconRun run = run_recon(world, area, 2, p);
  EXPECT_GT(run.frames, 8u);

  std::vector<Vec3d> roof, facade;
  for (double x = -8; x <= 8; x += 1.0) {
    for (double y = -4; y <= 4; y += 1.0) roof.emplace_back(x, y, 8.0);
    for (double z = 1.5; z <= 6.5; z += 1.0) facade.emplace_back(x, -6.0, z);
  }
  const Observation r = observe(run.map, roof), f = observe(run.map, facade);
  ASSERT_GT(r.voxels, 0.8 * roof.size());
  EXPECT_GT(r.well, 0.9 * r.voxels) << "roof: " << r.well << " of " << r.voxels;
  EXPECT_LT(f.well, 0.2 * std::max(f.voxels, 1)) << "facade: " << f.well << " of " << f.voxels;
  // Free space above the roof is known.
  const auto* above = run.map.observed_voxel_at({0, 0, 11.0});
  ASSERT_NE(above, nullptr);
  EXPECT_GT(above->distance_m, run.map.voxel_size());
}

/// The area over the procedural bunker: 40 m square, top 5.5 m.
Area bunker_area() {
  Area area;
  area.min_xy = Vec2d(-20, -20);
  area.max_xy = Vec2d(20, 20);
  area.top_z_m = 5.5;
  return area;
}

TEST(ReconRun, DeterministicForASeed) {
  const auto bunker = scene::make_bunker({});
  const sim::RayCaster world(bunker);
  const Area area = bunker_area();
  ReconRunParams p;
  p.tsdf.voxel_size_m = 0.4;
  const ReconRun a = run_recon(world, area, 1, p), b = run_recon(world, area, 1, p);
  ASSERT_EQ(a.frames, b.frames);
  const auto* va = a.map.observed_voxel_at({-4, 0, 4.5});
  const auto* vb = b.map.observed_voxel_at({-4, 0, 4.5});
  ASSERT_NE(va, nullptr);
  ASSERT_NE(vb, nullptr);
  EXPECT_EQ(va->distance_m, vb->distance_m);
  EXPECT_EQ(va->weight, vb->weight);
}

/// Points on the mesh's triangles (a regular barycentric grid per triangle, about `step_m`
/// apart) where the prior holds free space: surfaces the recon carved away.
int carved_surface_points(const map::TsdfMap& m, const scene::TriangleMesh& mesh, double step_m,
                          int* total) {
  int carved = 0;
  *total = 0;
  for (const auto& t : mesh.triangles) {
    const Vec3d a = mesh.vertices[t[0]].cast<double>(), b = mesh.vertices[t[1]].cast<double>(),
                c = mesh.vertices[t[2]].cast<double>();
    const double longest = std::max((b - a).norm(), (c - a).norm());
    const int n = static_cast<int>(std::clamp(std::ceil(longest / step_m), 1.0, 1000.0));
    for (int i = 0; i <= n; ++i) {
      for (int j = 0; i + j <= n; ++j) {
        const Vec3d q =
            a + (b - a) * (static_cast<double>(i) / n) + (c - a) * (static_cast<double>(j) / n);
        const auto* v = m.observed_voxel_at(q);
        if (!v) continue;
        ++*total;
        if (v->distance_m > m.voxel_size()) ++carved;
      }
    }
  }
  return carved;
}

TEST(ReconRun, HeldSurfacesAreNotCarvedByLaterFrames) {
  // A dense recon (front overlap 0.9): each surface is in many frames, and a completed depth that
  // overshoots an edge in one of them carves what the others saw.
  const auto bunker = scene::make_bunker({});
  const sim::RayCaster world(bunker);
  const Area area = bunker_area();
  ReconRunParams p;
  p.tsdf.voxel_size_m = 0.2;
  p.grid.front_overlap = 0.9;
  const ReconRun plain = run_recon(world, area, 2, p);
  p.hold_every_frames = 4;
  const ReconRun held = run_recon(world, area, 2, p);
  ASSERT_EQ(plain.frames, held.frames);
  int total_plain = 0, total_held = 0;
  const int carved_plain = carved_surface_points(plain.map, bunker, 0.1, &total_plain);
  const int carved_held = carved_surface_points(held.map, bunker, 0.1, &total_held);
  ASSERT_GT(total_plain, 1000);
  ASSERT_GT(carved_plain, 0) << "the completion no longer overshoots: this test proves nothing";
  // Measured: 112 938 of 541 034 points without, 90 187 with (70 124 holding every frame); what
  // is left is carved within a batch, before anything held it.
  EXPECT_LT(carved_held, 0.9 * carved_plain)
      << carved_held << " of " << total_held << " true surface points carved with holding, "
      << carved_plain << " of " << total_plain << " without";
}

}  // namespace
}  // namespace sweepmap::recon
