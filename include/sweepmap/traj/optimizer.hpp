#pragma once
/// \file
/// B-spline optimisation of one transit with Ceres (after Fast-Planner; thesis §4.5). The free
/// unknowns are the interior control points of a uniform cubic B-spline; the first and last three
/// are fixed by the boundary states (position, velocity, zero acceleration), so a transit joins
/// the sweeps before and after it with C² continuity. Costs: smoothness (jerk), ESDF collision
/// (safety radius + margin, evaluated on the curve), velocity and acceleration feasibility on
/// the derivative control points (convex hull: bounding them bounds the curve), and fidelity to
/// reference points. Two passes: shape (on the A* timing), then the path is re-timed with the
/// time-optimal profile (speed_profile.hpp) and refitted; while the limits do not hold the time
/// is re-allocated (knot span stretched) and the spline optimised again.

#include <sweepmap/map/distance_field.hpp>
#include <sweepmap/traj/bspline.hpp>
#include <sweepmap/traj/kinodynamic_astar.hpp>
#include <sweepmap/traj/types.hpp>

#include <vector>

namespace sweepmap::traj {

struct TransitResult {
  UniformBspline spline;
  bool feasible = false;        ///< |v| ≤ v_max and |a| ≤ a_max (control-point bounds)
  bool collision_free = false;  ///< field distance ≥ safety radius on dense samples
  double max_speed_bound_mps = 0.0, max_accel_bound_mps2 = 0.0;
  double min_clearance_m = 0.0;  ///< by the distance field
  int reallocations = 0;
};

/// Optimises a transit from `start` to `goal` (zero acceleration at both) that follows `path`
/// (e.g. the kinodynamic A* result, positions every `path_step_s`).
TransitResult optimize_transit(const map::DistanceField& field, const std::vector<Vec3d>& path,
                               double path_step_s, const KinoState& start, const KinoState& goal,
                               const TrajParams& params);

/// Minimum field distance along the spline on samples every knot/4 (−inf if any is unknown).
double spline_min_clearance(const map::DistanceField& field, const UniformBspline& spline);

}  // namespace sweepmap::traj
