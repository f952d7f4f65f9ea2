// Descent layers: a tall tower sets the recon's altitude far above a low block the depth range
// cannot reach; lower grids, planned on the prior alone, see the block and stay clear.
#include <sweepmap/recon/run.hpp>
#include <sweepmap/scene/procedural.hpp>

#include <gtest/gtest.h>

namespace sweepmap::recon {
namespace {

int observed_roof_voxels(const map::TsdfMap& m, int& total) {
  int seen = 0;
  total = 0;
  for (double x = -8; x <= 8; x += 1.0) {
    for (double y = -4; y <= 4; y += 1.0) {
      ++total;
      const auto* v = m.observed_voxel_at({x, y, 8.0});
      seen += v && std::abs(v->distance_m) <= m.voxel_size() ? 1 : 0;
    }
  }
  return seen;
}

TEST(ReconDescent, LowerGridsSeeWhatTheFirstCouldNotAndStayClear) {
  scene::TriangleMesh mesh;
  scene::add_ground(mesh, {-40, -40, 0}, {40, 40, 0});
  scene::add_box(mesh, {-10, -6, 0}, {10, 6, 8});       // the low block
  scene::add_box(mesh, {-38, -38, 0}, {-32, -32, 70});  // the tower: recon at 75 m
  const sim::RayCaster world(mesh);
  Area area;
  area.min_xy = Vec2d(-40, -40);
  area.max_xy = Vec2d(40, 40);
  area.top_z_m = 70.0;
  ReconRunParams p;
  p.tsdf.voxel_size_m = 0.5;
  p.tsdf.max_range_m = 44.8;
  p.descent.clearance_m = 5.0;

  p.descent.max_layers = 0;
  const ReconRun flat = run_recon(world, area, 2, p);
  p.descent.max_layers = 4;
  const ReconRun deep = run_recon(world, area, 2, p);

  int total = 0;
  EXPECT_TRUE(flat.descent.empty());
  const int flat_roof = observed_roof_voxels(flat.map, total);
  EXPECT_LT(flat_roof, total / 10) << "the roof is 67 m down";
  ASSERT_FALSE(deep.descent.empty());
  EXPECT_LT(deep.descent.front().altitude_m, 75.0 - 20.0);
  const int deep_roof = observed_roof_voxels(deep.map, total);
  EXPECT_GT(deep_roof, 0.8 * total);
  EXPECT_GT(deep.frames, flat.frames);
  EXPECT_GT(deep.plan.recon_time_s, flat.plan.recon_time_s);

  // Planned on the prior, checked against the truth: every recon sample keeps well clear of it.
  double min_clearance = 1e9;
  for (const auto& d : deep.plan.drones) {
    ASSERT_FALSE(d.flight.samples.empty());
    for (std::size_t i = 1; i < d.flight.samples.size(); ++i)
      EXPECT_GE(d.flight.samples[i].t_s, d.flight.samples[i - 1].t_s);
    for (const auto& s : d.flight.samples)
      min_clearance = std::min(
          min_clearance, static_cast<double>(world.closest_point(s.p.cast<float>()).distance_m));
    // Photos stay in time order and within the flight.
    for (const auto& c : d.captures) EXPECT_LE(c.t_s, d.flight.duration_s() + 1e-9);
    // Every drone ends where it started (the depot).
    EXPECT_LT((d.flight.samples.back().p - deep.plan.depot).norm(), 1e-6);
  }
  EXPECT_GT(min_clearance, 3.0);
  // The same inputs give the same recon.
  const ReconRun again = run_recon(world, area, 2, p);
  EXPECT_EQ(again.frames, deep.frames);
  EXPECT_DOUBLE_EQ(again.plan.recon_time_s, deep.plan.recon_time_s);
}

}  // namespace
}  // namespace sweepmap::recon
