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

// Completed pixels deeper than the truth by more than `by`: rays that would carve free space
// behind the surface they saw; `facade` counts those on walls (|normal z| < 0.5) apart.
struct Overshoot {
  std::size_t all = 0, facade = 0;
};
Overshoot overshoot(const sim::DepthFrame& gt, const sim::DepthFrame& c, float by) {
  Overshoot o;
  for (std::size_t i = 0; i < gt.depth_m.size(); ++i) {
    if (!std::isfinite(gt.depth_m[i]) || !std::isfinite(c.depth_m[i])) continue;
    if (c.depth_m[i] <= gt.depth_m[i] + by) continue;
    ++o.all;
    o.facade += std::abs(gt.normal[i].z()) < 0.5f;
  }
  return o;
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
  // Depth edges (ranges to 60 m) are where completion errs; the foreground fill errs towards the
  // camera there, the nearest fill less often but either way.
  EXPECT_LT(s.p90_m, 6.0);
  SparseDepthParams nearest_fill;
  nearest_fill.edge_fill = EdgeFill::Nearest;
  const auto nearest = prior_depth(gt, PriorDepth::Completed, nearest_fill, 3);
  EXPECT_LT(compare(gt, nearest).p90_m, 4.0);
  EXPECT_LT(overshoot(gt, completed, 2.f).all, overshoot(gt, nearest, 2.f).all);
  EXPECT_TRUE(completed.normal.empty());  // nothing of the rendering but depth is passed on
  const auto same = prior_depth(gt, PriorDepth::Completed, {}, 3);
  EXPECT_EQ(same.depth_m, completed.depth_m);  // deterministic for a seed
  const auto exact = prior_depth(gt, PriorDepth::GroundTruth, {}, 3);
  EXPECT_EQ(exact.depth_m, gt.depth_m);
  EXPECT_EQ(parse_prior_depth("gt"), PriorDepth::GroundTruth);
  EXPECT_THROW(parse_prior_depth("dense"), InputError);
}

// A nadir photo of a 16 m building 13 m to the side, as the recon takes them: its facade is seen
// at a grazing angle, with few corners on it, inside triangles that join the roof's edge and the
// ground. The nearest fill gives many of its pixels the ground's depth: rays that carve through
// the facade into the building (on the bundled city the prior lost 3 m of a building that way
// and a transit flew 1.26 m from its wall). The foreground fill gives far fewer.
TEST(PriorDepth, ForegroundFillDoesNotCarveThroughAFacade) {
  scene::TriangleMesh city;
  scene::add_ground(city, {-100, -100, 0}, {100, 100, 0});
  scene::add_box(city, {-20, -10, 0}, {-5, 10, 16});
  const sim::RayCaster caster(city);
  sim::CameraPose pose;
  pose.position_m = Vec3d(8.0, 0.5, 35.0);
  pose.gimbal_pitch_deg = -90.0;
  const auto gt = sim::render(caster, {}, pose);
  auto with = [&](EdgeFill fill) {
    SparseDepthParams p;
    p.edge_fill = fill;
    return overshoot(gt, prior_depth(gt, PriorDepth::Completed, p, 5), 2.f);
  };
  const Overshoot nearest = with(EdgeFill::Nearest), foreground = with(EdgeFill::Foreground);
  EXPECT_GT(nearest.facade, 2000u);
  EXPECT_LT(foreground.facade, nearest.facade / 3);
  EXPECT_LT(foreground.all, nearest.all / 3);
  // The free fill: the same pixels carve to the foreground's depth, stored negative (no surface),
  // and are left out of the frame's hits.
  const Overshoot free_fill = with(EdgeFill::Free);
  EXPECT_LE(free_fill.all, foreground.all);
  SparseDepthParams fp;
  fp.edge_fill = EdgeFill::Free;
  const auto freed = prior_depth(gt, PriorDepth::Completed, fp, 5);
  std::size_t free_only = 0, free_beyond = 0;
  for (std::size_t i = 0; i < freed.depth_m.size(); ++i) {
    if (!(freed.depth_m[i] < 0.f)) continue;
    ++free_only;
    EXPECT_EQ(freed.triangle[i], sim::kNoHit);
    free_beyond += std::isfinite(gt.depth_m[i]) && -freed.depth_m[i] > gt.depth_m[i] + 2.f;
  }
  EXPECT_GT(free_only, 1000u);
  EXPECT_LE(free_beyond + free_fill.all, foreground.all);  // it carves no deeper
  EXPECT_EQ(parse_edge_fill("free"), EdgeFill::Free);
  EXPECT_EQ(parse_edge_fill("nearest"), EdgeFill::Nearest);
  EXPECT_EQ(parse_edge_fill("foreground"), EdgeFill::Foreground);
  EXPECT_THROW(parse_edge_fill("background"), InputError);
}

}  // namespace
}  // namespace sweepmap::recon
