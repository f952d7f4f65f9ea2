#pragma once
/// \file
/// The pinhole camera on a yaw/pitch gimbal (DESIGN §2 Camera). Pure geometry, no ray casting:
/// intrinsics from the field of view, the world pose from body yaw + gimbal, pixel ↔ ray.
///
/// Conventions (DESIGN §1): yaw from +X towards +Y, pitch positive up (−90° looks straight
/// down). Image x right, y down, optical axis forward. Pixel (u, v) has its centre at
/// (u + 0.5, v + 0.5).

#include <sweepmap/core/types.hpp>

#include <cmath>

namespace sweepmap::sim {

/// Image size and field of view. The defaults are the thesis's camera: 752×480 px, 80°×55°.
struct CameraIntrinsics {
  int width_px = 752;
  int height_px = 480;
  double hfov_deg = 80.0;
  double vfov_deg = 55.0;

  /// Focal length along x in pixels (448.1 px for the defaults).
  double fx() const { return 0.5 * width_px / std::tan(0.5 * deg2rad(hfov_deg)); }
  /// Focal length along y in pixels.
  double fy() const { return 0.5 * height_px / std::tan(0.5 * deg2rad(vfov_deg)); }
  double cx() const { return 0.5 * width_px; }
  double cy() const { return 0.5 * height_px; }
  std::size_t pixels() const { return static_cast<std::size_t>(width_px) * height_px; }
};

/// Where the camera is and where it looks. The camera's world yaw is body yaw + gimbal yaw; the
/// gimbal pitch is the camera's pitch (the gimbal levels out body roll and pitch).
struct CameraPose {
  Vec3d position_m = Vec3d::Zero();
  double body_yaw_deg = 0.0;
  double gimbal_yaw_deg = 0.0;
  double gimbal_pitch_deg = -90.0;

  double world_yaw_deg() const { return body_yaw_deg + gimbal_yaw_deg; }

  /// Columns: image x (right), image y (down), optical axis (forward), in world coordinates.
  Eigen::Matrix3d rotation() const {
    const double yaw = deg2rad(world_yaw_deg());
    const double pitch = deg2rad(gimbal_pitch_deg);
    const Vec3d forward(std::cos(pitch) * std::cos(yaw), std::cos(pitch) * std::sin(yaw),
                        std::sin(pitch));
    const Vec3d right(std::sin(yaw), -std::cos(yaw), 0.0);
    const Vec3d down = forward.cross(right);
    Eigen::Matrix3d r;
    r.col(0) = right;
    r.col(1) = down;
    r.col(2) = forward;
    return r;
  }
  Vec3d forward() const { return rotation().col(2); }
};

/// Direction in the camera frame (z forward, not normalised: z = 1) through pixel centre (u, v).
inline Vec3d pixel_ray_camera(const CameraIntrinsics& k, double u, double v) {
  return Vec3d((u + 0.5 - k.cx()) / k.fx(), (v + 0.5 - k.cy()) / k.fy(), 1.0);
}

/// Projects a world point; returns false when it is behind the camera. (u, v) are continuous
/// pixel coordinates (pixel centres at +0.5); `depth_m` is the distance along the optical axis.
inline bool project(const CameraIntrinsics& k, const CameraPose& pose, const Vec3d& world,
                    double& u, double& v, double& depth_m) {
  const Vec3d c = pose.rotation().transpose() * (world - pose.position_m);
  depth_m = c.z();
  if (c.z() <= 1e-9) return false;
  u = k.fx() * c.x() / c.z() + k.cx();
  v = k.fy() * c.y() / c.z() + k.cy();
  return true;
}

/// True when continuous pixel coordinates fall inside the image.
inline bool inside_image(const CameraIntrinsics& k, double u, double v) {
  return u >= 0.0 && v >= 0.0 && u < k.width_px && v < k.height_px;
}

}  // namespace sweepmap::sim
