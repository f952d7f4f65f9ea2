#pragma once
/// \file
/// The drones' navigation sensor and the reflex it drives (issue 8: "a navigation depth sensor
/// simulated during execution that updates a local map and re-plans"). Trajectories are planned
/// on the prior map; where the prior is off by more than the planning margin (a plateau the depth
/// completion flattened, a wall a later round's update carved), a drone that follows its plan
/// blindly passes closer than the safety radius. Real drones carry a ranging sensor for that.
///
/// As a drone flies, every `scan_interval_s` it takes one omnidirectional range scan (a fan of
/// rays every `step_deg` in azimuth and elevation, `range_m` long) from where it is: what the
/// sensor sees, rendered on the simulator's world like the cameras' photos. The hits, thinned to
/// one per `point_spacing_m` cell, form the drone's local obstacle map. After each scan, the part
/// of the trajectory the drone has not flown yet — from `reaction_s` ahead to `lookahead_s` ahead
/// — is checked against that map; where it comes within safety radius + `margin_m` of a sensed
/// point, it is pushed away from it (a smooth raised-cosine bump along the path whose ramps keep
/// the extra acceleration within `ramp_accel_fraction` of a_max where the time allows), the worst
/// sample first, until the look-ahead is clear or `max_pushes` pushes were made.
///
/// Only what the sensor saw from the positions flown so far is used: nothing ahead of the scan's
/// reach, and nothing of the mesh but the rays' hits. The planning stages never see it.

#include <sweepmap/sim/raycaster.hpp>
#include <sweepmap/traj/types.hpp>

namespace sweepmap::sim {

struct NavGuardParams {
  double safety_radius_m = 1.5;
  double margin_m = 0.3;         ///< keep the radius plus this from what the sensor saw
  double range_m = 12.0;         ///< the sensor's reach
  double step_deg = 4.0;         ///< angular spacing of the scan's rays
  double scan_interval_s = 0.5;  ///< one scan per this much flight time
  double reaction_s = 0.5;       ///< the path this close ahead is no longer changed
  double lookahead_s = 6.0;      ///< how far ahead each scan's check reaches
  double point_spacing_m = 0.2;  ///< the local map keeps one hit per cell of this size
  double a_max_mps2 = 0.9;
  double ramp_accel_fraction = 0.3;  ///< of a_max, for the bumps' ramps (when time allows)
  int max_pushes = 12;               ///< per scan
};

/// What the reflex did on one flight.
struct NavGuardReport {
  int scans = 0;
  int pushes = 0;            ///< bumps applied
  double max_shift_m = 0.0;  ///< largest displacement of a trajectory sample
  int unresolved = 0;        ///< scans after which the look-ahead still came too close
  std::size_t points = 0;    ///< hits in the local map at the end
};

/// Flies `trajectory` with the sensor and the reflex, changing its samples (positions, and the
/// velocities and accelerations that go with them) where they were pushed; length and duration
/// are kept up to date. Deterministic.
NavGuardReport guard_trajectory(traj::DroneTrajectory& trajectory, const RayCaster& world,
                                const NavGuardParams& params);

}  // namespace sweepmap::sim
