#pragma once
/// \file
/// The whole mission of DESIGN §1, in a few lines of C++:
///
///     sweepmap::Mission mission(params);
///     const auto result = mission.run(mesh);          // recon → … → execution → scoring
///     sweepmap::write_outputs(result, mesh, "out/");  // plan.json, report.json, report.md, …
///
/// The ground-truth mesh is handed to the simulator (what the cameras see) and the scorer only.
/// Every planning stage — map, analysis, clustering, sweeps, VRP, trajectories — works from the
/// prior map built from the simulated recon photos; the recon grid from the area and altitude an
/// operator would set (the scene's bounding box).

#include <sweepmap/analysis/analysis.hpp>
#include <sweepmap/cluster/dbscan.hpp>
#include <sweepmap/core/progress.hpp>
#include <sweepmap/eval/coverage.hpp>
#include <sweepmap/eval/prior_quality.hpp>
#include <sweepmap/eval/trajectory_audit.hpp>
#include <sweepmap/io/mission_export.hpp>
#include <sweepmap/map/esdf.hpp>
#include <sweepmap/pipeline/execution.hpp>
#include <sweepmap/pipeline/params.hpp>
#include <sweepmap/recon/run.hpp>
#include <sweepmap/scene/mesh.hpp>
#include <sweepmap/sweep/sweep.hpp>
#include <sweepmap/traj/planner.hpp>
#include <sweepmap/vrp/sweeps.hpp>

#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace sweepmap {

/// One planning round: round 1 plans on the recon's prior, later rounds on the map updated with
/// the previous rounds' photos.
struct RoundSummary {
  double start_s = 0.0;    ///< after the recon
  double longest_s = 0.0;  ///< the round's longest drone
  int sweeps = 0, unplaced = 0;
  /// Before a later round: surface and inside voxels of the map that the round's photos had
  /// carved to free and the update put back (map::restore_obstacles), summed over its batches
  /// (plan.round_hold_every_frames: a voxel carved in several batches counts in each); 0 for
  /// round 1.
  std::size_t voxels_put_back = 0;
};

struct MissionResult {
  PipelineParams params;  ///< as resolved (voxel size, safety radius filled in)
  recon::ReconRun recon;
  std::shared_ptr<map::Esdf> esdf;  ///< distances to the prior's surfaces (analysis)
  std::shared_ptr<map::Esdf>
      plan_esdf;                       ///< the same, unknown space counting as a surface (planning)
  analysis::Analysis analysis;         ///< round 1
  analysis::Targets targets;           ///< round 1
  cluster::Clustering clustering;      ///< round 1
  sweep::SweepSet sweeps;              ///< every round's (ids unique)
  vrp::SweepRouting routing;           ///< round 1 (makespan and bound summed over rounds)
  std::vector<DronePlan> drones;       ///< every round's flight, one after the other
  std::vector<DronePlan> recon_audit;  ///< the recon flights audited against the truth
  std::vector<RoundSummary> rounds;
  MissionScores scores;
  double mission_time_s = 0.0;  ///< recon + the longest drone
  double longest_drone_s = 0.0;
  std::map<std::string, double> stage_seconds;
  std::vector<std::string> warnings;
};

class Mission {
 public:
  explicit Mission(PipelineParams params, bool quiet = false);
  /// Runs every stage on the ground-truth `world` mesh (mesh-local frame) in simulation.
  MissionResult run(const scene::TriangleMesh& world) const;

 private:
  PipelineParams params_;
  bool quiet_;
};

/// Resolves the automatic parameters (voxel size from the scene size, safety radius from the
/// voxel size) for a scene whose larger horizontal extent is `extent_m`.
PipelineParams resolve_params(PipelineParams params, double extent_m);

/// The operator's area for a scene: its bounding box in x/y grown by `survey_margin_m` on every
/// side (PipelineParams::recon_survey_margin_m), its ground height and its top (mesh-local frame)
/// — what Mission::run flies its recon over.
recon::Area mission_area(const scene::TriangleMesh& mesh, double survey_margin_m = 0.0);

/// The analysis parameters planning uses (ours and the baselines): θ_t, R, the surveyed area less
/// a border (with no survey margin that keeps out the mesh's cut-off edges, where the ground simply
/// ends; with one they lie inside and get views like any wall), and the same border around the
/// columns the recon saw free down to the ground, where the scene's ground ends inside the area
/// (AnalysisParams::open_floor_z_m).
analysis::AnalysisParams analysis_params_for(const PipelineParams& params, const recon::Area& area);

/// The parameters planning uses on `run`'s prior: when descent layers were flown, the planning
/// margin's floor is raised to recon_descent_inflation_min_m (see there).
PipelineParams params_for_prior(PipelineParams params, const recon::ReconRun& run);

/// The recon parameters Mission::run uses for resolved `params` (voxel size set): grid, camera,
/// prior depth, map. Baselines use the same to get the same prior.
recon::ReconRunParams recon_run_params(const PipelineParams& params,
                                       const scene::TriangleMesh& mesh);

/// Whether a sweep end at `end_m`, flown at `speed_mps`, has room to run in or brake beyond it
/// along `outward` (the planner checks it on the prior's planning field).
using RunRoom = std::function<bool(const Vec3d& end_m, const Vec3d& outward, double speed_mps)>;

/// A gap view is a point and a camera direction: its short pass may run whichever way the drone
/// is going. Along a drone's `route` (indices into `sweeps`, with their directions), each gap
/// view's pass is turned to run level from where the drone comes from (the previous task's end,
/// or `depot_m`) towards where it goes next (the next task's start, a gap view's centre, or the
/// depot), about its centre and at its length, so the drone flies through it instead of turning
/// onto a fixed axis; only when both new ends keep the `room`. The camera keeps its world
/// direction (gimbal yaw relative to the new axis). Left as they are: views with no level
/// heading to follow (both neighbours straight above or below).
void align_gap_views(const std::vector<vrp::DirectedSweep>& route,
                     std::vector<sweep::Sweep>& sweeps, const Vec3d& depot_m,
                     const std::vector<double>& speeds_mps, const RunRoom& room);

/// Writes plan.json, report.json, report.md, PNG plots, PLY files and the mission exports
/// (`mission/`: per-drone trajectory and photo CSVs; with `geo` also QGroundControl .plan files
/// and mission.kml) into `dir` (positions in the scene file's frame: local + mesh.origin_m).
/// Every file is written atomically.
void write_outputs(const MissionResult& result, const scene::TriangleMesh& world,
                   const sim::RayCaster& world_caster, const std::filesystem::path& dir,
                   const std::string& scene_name,
                   const std::optional<io::GeoOrigin>& geo = std::nullopt);

}  // namespace sweepmap
