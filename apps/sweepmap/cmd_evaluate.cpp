// sweepmap evaluate SCENE PLAN.json [--out DIR] [--no-fine]: re-scores a saved plan (ours, edited
// or another tool's) against the scene, flown by the same simulator and scored by the same rules.
#include "command.hpp"

#include <sweepmap/io/atomic_file.hpp>
#include <sweepmap/pipeline/plan_file.hpp>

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
  io::write_text_file(std::filesystem::path(a.out) / "evaluation.json",
                      evaluation_json(ev, a.scene.path, a.plan));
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
