// sweepmap map SCENE --poses POSES.csv --voxel V --out map.smap: a TSDF map from rendered depth.
#include "command.hpp"

#include <sweepmap/core/error.hpp>
#include <sweepmap/map/map_file.hpp>
#include <sweepmap/map/tsdf.hpp>
#include <sweepmap/sim/camera.hpp>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

namespace sweepmap::cli {
namespace {

struct MapArgs {
  SceneArgs scene;
  std::string poses;
  std::string out = "map.smap";
  double voxel_m = 0.2;
  double truncation_voxels = 3.0;
  double max_range_m = 100.0;
  double gsd_m = 0.05;
  std::string weight = "constant";
  double max_weight = 1e4;
};

/// A camera pose line of the CSV: x,y,z (scene file frame, m), yaw_deg, pitch_deg.
struct PoseRow {
  Vec3d position_m;
  double yaw_deg;
  double pitch_deg;
};

bool parse_double(const std::string& text, double& out) {
  try {
    std::size_t used = 0;
    out = std::stod(text, &used);
    while (used < text.size() && std::isspace(static_cast<unsigned char>(text[used]))) ++used;
    return used == text.size() && std::isfinite(out);
  } catch (const std::exception&) {
    return false;
  }
}

/// Reads x,y,z,yaw_deg,pitch_deg per line; '#' comments, blank lines and one header line skipped.
std::vector<PoseRow> read_poses(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError("poses file '" + path + "': cannot be opened");
  std::vector<PoseRow> rows;
  std::string line;
  int number = 0;
  bool first = true;
  while (std::getline(in, line)) {
    ++number;
    if (const auto hash = line.find('#'); hash != std::string::npos) line.erase(hash);
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    std::vector<std::string> fields;
    std::stringstream ss(line);
    std::string field;
    while (std::getline(ss, field, ',')) fields.push_back(field);
    double values[5];
    bool ok = fields.size() == 5;
    for (std::size_t i = 0; ok && i < 5; ++i) ok = parse_double(fields[i], values[i]);
    if (!ok && first && line.find_first_of("xyzXYZ") != std::string::npos) {
      first = false;  // a header such as x,y,z,yaw_deg,pitch_deg
      continue;
    }
    first = false;
    if (!ok) {
      throw InputError("poses file '" + path + "' line " + std::to_string(number) +
                       ": expected 5 comma-separated numbers x,y,z,yaw_deg,pitch_deg");
    }
    if (values[4] < -90.0 || values[4] > 90.0) {
      throw InputError("poses file '" + path + "' line " + std::to_string(number) +
                       ": pitch_deg must be within [-90, 90] (-90 looks straight down)");
    }
    rows.push_back({Vec3d(values[0], values[1], values[2]), values[3], values[4]});
  }
  if (rows.empty()) throw InputError("poses file '" + path + "': no poses in it");
  return rows;
}

int run_map(const MapArgs& args, const GlobalOptions& global) {
  if (!(args.voxel_m > 0.0) || args.voxel_m > 100.0) {
    throw InputError("--voxel " + std::to_string(args.voxel_m) + ": must be in (0, 100] m");
  }
  if (!(args.gsd_m > 0.0)) throw InputError("--gsd: must be positive (m per pixel)");
  map::TsdfParams params;
  params.voxel_size_m = args.voxel_m;
  params.truncation_voxels = args.truncation_voxels;
  params.max_range_m = args.max_range_m;
  params.max_weight = args.max_weight;
  if (args.weight == "constant") {
    params.weight_model = map::WeightModel::Constant;
  } else if (args.weight == "inverse_square") {
    params.weight_model = map::WeightModel::InverseSquare;
  } else {
    throw InputError("--weight '" + args.weight + "': use constant or inverse_square");
  }
  const sim::CameraIntrinsics camera;
  params.best_view_range_m = std::min(655.0, args.gsd_m * camera.fx());  // R = gsd · f
  const auto poses = read_poses(args.poses);
  const auto loaded = scene::load_scene(args.scene.path, args.scene.options());
  map::TsdfMap tsdf(params);
  tsdf.origin_m = loaded.mesh.origin_m;
  const sim::RayCaster caster(loaded.mesh);
  sim::DepthFrame frame;
  const auto start = std::chrono::steady_clock::now();
  std::size_t updates = 0;
  for (std::size_t i = 0; i < poses.size(); ++i) {
    sim::CameraPose pose;
    pose.position_m = poses[i].position_m - loaded.mesh.origin_m;  // file → local frame
    pose.body_yaw_deg = poses[i].yaw_deg;
    pose.gimbal_pitch_deg = poses[i].pitch_deg;
    sim::RenderOptions render_options;
    render_options.max_range_m = static_cast<float>(params.max_range_m);
    render_options.normals = false;  // the map estimates normals from depth alone
    sim::render(caster, camera, pose, frame, render_options);
    updates += tsdf.integrate(frame).voxels_updated;
    if (!global.quiet) std::fprintf(stderr, "\rintegrated %zu/%zu frames", i + 1, poses.size());
  }
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  map::save_map(tsdf, args.out);
  if (!global.quiet) {
    const auto s = map::compute_stats(tsdf);
    std::fprintf(stderr, "\n");
    std::printf(
        "map of %zu frames in %.2f s (%.1f M voxel updates): %zu blocks, %zu observed, "
        "%zu surface, %zu free voxels, %.1f MB\nwrote %s\n",
        poses.size(), seconds, updates / 1e6, s.blocks, s.voxels_observed, s.surface_voxels,
        s.free_voxels, s.bytes / 1e6, args.out.c_str());
  }
  return 0;
}

const Registrar reg{
    {"map", [](CLI::App& app, const GlobalOptions& global) {
       auto args = std::make_shared<MapArgs>();
       auto* cmd =
           app.add_subcommand("map", "integrate rendered depth from listed poses into a TSDF map");
       add_scene_args(*cmd, args->scene);
       cmd->add_option("--poses", args->poses,
                       "CSV of camera poses: x,y,z,yaw_deg,pitch_deg per line "
                       "(scene file frame)")
           ->required();
       cmd->add_option("--voxel", args->voxel_m, "voxel size in metres")->capture_default_str();
       cmd->add_option("--truncation", args->truncation_voxels, "truncation distance in voxels")
           ->capture_default_str();
       cmd->add_option("--max-range", args->max_range_m, "ignore depth beyond this range (m)")
           ->capture_default_str();
       cmd->add_option("--gsd", args->gsd_m,
                       "ground-sample distance (m/px) fixing the best-view range "
                       "R = gsd * f")
           ->capture_default_str();
       cmd->add_option("--weight", args->weight, "weight model: constant or inverse_square")
           ->capture_default_str();
       cmd->add_option("--max-weight", args->max_weight, "weight cap")->capture_default_str();
       cmd->add_option("--out", args->out, "output map file (.smap)")->capture_default_str();
       return std::function<int()>([args, &global] { return run_map(*args, global); });
     }}};

}  // namespace
}  // namespace sweepmap::cli
