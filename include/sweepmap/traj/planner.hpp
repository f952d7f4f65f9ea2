#pragma once
/// \file
/// The trajectory stage's entry points: one drone's depot + ordered sweeps → one timed,
/// collision-free, dynamically feasible trajectory with gimbal commands (DESIGN §2 Trajectory).
///
/// Structure of a flight: transit (depot → first entry), sweep, transit, sweep, …, transit
/// (last exit → end). Each transit is a kinodynamic A* search from the previous state (position
/// and velocity: the drone leaves a sweep at sweep speed and enters the next one at its speed)
/// followed by the B-spline optimisation (optimizer.hpp). Each sweep is a straight line flown at
/// constant speed — min(the sweep's speed, v_max) — with zero acceleration, so the pieces join
/// with continuous position, velocity and acceleration.
///
/// Gimbal: on a sweep the camera looks along −n; on a transit it looks ahead (gimbal yaw 0,
/// pitch 0), turning between the two over TrajParams::gimbal_blend_s before and after each
/// sweep. The body yaw follows the horizontal velocity.

#include <sweepmap/map/distance_field.hpp>
#include <sweepmap/traj/kinodynamic_astar.hpp>
#include <sweepmap/traj/optimizer.hpp>
#include <sweepmap/traj/types.hpp>

#include <vector>

namespace sweepmap::traj {

/// One transit between two states (zero acceleration at both): A* then the optimiser.
struct TransitPlan {
  TransitResult result;
  KinoPath search;
  bool ok = false;
  bool used_grid_fallback = false;  ///< the lattice A* (grid_search.hpp) made the guide
  std::string warning;              ///< empty when ok
};
TransitPlan plan_transit(const map::DistanceField& field, const KinoState& start,
                         const KinoState& goal, const TrajParams& params);

/// Plans one drone's flight.
DroneTrajectory plan_drone(const map::DistanceField& field, const DroneTask& task,
                           const TrajParams& params);

/// Plans every drone (in parallel; the result does not depend on the thread count).
std::vector<DroneTrajectory> plan_drones(const map::DistanceField& field,
                                         const std::vector<DroneTask>& tasks,
                                         const TrajParams& params);

/// The state of a trajectory at time t (clamped to [0, duration]): position, velocity,
/// acceleration, and the sweep index (−1 on a transit).
TrajSample evaluate(const DroneTrajectory& traj, double t);

}  // namespace sweepmap::traj
