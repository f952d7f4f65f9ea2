// Analysis of real recon priors: roofs well observed, facades poorly, the underside of the
// bunker roof and of the bridge deck accessible-unobserved, normals towards free space.
#include "analysis/recon_fixture.hpp"
#include "test_util.hpp"

#include <sweepmap/analysis/analysis.hpp>
#include <sweepmap/core/error.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <tuple>
#include <utility>

namespace sweepmap::analysis {
namespace {

struct Tally {
  int n = 0, well = 0, poor = 0, unobserved = 0, along = 0;
  int targets_along = 0;  ///< targets with a normal within 60°
};

/// Classified voxels inside the box, and how many have a normal within 30° of `dir`.
Tally tally(const Analysis& a, const Aabb& box, const Vec3d& dir) {
  Tally t;
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (!box.contains(a.positions[i])) continue;
    ++t.n;
    t.well += a.kinds[i] == VoxelKind::WellObserved;
    t.poor += a.kinds[i] == VoxelKind::PoorlyObserved;
    t.unobserved += a.kinds[i] == VoxelKind::Unobserved;
    t.along += a.normals[i].cast<double>().dot(dir) > std::cos(deg2rad(30.0));
    if (a.is_target(i)) t.targets_along += a.normals[i].cast<double>().dot(dir) > 0.5;
  }
  return t;
}

/// Unobserved voxels in the box whose normal leads out from under the slab: towards the open
/// side (the sign of (p − centre)·side) or downwards.
std::pair<int, int> out_from_under(const Analysis& a, const Aabb& b, const Vec3d& centre,
                                   const Vec3d& side) {
  int n = 0, out = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (!b.contains(a.positions[i]) || a.kinds[i] != VoxelKind::Unobserved) continue;
    const double s = (a.positions[i] - centre).dot(side);
    if (std::abs(s) < 0.5) continue;
    ++n;
    const Vec3d nn = a.normals[i].cast<double>();
    out += (nn.dot(side) * s > 0.0 || nn.z() < -0.5) ? 1 : 0;
  }
  return {n, out};
}

Aabb box(const Vec3d& lo, const Vec3d& hi) {
  Aabb b;
  b.extend(lo);
  b.extend(hi);
  return b;
}

class BlockAnalysis : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    prior_ = new test::Prior(test::recon_prior(test::block_scene(), 0.25, 2));
  }
  static void TearDownTestSuite() {
    delete prior_;
    prior_ = nullptr;
  }
  static test::Prior* prior_;
};
test::Prior* BlockAnalysis::prior_ = nullptr;

