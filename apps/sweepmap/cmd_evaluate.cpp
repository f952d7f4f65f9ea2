// sweepmap evaluate SCENE PLAN.json [--out DIR] [--no-fine]: re-scores a saved plan (ours, edited
// or another tool's) against the scene, flown by the same simulator and scored by the same rules.
#include "command.hpp"

#include <sweepmap/io/atomic_file.hpp>
#include <sweepmap/pipeline/plan_file.hpp>

#include <nlohmann/json.hpp>

#include <cstdio>

namespace sweepmap::cli {
namespace {

struct EvaluateArgs {
  SceneArgs scene;
  std::string plan, out = "out";
  bool no_fine = false;
};

int run_evaluate(const EvaluateArgs& a, const GlobalOptions& global) {
  const auto loaded = scene::load_scene(a.scene.path, a.scene.options());
  PlanFile plan = read_plan_file(a.plan, loaded.mesh.origin_m);
  if (a.no_fine) plan.params.fine_tsdf = false;
  io::ensure_output_dir(a.out);
  const Evaluation ev = evaluate_plan(loaded.mesh, std::move(plan), global.quiet);
  const auto& s = ev.scores;
  nlohmann::json j;
  j["scene"] = a.scene.path;
  j["plan"] = a.plan;
  j["coverage"] = s.coverage;
  j["coverage_recon"] = s.coverage_recon;
  j["fine_coverage_0p1"] = s.fine_coverage;
  j["rmse_m"] = s.fine_rmse_m;
  j["mission_time_s"] = ev.mission_time_s;
  j["longest_drone_s"] = ev.longest_drone_s;
  j["min_clearance_m"] = s.min_clearance_m;
  j["safety_violations"] = s.safety_violations;
  j["collisions"] = s.collisions;
  j["samples"] = s.samples;
  j["per_drone"] = nlohmann::json::array();
  for (const auto& d : ev.drones) {
    j["per_drone"].push_back({{"id", d.id},
                              {"length_m", d.trajectory.length_m},
                              {"time_s", d.trajectory.duration_s},
                              {"photos", d.captures.size()},
                              {"min_clearance_m", d.audit.min_clearance_m},
                              {"collisions", d.collisions}});
  }
  j["recon_per_drone"] = nlohmann::json::array();
  for (const auto& d : ev.recon) {
    j["recon_per_drone"].push_back({{"id", d.id},
                                    {"length_m", d.trajectory.length_m},
                                    {"time_s", d.trajectory.duration_s},
                                    {"min_clearance_m", d.audit.min_clearance_m},
                                    {"safety_violations", d.audit.clearance_violations},
                                    {"collisions", d.collisions}});
  }
  j["coverage_over_time"] = nlohmann::json::array();
  for (const auto& [t, c] : s.coverage_over_time)
    j["coverage_over_time"].push_back({{"t_s", t}, {"coverage", c}});
  io::write_text_file(std::filesystem::path(a.out) / "evaluation.json", j.dump(1) + "\n");
  if (!global.quiet) {
    std::printf(
        "coverage %.1f %% (recon alone %.1f %%), mission %.1f s, %d collisions, min "
        "clearance %.2f m; wrote %s/evaluation.json\n",
        100 * s.coverage, 100 * s.coverage_recon, ev.mission_time_s, s.collisions,
        s.min_clearance_m, a.out.c_str());
  }
  return 0;
}

const Registrar reg{
    {"evaluate", [](CLI::App& app, const GlobalOptions& global) {
       auto a = std::make_shared<EvaluateArgs>();
       auto* cmd = app.add_subcommand(
           "evaluate", "fly a saved plan.json in simulation and score it against the scene");
       add_scene_args(*cmd, a->scene);
       cmd->add_option("plan", a->plan, "plan.json (the schema is in the README)")
           ->required()
           ->check(CLI::ExistingFile);
       cmd->add_option("--out", a->out, "output directory")->capture_default_str();
       cmd->add_flag("--no-fine", a->no_fine, "skip the fine-TSDF reconstruction score (faster)");
       return std::function<int()>([a, &global] { return run_evaluate(*a, global); });
     }}};

}  // namespace
}  // namespace sweepmap::cli
