#pragma once
/// \file
/// The simulated depth camera: renders range, surface normal and triangle id per pixel by Embree
/// ray casts (4×4 pixel packets, TBB over tiles), plus a Lambert-shaded image for people.
/// Positions are in the ray caster's (mesh-local) frame.

#include <sweepmap/sim/camera_model.hpp>
#include <sweepmap/sim/raycaster.hpp>

#include <cstdint>
#include <limits>
#include <vector>

namespace sweepmap::sim {

/// One rendered frame, row-major (index = v * width + u).
struct DepthFrame {
  CameraIntrinsics intrinsics;
  CameraPose pose;
  std::vector<float> depth_m;           ///< along the optical axis; +inf where nothing was hit
  std::vector<Vec3f> normal;            ///< unit face normal turned towards the camera; 0 if none
  std::vector<std::uint32_t> triangle;  ///< hit triangle id, kNoHit where nothing was hit

  int width() const { return intrinsics.width_px; }
  int height() const { return intrinsics.height_px; }
  std::size_t index(int u, int v) const { return static_cast<std::size_t>(v) * width() + u; }
  bool valid(int u, int v) const { return triangle[index(u, v)] != kNoHit; }
  /// World point seen at pixel (u, v) (only meaningful where valid).
  Vec3d point(int u, int v) const {
    const Vec3d ray = pixel_ray_camera(intrinsics, u, v) * depth_m[index(u, v)];
    return pose.position_m + pose.rotation() * ray;
  }
};

struct RenderOptions {
  /// Hits farther than this along the ray count as no hit.
  float max_range_m = std::numeric_limits<float>::infinity();
  bool normals = true;  ///< fill DepthFrame::normal (skip for pure depth, a little faster)
};

/// Renders a frame; reuses `frame`'s buffers when the size matches.
void render(const RayCaster& caster, const CameraIntrinsics& intrinsics, const CameraPose& pose,
            DepthFrame& frame, const RenderOptions& options = {});
inline DepthFrame render(const RayCaster& caster, const CameraIntrinsics& intrinsics,
                         const CameraPose& pose, const RenderOptions& options = {}) {
  DepthFrame frame;
  render(caster, intrinsics, pose, frame, options);
  return frame;
}

/// Lambert shading of a frame (8-bit grey, row-major): ambient 0.2 plus a sun from the south-east
/// at 50° elevation by default; no-hit pixels are 0.
std::vector<std::uint8_t> shade(const DepthFrame& frame,
                                const Vec3f& sun_direction = Vec3f(0.45f, -0.45f, 0.77f));

}  // namespace sweepmap::sim