TEST_F(BlockAnalysis, RoofWellFacadesPoorlyObserved) {
  AnalysisParams p;
  p.range_m = prior_->range_m;
  const Analysis a = analyse(*prior_->tsdf, *prior_->esdf, p);
  ASSERT_GT(a.surface, 1000u);
  const Tally roof = tally(a, box({-8, -4, 7.5}, {8, 4, 8.5}), Vec3d::UnitZ());
  const Tally east = tally(a, box({9.5, -4, 1.5}, {10.5, 4, 6.5}), Vec3d::UnitX());
  const Tally south = tally(a, box({-8, -6.5, 1.5}, {8, -5.5, 6.5}), -Vec3d::UnitY());
  ASSERT_GT(roof.n, 200);
  EXPECT_GT(roof.well, 0.9 * roof.n) << roof.well << " of " << roof.n;
  EXPECT_GT(roof.along, 0.9 * roof.n);
  // Facades: seen from the side lanes at best (some parts within R at < 45°), most of each is
  // a target; target normals face out of the building (those of unobserved voxels lean up:
  // they lie on the boundary of the carved space, which slants away from a facade's foot).
  const Tally west = tally(a, box({-10.5, -4, 1.5}, {-9.5, 4, 6.5}), -Vec3d::UnitX());
  const Tally north = tally(a, box({-8, 5.5, 1.5}, {8, 6.5, 6.5}), Vec3d::UnitY());
  int n = 0, targets = 0;
  for (const Tally& f : {east, south, west, north}) {
    ASSERT_GT(f.n, 50);
    n += f.n;
    targets += f.poor + f.unobserved;
    EXPECT_GT(f.poor + f.unobserved, 0.4 * f.n) << f.poor << "+" << f.unobserved << " of " << f.n;
    // (0.55 with stop-and-go recon turns; the rounded turns move the photos a little and one
    // facade's unobserved-voxel normals then lean up more: 37 % within the angle.)
    EXPECT_GT(f.targets_along, 0.33 * (f.poor + f.unobserved))
        << "facade target normals: " << f.targets_along << " of " << f.poor + f.unobserved;
  }
  EXPECT_GT(targets, 0.7 * n) << targets << " of " << n;
  EXPECT_EQ(a.targets(), a.poorly_observed + a.unobserved);
  const Targets t = targets_of(a);
  EXPECT_EQ(t.size(), a.targets());
  // The thesis's mean-direction rule agrees on this scene.
  p.rule = PoorRule::MeanDirection;
  const Analysis m = analyse(*prior_->tsdf, *prior_->esdf, p);
  const Tally mroof = tally(m, box({-8, -4, 7.5}, {8, 4, 8.5}), Vec3d::UnitZ());
  const Tally meast = tally(m, box({9.5, -4, 1.5}, {10.5, 4, 6.5}), Vec3d::UnitX());
  EXPECT_GT(mroof.well, 0.9 * mroof.n);
  EXPECT_GT(meast.poor + meast.unobserved, 0.8 * meast.n);
}

TEST_F(BlockAnalysis, DeterministicAndWritesPly) {
  const Analysis a = analyse(*prior_->tsdf, *prior_->esdf);
  const Analysis b = analyse(*prior_->tsdf, *prior_->esdf);
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); i += 97) {
    EXPECT_EQ(a.voxels[i], b.voxels[i]);
    EXPECT_EQ(a.normals[i], b.normals[i]);
  }
  test::ScratchDir dir;
  write_analysis_ply(dir.path() / "targets.ply", a);
  std::ifstream in(dir.path() / "targets.ply", std::ios::binary);
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, "ply");
  // A region of interest keeps only what lies inside it.
  AnalysisParams p;
  p.region = box({0, -30, -1}, {30, 30, 30});
  const Analysis r = analyse(*prior_->tsdf, *prior_->esdf, p);
  for (const auto& q : r.positions) EXPECT_GE(q.x(), 0.0);
  EXPECT_LT(r.size(), a.size());
}

TEST(Analysis, BunkerRoofUndersideIsAccessibleUnobserved) {
  const test::Prior prior = test::recon_prior(scene::make_bunker({}), 0.25, 1);
  const Analysis a = analyse(*prior.tsdf, *prior.esdf);
  // Main roof slab: 16 × 12 m centred at x = −4, underside z = 4 (block below is 12 × 8);
  // the overhang strip along y = +5..+6 under it.
  const Tally under = tally(a, box({-10, 4.1, 3.0}, {2, 6.0, 4.0}), -Vec3d::UnitZ());
  // Raised block: underside z = 2.5 over x 10..16, y −3..3.
  const Tally raised = tally(a, box({10.8, -2.2, 1.6}, {15.2, 2.2, 2.5}), -Vec3d::UnitZ());
  EXPECT_GT(under.unobserved, 0.8 * under.n);
  EXPECT_GT(under.unobserved, 50);
  EXPECT_GT(raised.unobserved, 0.8 * raised.n);
  EXPECT_GT(raised.unobserved, 30);
  const auto [n, out] =
      out_from_under(a, box({10.8, -2.2, 1.6}, {15.2, 2.2, 2.5}), {13, 0, 2}, Vec3d::UnitY());
  EXPECT_GT(out, 0.65 * n) << out << " of " << n;
}

