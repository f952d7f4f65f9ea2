#pragma once
// The CLI's subcommand registry: each cmd_*.cpp registers itself with a static Registrar, so a
// new subcommand is a new file and main.cpp never changes.
#include <sweepmap/scene/load.hpp>

#include <CLI/CLI.hpp>

#include <functional>
#include <string>
#include <vector>

namespace sweepmap::cli {

/// Global flags every subcommand sees.
struct GlobalOptions {
  bool quiet = false;
};

struct Command {
  std::string name;
  /// Adds the subcommand to `app` and returns the callback that runs it (exit code).
  std::function<std::function<int()>(CLI::App& app, const GlobalOptions& global)> setup;
};

std::vector<Command>& registry();

struct Registrar {
  explicit Registrar(Command c) { registry().push_back(std::move(c)); }
};

/// --up and --scale, shared by every command that reads a scene.
struct SceneArgs {
  std::string path;
  std::string up = "auto";
  double scale = 1.0;
  scene::LoadOptions options() const {
    scene::LoadOptions o;
    o.up = scene::parse_up_axis(up);
    o.scale = scale;
    return o;
  }
};
void add_scene_args(CLI::App& cmd, SceneArgs& args);

/// Parses "a,b,c" into numbers; throws InputError naming `flag` otherwise.
std::vector<double> parse_numbers(const std::string& text, std::size_t count,
                                  const std::string& flag);

}  // namespace sweepmap::cli
