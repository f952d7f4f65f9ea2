// The whole recon on a small scene: the prior sees roofs well and facades poorly (the reason
// for the sweeps), free space is carved, and prior depth modes differ as they should.
#include <sweepmap/recon/run.hpp>
#include <sweepmap/scene/procedural.hpp>

#include <gtest/gtest.h>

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

TEST(ReconRun, DeterministicForASeed) {
  const auto bunker = scene::make_bunker({});
  const sim::RayCaster world(bunker);
  Area area;
  area.min_xy = Vec2d(-20, -20);
  area.max_xy = Vec2d(20, 20);
  area.top_z_m = 5.5;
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

}  // namespace
}  // namespace sweepmap::recon
