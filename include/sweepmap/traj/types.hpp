#pragma once
/// \file
/// Value types of the trajectory stage (DESIGN §2 Trajectory, thesis §4.5): what a drone is asked
/// to fly (a depot and an ordered list of sweeps), the parameters of the planner, and the timed
/// trajectory it returns. All positions are in the distance field's frame, metres; times in
/// seconds from the start of the drone's flight; angles in degrees (DESIGN §1 conventions).

#include <sweepmap/core/types.hpp>

#include <algorithm>
#include <cmath>
#include <optional>
#include <string>
#include <vector>

namespace sweepmap::traj {

/// One sweep: a straight pass from `entry_m` to `exit_m` flown at constant speed, the camera
/// aimed along −normal (at the surface the sweep observes). Produced by the sweep stage.
struct Sweep {
  Vec3d entry_m = Vec3d::Zero();
  Vec3d exit_m = Vec3d::Zero();
  Vec3d normal = Vec3d::UnitX();  ///< unit surface normal the camera must face (gimbal along −n)
  /// Desired sweep speed. ≤ 0: from the camera trigger (TrajParams::trigger) at `standoff_m`,
  /// or v_max when no stand-off is given either. Always capped by v_max.
  double speed_mps = 0.0;
  double standoff_m = 0.0;  ///< distance from the sweep line to the observed surface
};

/// The camera trigger that fixes the sweep speed: photos at `trigger_hz`, consecutive footprints
/// overlapping by `front_overlap` along the track.
struct TriggerParams {
  double trigger_hz = 1.0;            ///< photos per second
  double front_overlap = 0.8;         ///< fraction of the footprint shared by consecutive photos
  double along_track_fov_deg = 80.0;  ///< FoV along the flight direction (horizontal pass: hfov)
};

/// Speed at which photos taken at the trigger rate overlap by the wanted fraction, for a surface
/// at `standoff_m`, capped by `v_max_mps`.
inline double sweep_speed_mps(double standoff_m, const TriggerParams& t, double v_max_mps) {
  const double footprint_m = 2.0 * standoff_m * std::tan(0.5 * deg2rad(t.along_track_fov_deg));
  const double v = t.trigger_hz * footprint_m * (1.0 - t.front_overlap);
  return std::clamp(v, 0.0, v_max_mps);
}

/// What one drone flies: take off from (a hover point above) the depot, the sweeps in order,
/// then back to `end_m` (the depot unless given). The depot must lie in free space.
struct DroneTask {
  Vec3d depot_m = Vec3d::Zero();
  std::optional<Vec3d> end_m;  ///< where the flight ends; default: the depot
  std::vector<Sweep> sweeps;
};

/// Kinodynamic A* (state = position + velocity, constant-acceleration motion primitives).
struct AstarParams {
  double resolution_m = 0.5;  ///< position grid used to close visited states
  double primitive_s = 0.8;   ///< duration of one motion primitive
  int accel_levels = 2;       ///< per axis: accelerations k/levels·a_max, k = −levels..levels
  double time_weight = 10.0;  ///< ρ in cost = Σ(|a|² + ρ)·τ
  double heuristic_weight = 2.0;    ///< weight on the minimum-time heuristic (> 1: greedier)
  double clearance_margin_m = 0.3;  ///< searched paths keep safety radius + this margin
  double search_margin_m = 25.0;    ///< search box = endpoints' box grown by this (z ≥ ground)
  int max_expansions = 60000;
};

/// Uniform cubic B-spline optimisation (Ceres) and time re-allocation.
struct OptimizerParams {
  double knot_s = 0.25;              ///< target knot span of the spline
  double smoothness_weight = 1.0;    ///< on jerk (third differences of control points)
  double collision_weight = 20.0;    ///< on (safety + margin − distance)₊
  double feasibility_weight = 20.0;  ///< on (|v| − v_lim)₊ and (|a| − a_lim)₊
  double fidelity_weight = 2.0;      ///< on the distance to the re-timed reference points
  double clearance_margin_m = 0.2;   ///< the optimiser keeps safety radius + this margin
  double speed_fraction = 0.96;      ///< re-timing uses this fraction of v_max ...
  double accel_fraction = 0.85;      ///< ... and of a_max, leaving room for the fit
  int max_iterations = 60;           ///< Ceres iterations per solve
  int max_reallocations = 6;         ///< time re-allocation rounds until the limits hold
};

/// Everything the trajectory stage needs. Defaults are the thesis's limits.
struct TrajParams {
  double v_max_mps = 2.0;
  double a_max_mps2 = 0.9;
  double safety_radius_m = 1.0;      ///< minimum distance to any surface, metres
  double sample_hz = 20.0;           ///< output sample rate
  double ground_z_m = 0.0;           ///< the search never goes below ground_z_m + safety radius
  double gimbal_blend_s = 1.0;       ///< gimbal turns between "ahead" and −n over this time
  double min_sweep_speed_mps = 0.1;  ///< slower sweeps are raised to this (with a warning)
  TriggerParams trigger;             ///< fixes the speed of sweeps that do not give one
  AstarParams astar;
  OptimizerParams optimizer;
};

/// One timed sample of the flight. `yaw_deg` is the body heading (along the velocity); the
/// camera's world yaw is yaw_deg + gimbal_yaw_deg, its pitch gimbal_pitch_deg (positive up).
struct TrajSample {
  double t_s = 0.0;
  Vec3d p = Vec3d::Zero();
  Vec3d v = Vec3d::Zero();
  Vec3d a = Vec3d::Zero();
  double yaw_deg = 0.0;
  double gimbal_pitch_deg = 0.0;
  double gimbal_yaw_deg = 0.0;
  int sweep = -1;  ///< index into DroneTask::sweeps while on a sweep, else −1 (transit)
};

/// A piece of the trajectory: a transit (uniform cubic B-spline) or a sweep (straight line at
/// constant velocity). `control_points` and `knot_s` describe a transit's spline.
struct Piece {
  double t0_s = 0.0, t1_s = 0.0;
  int sweep = -1;                     ///< sweep index, −1 for a transit
  std::vector<Vec3d> control_points;  ///< transit: the spline's control points
  double knot_s = 0.0;                ///< transit: knot span
  Vec3d start_m = Vec3d::Zero();      ///< sweep: entry point
  Vec3d velocity = Vec3d::Zero();     ///< sweep: constant velocity
  Vec3d normal = Vec3d::UnitX();      ///< sweep: the surface normal (camera along −normal)
};

/// The trajectory of one drone.
struct DroneTrajectory {
  std::vector<Piece> pieces;
  std::vector<TrajSample> samples;  ///< at TrajParams::sample_hz, first at t = 0, last at the end
  double length_m = 0.0;            ///< flown path length
  double duration_s = 0.0;
  bool ok = true;                     ///< false when a transit could not be planned collision-free
  std::vector<std::string> warnings;  ///< what went wrong, one line each
  /// For every transit that could not be planned safely: the index of the sweep it leads to
  /// (DroneTask::sweeps.size() for the way back to the end point).
  std::vector<int> failed_transits;
};

}  // namespace sweepmap::traj
