// sweepmap info SCENE [--json]: what the loader made of a scene file.
#include "command.hpp"

#include <sweepmap/map/map_file.hpp>
#include <sweepmap/scene/load.hpp>
#include <sweepmap/scene/stats.hpp>

#include <nlohmann/json.hpp>

#include <cstdio>
#include <filesystem>

namespace sweepmap::cli {
namespace {

nlohmann::json vec(const Vec3d& v) {
  return nlohmann::json::array({v.x(), v.y(), v.z()});
}

struct InfoArgs {
  SceneArgs scene;
  bool json = false;
};

int run_info(const InfoArgs& args) {
  if (std::filesystem::path(args.scene.path).extension() == ".smap") {
    std::fputs(map::describe_map_file(args.scene.path, args.json).c_str(), stdout);
    return 0;
  }
  const auto loaded = scene::load_scene(args.scene.path, args.scene.options());
  const auto stats = scene::compute_stats(loaded.mesh);
  nlohmann::json j;
  j["file"] = args.scene.path;
  j["format"] = loaded.report.format;
  j["up_rule"] = loaded.report.up_rule;
  j["unit_scale_m"] = loaded.report.unit_scale_m;
  j["triangles"] = stats.triangles;
  j["vertices"] = stats.vertices;
  j["degenerate_dropped"] = loaded.report.degenerate_dropped;
  j["non_triangles_dropped"] = loaded.report.non_triangles_dropped;
  j["vertices_merged"] = loaded.report.vertices_merged;
  j["meshes"] = loaded.report.meshes;
  j["bounds_min_m"] = vec(stats.bounds_file_m.min);
  j["bounds_max_m"] = vec(stats.bounds_file_m.max);
  j["extent_m"] = vec(stats.bounds_file_m.size());
  j["area_m2"] = stats.area_m2;
  j["ground_height_m"] = stats.ground_height_m;
  j["origin_offset_m"] = vec(loaded.mesh.origin_m);
  if (args.json) {
    std::printf("%s\n", j.dump(2).c_str());
    return 0;
  }
  const Vec3d lo = stats.bounds_file_m.min, hi = stats.bounds_file_m.max, ex = hi - lo;
  std::printf("%s (%s)\n", args.scene.path.c_str(), loaded.report.format.c_str());
  std::printf("  axes        %s; --scale %.6g\n", loaded.report.up_rule.c_str(), args.scene.scale);
  std::printf("  triangles   %zu (%zu degenerate dropped, %zu non-triangles ignored)\n",
              stats.triangles, loaded.report.degenerate_dropped,
              loaded.report.non_triangles_dropped);
  std::printf("  vertices    %zu (%zu duplicates joined)\n", stats.vertices,
              loaded.report.vertices_merged);
  std::printf("  bounds      [%.3f, %.3f, %.3f] .. [%.3f, %.3f, %.3f] m\n", lo.x(), lo.y(), lo.z(),
              hi.x(), hi.y(), hi.z());
  std::printf("  extent      %.2f x %.2f x %.2f m\n", ex.x(), ex.y(), ex.z());
  std::printf("  area        %.1f m2\n", stats.area_m2);
  std::printf("  ground      z = %.2f m\n", stats.ground_height_m);
  return 0;
}

const Registrar reg{{"info", [](CLI::App& app, const GlobalOptions&) {
                       auto args = std::make_shared<InfoArgs>();
                       auto* cmd = app.add_subcommand("info", "print a scene's statistics");
                       add_scene_args(*cmd, args->scene);
                       cmd->add_flag("--json", args->json, "print JSON instead of text");
                       return std::function<int()>([args] { return run_info(*args); });
                     }}};

}  // namespace
}  // namespace sweepmap::cli
