// The exact box field: signs, gradients, unknown space, agreement with the mesh.
#include <sweepmap/traj/analytic_field.hpp>

#include <gtest/gtest.h>

#include <random>

#include "traj/box_scene.hpp"

namespace sweepmap::traj {
namespace {

using testing::box;

TEST(TrajBoxField, SignedDistanceAndGradient) {
  BoxField f;
  f.boxes = {box({0, 0, 0}, {4, 2, 6})};
  auto s = f.query({6, 1, 3});
  ASSERT_TRUE(s);
  EXPECT_NEAR(s->distance_m, 2.0, 1e-12);
  EXPECT_LT((s->gradient - Vec3d::UnitX()).norm(), 1e-12);
  s = f.query({5, 3, 7});  // off a corner
  EXPECT_NEAR(s->distance_m, std::sqrt(3.0), 1e-12);
  s = f.query({2, 0.5, 3});  // inside, nearest face y = 0
  EXPECT_NEAR(s->distance_m, -0.5, 1e-12);
  EXPECT_LT((s->gradient + Vec3d::UnitY()).norm(), 1e-12);
}

TEST(TrajBoxField, GradientMatchesFiniteDifferences) {
  BoxField f;
  f.boxes = {box({0, 0, 0}, {4, 2, 6}), box({6, -3, 0}, {8, 5, 3})};
  f.ground_z_m = 0.0;
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-3.0, 11.0);
  const double h = 1e-6;
  int checked = 0;
  for (int i = 0; i < 500; ++i) {
    const Vec3d p(u(rng), u(rng), u(rng) + 3.0);
    const auto s = f.query(p);
    ASSERT_TRUE(s);
    Vec3d fd;
    for (int k = 0; k < 3; ++k) {
      Vec3d e = Vec3d::Zero();
      e[k] = h;
      fd[k] = (f.query(p + e)->distance_m - f.query(p - e)->distance_m) / (2 * h);
    }
    if (std::abs(fd.norm() - 1.0) > 1e-3) continue;  // on a ridge between two surfaces
    EXPECT_LT((fd - s->gradient).norm(), 1e-4) << p.transpose();
    ++checked;
  }
  EXPECT_GT(checked, 400);
}

TEST(TrajBoxField, UnknownOutsideTheKnownBox) {
  BoxField f;
  f.known = box({-10, -10, -1}, {10, 10, 10});
  EXPECT_TRUE(f.query({0, 0, 5}));
  EXPECT_FALSE(f.query({0, 0, 11}));
}

TEST(TrajBoxField, AgreesWithTheMeshOutsideObstacles) {
  const testing::BoxScene scene({box({0, 0, 0}, {4, 2, 6}), box({6, -3, 0}, {8, 5, 3})});
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-5.0, 13.0);
  for (int i = 0; i < 300; ++i) {
    const Vec3d p(u(rng), u(rng), 0.5 * (u(rng) + 6.0));
    const double d = scene.field.query(p)->distance_m;
    if (d <= 0.0) continue;
    EXPECT_NEAR(d, scene.caster->closest_point(p.cast<float>()).distance_m, 1e-4);
  }
}

}  // namespace
}  // namespace sweepmap::traj
