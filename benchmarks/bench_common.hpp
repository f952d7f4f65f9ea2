#pragma once
// Pieces the benchmarks share: process CPU time, and the bunker depth frames the map benchmarks
// integrate (rendered once per process).
#include <sweepmap/scene/procedural.hpp>
#include <sweepmap/sim/camera.hpp>

#include <cmath>
#include <ctime>
#include <vector>

namespace sweepmap::bench {

/// CPU seconds of the whole process (all threads).
inline double cpu_now() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

/// 12 frames of 752×480 of the bunker: a recon-like pattern at 18 m (0.8·R above the ground)
/// plus six oblique facade views.
inline const std::vector<sim::DepthFrame>& bunker_frames() {
  static const std::vector<sim::DepthFrame> frames = [] {
    std::vector<sim::DepthFrame> out;
    const scene::TriangleMesh mesh = scene::make_bunker(scene::BunkerParams{});
    const sim::RayCaster caster(mesh);
    for (int i = 0; i < 12; ++i) {
      sim::CameraPose p;
      if (i < 6) {
        p.position_m = Vec3d(-12.0 + 8.0 * (i % 3), i < 3 ? -6.0 : 6.0, 18.0);
        p.gimbal_pitch_deg = -90.0;
      } else {
        const double a = deg2rad(60.0 * (i - 6));
        p.position_m = Vec3d(-2.0 + 16.0 * std::cos(a), 16.0 * std::sin(a), 8.0);
        p.body_yaw_deg = rad2deg(a) + 180.0;
        p.gimbal_pitch_deg = -25.0;
      }
      out.push_back(sim::render(caster, sim::CameraIntrinsics{}, p));
    }
    return out;
  }();
  return frames;
}

}  // namespace sweepmap::bench
