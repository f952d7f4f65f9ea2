#pragma once
/// \file
/// Execution in the simulator and scoring (DESIGN §4), shared by `sweepmap plan`, `sweepmap
/// evaluate` and the baselines of `sweepmap bench`: whatever planned a flight, it is flown by the
/// same follower, photographed by the same camera and scored by the same rules.
///
///     DronePlan d;
///     d.trajectory = ...;                         // planned on the prior (or read from a file)
///     execute(d, world, params);                  // follower, camera, audit against the truth
///     MissionScores s = score_photos(mesh, world, params, recon_photos, all_photos, t_end_s);

#include <sweepmap/eval/coverage.hpp>
#include <sweepmap/eval/surface_samples.hpp>
#include <sweepmap/eval/trajectory_audit.hpp>
#include <sweepmap/pipeline/params.hpp>
#include <sweepmap/recon/grid.hpp>
#include <sweepmap/scene/mesh.hpp>
#include <sweepmap/sim/camera_model.hpp>
#include <sweepmap/sim/flight.hpp>
#include <sweepmap/sim/nav_guard.hpp>
#include <sweepmap/sim/raycaster.hpp>
#include <sweepmap/traj/types.hpp>

#include <utility>
#include <vector>

namespace sweepmap {

/// What one drone does after the recon.
struct DronePlan {
  int id = 0;
  std::vector<int> sweeps;             ///< sweep ids in flying order
  traj::DroneTrajectory trajectory;    ///< planned on the prior map
  sim::Flight flight;                  ///< as flown by the follower
  std::vector<sim::Capture> captures;  ///< photos at the trigger rate
  eval::Validation audit;              ///< clearance and limits against the ground truth
  sim::NavGuardReport nav;  ///< what the navigation reflex did (PipelineParams::nav_guard)
  int collisions = 0;       ///< steps through the mesh, or samples within 5 cm of it
};

/// The scores of DESIGN §4.
struct MissionScores {
  std::size_t samples = 0;  ///< observable ground-truth samples
  /// Samples the box-exit test alone counts but no open sky within R sees (0 when
  /// PipelineParams::observable_open_sky is off), and the coverage with them counted.
  std::size_t samples_no_open_sky = 0;
  double coverage_box_exit = 0.0;
  double coverage = 0.0;        ///< recon + plan photos
  double coverage_recon = 0.0;  ///< recon photos alone
  double fine_coverage = 0.0;   ///< fine TSDF surface within fine_voxel_m of the samples
  double fine_rmse_m = 0.0;
  double min_clearance_m = 0.0;  ///< over every drone's trajectory, to the ground truth
  int safety_violations = 0;     ///< samples closer than the safety radius
  int collisions = 0;            ///< steps through the mesh, or samples within 5 cm of it
  std::vector<std::pair<double, double>> coverage_over_time;  ///< (mission time s, coverage)
  eval::CoverageResult detail;                                ///< per sample
  std::vector<eval::SurfaceSample> sample_points;
};

/// The camera of every drone, from the parameters.
sim::CameraIntrinsics camera_of(const PipelineParams& params);

/// A sampled flight (e.g. a baseline's sim::Flight) as a trajectory the audit and plan.json
/// understand: every sample a transit sample (sweep −1) unless `sweep_of` says otherwise.
traj::DroneTrajectory trajectory_of(const sim::Flight& flight);

/// Flies `plan.trajectory` in the simulator: with params.nav_guard, the navigation sensor's reflex
/// first changes the trajectory where what the sensor sees comes too close (plan.nav says how;
/// plan.trajectory is then the path as flown); the follower (params.follower_lag_s) tracks it, the
/// camera shoots at params.trigger_hz the whole flight, and the flight is audited against the
/// ground truth (clearance, limits, collisions). Fills flight, captures, audit and collisions.
void execute(DronePlan& plan, const sim::RayCaster& world, const PipelineParams& params);

/// Scores photos against the ground truth: observable samples of `mesh` (density from the
/// parameters), coverage by every photo and by `recon_photos` alone, coverage over mission time
/// (41 points up to `end_s`), and — when params.fine_tsdf — the fine reconstruction of every
/// photo (coverage at params.fine_voxel_m and RMSE). Clearance fields are left at zero.
MissionScores score_photos(const scene::TriangleMesh& mesh, const sim::RayCaster& world,
                           const PipelineParams& params,
                           const std::vector<eval::TimedCaptures>& recon_photos,
                           const std::vector<eval::TimedCaptures>& all_photos, double end_s,
                           bool quiet = true);

/// The recon flights (every layer) audited against the ground truth like the drones' trajectories
/// (clearance, collisions; limits at the recon's speed): one DronePlan per drone with trajectory,
/// audit and collisions filled (no photos: the recon's are scored on their own).
std::vector<DronePlan> audit_recon(const recon::ReconPlan& recon, const sim::RayCaster& world,
                                   const PipelineParams& params);
/// The same audit of recon flights given as trajectories (a saved plan's `recon_flights`).
std::vector<DronePlan> audit_recon(std::vector<DronePlan> flights, const sim::RayCaster& world,
                                   const PipelineParams& params);

/// Adds the audits of the drones' plans and of the recon flights to `scores`: minimum clearance,
/// violations and collisions.
void add_audits(MissionScores& scores, const std::vector<DronePlan>& drones,
                const std::vector<DronePlan>& recon = {});

}  // namespace sweepmap
