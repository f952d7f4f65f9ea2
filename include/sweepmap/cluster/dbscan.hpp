#pragma once
/// \file
/// Perception-aware DBSCAN over the targets M_t (DESIGN §2, thesis §4.3, eqs 4.6–4.8): clusters
/// grow through dense voxels (4.6) whose normal agrees with the cluster's running mean normal
/// (cosine distance below min(μ_d + 2σ_d, τ), 4.7–4.8), so each cluster is a surface one sweep
/// can observe. Small clusters merge into the most similar adjacent cluster, else are dropped.
///
/// Deterministic for a given input order: seeds are ordered by flatness then index, and every
/// neighbour query returns its points in a fixed order.

#include <sweepmap/core/types.hpp>

#include <algorithm>
#include <cstdint>
#include <span>
#include <vector>

namespace sweepmap::cluster {

/// How neighbours within the radius are found.
enum class NeighbourIndex : std::uint8_t {
  VoxelGrid = 0,  ///< a hash of cells one radius wide
  PclKdTree = 1,  ///< pcl::KdTreeFLANN radius search
  /// The voxel hash itself (default: measured fastest): blocks of 8³ voxels with an occupancy
  /// bit per voxel, queried row by row over the ball's integer stencil. Needs the points to be
  /// distinct voxel centres (as analysis targets are) and a radius of at most 8 voxels; falls
  /// back to VoxelGrid otherwise.
  VoxelLattice = 2,
};

struct DbscanParams {
  /// Neighbourhood radius σ of the density rule, in voxels (thesis: σ = 6).
  double radius_voxels = 6.0;
  /// Density threshold ε (4.6): a voxel is a core voxel when more than this many targets lie
  /// within the radius. < 0: the thesis's ε = 10·v_s with v_s in metres (rounded up, ≥ 2).
  int min_neighbours = -1;
  double tau = 0.4;  ///< absolute tolerance τ on the cosine distance (4.8)
  /// The relative tolerance μ_d + 2σ_d is only applied once a cluster has this many members
  /// (before, μ_d = σ_d = 0 would admit nothing), and never below `min_relative_tolerance`
  /// (a truncated distribution would otherwise ratchet its own tolerance down; 0.2 measured
  /// best on recon priors, whose frontier normals are noisy).
  int warmup_members = 30;
  double min_relative_tolerance = 0.2;
  /// Merge step: clusters with fewer members join the adjacent cluster (a member within the
  /// radius) whose mean normal is closest, if that cosine distance is below `merge_max_cosine`;
  /// else they are dropped.
  int min_cluster_size = 40;
  double merge_max_cosine = 0.6;
  /// Take seeds in order of local normal agreement (mean cosine distance of the neighbours'
  /// normals, ties by index) rather than input order. Off by default: on recon priors it split
  /// facades into more clusters (measured on the block scene, tests/cluster).
  bool seed_by_flatness = false;
  /// Boundary refinement after the merge (off by default): each clustered point whose cosine
  /// distance to its own cluster's mean normal is at least `reassign_min_cosine` moves to the
  /// cluster, among those within the radius, whose mean normal is closest (Jacobi passes, so the
  /// result does not depend on the visiting order). Growth is greedy: a cluster seeded near an
  /// edge takes voxels of the other side while its mean normal is still settling, and this gives
  /// them back. Measured on recon priors of the block scene (tests/cluster), with the mean-
  /// direction normals for unobserved voxels: purity 0.929 → 0.937; with today's free-moment
  /// normals (analysis::UnobservedNormal::FreeMoment) the corners already face their facades and
  /// it gives 0.965 → 0.962.
  int reassign_passes = 0;
  double reassign_min_cosine = 0.05;
  /// Edge clusters (off by default): a cluster whose mean normal is within
  /// `edge_bisector_max_deg` of the bisector of two bigger adjacent clusters meeting at 60° or
  /// more is the edge between them (at a building's vertical edge the frontier normals of a
  /// recon prior point diagonally). Its members go to the side most of their neighbours are on
  /// (the closer mean normal breaks ties), so two facades are never one cluster. Measured on the
  /// block scene's prior with mean-direction normals: facade purity 0.929 → 0.936; with the
  /// free-moment normals 0.965 → 0.955, and the sweeps see fewer of their targets (0.93 →
  /// 0.92): the diagonal voxels are beyond θ_t from a facade's sweep. On the recon prior with
  /// lanes spaced for resolution a corner cluster took 42 voxels of the second facade without
  /// it; but on the bunker it changed the sweeps so that a transit flew 1.41 m from the true
  /// scene (safety radius 1.5 m), so it stays off until the planner's margins are fixed.
  bool split_edge_clusters = false;
  /// Speed only, the clusters are the same either way: during the expansion (with the
  /// VoxelLattice index), a candidate rejected with a cosine distance above τ by a margin is left
  /// out of the neighbour queries until the cluster's mean normal has turned by that margin.
  bool hide_far_candidates = true;
  double edge_bisector_max_deg = 20.0;
  NeighbourIndex index = NeighbourIndex::VoxelLattice;
};

/// One cluster C_i.
struct Cluster {
  int id = 0;
  std::vector<std::uint32_t> members;  ///< indices into the input arrays, ascending
  Vec3d mean_normal = Vec3d::UnitZ();  ///< n_c (unit)
  Vec3d centroid = Vec3d::Zero();
  double mu_d = 0.0, sigma_d = 0.0;  ///< cosine-distance distribution to n_c
};

struct Clustering {
  std::vector<int> labels;        ///< per input point: cluster id, −1 noise or dropped
  std::vector<Cluster> clusters;  ///< ids 0..n−1, in order of their seeds
  std::size_t noise = 0;          ///< points in no cluster (not dense, or dropped)
  std::size_t merged = 0;         ///< small clusters merged into a neighbour
  std::size_t dropped = 0;        ///< small clusters dropped
  std::size_t reassigned = 0;     ///< points moved by the boundary refinement
  std::size_t edge_split = 0;     ///< edge clusters split between their two neighbours
  std::size_t hidden = 0;         ///< candidates hidden from the queries (hide_far_candidates)
  int min_neighbours = 0;         ///< the ε used
  double seconds = 0.0;
  double index_seconds = 0.0;  ///< of which building the neighbour index + queries
};

/// Clusters points (map frame, m) with unit normals. `voxel_size_m` scales the radius and ε.
Clustering perception_dbscan(std::span<const Vec3d> positions, std::span<const Vec3f> normals,
                             double voxel_size_m, const DbscanParams& params = {});

/// Cosine distance d_α of eq 4.7.
inline double cosine_distance(const Vec3d& a, const Vec3d& b) {
  return 1.0 - a.dot(b) / std::max(1e-12, a.norm() * b.norm());
}

}  // namespace sweepmap::cluster
