// sweepmap sample SCENE --density D --out samples.ply: observable ground-truth surface samples.
#include "command.hpp"

#include <sweepmap/core/error.hpp>
#include <sweepmap/eval/surface_samples.hpp>
#include <sweepmap/io/ply.hpp>

#include <cstdio>

namespace sweepmap::cli {
namespace {

struct SampleArgs {
  SceneArgs scene;
  double density = 25.0;
  std::string out = "samples.ply";
  std::uint64_t seed = 1;
  bool all = false;
};

int run_sample(const SampleArgs& args, const GlobalOptions& global) {
  if (!(args.density > 0.0) || args.density > 1e4) {
    throw InputError("--density " + std::to_string(args.density) +
                     ": must be in (0, 10000] samples per m2");
  }
  const auto loaded = scene::load_scene(args.scene.path, args.scene.options());
  const auto& mesh = loaded.mesh;
  double area = 0.0;
  for (std::size_t t = 0; t < mesh.num_triangles(); ++t) area += mesh.area(t);
  if (area * args.density > 5e7) {
    throw InputError("--density " + std::to_string(args.density) + ": would make " +
                     std::to_string(static_cast<long long>(area * args.density)) +
                     " samples (over 50 million); lower the density");
  }
  const sim::RayCaster caster(mesh);
  const auto samples = eval::sample_surface(mesh, {args.density, args.seed});
  Progress progress("observable test", samples.size(), global.quiet);
  const auto flags = eval::observable(caster, samples, {}, &progress);
  progress.finish();
  io::PointCloud cloud;
  std::size_t seen = 0;
  for (std::size_t i = 0; i < samples.size(); ++i) {
    seen += flags[i];
    if (!flags[i] && !args.all) continue;
    cloud.positions.push_back(mesh.to_file_frame(samples[i].position));
    cloud.normals.push_back(samples[i].normal);
    if (args.all) {
      cloud.colors.push_back(flags[i] ? io::Rgb{40, 180, 60} : io::Rgb{200, 40, 40});
    }
  }
  io::write_ply(args.out, cloud);
  if (!global.quiet) {
    std::printf(
        "%zu samples over %.1f m2 (%.2f per m2), %zu observable (%.1f %%); wrote %zu to %s\n",
        samples.size(), area, samples.size() / area, seen,
        samples.empty() ? 0.0 : 100.0 * seen / samples.size(), cloud.positions.size(),
        args.out.c_str());
  }
  return 0;
}

const Registrar reg{
    {"sample", [](CLI::App& app, const GlobalOptions& global) {
       auto args = std::make_shared<SampleArgs>();
       auto* cmd =
           app.add_subcommand("sample", "sample the observable ground-truth surface into a PLY");
       add_scene_args(*cmd, args->scene);
       cmd->add_option("--density", args->density, "samples per m2")->capture_default_str();
       cmd->add_option("--out", args->out, "output PLY")->capture_default_str();
       cmd->add_option("--seed", args->seed, "random seed")->capture_default_str();
       cmd->add_flag("--all", args->all, "write every sample, coloured green (observable) / red");
       return std::function<int()>([args, &global] { return run_sample(*args, global); });
     }}};

}  // namespace
}  // namespace sweepmap::cli
