// The whole mission on the bundled bunker: safe, better than the recon alone, reproducible,
// and its files carry the fields of DESIGN §3. Also the config file's error handling.
#include "test_util.hpp"

#include <algorithm>
#include <limits>
#include <sweepmap/core/error.hpp>
#include <sweepmap/pipeline/mission.hpp>
#include <sweepmap/pipeline/plan_file.hpp>
#include <sweepmap/scene/load.hpp>
#include <sweepmap/scene/procedural.hpp>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

namespace sweepmap {
namespace {

using test::ScratchDir;

PipelineParams quick() {
  PipelineParams p;
  p.drones = 2;
  p.voxel_m = 0.4;
  p.fine_tsdf = false;
  p.vrp_iterations = 300;
  return p;
}

/// Four drones at the scene's own voxel size, as `sweepmap plan` flies, with a shorter VRP search.
PipelineParams four_drones() {
  PipelineParams p;
  p.drones = 4;
  p.fine_tsdf = false;
  p.vrp_iterations = 300;
  return p;
}

/// No collision and no sample inside the safety radius, against the true mesh.
void expect_safe(const MissionResult& r) {
  EXPECT_EQ(r.scores.collisions, 0);
  EXPECT_EQ(r.scores.safety_violations, 0);
  EXPECT_GE(r.scores.min_clearance_m, r.params.safety_radius_m);
}

TEST(Mission, BunkerIsSafeAndBeatsTheRecon) {
  const auto scene = scene::load_scene(test::data_dir() / "scenes" / "bunker.obj");
  const MissionResult r = Mission(quick(), true).run(scene.mesh);
  EXPECT_GT(r.recon.frames, 0u);
  EXPECT_GT(r.targets.size(), 0u);
  EXPECT_GT(r.sweeps.sweeps.size(), 0u);
  EXPECT_EQ(r.scores.collisions, 0);
  EXPECT_EQ(r.scores.safety_violations, 0);
  for (const auto& d : r.drones) {
    if (d.trajectory.samples.empty()) continue;
    EXPECT_TRUE(d.trajectory.ok);
    EXPECT_GE(d.audit.min_clearance_m, r.params.safety_radius_m - 1e-6);
    EXPECT_LE(d.audit.max_speed_mps, 1.01 * r.params.v_max_mps);
  }
  // The sweeps add what the nadir recon could not see well (facades, the roof's underside).
  EXPECT_GT(r.longest_drone_s, 0.0);
  EXPECT_GT(r.scores.coverage, r.scores.coverage_recon + 0.03)
      << r.scores.coverage << " vs recon " << r.scores.coverage_recon;
  EXPECT_GT(r.scores.coverage_recon, 0.5);
  EXPECT_NEAR(r.mission_time_s, r.recon.plan.recon_time_s + r.longest_drone_s, 1e-9);

  // Files.
  ScratchDir dir;
  const sim::RayCaster world(scene.mesh);
  write_outputs(r, scene.mesh, world, dir.path(), "bunker");
  const auto plan = nlohmann::json::parse(test::read_file(dir / "plan.json"));
  for (const char* k : {"version", "seed", "depot", "params", "drones", "recon_captures"}) {
    EXPECT_TRUE(plan.contains(k)) << k;
  }
  for (const char* k :
       {"safety_radius_m", "v_max_mps", "a_max_mps2", "voxel_m", "gsd_m", "theta_t_deg"}) {
    EXPECT_TRUE(plan["params"].contains(k)) << k;
  }
  for (const char* k : {"width_px", "height_px", "hfov_deg", "vfov_deg"}) {
    EXPECT_TRUE(plan["params"]["camera"].contains(k)) << k;
  }
  ASSERT_EQ(plan["drones"].size(), 2u);
  for (const auto& d : plan["drones"]) {
    for (const char* k : {"id", "length_m", "time_s", "sweeps", "samples", "captures"}) {
      EXPECT_TRUE(d.contains(k)) << k;
    }
    if (!d["samples"].empty()) {
      const auto& s = d["samples"][0];
      for (const char* k : {"t", "p", "v", "yaw_deg", "gimbal_pitch_deg", "gimbal_yaw_deg"}) {
        EXPECT_TRUE(s.contains(k)) << k;
      }
    }
  }
  const auto report = nlohmann::json::parse(test::read_file(dir / "report.json"));
  for (const char* k :
       {"coverage", "coverage_recon", "mission_time_s", "recon_time_s", "per_drone",
        "min_clearance_m", "collisions", "stage_seconds", "counts", "version", "seed"}) {
    EXPECT_TRUE(report.contains(k)) << k;
  }
  for (const char* k :
       {"map", "analysis", "clustering", "sweeps", "vrp", "trajectory", "evaluate"}) {
    EXPECT_TRUE(report["stage_seconds"].contains(k)) << k;
  }
  for (const char* f : {"report.md", "top_view.png", "coverage_map.png", "speed.png",
                        "clusters.ply", "sweeps.ply", "coverage.ply", "analysis.ply"}) {
    EXPECT_TRUE(std::filesystem::exists(dir / f)) << f;
  }
  // Mission exports: CSVs always (one row per sample), QGC plans only with a geo origin.
  for (const auto& d : r.drones) {
    const auto csv = test::read_file(dir.path() / "mission" /
                                     ("drone_" + std::to_string(d.id) + "_trajectory.csv"));
    EXPECT_EQ(static_cast<std::size_t>(std::count(csv.begin(), csv.end(), '\n')),
              d.trajectory.samples.size() + 1);
    EXPECT_FALSE(std::filesystem::exists(dir.path() / "mission" /
                                         ("drone_" + std::to_string(d.id) + ".plan")));
  }
  {
    ScratchDir geo_dir;
    write_outputs(r, scene.mesh, world, geo_dir.path(), "bunker",
                  io::GeoOrigin{47.3977, 8.5456, 488.0, Vec3d::Zero()});
    for (const auto& d : r.drones) {
      if (d.trajectory.samples.empty()) continue;
      const auto qgc = nlohmann::json::parse(test::read_file(
          geo_dir.path() / "mission" / ("drone_" + std::to_string(d.id) + ".plan")));
      EXPECT_EQ(qgc["fileType"], "Plan");
      EXPECT_GT(qgc["mission"]["items"].size(), 3u);
    }
    EXPECT_TRUE(std::filesystem::exists(geo_dir.path() / "mission" / "mission.kml"));
  }

  // The saved plan re-scores to the same figures (positions are rounded to the millimetre).
  {
    const Evaluation ev =
        evaluate_plan(scene.mesh, read_plan_file(dir / "plan.json", scene.mesh.origin_m));
    EXPECT_NEAR(ev.scores.coverage, r.scores.coverage, 0.005);
    EXPECT_NEAR(ev.scores.coverage_recon, r.scores.coverage_recon, 1e-3);
    EXPECT_NEAR(ev.mission_time_s, r.mission_time_s, 0.01);
    EXPECT_EQ(ev.scores.collisions, r.scores.collisions);
    // The recon flights are in the file and audited again, with the same clearances.
    ASSERT_EQ(ev.recon.size(), r.recon_audit.size());
    ASSERT_FALSE(ev.recon.empty());
    for (std::size_t i = 0; i < ev.recon.size(); ++i) {
      EXPECT_EQ(ev.recon[i].id, r.recon_audit[i].id);
      EXPECT_NEAR(ev.recon[i].trajectory.duration_s, r.recon_audit[i].trajectory.duration_s, 0.01);
      EXPECT_NEAR(ev.recon[i].audit.min_clearance_m, r.recon_audit[i].audit.min_clearance_m, 0.01);
    }
    EXPECT_NEAR(ev.scores.min_clearance_m, r.scores.min_clearance_m, 0.01);
    EXPECT_EQ(ev.scores.safety_violations, r.scores.safety_violations);
  }

  // Same inputs and seed: the same plan.
  const MissionResult again = Mission(quick(), true).run(scene.mesh);
  ASSERT_EQ(again.drones.size(), r.drones.size());
  for (std::size_t i = 0; i < r.drones.size(); ++i) {
    EXPECT_EQ(again.drones[i].sweeps, r.drones[i].sweeps);
    EXPECT_DOUBLE_EQ(again.drones[i].trajectory.duration_s, r.drones[i].trajectory.duration_s);
  }
  EXPECT_DOUBLE_EQ(again.scores.coverage, r.scores.coverage);
}

// Gap views: the targets no sweep sees get single views, flown as short slow passes; they add
// coverage and stay safe against the true scene.
TEST(Mission, GapViewsAddCoverageSafely) {
  const auto scene = scene::load_scene(test::data_dir() / "scenes" / "bunker.obj");
  PipelineParams off = quick();
  off.gap_views = false;
  const MissionResult without = Mission(off, true).run(scene.mesh);
  const MissionResult with = Mission(quick(), true).run(scene.mesh);
  int views = 0, flown = 0;
  for (const auto& s : with.sweeps.sweeps) views += s.gap_view() ? 1 : 0;
  for (const auto& s : without.sweeps.sweeps) EXPECT_FALSE(s.gap_view());
  for (const auto& d : with.drones)
    for (const int id : d.sweeps)
      for (const auto& s : with.sweeps.sweeps) flown += (s.id == id && s.gap_view()) ? 1 : 0;
  EXPECT_GT(views, 0);
  EXPECT_GT(flown, 0);
  for (const auto& s : with.sweeps.sweeps) {
    if (!s.gap_view()) continue;
    EXPECT_NEAR(s.length_m(), 2.0, 0.5);  // pulled in at most a little
    EXPECT_GT(s.speed_mps, 0.0);
    EXPECT_LE(s.length_m() / s.speed_mps, 2.0 / with.params.trigger_hz + 1e-9);
  }
  EXPECT_GT(with.scores.coverage, without.scores.coverage + 0.01)
      << with.scores.coverage << " vs " << without.scores.coverage;
  expect_safe(with);
  EXPECT_GT(with.stage_seconds.at("gap_views"), 0.0);
}

// A single view keeps the planning distance plus its own room (plan.gap_view_room_m) along its
// whole pass on the planning field, and sits that much higher than the lowest height the planner
// allows; with no room, some view uses space the sweeps' 0.5 m would have refused it, and the
// mission stays safe against the true scene.
TEST(Mission, GapViewsKeepThePlanningDistancePlusTheirRoom) {
  const auto scene = scene::load_scene(test::data_dir() / "scenes" / "bunker.obj");
  double closest_at_no_room = std::numeric_limits<double>::infinity();
  for (const double room : {0.0, 0.5}) {
    PipelineParams p = quick();
    p.gap_view_room_m = room;
    const MissionResult r = Mission(p, true).run(scene.mesh);
    const double need = plan_radius_m(r.params) + room;
    const double floor_z =
        mission_area(scene.mesh, r.params.recon_survey_margin_m).ground_z_m + need + 0.5;
    int views = 0;
    double closest = std::numeric_limits<double>::infinity();
    for (const auto& s : r.sweeps.sweeps) {
      if (!s.gap_view()) continue;
      ++views;
      EXPECT_GE(s.centroid_m.z(), floor_z - 1e-9) << "view " << s.id << ", room " << room;
      for (int i = 0; i <= 20; ++i) {
        const Vec3d q = s.entry_m + (s.exit_m - s.entry_m) * (i / 20.0);
        const auto d = r.plan_esdf->query(q);
        ASSERT_TRUE(d.has_value()) << "view " << s.id << " leaves the map";
        closest = std::min(closest, d->distance_m);
      }
    }
    ASSERT_GT(views, 0) << "room " << room;
    EXPECT_GE(closest, need - 1e-6) << "room " << room;
    if (room == 0.0) closest_at_no_room = closest - plan_radius_m(r.params);
    expect_safe(r);
  }
  EXPECT_LT(closest_at_no_room, 0.5);
}

// The planner's margin on incidence: judged within θ_t − 10° of the prior's normals, a view is
// credited with fewer targets on the prior (its cone is narrower), and the mission stays safe
// and about as good. (With the views' extra room, plan.gap_view_room_m 0.5, the margin also
// left more targets to more views; at room 0 both settings fly 32 views here.)
TEST(Mission, AnIncidenceMarginCreditsEachViewWithLess) {
  const auto scene = scene::load_scene(test::data_dir() / "scenes" / "bunker.obj");
  PipelineParams margin = quick();
  margin.view_incidence_margin_deg = 10.0;
  const MissionResult without = Mission(quick(), true).run(scene.mesh);
  const MissionResult with = Mission(margin, true).run(scene.mesh);
  const auto per_view = [](const MissionResult& r) {
    double n = 0.0, seen = 0.0;
    for (const auto& s : r.sweeps.sweeps) {
      if (!s.gap_view()) continue;
      n += 1.0;
      seen += static_cast<double>(s.targets);
    }
    return n > 0.0 ? seen / n : 0.0;
  };
  EXPECT_GT(per_view(without), 0.0);
  EXPECT_LT(per_view(with), 0.9 * per_view(without))
      << per_view(with) << " vs " << per_view(without);
  EXPECT_GT(with.scores.coverage, without.scores.coverage - 0.01)
      << with.scores.coverage << " vs " << without.scores.coverage;
  expect_safe(with);
}

// Redundant sweeps: those whose photos would add little that no other sweep sees (on the prior)
// are not flown; the mission gets shorter for little coverage, and stays safe.
TEST(Mission, RedundantSweepsAreLeftOut) {
  const auto scene = scene::load_scene(test::data_dir() / "scenes" / "bunker.obj");
  // Surveyed to the box's edge only: with the default 10 m margin no sweep of the bunker at this
  // voxel size is redundant (5 flown either way); without it 3 are.
  PipelineParams all = quick();
  all.recon_survey_margin_m = 0.0;
  all.prune_unique_fraction = 0.0;
  PipelineParams pruned = all;
  pruned.prune_unique_fraction = 0.25;
  const MissionResult a = Mission(all, true).run(scene.mesh);
  const MissionResult b = Mission(pruned, true).run(scene.mesh);
  const auto swept = [](const MissionResult& r) {
    int n = 0;
    for (const auto& s : r.sweeps.sweeps) n += s.gap_view() ? 0 : 1;
    return n;
  };
  EXPECT_LT(swept(b), swept(a));
  int redundant = 0;
  for (const auto& u : b.sweeps.unplaced) redundant += u.reason.rfind("redundant", 0) == 0;
  EXPECT_EQ(redundant, swept(a) - swept(b));
  EXPECT_LT(b.mission_time_s, a.mission_time_s);
  EXPECT_GT(b.scores.coverage, a.scores.coverage - 0.015)
      << b.scores.coverage << " vs " << a.scores.coverage;
  EXPECT_EQ(b.scores.collisions, 0);
  EXPECT_EQ(b.scores.safety_violations, 0);
  EXPECT_EQ(a.stage_seconds.count("prune"), 0u);
  EXPECT_EQ(b.stage_seconds.count("prune"), 1u);
}

// One cost-effective choice of tasks ("cover"): sweeps and single views compete on what they
// add per second, so fewer tasks are flown and the mission is shorter; it stays safe.
TEST(Mission, CoverChoosesFewerTasksAndStaysSafe) {
  const auto scene = scene::load_scene(test::data_dir() / "scenes" / "bunker.obj");
  PipelineParams cover = quick();
  cover.task_selection = "cover";
  cover.gap_view_min_gain = 0.0003;
  const MissionResult a = Mission(quick(), true).run(scene.mesh);
  const MissionResult b = Mission(cover, true).run(scene.mesh);
  EXPECT_LT(b.sweeps.sweeps.size(), a.sweeps.sweeps.size());
  int views = 0, swept = 0, left_out = 0;
  for (const auto& s : b.sweeps.sweeps) (s.gap_view() ? views : swept) += 1;
  // Left out by the choice itself or, after it, as redundant (since gap views need only the
  // room of their level pass, the bunker's choice keeps every sweep and the pruning drops some).
  for (const auto& u : b.sweeps.unplaced)
    left_out +=
        u.reason.rfind("views or other sweeps", 0) == 0 || u.reason.rfind("redundant", 0) == 0 ? 1
                                                                                               : 0;
  EXPECT_GT(views, 0);
  EXPECT_GT(swept, 0);
  EXPECT_GT(left_out, 0) << "the choice leaves some sweep out on the bunker";
  EXPECT_LT(b.mission_time_s, a.mission_time_s);
  EXPECT_GT(b.scores.coverage, a.scores.coverage - 0.02)
      << b.scores.coverage << " vs " << a.scores.coverage;
  expect_safe(b);
  EXPECT_EQ(b.stage_seconds.count("task_cover"), 1u);
  EXPECT_EQ(b.stage_seconds.count("gap_views"), 0u);
  EXPECT_EQ(a.stage_seconds.count("task_cover"), 0u);
}

// A second round plans on the map updated with round 1's photos. The update puts back every
// surface the map held (at a sweep's close range the photos' completed depth carves most of them
// to free): without that, round 2 on the bunker flew 64 samples inside the safety radius. On
// gas_station it also looks under the canopy and beside the pumps, which the recon could not
// (79.4 → 81.2 %; 79.1 → 81.6 % before gap views got the room of their level pass, and 5 points
// and more before round 1 viewed the outer walls from the survey margin).
TEST(Mission, SecondRoundIsSafeAndSeesWhatTheReconMissed) {
  struct Case {
    std::filesystem::path scene;
    // Coverage round 2 must add. gas_station (session 21): 79.91 → 81.31 %; before the views
    // lost their extra room (plan.gap_view_room_m), round 1 saw less: 78.99 → 81.21 %.
    double min_gain;
  };
  for (const Case& c :
       {Case{test::data_dir() / "scenes" / "bunker.obj", 0.0},
        Case{test::shared_dir() / "data" / "meshes" / "gas_station" / "gas_station.dae", 0.01}}) {
    SCOPED_TRACE(c.scene.string());
    const auto scene = scene::load_scene(c.scene);
    PipelineParams p = four_drones();
    const MissionResult one = Mission(p, true).run(scene.mesh);
    p.sweep_rounds = 2;
    const MissionResult two = Mission(p, true).run(scene.mesh);
    ASSERT_EQ(two.rounds.size(), 2u);
    EXPECT_EQ(two.rounds[0].voxels_put_back, 0u);
    EXPECT_GT(two.rounds[1].voxels_put_back, 1000u);
    EXPECT_GT(two.rounds[1].sweeps, 0);
    EXPECT_NEAR(two.rounds[1].start_s, two.rounds[0].longest_s, 1e-6);
    EXPECT_GT(two.mission_time_s, one.mission_time_s);
    expect_safe(two);
    // Without the navigation reflex later rounds are not safe on every scene (cpr at seed 2,
    // session 12): such a plan says so. With it (the default) they need not.
    const auto warns = [](const MissionResult& r) {
      return std::any_of(r.warnings.begin(), r.warnings.end(), [](const std::string& w) {
        return w.find("without sim.nav_guard is not safe on every scene") != std::string::npos;
      });
    };
    EXPECT_FALSE(warns(two));
    EXPECT_FALSE(warns(one));
    if (c.min_gain == 0.0) {
      PipelineParams blind = p;
      blind.nav_guard = false;
      EXPECT_TRUE(warns(Mission(blind, true).run(scene.mesh)));
    }
    EXPECT_GT(two.scores.coverage, one.scores.coverage + c.min_gain)
        << two.scores.coverage << " vs " << one.scores.coverage;
  }
}

// The castle: the recon flies 112 m above its lowest ground. Depth from beyond 2 R is too wrong
// to plan near (with a 100 m range the drones flew into the scene: 5 collisions, 1295 samples
// inside the safety radius), so it stays out of the prior and every flight keeps the radius.
TEST(Mission, CastlePriorFromFarDepthStaysSafe) {
  const auto scene = scene::load_scene(test::shared_dir() / "data" / "meshes" /
                                       "medieval_castle_village" / "settlementType1.glb");
  const MissionResult r = Mission(four_drones(), true).run(scene.mesh);
  EXPECT_GT(r.recon.plan.altitude_m - r.recon.map.params().max_range_m, 20.0);
  EXPECT_GT(r.longest_drone_s, 0.0);  // it does fly
  expect_safe(r);
}

// A building whose west wall stands 2 m inside the scene's box under a 1 m eave, as
// gas_station's outer walls do (2.3 m inside theirs): a view of the wall stands outside the box,
// in air the recon sees only when it surveys past the box (PipelineParams::recon_survey_margin_m).
TEST(Mission, SurveyMarginLetsTheWallAtTheBoxsEdgeBeSeen) {
  scene::TriangleMesh mesh;
  scene::add_ground(mesh, {-15, -15, 0}, {15, 15, 0});
  scene::add_box(mesh, {-13, -6, 0}, {-5, 6, 2.8});
  scene::add_box(mesh, {-14, -7, 2.8}, {-4, 7, 3.2});  // the roof, 1 m over the walls
  EXPECT_EQ(mission_area(mesh, 10.0).min_xy.x(), mission_area(mesh).min_xy.x() - 10.0);
  EXPECT_EQ(mission_area(mesh, 10.0).max_xy.y(), mission_area(mesh).max_xy.y() + 10.0);
  auto west_wall = [&](double margin) {
    PipelineParams p = quick();
    p.voxel_m = 0.2;  // gas_station's
    p.recon_survey_margin_m = margin;
    const MissionResult r = Mission(p, true).run(mesh);
    expect_safe(r);
    std::size_t n = 0, covered = 0;
    for (std::size_t i = 0; i < r.scores.sample_points.size(); ++i) {
      const auto& s = r.scores.sample_points[i];
      if (std::abs(s.normal.x()) < 0.9f || std::abs(s.position.x() + 13.f) > 0.05f) continue;
      ++n;
      covered += r.scores.detail.covered[i];
    }
    EXPECT_GT(n, 100u);
    return static_cast<double>(covered) / std::max<std::size_t>(n, 1);
  };
  const double without = west_wall(0.0), with = west_wall(10.0);
  EXPECT_GT(with, 0.6) << "without the margin " << without;
  EXPECT_GT(with, without + 0.2);
}

TEST(Params, DumpLoadsBackAndErrorsNameTheKey) {
  const PipelineParams defaults;
  const PipelineParams back = parse_params_json(dump_params_json(defaults), "dump");
  EXPECT_EQ(dump_params_json(back), dump_params_json(defaults));
  const auto p = parse_params_json(R"({"drones": 3, "camera": {"hfov_deg": 70}})", "t");
  EXPECT_EQ(p.drones, 3);
  EXPECT_DOUBLE_EQ(p.hfov_deg, 70.0);
  auto expect_error = [](const std::string& text, const std::string& needle) {
    try {
      parse_params_json(text, "cfg.json");
      ADD_FAILURE() << "accepted: " << text;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("cfg.json"), std::string::npos) << e.what();
    }
  };
  expect_error(R"({"dronez": 3})", "dronez");
  expect_error(R"({"camera": {"hfov": 70}})", "camera.hfov");
  expect_error(R"({"drones": 0})", "drones");
  expect_error(R"({"drones": 2.5})", "drones");
  expect_error(R"({"gsd_m": "fine"})", "gsd_m");
  expect_error(R"({"recon": {"prior_depth": "lidar"}})", "recon.prior_depth");
  expect_error(R"({"recon": {"edge_fill": "background"}})", "recon.edge_fill");
  expect_error(R"({"recon": {"survey_margin_m": -5}})", "recon.survey_margin_m");
  expect_error(R"({"plan": {"task_selection": "best"}})", "plan.task_selection");
  expect_error(R"({"plan": {"round_hold_every_frames": -1}})", "plan.round_hold_every_frames");
  expect_error(R"({"plan": {"view_lift_step_deg": 45}})", "plan.view_lift_step_deg");
  expect_error(R"({"plan": {"shadow_undersides": "yes"}})", "plan.shadow_undersides");
  expect_error(R"({"plan": {"sweep_inflation_voxels": -1}})", "plan.sweep_inflation_voxels");
  expect_error(R"({"plan": {"view_incidence_margin_deg": 31}})", "plan.view_incidence_margin_deg");
  expect_error(R"({"theta_t_deg": 10, "plan": {"view_incidence_margin_deg": 9.5}})",
               "plan.view_incidence_margin_deg");
  expect_error("{not json", "JSON");
}

// A command-line flag is checked against the same table as the config key it sets.
TEST(Params, FlagsAreCheckedAgainstTheConfigKeysRange) {
  EXPECT_NO_THROW(check_flag_range("--survey-margin", "recon.survey_margin_m", 0.0));
  EXPECT_NO_THROW(check_flag_range("--survey-margin", "recon.survey_margin_m", 100.0));
  try {
    check_flag_range("--survey-margin", "recon.survey_margin_m", -3.0);
    ADD_FAILURE() << "accepted -3";
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("--survey-margin -3"), std::string::npos) << what;
    EXPECT_NE(what.find("[0, 100]"), std::string::npos) << what;
    EXPECT_NE(what.find("recon.survey_margin_m"), std::string::npos) << what;
  }
  EXPECT_THROW(check_flag_range("--gsd", "gsd_m", 0.0), InputError);
  EXPECT_THROW(check_flag_range("--voxel", "voxel_m", 5.5), InputError);
  EXPECT_THROW(check_flag_range("--x", "no.such_key", 1.0), std::invalid_argument);
  EXPECT_THROW(check_flag_range("--x", "plan.gap_views", 1.0), std::invalid_argument);
}

