// Sparse depth and its completion: bounded error on a plane and on a box scene, sky kept empty.
#include <sweepmap/core/error.hpp>
#include <sweepmap/recon/prior_depth.hpp>
#include <sweepmap/scene/procedural.hpp>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

namespace sweepmap::recon {
namespace {

struct ErrorStats {
  double valid_fraction = 0.0;  // of the rendered (hit) pixels, completed too
  double median_m = 0.0, p90_m = 0.0;
  std::size_t phantom = 0;  // completed where the rendering saw nothing
};

ErrorStats compare(const sim::DepthFrame& gt, const sim::DepthFrame& c) {
  std::vector<double> err;
  std::size_t hits = 0;
  ErrorStats s;
  for (std::size_t i = 0; i < gt.depth_m.size(); ++i) {
    const bool g = std::isfinite(gt.depth_m[i]), k = std::isfinite(c.depth_m[i]);
    hits += g;
    if (!g && k) ++s.phantom;
    if (g && k) err.push_back(std::abs(gt.depth_m[i] - c.depth_m[i]));
  }
  s.valid_fraction = hits ? static_cast<double>(err.size()) / hits : 0.0;
  std::sort(err.begin(), err.end());
  if (!err.empty()) {
    s.median_m = err[err.size() / 2];
    s.p90_m = err[err.size() * 9 / 10];
  }
  return s;
}

TEST(PriorDepth, PlaneIsCompletedWithinTheNoise) {
  scene::TriangleMesh plane;
  scene::add_ground(plane, {-200, -200, 0}, {200, 200, 0});
  const sim::RayCaster caster(plane);
  sim::CameraPose pose;
  pose.position_m = Vec3d(0.3, 0.7, 30.0);
  const auto gt = sim::render(caster, {}, pose);
  SparseDepthParams p;
  const auto image = textured_image(gt);
  const auto points = sparse_depth(gt, image, p, 1);
  EXPECT_GT(points.size(), 150u);  // a few hundred, like a SLAM front end
  EXPECT_LE(points.size(), static_cast<std::size_t>(p.max_points));
  const auto s = compare(gt, complete_depth(gt, image, points, p));
  EXPECT_GT(s.valid_fraction, 0.999);
  // σ = 2e-4 · 30² ≈ 0.18 m at the centre; interpolation averages it down.
  EXPECT_LT(s.median_m, 0.2);
  EXPECT_LT(s.p90_m, 0.5);
  p.noise_per_m2 = 0.0;
  const auto exact = compare(gt, complete_depth(gt, image, sparse_depth(gt, image, p, 1), p));
  EXPECT_LT(exact.p90_m, 0.01);  // inverse depth is affine in the image: planes come back exact
}

TEST(PriorDepth, BoxSceneErrorIsBoundedAndSkyStaysEmpty) {
  const auto bunker = scene::make_bunker({});
  const sim::RayCaster caster(bunker);
  sim::CameraPose pose;
  pose.position_m = Vec3d(-30, -30, 15);
  pose.body_yaw_deg = 45;
  pose.gimbal_pitch_deg = -20;  // oblique: sky in the top of the image
  const auto gt = sim::render(caster, {}, pose);
  const auto completed = prior_depth(gt, PriorDepth::Completed, {}, 3);
  const auto s = compare(gt, completed);
  EXPECT_EQ(s.phantom, 0u);
  EXPECT_GT(s.valid_fraction, 0.95);
  EXPECT_LT(s.median_m, 0.3);
  EXPECT_LT(s.p90_m, 4.0);                // depth edges (ranges to 60 m) are where completion errs
  EXPECT_TRUE(completed.normal.empty());  // nothing of the rendering but depth is passed on
  const auto same = prior_depth(gt, PriorDepth::Completed, {}, 3);
  EXPECT_EQ(same.depth_m, completed.depth_m);  // deterministic for a seed
  const auto exact = prior_depth(gt, PriorDepth::GroundTruth, {}, 3);
  EXPECT_EQ(exact.depth_m, gt.depth_m);
  EXPECT_EQ(parse_prior_depth("gt"), PriorDepth::GroundTruth);
  EXPECT_THROW(parse_prior_depth("dense"), InputError);
}

}  // namespace
}  // namespace sweepmap::recon
