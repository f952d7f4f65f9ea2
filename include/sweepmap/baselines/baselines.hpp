#pragma once
/// \file
/// The usual ways to fly a visual-coverage mission, planned in the same simulator as ours so the
/// comparison of `sweepmap bench` is fair (issue 9):
///
/// - `recon`: the nadir lawn-mower grid alone (the thesis's ablation);
/// - `oblique`: what survey apps fly for 3D models — the nadir grid plus four oblique grids
///   (camera pitched 45°, facing N, E, S and W) at the altitude the GSD asks for (above the top
///   plus the margin), each with the nadir route's lane spacing, shifted so the optical axis
///   sweeps the area, and its lanes split among the K drones;
/// - `orbit`: "point of interest" circles around every structure found in the prior map (its
///   surface above the local ground, clustered on a footprint grid; city blocks in tiles), at
///   two heights, the camera aimed at the structure's centre, the circles shared by the VRP;
/// - `nbv`: stop-and-go view planning on the prior map — candidate views facing the prior's
///   targets, a small set chosen by greedy set cover, ordered by our min-max VRP, a hover at
///   every view (a view must have a free climb to the transit altitude: none under overhangs).
///
/// Safety on the prior: every leg keeps the safety radius + 0.3 m in the prior's ESDF (unknown
/// space blocked), except at or above the operator's stated highest point + that clearance,
/// which is free by the statement (the grids fly there, also beyond the area); transits are
/// straight when free, else up, across and down ("over the top", at most the recon altitude).
///
/// Every planner sees what ours sees and nothing more: the operator's area (recon::Area, from
/// the scene's bounding box), the resolved parameters and the recon's prior map. None of these
/// functions takes the ground-truth mesh. Their flights are then flown and scored by
/// pipeline/execution.hpp exactly like ours (see baselines/bench.hpp).
///
///     baselines::PlanningInput in{params, area, &recon, &esdf};
///     baselines::BaselineResult r = baselines::plan_oblique(in);
///     // r.drones[d].trajectory: what drone d flies after the recon

#include <sweepmap/analysis/analysis.hpp>
#include <sweepmap/map/esdf.hpp>
#include <sweepmap/pipeline/execution.hpp>
#include <sweepmap/pipeline/params.hpp>
#include <sweepmap/recon/run.hpp>

#include <map>
#include <string>
#include <vector>

namespace sweepmap::baselines {

/// What every baseline plans from: never the ground truth.
struct PlanningInput {
  PipelineParams params;                   ///< resolved (voxel size and safety radius set)
  recon::Area area;                        ///< the operator's area (map frame)
  const recon::ReconRun* recon = nullptr;  ///< the recon flight and its TSDF prior
  const map::Esdf* esdf = nullptr;         ///< ESDF of the prior
  /// The prior's analysis with analysis_params_for() (pipeline/mission.hpp, as ours; shared by
  /// orbit and nbv); null: computed.
  const analysis::Analysis* analysis = nullptr;
};

/// Parameters of the baselines. Zero means "derived", as documented per field.
struct BaselineParams {
  // ---- Grids (oblique)
  /// Speed of the grid flights, m/s. They fly above the highest point, like the recon, so they
  /// use the recon's speed by default (0); the trigger rate is the same as every method's.
  double grid_speed_mps = 0.0;
  double grid_accel_mps2 = 0.0;      ///< 0: the recon's acceleration
  double oblique_pitch_deg = -45.0;  ///< camera pitch of the oblique grids (positive up)
  /// The oblique grids' slant range along the optical axis to the ground, as a fraction of the
  /// resolution range R (survey apps derive the altitude from the GSD; 0.8 as the recon).
  double oblique_range_fraction = 0.8;
  double side_overlap = 0.0;  ///< between oblique lanes; 0: the recon's side overlap
  /// Along the oblique lanes: the survey apps' usual 70 %, whatever photo rate the recon uses.
  double front_overlap = 0.7;

  // ---- Orbit
  /// Horizontal distance from a structure's outline to its orbit, m; 0: R / 2.
  double orbit_standoff_m = 0.0;
  /// Prior surface this far above the local ground is a structure, m. The local ground of a
  /// footprint cell is the lowest prior surface within orbit_ground_window_m (so hills and
  /// slopes are ground, not structures).
  double orbit_min_height_m = 2.0;
  double orbit_ground_window_m = 40.0;
  double orbit_cell_m = 2.0;  ///< footprint grid for clustering structures, m
  int orbit_min_cells = 2;    ///< smaller clusters (in cells) are not orbited
  /// Footprints wider than this are orbited tile by tile (m); 0: four stand-offs (2 R).
  double orbit_max_size_m = 0.0;
  double orbit_leg_m = 3.0;  ///< the circle is flown as rounded legs of about this length

  // ---- NBV
  double nbv_standoff_m = 0.0;  ///< view distance along the target normal, m; 0: R / 2
  double nbv_hover_s = 1.2;     ///< hover at every view (≥ 1 s, at least one photo)
  /// Targets are grouped into cells of this size, m; 0: max(1 m, 2.5 voxels).
  double nbv_target_cell_m = 0.0;
  /// One candidate view per target cell of this size (and face), m; 0: max(2 m, 5 voxels).
  double nbv_candidate_cell_m = 0.0;
  double nbv_goal_fraction = 0.97;  ///< stop when this share of the coverable targets is seen
  double nbv_min_gain = 0.001;      ///< ... or when the best view adds less than this share
  int nbv_max_views = 1500;
  double nbv_min_pitch_deg = -90.0, nbv_max_pitch_deg = 30.0;  ///< gimbal pitch range
};

/// A baseline's plan: per-drone flights after the recon (DronePlan::trajectory filled; flight,
/// captures and audit are filled when it is flown, see bench.hpp).
struct BaselineResult {
  std::string method;
  /// The parameters the flights keep (the audit's limits): the resolved ones, with the grid
  /// speed for the grid flights.
  PipelineParams flown_params;
  std::vector<DronePlan> drones;
  double recon_time_s = 0.0;
  double longest_drone_s = 0.0;
  double mission_time_s = 0.0;           ///< recon + the longest drone
  double plan_seconds = 0.0;             ///< wall time of the planning
  std::map<std::string, double> counts;  ///< e.g. lanes, structures, views
  std::vector<std::string> warnings;
  /// Flight samples closer to the prior's surfaces than the safety radius (should be 0).
  int prior_violations = 0;
};

/// The methods this module plans, in the bench's order.
const std::vector<std::string>& method_names();

BaselineResult plan_recon_only(const PlanningInput& in);
BaselineResult plan_oblique(const PlanningInput& in, const BaselineParams& bp = {});
BaselineResult plan_orbit(const PlanningInput& in, const BaselineParams& bp = {});
BaselineResult plan_nbv(const PlanningInput& in, const BaselineParams& bp = {});

/// Dispatches on the method name ("recon", "oblique", "orbit", "nbv"); throws InputError on
/// another name.
BaselineResult plan_baseline(const std::string& method, const PlanningInput& in,
                             const BaselineParams& bp = {});

}  // namespace sweepmap::baselines
