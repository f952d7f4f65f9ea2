// sweepmap plan SCENE [--drones K] [--voxel V] [--gsd M] [--rounds R] [--config F] [--out DIR]
// [--seed N]:
// the whole mission in simulation, scored.
#include "command.hpp"
#include "geo_args.hpp"

#include <sweepmap/core/error.hpp>
#include <sweepmap/io/atomic_file.hpp>
#include <sweepmap/pipeline/mission.hpp>

#include <cstdio>

namespace sweepmap::cli {
namespace {

struct PlanArgs {
  SceneArgs scene;
  std::string config, out = "out", geo, geo_at = "0,0,0";
  int drones = 0, rounds = 0;
  double voxel = -1.0, gsd = -1.0;
  long long seed = -1;
  bool no_fine = false;
};

int run_plan(const PlanArgs& a, const GlobalOptions& global) {
  PipelineParams p;
  if (!a.config.empty()) p = load_params_json(a.config);
  // Command-line values override the config file.
  if (a.drones != 0) p.drones = a.drones;
  if (a.rounds != 0) p.sweep_rounds = a.rounds;
  if (a.voxel >= 0.0) p.voxel_m = a.voxel;
  if (a.gsd >= 0.0) p.gsd_m = a.gsd;
  if (a.seed >= 0) p.seed = static_cast<std::uint64_t>(a.seed);
  if (a.no_fine) p.fine_tsdf = false;
  validate_params(p);
  const std::optional<io::GeoOrigin> geo = parse_geo_flags(a.geo, a.geo_at);
  const auto loaded = scene::load_scene(a.scene.path, a.scene.options());
  io::ensure_output_dir(a.out);
  const Mission mission(p, global.quiet);
  const MissionResult r = mission.run(loaded.mesh);
  const sim::RayCaster world(loaded.mesh);
  write_outputs(r, loaded.mesh, world, a.out, a.scene.path, geo);
  if (!global.quiet) {
    std::printf(
        "coverage %.1f %% (recon alone %.1f %%), mission %.1f s (recon %.1f s), %d of %d "
        "drones used\n",
        100 * r.scores.coverage, 100 * r.scores.coverage_recon, r.mission_time_s,
        r.recon.plan.recon_time_s, r.routing.drones_used, r.params.drones);
    std::printf("min clearance %.2f m (safety radius %.2f m), %d collisions; wrote %s/\n",
                r.scores.min_clearance_m, r.params.safety_radius_m, r.scores.collisions,
                a.out.c_str());
  }
  return 0;
}

const Registrar reg{
    {"plan", [](CLI::App& app, const GlobalOptions& global) {
       auto a = std::make_shared<PlanArgs>();
       auto* cmd =
           app.add_subcommand("plan", "plan, fly (in simulation) and score the whole mission");
       add_scene_args(*cmd, a->scene);
       cmd->add_option("--drones", a->drones, "number of drones (default 4)");
       cmd->add_option("--voxel", a->voxel, "prior voxel size, m (default: from the scene size)");
       cmd->add_option("--gsd", a->gsd, "ground-sample distance, m/px (0.05)");
       cmd->add_option(
           "--rounds", a->rounds,
           "planning rounds (plan.sweep_rounds, 1–3; default 1): 2 plans again on the "
           "map updated with round 1's photos (not safe on every scene yet: see the README)");
       cmd->add_option("--config", a->config, "JSON config (sweepmap config --dump)");
       cmd->add_option("--out", a->out, "output directory")->capture_default_str();
       cmd->add_option("--seed", a->seed, "random seed (default 1)");
       cmd->add_flag("--no-fine", a->no_fine, "skip the fine-TSDF reconstruction score (faster)");
       cmd->add_option("--geo", a->geo,
                       "LAT,LON,ALT (WGS-84 degrees, metres) of the scene frame's origin (or of "
                       "--geo-at): also write QGroundControl .plan files and mission.kml");
       cmd->add_option("--geo-at", a->geo_at, "X,Y,Z: the scene-frame point --geo gives")
           ->capture_default_str();
       return std::function<int()>([a, &global] { return run_plan(*a, global); });
     }}};

struct ConfigArgs {
  bool dump = false;
  std::string check;
};

const Registrar reg_config{
    {"config", [](CLI::App& app, const GlobalOptions&) {
       auto a = std::make_shared<ConfigArgs>();
       auto* cmd = app.add_subcommand("config", "print the default parameters, or check a file");
       cmd->add_flag("--dump", a->dump, "print every parameter with its default (JSON)");
       cmd->add_option("--check", a->check, "validate a config file");
       return std::function<int()>([a] {
         if (!a->check.empty()) {
           load_params_json(a->check);
           std::printf("%s: ok\n", a->check.c_str());
           return 0;
         }
         std::printf("%s", dump_params_json(PipelineParams{}).c_str());
         return 0;
       });
     }}};

}  // namespace
}  // namespace sweepmap::cli
