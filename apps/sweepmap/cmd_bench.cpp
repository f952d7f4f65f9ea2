// sweepmap bench SCENE... [--methods ours,recon,oblique,orbit,nbv] [--drones 1,4] [--out DIR]
// [--seed N | --seeds 1,2,3] [--no-fine]: ours against the usual ways to fly, same simulator, same
// scoring.
#include "command.hpp"

#include <sweepmap/baselines/bench.hpp>
#include <sweepmap/core/error.hpp>
#include <sweepmap/io/atomic_file.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

namespace sweepmap::cli {
namespace {

struct BenchArgs {
  std::vector<std::string> scenes;
  SceneArgs scene;  // --up, --scale for every scene
  std::string methods = "ours,recon,oblique,orbit,nbv", drones = "1,4", out = "bench_out";
  std::string config;
  double voxel = -1.0, gsd = -1.0;
  int rounds = 0;
  long long seed = -1;
  std::string seeds;  // "1,2,3": a run per seed
  bool no_fine = false;
  std::string command_line;
};

std::vector<std::string> split(const std::string& text) {
  std::vector<std::string> out;
  std::stringstream ss(text);
  for (std::string item; std::getline(ss, item, ',');) {
    if (!item.empty()) out.push_back(item);
  }
  return out;
}

int run_bench(const BenchArgs& a, const GlobalOptions& global) {
  baselines::BenchOptions o;
  o.methods = split(a.methods);
  if (o.methods.empty()) throw InputError("--methods: give at least one method");
  o.drones.clear();
  for (const auto& k : split(a.drones)) {
    const auto v = parse_numbers(k, 1, "--drones")[0];
    if (v < 1 || v > 1000 || v != std::floor(v)) {
      throw InputError("--drones '" + a.drones +
                       "': every count must be a whole number in 1..1000");
    }
    o.drones.push_back(static_cast<int>(v));
  }
  if (o.drones.empty()) throw InputError("--drones: give at least one drone count");
  if (!a.config.empty()) o.params = load_params_json(a.config);
  if (a.voxel >= 0.0) o.params.voxel_m = a.voxel;
  if (a.rounds != 0) o.params.sweep_rounds = a.rounds;
  if (a.gsd >= 0.0) o.params.gsd_m = a.gsd;
  if (a.seed >= 0) o.params.seed = static_cast<std::uint64_t>(a.seed);
  if (a.no_fine) o.params.fine_tsdf = false;
  std::vector<std::uint64_t> seeds{o.params.seed};
  if (!a.seeds.empty()) {
    if (a.seed >= 0) throw InputError("--seed and --seeds: give one of them");
    seeds.clear();
    for (const auto& item : split(a.seeds)) {
      const double v = parse_numbers(item, 1, "--seeds")[0];
      if (v < 0 || v > 1e15 || v != std::floor(v)) {
        throw InputError("--seeds '" + a.seeds + "': every seed must be a whole number ≥ 0");
      }
      if (std::find(seeds.begin(), seeds.end(), static_cast<std::uint64_t>(v)) != seeds.end()) {
        throw InputError("--seeds '" + a.seeds + "': seed " + item + " is given twice");
      }
      seeds.push_back(static_cast<std::uint64_t>(v));
    }
    if (seeds.empty()) throw InputError("--seeds: give at least one seed");
  }
  validate_params(o.params);
  o.quiet = global.quiet;
  // Check everything before the long runs: the output directory, the methods, the scenes.
  io::ensure_output_dir(a.out);
  std::vector<baselines::BenchRow> rows;
  for (const auto& path : a.scenes) {
    const auto loaded = scene::load_scene(path, a.scene.options());
    const std::string name = std::filesystem::path(path).stem().string();
    for (const auto seed : seeds) {
      o.params.seed = seed;
      auto scene_rows = baselines::bench_scene(name, loaded.mesh, o);
      rows.insert(rows.end(), scene_rows.begin(), scene_rows.end());
      // Written after every scene and seed, so a long run leaves its finished runs behind.
      baselines::write_bench_outputs(rows, a.out, a.command_line);
    }
  }
  if (!global.quiet) {
    for (const auto& r : rows) {
      std::printf(
          "%-16s %-8s K=%-3d seed %-3llu coverage %5.1f %%  mission %7.1f s (recon %6.1f s)  %d "
          "collisions\n",
          r.scene.c_str(), r.method.c_str(), r.drones, static_cast<unsigned long long>(r.seed),
          100.0 * r.coverage, r.mission_time_s, r.recon_time_s, r.collisions);
    }
    std::printf("wrote %s/results.csv, results.md, compute.md, coverage_over_time.csv, plots\n",
                a.out.c_str());
  }
  return 0;
}

const Registrar reg{
    {"bench", [](CLI::App& app, const GlobalOptions& global) {
       auto a = std::make_shared<BenchArgs>();
       auto* cmd = app.add_subcommand(
           "bench", "ours against the baselines (recon, oblique, orbit, nbv), scored alike");
       cmd->add_option("scenes", a->scenes, "scene meshes")->required();
       cmd->add_option("--up", a->scene.up, "up axis of the files' raw coordinates: auto, z or y")
           ->capture_default_str();
       cmd->add_option("--scale", a->scene.scale, "multiply coordinates by this")
           ->capture_default_str();
       cmd->add_option("--methods", a->methods, "comma-separated methods")->capture_default_str();
       cmd->add_option("--drones", a->drones, "comma-separated drone counts")
           ->capture_default_str();
       cmd->add_option("--out", a->out, "output directory")->capture_default_str();
       cmd->add_option("--config", a->config, "JSON config (sweepmap config --dump)");
       cmd->add_option("--voxel", a->voxel, "prior voxel size, m (default: from the scene size)");
       cmd->add_option("--rounds", a->rounds,
                       "planning rounds of ours (plan.sweep_rounds; default 1)");
       cmd->add_option("--gsd", a->gsd, "ground-sample distance, m/px (0.05)");
       cmd->add_option("--seed", a->seed, "random seed (default 1)");
       cmd->add_option("--seeds", a->seeds,
                       "comma-separated seeds, a run of every scene per seed; results.md adds "
                       "the mean and range over them");
       cmd->add_flag("--no-fine", a->no_fine, "skip the fine-TSDF reconstruction score (faster)");
       return std::function<int()>([a, &global] {
         std::string line = "sweepmap bench";
         for (const auto& s : a->scenes) line += " " + s;
         line += " --methods " + a->methods + " --drones " + a->drones;
         if (a->rounds != 0) line += " --rounds " + std::to_string(a->rounds);
         if (a->no_fine) line += " --no-fine";
         if (a->seed >= 0) line += " --seed " + std::to_string(a->seed);
         if (!a->seeds.empty()) line += " --seeds " + a->seeds;
         a->command_line = line;
         return run_bench(*a, global);
       });
     }}};

}  // namespace
}  // namespace sweepmap::cli
