// sweepmap generate KIND --out FILE.obj: procedural scenes for tests and demos.
#include "command.hpp"

#include <sweepmap/core/error.hpp>
#include <sweepmap/io/ply.hpp>
#include <sweepmap/scene/procedural.hpp>
#include <sweepmap/version.hpp>

#include <cstdio>

namespace sweepmap::cli {
namespace {

struct GenerateArgs {
  std::string kind;
  std::string out;
  std::uint64_t seed = 1;
  int rows = 3, cols = 3;
};

int run_generate(const GenerateArgs& args, const GlobalOptions& global) {
  scene::TriangleMesh mesh;
  std::string description;
  if (args.kind == "bunker") {
    mesh = scene::make_bunker({});
  } else if (args.kind == "city") {
    if (args.rows < 1 || args.cols < 1 || args.rows > 100 || args.cols > 100) {
      throw InputError("--rows/--cols: must be between 1 and 100");
    }
    scene::CityParams p;
    p.rows = args.rows;
    p.cols = args.cols;
    p.seed = args.seed;
    mesh = scene::make_box_city(p);
  } else if (args.kind == "bridge") {
    mesh = scene::make_bridge({});
  } else if (args.kind == "tower") {
    mesh = scene::make_tower({});
  } else {
    throw InputError("scene kind '" + args.kind + "': expected bunker, city, bridge or tower");
  }
  const std::string comment = std::string("sweepmap ") + kVersion + " generate " + args.kind +
                              " --seed " + std::to_string(args.seed) + " --rows " +
                              std::to_string(args.rows) + " --cols " + std::to_string(args.cols) +
                              "\nZ-up, metres";
  io::write_obj(args.out, mesh, comment);
  if (!global.quiet) {
    std::printf("%s: %zu triangles -> %s\n", args.kind.c_str(), mesh.num_triangles(),
                args.out.c_str());
  }
  return 0;
}

const Registrar reg{
    {"generate", [](CLI::App& app, const GlobalOptions& global) {
       auto args = std::make_shared<GenerateArgs>();
       auto* cmd =
           app.add_subcommand("generate", "write a procedural scene (bunker, city, bridge, tower)");
       cmd->add_option("kind", args->kind, "bunker, city, bridge or tower")->required();
       cmd->add_option("--out", args->out, "output OBJ file")->required();
       cmd->add_option("--seed", args->seed, "random seed (city)")->capture_default_str();
       cmd->add_option("--rows", args->rows, "city rows")->capture_default_str();
       cmd->add_option("--cols", args->cols, "city columns")->capture_default_str();
       return std::function<int()>([args, &global] { return run_generate(*args, global); });
     }}};

}  // namespace
}  // namespace sweepmap::cli
