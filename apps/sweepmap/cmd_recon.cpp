// sweepmap recon SCENE --drones K --voxel V --out DIR: the reconnaissance flight and prior map.
#include "command.hpp"

#include <sweepmap/core/error.hpp>
#include <sweepmap/eval/coverage.hpp>
#include <sweepmap/eval/prior_quality.hpp>
#include <sweepmap/eval/top_view.hpp>
#include <sweepmap/io/atomic_file.hpp>
#include <sweepmap/map/map_file.hpp>
#include <sweepmap/pipeline/mission.hpp>
#include <sweepmap/pipeline/params.hpp>
#include <sweepmap/recon/run.hpp>
#include <sweepmap/scene/stats.hpp>
#include <sweepmap/version.hpp>

#include <nlohmann/json.hpp>

#include <chrono>
#include <cstdio>

namespace sweepmap::cli {
namespace {

struct ReconArgs {
  SceneArgs scene;
  int drones = 4;
  double voxel = 0.0;
  double gsd = 0.05;
  double altitude = 0.0;
  double turn_radius = recon::ReconParams{}.max_turn_radius_m;
  double area_margin = recon::ReconParams{}.area_margin_m;
  std::string prior_depth = "completed";
  std::string edge_fill = PipelineParams{}.recon_edge_fill;
  double survey_margin = PipelineParams{}.recon_survey_margin_m;
  std::string out = "recon";
  std::uint64_t seed = 1;
};

nlohmann::json vec(const Vec3d& v) {
  return nlohmann::json::array({v.x(), v.y(), v.z()});
}

int run_recon_cmd(const ReconArgs& args, const GlobalOptions& global) {
  const auto t_start = std::chrono::steady_clock::now();
  // The same ranges as `sweepmap plan` and the config file (0: the voxel from the scene size).
  check_flag_range("--drones", "drones", args.drones);
  check_flag_range("--voxel", "voxel_m", args.voxel);
  check_flag_range("--gsd", "gsd_m", args.gsd);
  check_flag_range("--survey-margin", "recon.survey_margin_m", args.survey_margin);
  const recon::PriorDepth mode = recon::parse_prior_depth(args.prior_depth);
  const recon::EdgeFill edge_fill = recon::parse_edge_fill(args.edge_fill);
  const auto loaded = scene::load_scene(args.scene.path, args.scene.options());
  io::ensure_output_dir(args.out);
  const auto& mesh = loaded.mesh;
  const auto stats = scene::compute_stats(mesh);

  // What an operator knows: the area (the scene's bounding box, grown by the survey margin as
  // `sweepmap plan` flies it), the ground and the top.
  const recon::Area area = mission_area(mesh, args.survey_margin);

  recon::ReconRunParams p;
  p.grid.gsd_m = args.gsd;
  if (args.altitude > 0.0) p.grid.altitude_m = args.altitude - mesh.origin_m.z();
  p.grid.max_turn_radius_m = args.turn_radius;
  p.grid.area_margin_m = args.area_margin;
  p.depth = mode;
  p.seed = args.seed;
  p.sparse.seed = args.seed;
  p.sparse.edge_fill = edge_fill;
  p.tsdf.voxel_size_m =
      args.voxel > 0.0 ? args.voxel : recon::default_voxel_m(stats.bounds_local.size().maxCoeff());

  const sim::RayCaster world(mesh);  // the simulator's camera renders from the ground truth
  const recon::ReconPlan preview = recon::plan_recon(area, args.drones, p.grid);
  std::size_t frames = 0;
  for (const auto& d : preview.drones) frames += d.captures.size();
  Progress progress("recon: render + depth + integrate", frames, global.quiet);
  recon::ReconRun run = recon::run_recon(world, area, args.drones, p, &progress);
  progress.finish();
  run.map.origin_m = mesh.origin_m;

  const std::filesystem::path dir(args.out);
  map::save_map(run.map, dir / "map.smap");

  // Prior quality against the ground truth (eval).
  // DESIGN §4: about one sample per (v_s / 2)² of surface.
  const double density = 4.0 / std::pow(p.tsdf.voxel_size_m, 2);
  const auto samples =
      eval::observable_samples(world, eval::sample_surface(mesh, {density, args.seed}));
  const auto quality = eval::prior_quality(run.map, world, samples, 2.0 * p.tsdf.voxel_size_m);

  std::vector<eval::TimedCaptures> photos;
  for (const auto& d : run.plan.drones) photos.push_back({&d.captures, 0.0});
  eval::CoverageParams cp;
  cp.range_m = run.plan.range_m;
  cp.camera = p.grid.camera;
  const auto coverage = eval::score_coverage(world, samples, photos, cp);

  nlohmann::json j;
  j["version"] = kVersion;
  j["seed"] = args.seed;
  j["scene"] = args.scene.path;
  j["recon_time_s"] = run.plan.recon_time_s;
  j["frames"] = run.frames;
  j["prior_surface_recall"] = quality.surface_recall;
  j["prior_rmse_m"] = quality.rmse_m;
  j["coverage_recon"] = coverage.fraction();
  j["samples"] = samples.size();
  j["prior_depth"] = args.prior_depth;
  j["edge_fill"] = args.edge_fill;
  j["survey_margin_m"] = args.survey_margin;
  j["voxel_m"] = p.tsdf.voxel_size_m;
  j["gsd_m"] = args.gsd;
  j["altitude_m"] = run.plan.altitude_m + mesh.origin_m.z();
  j["range_m"] = run.plan.range_m;
  j["lane_spacing_m"] = run.plan.lane_spacing_m;
  j["trigger_spacing_m"] = run.plan.trigger_spacing_m;
  j["turn_radius_m"] = run.plan.turn_radius_m;
  j["depot"] = vec(run.plan.depot + mesh.origin_m);
  const auto mstats = map::compute_stats(run.map);
  j["map"] = {{"blocks", mstats.blocks},
              {"voxels_observed", mstats.voxels_observed},
              {"surface_voxels", mstats.surface_voxels},
              {"memory_bytes", mstats.bytes}};
  j["stage_seconds"] = {
      {"render", run.render_s},
      {"depth", run.depth_s},
      {"integrate", run.integrate_s},
      {"total", std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count()}};
  for (const auto& d : run.plan.drones) {
    j["drones"].push_back({{"id", d.id},
                           {"lanes", d.lanes},
                           {"length_m", d.length_m},
                           {"time_s", d.time_s},
                           {"photos", d.captures.size()}});
  }
  io::write_text_file(dir / "recon.json", j.dump(2) + "\n");

  eval::TopView view(world, area.min_xy - Vec2d(10, 10), area.max_xy + Vec2d(10, 10));
  for (const auto& d : run.plan.drones) {
    std::vector<Vec3d> path;  // as flown, rounded turns included
    for (const auto& s : d.flight.samples) path.push_back(s.p);
    view.polyline(path, eval::palette(d.id));
    for (const auto& c : d.captures) view.point(c.pose.position_m, eval::palette(d.id), 2);
  }
  view.marker(run.plan.depot, {0, 0, 0}, 14);
  view.save(dir / "recon.png");

  if (!global.quiet) {
    std::printf("recon: %zu drones, %zu photos, %.1f s (longest drone), altitude %.1f m\n",
                run.plan.drones.size(), run.frames, run.plan.recon_time_s,
                run.plan.altitude_m + mesh.origin_m.z());
    std::printf("prior (%s, voxel %.2f m): surface recall %.1f %%, RMSE %.3f m\n",
                args.prior_depth.c_str(), p.tsdf.voxel_size_m, 100.0 * quality.surface_recall,
                quality.rmse_m);
    std::printf("coverage of the recon photos alone: %.1f %% of %zu observable samples\n",
                100.0 * coverage.fraction(), samples.size());
    std::printf("wrote %s/{map.smap, recon.json, recon.png}\n", args.out.c_str());
  }
  return 0;
}

const Registrar reg{
    {"recon", [](CLI::App& app, const GlobalOptions& global) {
       auto a = std::make_shared<ReconArgs>();
       auto* cmd = app.add_subcommand(
           "recon", "fly the nadir recon grid in simulation; build the prior map");
       add_scene_args(*cmd, a->scene);
       cmd->add_option("--drones", a->drones, "number of drones")->capture_default_str();
       cmd->add_option("--voxel", a->voxel, "voxel size, m (default: from the scene size)");
       cmd->add_option("--gsd", a->gsd, "ground-sample distance, m/px")->capture_default_str();
       cmd->add_option("--altitude", a->altitude,
                       "flight altitude, m (file frame; default: DESIGN §2)");
       cmd->add_option("--turn-radius", a->turn_radius,
                       "largest radius of the turns between lanes, m (0: stop and turn in place)")
           ->capture_default_str();
       cmd->add_option("--area-margin", a->area_margin,
                       "how far outside the area the drones may fly, m (the turns lie there)")
           ->capture_default_str();
       cmd->add_option("--prior-depth", a->prior_depth,
                       "gt (rendered depth) or completed (sparse + completion)")
           ->capture_default_str();
       cmd->add_option("--edge-fill", a->edge_fill,
                       "inside the completion's triangles across a depth edge: foreground, free "
                       "or nearest")
           ->capture_default_str();
       cmd->add_option("--survey-margin", a->survey_margin,
                       "the grid surveys the scene's box grown by this on every side, m")
           ->capture_default_str();
       cmd->add_option("--out", a->out, "output directory")->capture_default_str();
       cmd->add_option("--seed", a->seed, "random seed")->capture_default_str();
       return std::function<int()>([a, &global] { return run_recon_cmd(*a, global); });
     }}};

}  // namespace
}  // namespace sweepmap::cli
