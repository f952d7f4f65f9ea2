// The pinhole camera: intrinsics, pose conventions, pixel model, rendered depth and normals.
#include <sweepmap/scene/procedural.hpp>
#include <sweepmap/sim/camera.hpp>

#include <gtest/gtest.h>

#include <cmath>

namespace sweepmap::sim {
namespace {

TEST(CameraModel, DefaultIntrinsicsMatchTheThesisCamera) {
  const CameraIntrinsics k;
  EXPECT_EQ(k.width_px, 752);
  EXPECT_EQ(k.height_px, 480);
  EXPECT_NEAR(k.fx(), 448.1, 0.1);  // DESIGN §2: f = 448 px
  // The edges of the image are at ±40° and ±27.5° from the axis.
  EXPECT_NEAR(rad2deg(std::atan((0.0 - k.cx()) / k.fx())), -40.0, 1e-9);
  EXPECT_NEAR(rad2deg(std::atan((k.height_px - k.cy()) / k.fy())), 27.5, 1e-9);
}

TEST(CameraModel, PoseConventions) {
  CameraPose pose;  // pitch -90 by default: looking straight down
  EXPECT_NEAR((pose.forward() - Vec3d(0, 0, -1)).norm(), 0.0, 1e-12);
  pose.gimbal_pitch_deg = 0.0;
  pose.body_yaw_deg = 60.0;
  pose.gimbal_yaw_deg = 30.0;  // world yaw 90: looking along +Y
  EXPECT_NEAR((pose.forward() - Vec3d(0, 1, 0)).norm(), 0.0, 1e-12);
  const Eigen::Matrix3d r = pose.rotation();
  EXPECT_NEAR((r.col(0) - Vec3d(1, 0, 0)).norm(), 0.0, 1e-12);   // image right = +X
  EXPECT_NEAR((r.col(1) - Vec3d(0, 0, -1)).norm(), 0.0, 1e-12);  // image down = -Z
  EXPECT_NEAR(r.determinant(), 1.0, 1e-12);
  pose.gimbal_pitch_deg = 30.0;
  EXPECT_NEAR(pose.forward().z(), 0.5, 1e-12);  // pitch positive up
}

TEST(CameraModel, ProjectInvertsPixelRays) {
  const CameraIntrinsics k;
  CameraPose pose;
  pose.position_m = Vec3d(3, -2, 10);
  pose.body_yaw_deg = 25;
  pose.gimbal_pitch_deg = -50;
  for (const auto& [u, v] :
       {std::pair{0, 0}, std::pair{751, 479}, std::pair{376, 240}, std::pair{100, 400}}) {
    const Vec3d world = pose.position_m + pose.rotation() * (pixel_ray_camera(k, u, v) * 7.5);
    double pu, pv, depth;
    ASSERT_TRUE(project(k, pose, world, pu, pv, depth));
    EXPECT_NEAR(pu, u + 0.5, 1e-9);
    EXPECT_NEAR(pv, v + 0.5, 1e-9);
    EXPECT_NEAR(depth, 7.5, 1e-9);
    EXPECT_TRUE(inside_image(k, pu, pv));
  }
  double pu, pv, depth;
  EXPECT_FALSE(project(k, pose, pose.position_m - pose.forward(), pu, pv, depth));
}

TEST(Camera, NadirOverPlaneGivesConstantDepth) {
  scene::TriangleMesh plane;
  scene::add_ground(plane, {-500, -500, 0}, {500, 500, 0});
  const RayCaster caster(plane);
  CameraPose pose;
  pose.position_m = Vec3d(1.0, 2.0, 30.0);
  const DepthFrame f = render(caster, {}, pose);
  ASSERT_EQ(f.depth_m.size(), 752u * 480u);
  for (int v = 0; v < f.height(); v += 7) {
    for (int u = 0; u < f.width(); u += 7) {
      ASSERT_TRUE(f.valid(u, v));
      EXPECT_NEAR(f.depth_m[f.index(u, v)], 30.f, 1e-3f);  // depth along the optical axis
      EXPECT_NEAR(f.point(u, v).z(), 0.0, 1e-3);
      EXPECT_NEAR(f.normal[f.index(u, v)].z(), 1.f, 1e-6f);
    }
  }
  // The footprint: the image's corners land at ±h·tan(40°), ±h·tan(27.5°).
  const Vec3d corner = f.point(0, 0) - Vec3d(1.0, 2.0, 0.0);
  EXPECT_NEAR(std::abs(corner.y()), 30.0 * std::tan(deg2rad(40.0)) * (375.5 / 376.0), 1e-2);
  EXPECT_NEAR(std::abs(corner.x()), 30.0 * std::tan(deg2rad(27.5)) * (239.5 / 240.0), 1e-2);
}

TEST(Camera, WallAheadWithNormalsFacingTheCamera) {
  scene::TriangleMesh wall;
  scene::add_box(wall, {-20, 10, 0}, {20, 11, 20});  // its -Y face at y = 10
  const RayCaster caster(wall);
  CameraPose pose;
  pose.position_m = Vec3d(0, 0, 5);
  pose.body_yaw_deg = 90;  // looking along +Y
  pose.gimbal_pitch_deg = 0;
  RenderOptions opt;
  const DepthFrame f = render(caster, {}, pose, opt);
  const std::size_t c = f.index(376, 240);
  ASSERT_TRUE(f.valid(376, 240));
  EXPECT_NEAR(f.depth_m[c], 10.f, 1e-3f);
  EXPECT_NEAR(f.normal[c].y(), -1.f, 1e-6f);
  // Looking north (+Y), east (+X) is to the right of the image and up is +Z.
  EXPECT_GT(f.point(700, 240).x(), 1.0);
  EXPECT_GT(f.point(376, 20).z(), 6.0);
  // Max range cuts the wall away.
  opt.max_range_m = 9.f;
  const DepthFrame near = render(caster, {}, pose, opt);
  EXPECT_FALSE(near.valid(376, 240));
  EXPECT_TRUE(std::isinf(near.depth_m[c]));
  // Inside the box the faces are seen from behind: normals still face the camera.
  pose.position_m = Vec3d(0, 10.5, 5);
  const DepthFrame inside = render(caster, {}, pose);
  ASSERT_TRUE(inside.valid(376, 240));
  EXPECT_NEAR(inside.depth_m[c], 0.5f, 1e-3f);
  EXPECT_NEAR(inside.normal[c].y(), -1.f, 1e-6f);
}

TEST(Camera, ShadingIsBlackWhereNothingWasHit) {
  scene::TriangleMesh wall;
  scene::add_box(wall, {-1, 10, 0}, {1, 11, 2});
  const RayCaster caster(wall);
  CameraPose pose;
  pose.position_m = Vec3d(0, 0, 1);
  pose.body_yaw_deg = 90;
  pose.gimbal_pitch_deg = 0;
  const DepthFrame f = render(caster, {}, pose);
  const auto img = shade(f);
  EXPECT_EQ(img[f.index(0, 0)], 0);
  EXPECT_GT(img[f.index(376, 240)], 40);
}

}  // namespace
}  // namespace sweepmap::sim
