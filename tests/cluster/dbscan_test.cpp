// Perception-aware DBSCAN: on analytic point sets (two planes at an edge, a curved wall, noise)
// and on the targets of a real recon prior of a block, scored against the generator's facades.
#include "analysis/recon_fixture.hpp"

#include <sweepmap/analysis/analysis.hpp>
#include <sweepmap/cluster/dbscan.hpp>
#include <sweepmap/core/error.hpp>

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <map>

namespace sweepmap::cluster {
namespace {

struct Points {
  std::vector<Vec3d> p;
  std::vector<Vec3f> n;
  std::vector<int> label;
  void add(const Vec3d& q, const Vec3d& normal, int l) {
    p.push_back(q);
    n.push_back(normal.cast<float>());
    label.push_back(l);
  }
};

/// Two 10 × 6 m walls meeting at an edge along z (x = 0 facing −x, y = 0 facing −y), on a
/// 0.2 m grid, plus scattered noise points.
Points corner(double vs) {
  Points s;
  for (double a = 0.0; a <= 10.0; a += vs)
    for (double z = 0.0; z <= 6.0; z += vs) {
      s.add({0.0, a, z}, -Vec3d::UnitX(), 0);
      if (a > 0.0) s.add({a, 0.0, z}, -Vec3d::UnitY(), 1);
    }
  for (int i = 0; i < 5; ++i) s.add({30.0 + 7.0 * i, 30.0, 3.0}, Vec3d::UnitZ(), 2);
  return s;
}

/// Majority share of generator labels in every cluster, weighted by cluster size.
double purity(const Clustering& c, const std::vector<int>& truth, int ignore = -1) {
  std::size_t agree = 0, total = 0;
  for (const auto& cl : c.clusters) {
    std::map<int, std::size_t> count;
    std::size_t n = 0;
    for (const auto m : cl.members) {
      if (truth[m] == ignore) continue;
      ++count[truth[m]];
      ++n;
    }
    std::size_t best = 0;
    for (const auto& [l, k] : count) best = std::max(best, k);
    agree += best;
    total += n;
  }
  return total ? static_cast<double>(agree) / total : 0.0;
}

TEST(PerceptionDbscan, TwoWallsAtAnEdgeAreTwoClusters) {
  const double vs = 0.2;
  const Points s = corner(vs);
  for (const auto index :
       {NeighbourIndex::VoxelLattice, NeighbourIndex::VoxelGrid, NeighbourIndex::PclKdTree}) {
    DbscanParams p;
    p.index = index;
    const Clustering c = perception_dbscan(s.p, s.n, vs, p);
    ASSERT_EQ(c.clusters.size(), 2u);
    EXPECT_GE(purity(c, s.label), 0.999);
    for (const auto& cl : c.clusters) EXPECT_GT(cl.members.size(), 1400u);
    // The isolated points are noise, never a cluster.
    for (std::size_t i = s.p.size() - 5; i < s.p.size(); ++i) EXPECT_EQ(c.labels[i], -1);
    EXPECT_GE(c.noise, 5u);
    EXPECT_EQ(c.min_neighbours, 2);  // ε = 10·v_s with v_s = 0.2 m
  }
}

TEST(PerceptionDbscan, CurvedWallSplitsOnlyByTau) {
  // A quarter cylinder of radius 12 m: the normal turns 90° gradually. τ = 0.4 (53°) bounds
  // the spread of one cluster, so the arc needs a few clusters, each within τ of its mean.
  const double vs = 0.2, r = 12.0;
  Points s;
  for (double a = 0.0; a <= 0.5 * kPi; a += vs / r)
    for (double z = 0.0; z <= 4.0; z += vs) {
      const Vec3d n(std::cos(a), std::sin(a), 0.0);
      s.add(r * n + Vec3d(0, 0, z), n, 0);
    }
  DbscanParams p;
  p.tau = 0.4;
  const Clustering c = perception_dbscan(s.p, s.n, vs, p);
  ASSERT_GE(c.clusters.size(), 1u);
  EXPECT_LE(c.clusters.size(), 4u);
  EXPECT_LT(c.noise, s.p.size() / 50);
  for (const auto& cl : c.clusters) {
    for (const auto m : cl.members)
      EXPECT_LT(cosine_distance(s.n[m].cast<double>(), cl.mean_normal), 0.4 + 1e-9);
  }
}

TEST(PerceptionDbscan, EdgeClusterGoesToTheTwoWalls) {
  // A strip of diagonal normals along the vertical edge where the two walls meet (what a recon
  // prior's frontier looks like at a building's corner): without the split it is a cluster of
  // its own touching both walls; with it, its points join the wall they are next to.
  const double vs = 0.2;
  Points s = corner(vs);
  const Vec3d diagonal = Vec3d(-1.0, -1.0, 0.0).normalized();
  for (int i = 1; i <= 3; ++i)
    for (int j = 1; j <= 3; ++j)
      for (double z = 0.0; z <= 6.0; z += vs) s.add({-vs * i, -vs * j, z}, diagonal, 2);
  DbscanParams p;
  p.split_edge_clusters = false;
  const Clustering before = perception_dbscan(s.p, s.n, vs, p);
  p.split_edge_clusters = true;
  const Clustering after = perception_dbscan(s.p, s.n, vs, p);
  EXPECT_EQ(before.clusters.size(), 3u);
  EXPECT_EQ(before.edge_split, 0u);
  ASSERT_EQ(after.clusters.size(), 2u);
  EXPECT_EQ(after.edge_split, 1u);
  for (const auto& cl : after.clusters)  // still a wall's normal
    EXPECT_LT(std::min(cosine_distance(cl.mean_normal, -Vec3d::UnitX()),
                       cosine_distance(cl.mean_normal, -Vec3d::UnitY())),
              0.05);
}

TEST(PerceptionDbscan, SmallClustersMergeOrDrop) {
  const double vs = 0.2;
  Points s = corner(vs);
  // A small patch touching wall 0 with a slightly different normal: merges into it.
  for (double y = 4.0; y < 5.0; y += vs)
    for (double z = 2.0; z < 3.0; z += vs)
      s.add({-0.2, y, z}, Vec3d(-1.0, 0.0, 0.75).normalized(), 0);
  // A small patch far away: dropped.
  for (double y = 0.0; y < 1.0; y += vs)
    for (double z = 0.0; z < 1.0; z += vs) s.add({20.0, y, z}, Vec3d::UnitX(), 3);
  DbscanParams p;
  const Clustering c = perception_dbscan(s.p, s.n, vs, p);
  EXPECT_EQ(c.clusters.size(), 2u);
  EXPECT_GE(c.merged, 1u);
  EXPECT_GE(c.dropped, 1u);
  EXPECT_EQ(c.labels.back(), -1);
}

TEST(PerceptionDbscan, LatticeIndexMatchesTheGridAndFallsBack) {
  // On voxel centres the lattice index finds the neighbours the cell hash finds (up to points at
  // exactly the radius, which the lattice's integer test keeps), so the clusters agree; off the
  // lattice (shifted points) it falls back to the cell hash.
  const double vs = 0.2;
  Points s = corner(vs);
  for (auto& q : s.p) q = (q / vs).array().round().matrix() * vs + Vec3d::Constant(0.5 * vs);
  DbscanParams lattice, grid;
  lattice.index = NeighbourIndex::VoxelLattice;
  grid.index = NeighbourIndex::VoxelGrid;
  const Clustering a = perception_dbscan(s.p, s.n, vs, lattice);
  const Clustering b = perception_dbscan(s.p, s.n, vs, grid);
  ASSERT_EQ(a.clusters.size(), 2u);
  ASSERT_EQ(a.clusters.size(), b.clusters.size());
  for (std::size_t k = 0; k < a.clusters.size(); ++k)
    EXPECT_NEAR(static_cast<double>(a.clusters[k].members.size()),
                static_cast<double>(b.clusters[k].members.size()),
                0.01 * static_cast<double>(b.clusters[k].members.size()));
  std::vector<Vec3d> shifted(s.p);
  for (auto& q : shifted) q += Vec3d(0.03, 0.0, 0.0);
  const Clustering c = perception_dbscan(shifted, s.n, vs, lattice);
  EXPECT_EQ(c.clusters.size(), 2u);
}

TEST(PerceptionDbscan, HidingFarCandidatesChangesNothing) {
  // On a real recon prior (facades, roofs, ground meeting at edges), the expansion with far
  // candidates hidden from the lattice queries takes exactly the decisions of the full test.
  const test::Prior prior = test::recon_prior(test::block_scene(), 0.25, 2);
  analysis::AnalysisParams ap;
  ap.range_m = prior.range_m;
  const analysis::Targets t = analysis::targets_of(analysis::analyse(*prior.tsdf, *prior.esdf, ap));
  ASSERT_GT(t.size(), 1000u);
  for (const double tau : {0.4, 0.15}) {
    DbscanParams on, off;
    on.index = off.index = NeighbourIndex::VoxelLattice;
    on.tau = off.tau = tau;
    off.hide_far_candidates = false;
    const Clustering a = perception_dbscan(t.positions, t.normals, t.voxel_size_m, on);
    const Clustering b = perception_dbscan(t.positions, t.normals, t.voxel_size_m, off);
    EXPECT_GT(a.hidden, 100u) << "tau " << tau;
    EXPECT_EQ(b.hidden, 0u);
    EXPECT_EQ(a.labels, b.labels) << "tau " << tau;
    ASSERT_EQ(a.clusters.size(), b.clusters.size());
    for (std::size_t k = 0; k < a.clusters.size(); ++k) {
      EXPECT_EQ(a.clusters[k].members, b.clusters[k].members);
      EXPECT_EQ(a.clusters[k].mean_normal, b.clusters[k].mean_normal);
    }
  }
}

TEST(PerceptionDbscan, DeterministicAndChecksInput) {
  const Points s = corner(0.2);
  const Clustering a = perception_dbscan(s.p, s.n, 0.2), b = perception_dbscan(s.p, s.n, 0.2);
  EXPECT_EQ(a.labels, b.labels);
  std::vector<Vec3f> short_normals(s.n.begin(), s.n.end() - 1);
  EXPECT_THROW(perception_dbscan(s.p, short_normals, 0.2), InputError);
  EXPECT_THROW(perception_dbscan(s.p, s.n, 0.0), InputError);
}

using test::facade_of;

TEST(PerceptionDbscan, RealPriorFacadesArePureClusters) {
  const test::Prior prior = test::recon_prior(test::block_scene(), 0.25, 2);
  analysis::AnalysisParams ap;
  ap.range_m = prior.range_m;
  // The free-moment normals (not yet the pipeline's default: see analysis.hpp).
  ap.unobserved_normal = analysis::UnobservedNormal::FreeMoment;
  ap.unobserved_normal_radius = 5;
  const analysis::Targets t = analysis::targets_of(analysis::analyse(*prior.tsdf, *prior.esdf, ap));
  ASSERT_GT(t.size(), 1000u);
  std::vector<int> truth(t.size());
  for (std::size_t i = 0; i < t.size(); ++i) truth[i] = facade_of(t.positions[i]);
  for (const auto index :
       {NeighbourIndex::VoxelLattice, NeighbourIndex::VoxelGrid, NeighbourIndex::PclKdTree}) {
    DbscanParams p;
    p.index = index;
    const Clustering c = perception_dbscan(t.positions, t.normals, t.voxel_size_m, p);
    // Issue 5: purity ≥ 0.95 against the generator's facades. The completed depth carves the
    // block about 1 m deep at its vertical edges, so the frontier there bends diagonally; with
    // the unobserved normals as the first moment of the free space over 11³ voxels
    // (analysis::UnobservedNormal::FreeMoment) those voxels face their facade: measured 0.965
    // (0.929 with the mean unit direction over 7³). The analytic walls above reach 1.0.
    EXPECT_GE(purity(c, truth), 0.95);
    // No cluster spans two facades, and each facade is mostly one cluster.
    std::array<std::map<int, std::size_t>, 4> by_facade;
    std::array<std::size_t, 4> facade_total{};
    for (std::size_t i = 0; i < t.size(); ++i) {
      if (truth[i] < 0) continue;
      ++facade_total[truth[i]];
      if (c.labels[i] >= 0) ++by_facade[truth[i]][c.labels[i]];
    }
    for (int f = 0; f < 4; ++f) {
      std::size_t best = 0;
      for (const auto& [cl, k] : by_facade[f]) best = std::max(best, k);
      EXPECT_GT(best, 0.65 * facade_total[f])
          << "facade " << f << ": " << best << " of " << facade_total[f];
    }
    for (const auto& cl : c.clusters) {
      std::array<std::size_t, 4> k{};
      for (const auto m : cl.members)
        if (truth[m] >= 0) ++k[truth[m]];
      std::sort(k.begin(), k.end());
      EXPECT_LT(k[2], 0.3 * cl.members.size() + 5) << "cluster " << cl.id << " spans facades";
    }
  }
}

}  // namespace
}  // namespace sweepmap::cluster