TEST(Cli, PlanRejectsBadInput) {
  ScratchDir dir;
  test::write_file(dir / "bad.json", R"({"drones": -2})");
  const auto r =
      test::run_cli("plan " + (test::data_dir() / "scenes" / "bunker.obj").string() + " --config " +
                    (dir / "bad.json").string() + " --out " + (dir / "o").string());
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("drones"), std::string::npos) << r.output;
  const auto dump = test::run_cli("config --dump");
  EXPECT_EQ(dump.exit_code, 0);
  EXPECT_NO_THROW(parse_params_json(dump.output, "dump"));
}

TEST(Cli, PlanWithDefaultsThenExportReadsItsOwnPlan) {
  // The README's command (without the fine score): the plan it writes must be readable by the
  // tools that read plan.json (times written to the millisecond still strictly increase).
  ScratchDir dir;
  const auto plan = test::run_cli("plan " + (test::data_dir() / "scenes" / "bunker.obj").string() +
                                  " --drones 2 --no-fine --quiet --out " + (dir / "o").string());
  ASSERT_EQ(plan.exit_code, 0) << plan.output;
  const auto ex =
      test::run_cli("export " + (dir / "o").string() +
                    "/plan.json --geo 47.3977,8.5456,488 --out " + (dir / "x").string());
  EXPECT_EQ(ex.exit_code, 0) << ex.output;
  EXPECT_TRUE(std::filesystem::exists(dir.path() / "x" / "drone_0.plan"));
  EXPECT_NO_THROW(read_plan_file(dir.path() / "o" / "plan.json", Vec3d::Zero()));
}

}  // namespace
}  // namespace sweepmap

