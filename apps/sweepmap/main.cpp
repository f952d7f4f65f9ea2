// sweepmap: plan, simulate and score visual-coverage missions for drone teams.
#include "command.hpp"

#include <sweepmap/core/error.hpp>
#include <sweepmap/version.hpp>

#include <cstdio>
#include <exception>
#include <iostream>
#include <sstream>

namespace sweepmap::cli {

std::vector<Command>& registry() {
  static std::vector<Command> commands;
  return commands;
}

void add_scene_args(CLI::App& cmd, SceneArgs& args) {
  cmd.add_option("scene", args.path, "scene mesh (OBJ, PLY, STL, glTF/GLB, DAE, FBX, AC3D, ...)")
      ->required();
  cmd.add_option("--up", args.up,
                 "up axis of the file's raw coordinates: auto (the format's own convention, "
                 "else Z), z or y")
      ->capture_default_str();
  cmd.add_option("--scale", args.scale, "multiply coordinates by this after unit conversion")
      ->capture_default_str();
}

std::vector<double> parse_numbers(const std::string& text, std::size_t count,
                                  const std::string& flag) {
  std::vector<double> values;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    try {
      std::size_t used = 0;
      values.push_back(std::stod(item, &used));
      if (used != item.size()) throw std::invalid_argument(item);
    } catch (const std::exception&) {
      throw InputError(flag + " '" + text + "': '" + item + "' is not a number");
    }
  }
  if (values.size() != count) {
    throw InputError(flag + " '" + text + "': expected " + std::to_string(count) +
                     " comma-separated numbers");
  }
  return values;
}

}  // namespace sweepmap::cli

int main(int argc, char** argv) {
  using namespace sweepmap;
  CLI::App app{"sweepmap: fast visual-coverage missions for drone teams (Sweep-Your-Map)"};
  app.set_version_flag("--version", std::string("sweepmap ") + kVersion);
  app.require_subcommand(1);
  app.fallthrough();  // global flags may follow the subcommand
  cli::GlobalOptions global;
  app.add_flag("-q,--quiet", global.quiet, "no progress output on stderr");

  std::function<int()> run;
  for (auto& command : cli::registry()) {
    auto callback = command.setup(app, global);
    app.get_subcommand(command.name)->callback([&run, callback] { run = callback; });
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? 0 : 2;
  }
  try {
    return run ? run() : 2;
  } catch (const InputError& e) {
    std::fprintf(stderr, "sweepmap: error: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "sweepmap: internal error: %s\n", e.what());
    return 1;
  }
}
