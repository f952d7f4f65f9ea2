// The depth camera: pixel tiles of 4×4 rays cast as Embree packets, rows of tiles over TBB.
#include <sweepmap/sim/camera.hpp>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

namespace sweepmap::sim {

void render(const RayCaster& caster, const CameraIntrinsics& k, const CameraPose& pose,
            DepthFrame& frame, const RenderOptions& options) {
  frame.intrinsics = k;
  frame.pose = pose;
  const std::size_t n = k.pixels();
  frame.depth_m.resize(n);
  frame.triangle.resize(n);
  if (options.normals) {
    frame.normal.resize(n);
  } else {
    frame.normal.clear();
  }

  const Eigen::Matrix3f rot = pose.rotation().cast<float>();
  const Vec3f origin = pose.position_m.cast<float>();
  const float fx = static_cast<float>(k.fx()), fy = static_cast<float>(k.fy());
  const float cx = static_cast<float>(k.cx()), cy = static_cast<float>(k.cy());
  const int tiles_x = (k.width_px + 3) / 4;
  const int tiles_y = (k.height_px + 3) / 4;
  const auto& face_normals = caster.mesh().face_normals;
  const float max_range = options.max_range_m;
  const float inf = std::numeric_limits<float>::infinity();

  tbb::parallel_for(tbb::blocked_range<int>(0, tiles_y), [&](const tbb::blocked_range<int>& rows) {
    bool valid[16];
    float ox[16], oy[16], oz[16], dx[16], dy[16], dz[16], t[16];
    std::uint32_t tri[16];
    std::fill(ox, ox + 16, origin.x());
    std::fill(oy, oy + 16, origin.y());
    std::fill(oz, oz + 16, origin.z());
    for (int ty = rows.begin(); ty != rows.end(); ++ty) {
      for (int tx = 0; tx < tiles_x; ++tx) {
        for (int i = 0; i < 16; ++i) {
          const int u = tx * 4 + (i & 3), v = ty * 4 + (i >> 2);
          valid[i] = u < k.width_px && v < k.height_px;
          // Camera-frame direction with z = 1, so the hit distance t is the depth along the axis.
          const Vec3f dc((static_cast<float>(u) + 0.5f - cx) / fx,
                         (static_cast<float>(v) + 0.5f - cy) / fy, 1.f);
          const Vec3f d = rot * dc;
          dx[i] = d.x();
          dy[i] = d.y();
          dz[i] = d.z();
        }
        caster.intersect16(valid, ox, oy, oz, dx, dy, dz, inf, t, tri, /*coherent=*/true);
        for (int i = 0; i < 16; ++i) {
          if (!valid[i]) continue;
          const int u = tx * 4 + (i & 3), v = ty * 4 + (i >> 2);
          const std::size_t idx = static_cast<std::size_t>(v) * k.width_px + u;
          const Vec3f d(dx[i], dy[i], dz[i]);
          bool hit = tri[i] != kNoHit;
          if (hit && max_range < inf && t[i] * d.norm() > max_range) hit = false;
          frame.depth_m[idx] = hit ? t[i] : inf;
          frame.triangle[idx] = hit ? tri[i] : kNoHit;
          if (options.normals) {
            if (hit) {
              const Vec3f& nf = face_normals[tri[i]];
              frame.normal[idx] = nf.dot(d) > 0.f ? Vec3f(-nf) : nf;
            } else {
              frame.normal[idx] = Vec3f::Zero();
            }
          }
        }
      }
    }
  });
}

std::vector<std::uint8_t> shade(const DepthFrame& frame, const Vec3f& sun_direction) {
  const Vec3f sun = sun_direction.normalized();
  std::vector<std::uint8_t> image(frame.intrinsics.pixels(), 0);
  const bool have_normals = frame.normal.size() == image.size();
  for (std::size_t i = 0; i < image.size(); ++i) {
    if (frame.triangle[i] == kNoHit) continue;
    // Without normals fall back to a head-light: surfaces facing the camera are bright.
    const float lambert = have_normals ? std::max(0.f, frame.normal[i].dot(sun)) : 0.8f;
    const float intensity = 0.2f + 0.8f * lambert;
    image[i] = static_cast<std::uint8_t>(std::clamp(intensity * 255.f, 0.f, 255.f));
  }
  return image;
}

}  // namespace sweepmap::sim
