// sweepmap render SCENE --at X,Y,Z --look YAW,PITCH --out DIR: one depth-camera frame.
#include "command.hpp"

#include <sweepmap/core/error.hpp>
#include <sweepmap/io/atomic_file.hpp>
#include <sweepmap/io/image.hpp>
#include <sweepmap/sim/camera.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace sweepmap::cli {
namespace {

struct RenderArgs {
  SceneArgs scene;
  std::string at, look = "0,-90";
  std::string out = "render";
  sim::CameraIntrinsics camera;
};

int run_render(const RenderArgs& args, const GlobalOptions& global) {
  const auto at = parse_numbers(args.at, 3, "--at");
  const auto look = parse_numbers(args.look, 2, "--look");
  if (look[1] < -90.0 || look[1] > 90.0) {
    throw InputError("--look '" + args.look + "': pitch must be within [-90, 90] degrees");
  }
  if (args.camera.width_px < 4 || args.camera.height_px < 4 || args.camera.width_px > 16384 ||
      args.camera.height_px > 16384) {
    throw InputError("--width/--height: the image must be 4 to 16384 pixels on each side");
  }
  if (!(args.camera.hfov_deg > 1.0 && args.camera.hfov_deg < 179.0 && args.camera.vfov_deg > 1.0 &&
        args.camera.vfov_deg < 179.0)) {
    throw InputError("--hfov/--vfov: the field of view must be between 1 and 179 degrees");
  }
  const auto loaded = scene::load_scene(args.scene.path, args.scene.options());
  io::ensure_output_dir(args.out);
  const sim::RayCaster caster(loaded.mesh);
  sim::CameraPose pose;
  pose.position_m = Vec3d(at[0], at[1], at[2]) - loaded.mesh.origin_m;  // file → local frame
  pose.body_yaw_deg = look[0];
  pose.gimbal_yaw_deg = 0.0;
  pose.gimbal_pitch_deg = look[1];
  const sim::DepthFrame frame = sim::render(caster, args.camera, pose);

  const std::filesystem::path dir(args.out);
  io::write_depth_tiff(dir / "depth.tiff", frame);
  io::write_gray_png(dir / "shaded.png", frame.width(), frame.height(), sim::shade(frame));
  io::write_normals_png(dir / "normals.png", frame);

  std::size_t hits = 0;
  float near = std::numeric_limits<float>::infinity(), far = 0.f;
  for (std::size_t i = 0; i < frame.depth_m.size(); ++i) {
    if (frame.triangle[i] == sim::kNoHit) continue;
    ++hits;
    near = std::min(near, frame.depth_m[i]);
    far = std::max(far, frame.depth_m[i]);
  }
  if (!global.quiet) {
    std::printf("rendered %dx%d px: %.1f %% hit", frame.width(), frame.height(),
                100.0 * hits / frame.depth_m.size());
    if (hits) std::printf(", depth %.2f .. %.2f m", near, far);
    std::printf("\nwrote %s/{depth.tiff, shaded.png, normals.png}\n", args.out.c_str());
  }
  return 0;
}

const Registrar reg{
    {"render", [](CLI::App& app, const GlobalOptions& global) {
       auto args = std::make_shared<RenderArgs>();
       auto* cmd =
           app.add_subcommand("render", "render one depth-camera frame (depth, shaded, normals)");
       add_scene_args(*cmd, args->scene);
       cmd->add_option("--at", args->at,
                       "camera position X,Y,Z in metres (the "
                       "scene file's frame)")
           ->required();
       cmd->add_option("--look", args->look,
                       "camera YAW,PITCH in degrees (yaw from +X towards +Y, "
                       "pitch -90 looks down)")
           ->capture_default_str();
       cmd->add_option("--out", args->out, "output directory")->capture_default_str();
       cmd->add_option("--width", args->camera.width_px, "image width, px")->capture_default_str();
       cmd->add_option("--height", args->camera.height_px, "image height, px")
           ->capture_default_str();
       cmd->add_option("--hfov", args->camera.hfov_deg, "horizontal FoV, deg")
           ->capture_default_str();
       cmd->add_option("--vfov", args->camera.vfov_deg, "vertical FoV, deg")->capture_default_str();
       return std::function<int()>([args, &global] { return run_render(*args, global); });
     }}};

}  // namespace
}  // namespace sweepmap::cli