namespace sweepmap {
namespace {

TEST(Cli, EvaluateRejectsABadPlanNamingTheField) {
  test::ScratchDir dir;
  const auto scene = test::data_dir() / "scenes" / "bunker.obj";
  test::write_file(dir.path() / "plan.json",
                   R"({"drones": [{"id": 0, "samples": [{"t": 0, "p": [0, 0, 10]},
                                                         {"t": 1, "p": [0, 0]}]}]})");
  const auto r =
      test::run_cli("evaluate " + scene.string() + " " + (dir.path() / "plan.json").string() +
                    " --out " + (dir.path() / "out").string());
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("drones[0].samples[1].p"), std::string::npos) << r.output;
  EXPECT_FALSE(std::filesystem::exists(dir.path() / "out" / "evaluation.json"));
  test::write_file(dir.path() / "recon.json",
                   R"({"drones": [], "recon_flights": [{"drone": 0, "samples": [{"t": 0}]}]})");
  const auto rr =
      test::run_cli("evaluate " + scene.string() + " " + (dir.path() / "recon.json").string() +
                    " --out " + (dir.path() / "out").string());
  EXPECT_EQ(rr.exit_code, 2) << rr.output;
  EXPECT_NE(rr.output.find("recon_flights[0].samples[0].p"), std::string::npos) << rr.output;

  // A hand-written plan: one drone hovering over the bunker, photos at the trigger rate.
  test::write_file(dir.path() / "hover.json",
                   R"({"params": {"voxel_m": 0.4, "eval": {"fine_tsdf": false}},
                       "drones": [{"samples": [{"t": 0, "p": [0, 0, 25]},
                                               {"t": 5, "p": [0, 0, 25]}]}]})");
  const auto ok =
      test::run_cli("evaluate " + scene.string() + " " + (dir.path() / "hover.json").string() +
                    " --quiet --out " + (dir.path() / "out").string());
  ASSERT_EQ(ok.exit_code, 0) << ok.output;
  const auto j = nlohmann::json::parse(test::read_file(dir.path() / "out" / "evaluation.json"));
  EXPECT_GT(j["coverage"].get<double>(), 0.05);
  EXPECT_EQ(j["collisions"].get<int>(), 0);
  EXPECT_EQ(j["per_drone"][0]["photos"].get<int>(), 6);
  EXPECT_TRUE(j["recon_per_drone"].empty());  // the file gave no recon flights
}

}  // namespace
}  // namespace sweepmap