TEST(Analysis, BridgeDeckUndersideIsAccessibleUnobserved) {
  const test::Prior prior = test::recon_prior(scene::make_bridge({}), 0.3, 1);
  const Analysis a = analyse(*prior.tsdf, *prior.esdf);
  const Tally under = tally(a, box({-15, -2.5, 7.0}, {15, 2.5, 8.0}), -Vec3d::UnitZ());
  EXPECT_GT(under.unobserved, 0.9 * under.n);
  EXPECT_GT(under.unobserved, 100);
  const auto [n, out] =
      out_from_under(a, box({-15, -2.5, 7.0}, {15, 2.5, 8.0}), {0, 0, 7.5}, Vec3d::UnitY());
  EXPECT_GT(out, 0.8 * n) << out << " of " << n;
}

TEST(Analysis, TargetsWhereTheGroundEndsAreIgnored) {
  // An L of ground (the quadrant x, y > 0 has none: a terrain cut off inside the area, as
  // survey meshes are) with a block on it, and a slab 3 m up reaching out over the edge. The
  // recon's rays that miss carve the quadrant free down to the floor and no further, so along
  // the quadrant the voxels under the floor show as accessible unobserved targets.
  scene::TriangleMesh mesh;
  scene::add_ground(mesh, {-30, -30, 0}, {30, 0, 0});
  scene::add_ground(mesh, {-30, 0, 0}, {0, 30, 0});
  scene::add_box(mesh, {-20, -20, 0}, {-10, -12, 6});
  scene::add_box(mesh, {-3, 10, 3}, {4, 16, 3.5});
  const test::Prior prior = test::recon_prior(mesh, 0.3, 1);
  const auto to_quadrant = [](const Vec3d& q) {
    return Vec2d(std::max(0.0, -q.x()), std::max(0.0, -q.y())).norm();
  };
  const auto count = [&](const Analysis& a, double within_m) {
    int edge = 0, block = 0, slab = 0;
    for (std::size_t i = 0; i < a.size(); ++i) {
      if (!a.is_target(i)) continue;
      const Vec3d& q = a.positions[i];
      const bool under_slab = q.x() > -3.5 && q.x() < 4.5 && q.y() > 9.5 && q.y() < 16.5;
      // (Within 3 m of the slab the columns over the void are not open: it stands above them.)
      const bool near_slab = q.x() > -6 && q.x() < 7 && q.y() > 7 && q.y() < 19;
      edge +=
          to_quadrant(q) < within_m && std::abs(q.x()) < 28 && std::abs(q.y()) < 28 && !near_slab;
      block += q.x() > -22 && q.x() < -8 && q.y() > -22 && q.y() < -10;
      slab += under_slab && q.z() > 2.0 && q.z() < 3.2;
    }
    return std::tuple{edge, block, slab};
  };
  AnalysisParams p;
  p.range_m = prior.range_m;
  const Analysis off = analyse(*prior.tsdf, *prior.esdf, p);
  p.open_floor_z_m = 0.0;
  p.open_column_border_m = 2.0;
  const Analysis on = analyse(*prior.tsdf, *prior.esdf, p);
  const auto [edge_off, block_off, slab_off] = count(off, 1.5);
  const auto [edge_on, block_on, slab_on] = count(on, 1.5);
  EXPECT_GT(edge_off, 40) << "the cut edge should show targets without the rule";
  EXPECT_EQ(edge_on, 0);
  EXPECT_GT(on.beyond_edge, static_cast<std::size_t>(edge_off));
  // The block's facades, 10 m from the edge, keep every target; so does the slab's underside,
  // over the ground and over the void alike (it stands above the floor).
  EXPECT_GT(block_off, 200);
  EXPECT_EQ(block_on, block_off);
  EXPECT_GT(slab_off, 100);
  EXPECT_EQ(slab_on, slab_off);
  EXPECT_EQ(on.size() + on.beyond_edge, off.size());
}

