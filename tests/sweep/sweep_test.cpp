// Sweeps: the stand-off formula (4.12) and the geometry (4.9–4.11) on analytic walls, stacked
// passes for a tall wall, rotation around an obstacle, and on a real recon prior of a block:
// axes parallel to the facades, never inside the safety radius, targets in view.
#include "analysis/recon_fixture.hpp"

#include <sweepmap/analysis/analysis.hpp>
#include <sweepmap/cluster/dbscan.hpp>
#include <sweepmap/core/error.hpp>
#include <sweepmap/sweep/sweep.hpp>

#include <gtest/gtest.h>

#include <array>
#include <cmath>

namespace sweepmap::sweep {
namespace {

/// Solid half-space x < 0 (a wall facing +x), plus optional boxes.
class WallField : public map::DistanceField {
 public:
  std::vector<Aabb> boxes;
  std::optional<map::DistanceSample> query(const Vec3d& p) const override {
    map::DistanceSample s{p.x(), Vec3d::UnitX()};
    for (const Aabb& b : boxes) {
      const Vec3d q = (p - b.center()).cwiseAbs() - 0.5 * b.size();
      const double out = q.cwiseMax(0.0).norm();
      const double d = out + std::min(q.maxCoeff(), 0.0);
      if (d < s.distance_m) s.distance_m = d;
    }
    s.distance_m = std::min(s.distance_m, max_distance_m());
    return s;
  }
  double max_distance_m() const override { return 50.0; }
};

/// One cluster of points on the wall x = 0 over y ∈ [−w/2, w/2], z ∈ [z0, z1].
struct WallCluster {
  std::vector<Vec3d> p;
  std::vector<Vec3f> n;
  cluster::Clustering c;
  WallCluster(double w, double z0, double z1, double vs) {
    cluster::Cluster cl;
    for (double y = -0.5 * w; y <= 0.5 * w + 1e-9; y += vs)
      for (double z = z0; z <= z1 + 1e-9; z += vs) {
        cl.members.push_back(static_cast<std::uint32_t>(p.size()));
        p.emplace_back(0.0, y, z);
        n.push_back(Vec3f::UnitX());
      }
    cl.mean_normal = Vec3d::UnitX();
    Vec3d sum = Vec3d::Zero();
    for (const auto& q : p) sum += q;
    cl.centroid = sum / static_cast<double>(p.size());
    c.clusters.push_back(cl);
    c.labels.assign(p.size(), 0);
  }
};

TEST(Sweeps, StandoffFormulaAndGeometryOnAWall) {
  const double vs = 0.2;
  const WallCluster w(20.0, 0.0, 6.0, vs);
  const WallField field;
  SweepParams p;
  const SweepSet set = make_sweeps(w.c, w.p, w.n, vs, field, p);
  ASSERT_EQ(set.sweeps.size(), 1u);
  const Sweep& s = set.sweeps[0];
  // h* = 3 m across a horizontal pass: the vertical FoV (55°); plus the 20·v_s inflation.
  const double expected = 3.0 / std::tan(deg2rad(27.5)) + 20.0 * vs;
  EXPECT_NEAR(s.standoff_m, expected, 1e-6);
  EXPECT_NEAR(s.standoff_m, standoff_for(3.0, 55.0) + 4.0, 1e-9);
  EXPECT_NEAR(s.half_length_m, 10.0, 1e-6);
  EXPECT_NEAR(s.half_height_m, 3.0, 1e-6);
  EXPECT_EQ(s.passes, 1);
  EXPECT_NEAR(s.axis.dot(Vec3d::UnitY()), 1.0, 1e-9);
  EXPECT_NEAR(s.entry_m.x(), expected, 1e-6);
  EXPECT_NEAR(s.entry_m.z(), 3.0, 1e-6);
  EXPECT_NEAR(s.entry_m.y(), -10.0, 1e-6);
  EXPECT_NEAR(s.exit_m.y(), 10.0, 1e-6);
  // The camera looks at the wall (−x): pitch 0, world yaw 180°, the body flies along +y.
  EXPECT_NEAR(s.gimbal_pitch_deg, 0.0, 1e-6);
  EXPECT_NEAR(std::abs(s.camera_yaw_deg), 180.0, 1e-6);
  EXPECT_NEAR(s.gimbal_yaw_deg, 90.0, 1e-6);
  EXPECT_NEAR(s.targets_in_view, 1.0, 1e-9);
  EXPECT_EQ(s.rotation_deg, 0.0);
  const traj::Sweep t = s.to_traj();
  EXPECT_EQ(t.entry_m, s.entry_m);
  EXPECT_NEAR(t.normal.dot(Vec3d::UnitX()), 1.0, 1e-9);
  EXPECT_DOUBLE_EQ(t.standoff_m, s.standoff_m);
}

TEST(Sweeps, TallWallBecomesStackedPassesWithinR) {
  const double vs = 0.2;
  const WallCluster w(40.0, 0.0, 30.0, vs);
  const WallField field;
  SweepParams p;
  const SweepSet set = make_sweeps(w.c, w.p, w.n, vs, field, p);
  ASSERT_GE(set.sweeps.size(), 2u);
  const double cap = p.range_m() - p.range_margin_m;
  // Each pass covers ±(d_o − inflation)·tan(27.5°) around its height; together all of 0..30 m.
  std::vector<std::pair<double, double>> bands;
  std::size_t targets = 0;
  for (const Sweep& s : set.sweeps) {
    EXPECT_LE(s.standoff_m, cap + 1e-9);
    EXPECT_EQ(s.passes, static_cast<int>(set.sweeps.size()));
    const double half = (s.standoff_m - 20.0 * vs) * std::tan(deg2rad(27.5));
    bands.emplace_back(s.entry_m.z() - half, s.entry_m.z() + half);
    targets += s.targets;
    EXPECT_GT(s.targets_in_view, 0.95);
  }
  EXPECT_EQ(targets, w.p.size());
  std::sort(bands.begin(), bands.end());
  EXPECT_LE(bands.front().first, 0.0 + 1e-6);
  EXPECT_GE(bands.back().second, 30.0 - 1e-6);
  for (std::size_t i = 1; i < bands.size(); ++i) EXPECT_LT(bands[i].first, bands[i - 1].second);
}

TEST(Sweeps, BlockedSegmentRotatesTheObservationDirection) {
  const double vs = 0.2;
  const WallCluster w(20.0, 0.0, 6.0, vs);
  WallField field;
  // A slab in front of the wall where the straight sweep would fly.
  Aabb slab;
  slab.extend({7.0, -30.0, 2.0});
  slab.extend({13.0, 30.0, 4.0});
  field.boxes.push_back(slab);
  const SweepSet set = make_sweeps(w.c, w.p, w.n, vs, field);
  ASSERT_EQ(set.sweeps.size(), 1u);
  const Sweep& s = set.sweeps[0];
  EXPECT_GT(s.rotation_deg, 0.0);
  EXPECT_GE(s.min_clearance_m, 1.0);
  EXPECT_GT(s.entry_m.z(), 4.0);  // rotated up first: the camera looks down at the wall
  EXPECT_LT(s.gimbal_pitch_deg, 0.0);
  // Nowhere to go: a slab all around → reported as not placed.
  WallField closed;
  Aabb cage;
  cage.extend({0.5, -40.0, -40.0});
  cage.extend({40.0, 40.0, 40.0});
  closed.boxes.push_back(cage);
  const SweepSet none = make_sweeps(w.c, w.p, w.n, vs, closed);
  EXPECT_TRUE(none.sweeps.empty());
  ASSERT_EQ(none.unplaced.size(), 1u);
  EXPECT_FALSE(none.unplaced[0].reason.empty());
}

TEST(Sweeps, RejectsBadParameters) {
  const WallCluster w(4.0, 0.0, 2.0, 0.2);
  const WallField field;
  SweepParams p;
  p.pass_overlap = 1.0;
  EXPECT_THROW(make_sweeps(w.c, w.p, w.n, 0.2, field, p), InputError);
}

using test::facade_of;

TEST(Sweeps, RealPriorSweepsAlongFacadesOutsideTheSafetyRadius) {
  const test::Prior prior = test::recon_prior(test::block_scene(), 0.25, 2);
  analysis::AnalysisParams ap;
  ap.range_m = prior.range_m;
  // The operator's region of interest: the ground's outer edge (the end of the scene, where
  // nothing can be flown) is left out.
  ap.region.extend({-25.0, -25.0, -1.0});
  ap.region.extend({25.0, 25.0, 30.0});
  const analysis::Targets t = analysis::targets_of(analysis::analyse(*prior.tsdf, *prior.esdf, ap));
  const cluster::Clustering c = cluster::perception_dbscan(t.positions, t.normals, t.voxel_size_m);
  SweepParams p;
  const SweepSet set = make_sweeps(c, t.positions, t.normals, t.voxel_size_m, *prior.esdf, p);
  ASSERT_GE(set.sweeps.size(), 4u);
  const std::array<Vec3d, 4> facade_normal{Vec3d::UnitX(), -Vec3d::UnitX(), Vec3d::UnitY(),
                                           -Vec3d::UnitY()};
  int facade_sweeps = 0;
  for (const Sweep& s : set.sweeps) {
    // Independent clearance check along the segment in the ESDF.
    for (int i = 0; i <= 100; ++i) {
      const auto q = prior.esdf->query(s.entry_m + (s.exit_m - s.entry_m) * (i / 100.0));
      ASSERT_TRUE(q.has_value());
      EXPECT_GE(q->distance_m, p.safety_radius_m - 1e-6);
    }
    EXPECT_LE(s.standoff_m, p.range_m() - p.range_margin_m + 1e-9);
    // Sweeps of clusters that lie on one facade ...
    std::array<int, 4> k{};
    const auto& members = c.clusters[s.cluster].members;
    for (const auto m : members)
      if (const int f = facade_of(t.positions[m]); f >= 0) ++k[f];
    const int f = static_cast<int>(std::max_element(k.begin(), k.end()) - k.begin());
    if (k[f] < 0.75 * (k[0] + k[1] + k[2] + k[3]) || k[f] < 300) continue;
    // ... and face it (corner clusters of the frontier face diagonally: not a facade's sweep).
    if (s.normal.dot(facade_normal[f]) < std::cos(deg2rad(30.0))) continue;
    ++facade_sweeps;  // ... run along it
    EXPECT_LT(std::abs(s.axis.dot(facade_normal[f])), std::sin(deg2rad(5.0)))
        << "sweep " << s.id << " on facade " << f;
  }
  EXPECT_GE(facade_sweeps, 4);
  EXPECT_GT(set.targets_in_view, 0.85);
  EXPECT_LE(set.unplaced.size(), 2u);
}

/// Forwards to a field through DistanceField::query only (make_sweeps samples an Esdf itself).
class Forwarding : public map::DistanceField {
 public:
  explicit Forwarding(const map::DistanceField& f) : f_(f) {}
  std::optional<map::DistanceSample> query(const Vec3d& p) const override { return f_.query(p); }
  double max_distance_m() const override { return f_.max_distance_m(); }

