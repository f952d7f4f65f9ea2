#pragma once
/// \file
/// Audit of a planned trajectory against the ground truth, independent of the map the planner
/// used: clearance of every sample to the true mesh (Embree closest point through
/// sim::RayCaster) and of every step between samples (ray cast), the dynamic limits at every
/// sample, and the efficiency — duration ÷ the time-optimal bound for the same geometric path.
/// It reads the ground truth, so it lives in eval: the planner never includes it.

#include <sweepmap/sim/raycaster.hpp>
#include <sweepmap/traj/types.hpp>

namespace sweepmap::eval {

struct ValidationParams {
  double safety_radius_m = 1.0;
  double v_max_mps = 2.0;
  double a_max_mps2 = 0.9;
  double limit_tolerance = 1.01;        ///< |v| ≤ tol·v_max and |a| ≤ tol·a_max pass
  Vec3d mesh_offset_m = Vec3d::Zero();  ///< added to sample positions to get mesh-local ones
};

/// Builds the validation parameters from the planner's.
inline ValidationParams validation_params(const traj::TrajParams& p) {
  ValidationParams v;
  v.safety_radius_m = p.safety_radius_m;
  v.v_max_mps = p.v_max_mps;
  v.a_max_mps2 = p.a_max_mps2;
  return v;
}

struct Validation {
  std::size_t samples = 0;
  double min_clearance_m = 0.0;  ///< smallest sample-to-mesh distance
  int clearance_violations = 0;  ///< samples closer than the safety radius
  int crossings = 0;             ///< sample-to-sample steps that pass through the mesh
  double max_speed_mps = 0.0, max_accel_mps2 = 0.0;
  int speed_violations = 0, accel_violations = 0;
  double duration_s = 0.0;
  double time_bound_s = 0.0;  ///< time-optimal bound along the same path
  double efficiency = 0.0;    ///< duration_s / time_bound_s (≥ 1; 1 is optimal)
  double sweep_s = 0.0;       ///< time on sweeps (at their mandated speed in both)
  /// The same ratio over the transits alone: (duration − sweep time) / (bound − sweep time).
  double transit_efficiency = 0.0;

  bool ok() const {
    return clearance_violations == 0 && crossings == 0 && speed_violations == 0 &&
           accel_violations == 0;
  }
};

/// The time-optimal bound: the fastest timing of the samples' path with |v| ≤ v_max on transits,
/// the sweep's own (mandated) speed on sweeps, |a| ≤ a_max (tangential and normal together),
/// starting and ending at the trajectory's speeds. On straight pieces this is the trapezoidal
/// (bang-bang) profile.
double time_optimal_bound_s(const traj::DroneTrajectory& traj, double v_max_mps, double a_max_mps2);

Validation validate(const traj::DroneTrajectory& traj, const sim::RayCaster& mesh,
                    const ValidationParams& params);

}  // namespace sweepmap::eval
