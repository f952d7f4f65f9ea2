// sweepmap mesh MAP.smap --out mesh.ply: marching-cubes surface of a TSDF map.
#include "command.hpp"

#include <sweepmap/core/error.hpp>
#include <sweepmap/map/map_file.hpp>
#include <sweepmap/map/mesh.hpp>

#include <cstdio>

namespace sweepmap::cli {
namespace {

struct MeshArgs {
  std::string map;
  std::string out = "mesh.ply";
  float min_weight = 0.f;
};

int run_mesh(const MeshArgs& args, const GlobalOptions& global) {
  if (args.min_weight < 0.f) throw InputError("--min-weight: must be 0 or more");
  const map::TsdfMap tsdf = map::load_map(args.map);
  map::MeshParams params;
  params.min_weight = args.min_weight;
  const map::SurfaceMesh mesh = map::extract_mesh(tsdf, params);
  map::write_ply(mesh, args.out, tsdf.origin_m);  // vertices in the scene file's frame
  if (!global.quiet) {
    std::printf("mesh of %zu vertices, %zu triangles, %.1f m2\nwrote %s\n", mesh.vertices.size(),
                mesh.triangles.size(), mesh.area_m2(), args.out.c_str());
  }
  return 0;
}

const Registrar reg{
    {"mesh", [](CLI::App& app, const GlobalOptions& global) {
       auto args = std::make_shared<MeshArgs>();
       auto* cmd = app.add_subcommand("mesh", "extract the surface of a map (.smap) as a PLY mesh");
       cmd->add_option("map", args->map, "map file written by 'sweepmap map'")->required();
       cmd->add_option("--out", args->out, "output PLY mesh")->capture_default_str();
       cmd->add_option("--min-weight", args->min_weight,
                       "skip cubes with a corner weight below this")
           ->capture_default_str();
       return std::function<int()>([args, &global] { return run_mesh(*args, global); });
     }}};

}  // namespace
}  // namespace sweepmap::cli