 private:
  const map::DistanceField& f_;
};

TEST(Sweeps, SameSweepsOnTheEsdfAsThroughItsQuery) {
  const test::Prior prior = test::recon_prior(test::block_scene(), 0.25, 2);
  analysis::AnalysisParams ap;
  ap.range_m = prior.range_m;
  const analysis::Targets t = analysis::targets_of(analysis::analyse(*prior.tsdf, *prior.esdf, ap));
  const cluster::Clustering c = cluster::perception_dbscan(t.positions, t.normals, t.voxel_size_m);
  const SweepSet direct = make_sweeps(c, t.positions, t.normals, t.voxel_size_m, *prior.esdf);
  const SweepSet through =
      make_sweeps(c, t.positions, t.normals, t.voxel_size_m, Forwarding(*prior.esdf));
  ASSERT_GE(direct.sweeps.size(), 4u);
  ASSERT_EQ(direct.sweeps.size(), through.sweeps.size());
  ASSERT_EQ(direct.unplaced.size(), through.unplaced.size());
  EXPECT_EQ(direct.targets_in_view, through.targets_in_view);
  for (std::size_t i = 0; i < direct.sweeps.size(); ++i) {
    const Sweep &a = direct.sweeps[i], &b = through.sweeps[i];
    EXPECT_EQ(a.cluster, b.cluster);
    EXPECT_EQ(a.entry_m, b.entry_m) << "sweep " << i;
    EXPECT_EQ(a.exit_m, b.exit_m) << "sweep " << i;
    EXPECT_EQ(a.view_dir, b.view_dir) << "sweep " << i;
    EXPECT_EQ(a.min_clearance_m, b.min_clearance_m) << "sweep " << i;
    EXPECT_EQ(a.targets_in_view, b.targets_in_view) << "sweep " << i;
  }
}

}  // namespace
}  // namespace sweepmap::sweep
