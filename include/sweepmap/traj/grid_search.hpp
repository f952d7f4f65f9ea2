#pragma once
/// \file
/// Geometric A* on a lattice over the distance field: the transit planner's fallback where the
/// kinodynamic search gives up (tight gaps, a start at speed next to a wall). Cells are
/// 26-connected, a cell is free when the field is known there and at least the required
/// clearance (safety radius + margin, fading near the ends) from every surface, and the path is
/// shortened by line-of-sight pruning. The polyline is then timed and smoothed by the B-spline
/// optimiser like an A* result.

#include <sweepmap/map/distance_field.hpp>
#include <sweepmap/traj/types.hpp>

#include <vector>

namespace sweepmap::traj {

struct GridSearchParams {
  double cell_m = 0.4;          ///< lattice spacing
  double margin_m = 0.3;        ///< clearance beyond the safety radius
  double search_margin_m = 30;  ///< search box = endpoints' box grown by this (z ≥ ground)
  std::size_t max_cells = 600000;
};

struct GridPath {
  bool found = false;
  std::size_t expanded = 0;
  std::vector<Vec3d> points;  ///< start, pruned corners, goal
};

/// Shortest lattice path from `start` to `goal` keeping clearance (unknown space is blocked).
GridPath grid_search(const map::DistanceField& field, const Vec3d& start, const Vec3d& goal,
                     const TrajParams& params, const GridSearchParams& grid = {});

/// Is the segment a → b clear (sampled every 0.1 m) with the clearance grid_search keeps?
bool grid_segment_clear(const map::DistanceField& field, const Vec3d& a, const Vec3d& b,
                        const Vec3d& start, const Vec3d& goal, const TrajParams& params,
                        double margin_m);

}  // namespace sweepmap::traj