TEST(Analysis, AirInAShellsShadowIsATargetDownToItsFloor) {
  // A slab 12 m up, 16 × 16 m, over open ground. The nadir recon sees the ground under its
  // edges obliquely and leaves its shadow unknown: a pyramid of air under the slab whose faces
  // run down from its rim, most of them farther from any surface the recon saw than the surface
  // gap (4 voxels), so only the rule for shadows makes them targets.
  scene::TriangleMesh mesh;
  scene::add_ground(mesh, {-30, -30, 0}, {30, 30, 0});
  scene::add_box(mesh, {-8, -8, 12}, {8, 8, 12.5});
  const test::Prior prior = test::recon_prior(mesh, 0.3, 1);
  AnalysisParams p;
  p.range_m = prior.range_m;
  const Analysis off = analyse(*prior.tsdf, *prior.esdf, p);
  p.shadow_depth_m = prior.range_m;
  const Analysis on = analyse(*prior.tsdf, *prior.esdf, p);
  const auto count = [](const Analysis& a) {
    int deep = 0, outside = 0;
    for (std::size_t i = 0; i < a.size(); ++i) {
      if (a.kinds[i] != VoxelKind::Unobserved) continue;
      const Vec3d& q = a.positions[i];
      // (The slab's voxels reach half a voxel or so past its rim.)
      const bool under = std::abs(q.x()) < 9.0 && std::abs(q.y()) < 9.0 && q.z() < 12.0;
      deep += under && q.z() > 1.5 && q.z() < 10.0;
      outside += !under;
    }
    return std::pair{deep, outside};
  };
  const auto [deep_off, outside_off] = count(off);
  const auto [deep_on, outside_on] = count(on);
  EXPECT_LT(deep_off, 100) << "the surface gap alone keeps the shadow's faces out";
  EXPECT_GT(deep_on, 500);
  EXPECT_GT(deep_on, 5 * std::max(deep_off, 1));
  // Nothing is added outside the shadow, and what the gap rule lists stays listed.
  EXPECT_EQ(outside_on, outside_off);
  EXPECT_EQ(on.well_observed, off.well_observed);
  EXPECT_EQ(on.poorly_observed, off.poorly_observed);
  // Their normals lead out of the shadow: down or out past the rim, never up into the slab.
  int up = 0, n = 0;
  for (std::size_t i = 0; i < on.size(); ++i) {
    const Vec3d& q = on.positions[i];
    if (on.kinds[i] != VoxelKind::Unobserved || std::abs(q.x()) > 8.5 || std::abs(q.y()) > 8.5 ||
        q.z() < 1.5 || q.z() > 10.0)
      continue;
    ++n;
    up += on.normals[i].z() > 0.3f;
  }
  EXPECT_LT(up, n / 20) << up << " of " << n;

  // A shallower limit keeps the shadow's top only: a voxel counts when its column meets the slab
  // within 3 m, so the faces from 9 m up stay targets and those lower down are left as without.
  p.shadow_depth_m = 3.0;
  const Analysis shallow = analyse(*prior.tsdf, *prior.esdf, p);
  const auto bands = [](const Analysis& a) {
    int low = 0, high = 0;
    for (std::size_t i = 0; i < a.size(); ++i) {
      const Vec3d& q = a.positions[i];
      if (a.kinds[i] != VoxelKind::Unobserved || std::abs(q.x()) > 9.0 || std::abs(q.y()) > 9.0)
        continue;
      low += q.z() > 1.5 && q.z() < 8.5;
      high += q.z() > 9.2 && q.z() < 10.8;
    }
    return std::pair{low, high};
  };
  const auto [low_off, high_off] = bands(off);
  const auto [low_shallow, high_shallow] = bands(shallow);
  const auto [low_on, high_on] = bands(on);
  EXPECT_EQ(low_shallow, low_off);
  EXPECT_GT(low_on, low_off + 200);
  EXPECT_GT(high_shallow, high_off + 50);
  EXPECT_EQ(high_shallow, high_on);
}

TEST(Analysis, RejectsBadParameters) {
  const map::TsdfMap m;
  const map::Esdf e(m);
  AnalysisParams p;
  p.theta_t_deg = 95.0;
  EXPECT_THROW(analyse(m, e, p), InputError);
}

}  // namespace
}  // namespace sweepmap::analysis
