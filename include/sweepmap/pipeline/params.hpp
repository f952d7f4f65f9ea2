#pragma once
/// \file
/// Every parameter of the mission, in one struct with documented defaults and units, loadable
/// from a JSON config file. `sweepmap config --dump` prints the defaults; loading rejects an
/// unknown key or a value out of range with a message naming the key.

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace sweepmap {

struct PipelineParams {
  // Mission
  int drones = 4;
  std::uint64_t seed = 1;
  double voxel_m = 0.0;          ///< prior map voxel; 0: from the scene size (0.2/0.5/0.7 m)
  double gsd_m = 0.05;           ///< wanted ground-sample distance, m/px (R = gsd · f)
  double theta_t_deg = 45.0;     ///< a view counts when its incidence is below this
  double safety_radius_m = 0.0;  ///< 0: max(1.5 m, 4 · voxel) — the prior's resolution
  double v_max_mps = 2.0;
  double a_max_mps2 = 0.9;
  // Camera (the same on every drone)
  int width_px = 752, height_px = 480;
  double hfov_deg = 80.0, vfov_deg = 55.0;
  double trigger_hz = 1.0;     ///< photos per second after the recon
  double front_overlap = 0.8;  ///< sweep speed: consecutive photos overlap this much
  // Recon
  double recon_altitude_m = 0.0;  ///< absolute, file frame; 0: DESIGN §2 default
  double recon_side_overlap = 0.6, recon_front_overlap = 0.7;
  /// Every this many recon frames the surfaces the prior held are put back (ReconRunParams::
  /// hold_every_frames); 0: off. A denser recon (recon.front_overlap 0.9: the photo rate, not
  /// the flight, changes) needs it: without it bunker flew 11 samples inside the safety radius.
  int recon_hold_every_frames = 0;
  double recon_speed_mps = 5.0, recon_accel_mps2 = 2.0;
  std::string prior_depth = "completed";  ///< "completed" or "gt"
  /// Inside the completion's triangles across a depth edge: "foreground" (the corner nearest the
  /// camera), "free" (free space to that depth, no surface) or "nearest" (the nearest corner;
  /// recon::EdgeFill).
  std::string recon_edge_fill = "foreground";
  /// The recon surveys the scene's box grown by this on every side, m, so that the prior knows the
  /// air beside the box's edges, where the views of its outer walls stand (mission_area). With 0
  /// (before session 14) gas_station's outer walls, 2.3 m inside its box under a 1 m eave, had no
  /// admissible view: seeds 1-4 at K = 4 covered 63.3 %, with 10 m 79.4 % (both with the
  /// foreground fill).
  double recon_survey_margin_m = 10.0;
  /// Depth beyond this range does not enter the prior, m; 0: 2 R (44.8 m by default). Farther
  /// depth is too wrong to plan near: with the recon 112 m above the castle's lowest ground, a
  /// 100 m range gave plans flying into the scene (1295 samples inside the safety radius, 5
  /// collisions), 60 m 97 samples, 52 m 30, 2 R none.
  double recon_max_range_m = 0.0;
  /// Descent layers (recon/descent.hpp): lower nadir grids where the first saw no ground, each
  /// 0.6 × the depth range lower, never below ground + 0.8 R; 0 flies none. Only scenes much
  /// taller than R get any (of the bundled and benchmark scenes: the city and the castle).
  int recon_descent_layers = 4;
  /// When descent layers were flown, planning keeps at least this much more than the safety
  /// radius from the prior (plan.inflation_min_m is raised to it), m. The deeper prior holds depth
  /// from up to 2 R (±1.2 m at 3σ there) seen from lower, more oblique views: with the usual
  /// 1.05 m at the castle's 0.7 m voxels a transit flew 2.61 m from the truth (radius 2.8 m);
  /// with 1.5 m the castle kept 3.33 m in both VRP settings tried.
  double recon_descent_inflation_min_m = 1.5;
  /// Distance the descent flights keep from surfaces and unknown space in the prior, m; 0:
  /// max(5 m, the planning radius + 1 m).
  double recon_descent_clearance_m = 0.0;
  // Simulation and scoring
  double follower_lag_s = 0.0;  ///< first-order lag of the position controller
  /// The drones' navigation sensor and reflex (sim/nav_guard.hpp): during execution each drone
  /// scans its surroundings every 0.5 s and pushes the part of its path it has not flown yet
  /// away from what it saw, to keep the safety radius + nav_margin_m.
  bool nav_guard = true;
  double nav_margin_m = 0.3;           ///< beyond the safety radius, m
  double nav_range_m = 12.0;           ///< the sensor's reach, m
  double sample_density_per_m2 = 0.0;  ///< scoring samples; 0: one per (voxel / 2)²
  double fine_voxel_m = 0.1;           ///< fine TSDF of the captured views (thesis Table III)
  bool fine_tsdf = true;               ///< build the fine reconstruction and score it
  /// Observable samples must also be seen from open sky (nothing above) within the range R, not
  /// only leave the scene's box (eval/surface_samples.hpp): this drops faces buried under
  /// one-sided shells that the box-exit test lets through gaps. Both coverages are reported.
  bool observable_open_sky = true;
  /// Planning rounds: 1 plans once on the recon's prior (the thesis); 2 adds a round planned on
  /// the map updated with round 1's photos: what is still poorly observed and the space round 1
  /// saw first (under the canopy, under overhangs, between buildings). The update keeps every
  /// surface the map held (map::restore_obstacles), so round 2 keeps the same margins to the
  /// truth as round 1 (0 collisions and 0 samples inside the safety radius on all six benchmark
  /// scenes with 2 rounds, K = 4 and 1, and with 3 on gas_station, cpr and the castle; session
  /// 9). At most 3: with 5 the castle's round 4 flew a transit 1.77 m from a wall (radius 2.8 m),
  /// presumably a surface first seen, and eroded, within one round's photos.
  /// It costs flight time: gas_station 101 → 187 s for 63 → 77 %. Not safe on every scene
  /// (session 11): cpr at seed 3 flew round 2 inside its hill's open shell, which round 1's photos
  /// had seen into and the update carved free (4 collisions; since then such space is made unknown
  /// again, map::unobserve_floorless_free). Later rounds fly where round 1 did not, and the prior
  /// can be off there by more than the planning margin (cpr seed 2: a plateau 1.1 m lower in the
  /// prior, passed at 1.43 m, radius 1.5 m): with nav_guard off, plans with more than one round
  /// carry a warning; the navigation reflex is what keeps such a pass clear at flight time.
  int sweep_rounds = 1;
  /// Rounds 2 on: while the map is updated with a round's photos, every this many frames the
  /// surfaces the map holds (the earlier frames' too) are put back, as recon.hold_every_frames
  /// does for the recon; 0: only the surfaces held before the update. With 4 (session 12, 4
  /// drones, 2 rounds) the castle's round 2 kept 3.29 m from the truth (1.85 m with 0, radius
  /// 2.8 m), at some cost in later rounds' coverage (3 rounds: the castle 83.6 %, cpr 86.4 %;
  /// 87.2 % and 90.8 % without it in session 9, unsafe at other seeds); 16: cpr 88.0 % at
  /// 1.55 m.
  int round_hold_every_frames = 4;
  /// Planning keeps safety_radius_m + max(this × voxel_m, plan_inflation_min_m) from the
  /// prior's surfaces: the prior's own error (blurred corners, a surface up to a voxel off, and
  /// the depth completion's error at edges, which does not shrink with the voxel), so the true
  /// clearance holds.
  double plan_inflation_voxels = 1.5;
  double plan_inflation_min_m = 0.5;
  /// A sweep's stand-off is eq 4.12's plus this many voxels (the thesis's 20). 15 measured no
  /// better: gas_station, seeds 1–8, 69.1 → 70.7 % with 4 drones but 72.8 → 72.0 % with one;
  /// the other scenes within 0.5 point either way.
  double sweep_inflation_voxels = 20.0;
  /// Gap views: targets that no sweep's photos would see on the prior get single views, chosen
  /// by greedy set cover and flown as short slow passes (2 m in 2 photo periods). A view is
  /// added while it sees at least this share of all targets (0.002 left Delft at 89.2 % with
  /// 4 drones; 0.0007 reaches 90.4 %, and the bundled city 94.2 % for 39 % more flight).
  /// 0.0003 since session 20 (4 drones, seed 1, against 0.0007): Delft 90.52 → 91.87 %, the
  /// castle 83.11 → 84.16 %, the bundled city 97.00 → 97.94 %, for 11 %, 6 % and 22 % more
  /// flight; the small features a view needs on a large scene (the walls between roofs of two
  /// heights on Delft) fell short of the larger share.
  bool gap_views = true;
  double gap_view_min_gain = 0.0003;
  /// The last this many metres of a candidate single view's line of sight (gap views, "cover")
  /// may cross space the prior never saw, though not a surface it saw
  /// (sweep::field_sight_near_unknown); 0: the sweeps' test (1.5 voxels). Unseen air beside a
  /// target is what makes it one. 2 m, 4 drones, seed 1: gas_station 78.9 → 80.5 %, Delft
  /// 90.7 → 91.3 %, the bundled city 97.5 → 98.0 % (15 % more flight), the castle 82.4 → 82.7 %,
  /// bunker 94.8 → 94.9 % (14 % more), but cpr 88.8 → 88.0 % (seeds 1–3 all lose): fewer views
  /// are chosen and fewer see its pipe undersides by chance. Off by default.
  double gap_view_unknown_sight_m = 0.0;
  /// Room a single view (gap views, "cover") keeps beyond the planning distance
  /// (plan_radius_m): its whole pass keeps the planning distance plus this from the planning
  /// field's surfaces, and the view sits no lower than the ground + the planning distance + this
  /// + 0.5 m. The sweeps keep 0.5 m of room, since they are flown at speed and entered from
  /// either end; a view's pass is 2 m long and flown at 1 m/s. The views kept the sweeps' 0.5 m
  /// until session 21. 0 against 0.5, 4 drones, seed 1: gas_station 79.15 → 79.91 % (seeds 2,
  /// 3: +1.19, +1.45), cpr 90.23 → 90.29 % (seed 3: 89.88 → 90.08 %) in 5.5 % less flight,
  /// Delft 91.87 → 92.10 %, the bundled city 97.94 → 98.20 %, the castle −0.02, bunker
  /// +0.14 for 11 % more flight.
  double gap_view_room_m = 0.0;
  /// Shadows (analysis::AnalysisParams::shadow_depth_m): the boundary of the unknown air under a
  /// surface the recon saw is a target however far it lies from that surface, when its column,
  /// up through unknown voxels only, meets that surface within `shadow_depth_m`. A nadir recon
  /// leaves such a shadow under every pipe, canopy and shelf; the thin ones are where a view from
  /// below sees what no sweep along the prior's surfaces does.
  bool shadow_undersides = true;
  /// The deepest shadow that counts, m (above). 3 m, 4 drones, seed 1, against no shadows: cpr
  /// 88.75 → 90.08 % (seeds 2, 3: 88.85 → 90.29, 88.72 → 89.78 %; 1 drone 88.42 → 90.11 %) at
  /// the same mission time, the castle 82.43 → 83.11 %; elsewhere within half a point either way.
  /// R (22.4 m) gave cpr the same but the others less, for 10–15 % more flight.
  double shadow_depth_m = 3.0;
  /// Candidate single views (gap views, "cover" and the nbv baseline) sit along their target
  /// group's normal; where none of the stand-offs is admissible there (a low wall: the camera
  /// would fly below the lowest height the views keep), the direction is raised in steps of
  /// this many degrees, up to 30°, towards the vertical. 0: along the normal only. 15, 4 drones,
  /// seeds 1–8 on gas_station: 66.9 → 69.1 % for 14 % more flight (1 drone: 71.1 → 72.8 %); the
  /// bundled city 94.8 → 95.6 %, cpr (seeds 1–2) 85.0 → 85.5 %, bunker (seeds 1–3) 94.0 → 93.8 %.
  double view_lift_step_deg = 15.0;
  /// A margin on incidence for the planner's own reckoning: where the pipeline judges on the
  /// prior what a sweep's photos or a single view would see (which sweeps are redundant, which
  /// targets the gap views still need), a target counts as seen only within theta_t_deg − this
  /// of its normal. The prior's normals are a few voxels' estimate: a view at 40° to it can be at
  /// 50° to the true surface, and the scoring keeps theta_t_deg. The sweeps' own orientation and
  /// the analysis (which surfaces are poorly observed) keep theta_t_deg. 10, 4 drones, seed 1,
  /// against 0: gas_station 79.15 → 80.02 % (seeds 2, 3: +0.49, +0.19), the castle 83.11 →
  /// 83.50 %, Delft 90.52 → 90.65 %, the bundled city 97.00 → 97.52 % (seeds 2, 3: +0.05,
  /// −0.19); bunker −0.07, cpr −0.04 (1 drone 90.11 → 89.96 %), for 3–8 % more flight. Off by
  /// default: it costs cpr, the scene at the 90 % bar. (Measured with gap_view_room_m 0.5.)
  double view_incidence_margin_deg = 0.0;
  /// Redundant sweeps: a sweep whose photos would see (on the prior, as the gap views reckon)
  /// less than this share of its seen targets that no other kept sweep sees is not flown; the
  /// least useful per second goes first, and the gap views then cover what is left. 0: every
  /// sweep. 0.25, 4 drones: bundled city 871 → 791 s (95.3 → 95.0 %), bunker 134 → 124 s,
  /// cpr 385 → 377 s, Delft 1927 → 1894 s (coverage within 0.3 point), castle 3689 → 3198 s
  /// (82.5 → 81.6 %); 0.5 took more time to reach nbv's coverage on bunker and cpr.
  double prune_unique_fraction = 0.25;
  /// How the tasks are chosen. "prune_then_gaps" (default): every sweep but the redundant ones
  /// (prune_unique_fraction), then gap views for what no sweep sees. "cover": the sweeps and
  /// single views facing every target group compete in one greedy set cover on the target weight
  /// each adds per second of flight (its time, the turn into and out of it, and task_transit_s);
  /// a task adding less than gap_view_min_gain of all targets is left out, then the redundant
  /// ones go. Shorter missions for less coverage: with gap_view_min_gain 0.0003, 4 drones
  /// (session 11), cpr 374.0 → 283.4 s (84.7 → 84.0 %), the castle 3155.1 → 2640.7 s (81.5 →
  /// 78.0 %), the bundled city 783.9 → 612.3 s (94.8 → 89.0 %). It stops where the prior says
  /// everything it can judge is seen; the default's longer plan sees more in truth than the
  /// prior credits. Reaching the same coverage it is 2–16 % faster than the default's plan on
  /// five scenes of six (bunker 5 % slower).
  std::string task_selection = "prune_then_gaps";
  /// "cover": seconds of transit reckoned for every task on top of its own time and turns.
  double task_transit_s = 0.0;
  /// "cover": a target group seen a second time still counts for this share of its weight (the
  /// prior's prediction of what a photo sees is uncertain).
  double task_second_view = 0.3;
  // Global planner
  std::int64_t vrp_iterations = 3000;  ///< search rounds (deterministic for the seed)
  /// Transit costs also pay for changing velocity between sweeps (vrp::TransitDynamics).
  bool vrp_dynamics = true;
  double vrp_time_limit_s = 0.0;  ///< wall-clock cap on the search, 0 = none: the iterations
                                  ///< alone decide, so results do not depend on machine load
};

/// The distance planning keeps from the prior's surfaces: safety_radius_m +
/// max(plan_inflation_voxels × voxel_m, plan_inflation_min_m) (resolved parameters).
inline double plan_radius_m(const PipelineParams& p) {
  const double inflation = p.plan_inflation_voxels * p.voxel_m;
  return p.safety_radius_m +
         (inflation > p.plan_inflation_min_m ? inflation : p.plan_inflation_min_m);
}

/// The raises tried for a candidate view, in order (sweep::ViewParams::lifts_deg): 0, then
/// multiples of view_lift_step_deg up to 30°.
inline std::vector<double> view_lifts_deg(const PipelineParams& p) {
  std::vector<double> lifts{0.0};
  if (p.view_lift_step_deg > 0.0)
    for (double a = p.view_lift_step_deg; a <= 30.0 + 1e-9; a += p.view_lift_step_deg)
      lifts.push_back(a);
  return lifts;
}

/// The defaults as JSON text (every key, with units in the key names).
std::string dump_params_json(const PipelineParams& params);
/// Reads a JSON config: keys override `base`. Throws InputError naming the file and the key on
/// an unknown key, a wrong type or a value out of range.
PipelineParams load_params_json(const std::filesystem::path& path, PipelineParams base = {});
/// The same from a string (`source` names it in errors).
PipelineParams parse_params_json(const std::string& text, const std::string& source,
                                 PipelineParams base = {});
/// Checks ranges (also for values set from the command line); throws InputError naming the key.
void validate_params(const PipelineParams& params);
/// Checks one value given by a command-line flag against the range of the config key it sets
/// (the same table `validate_params` reads); throws InputError naming the flag, the range and the
/// key. Throws std::invalid_argument if `key` is not a numeric parameter.
void check_flag_range(std::string_view flag, std::string_view key, double value);

}  // namespace sweepmap
