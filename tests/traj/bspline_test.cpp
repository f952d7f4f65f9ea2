// Uniform cubic B-spline: boundary states, derivatives, convex-hull bounds.
#include <sweepmap/traj/bspline.hpp>

#include <gtest/gtest.h>

#include <random>

namespace sweepmap::traj {
namespace {

UniformBspline random_spline(int n, double dt, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-5.0, 5.0);
  UniformBspline b;
  b.dt = dt;
  for (int i = 0; i < n; ++i) b.control_points.emplace_back(u(rng), u(rng), u(rng));
  return b;
}

TEST(TrajBspline, BoundaryPointsGiveTheWantedState) {
  const Vec3d p(1, 2, 3), v(0.5, -1, 0.2), a(0.1, 0.3, -0.4);
  const double dt = 0.3;
  UniformBspline b;
  b.dt = dt;
  const auto s = bspline_boundary_points(p, v, a, dt);
  b.control_points = {s[0], s[1], s[2], Vec3d(4, 4, 4), Vec3d(5, 5, 5)};
  EXPECT_LT((b.position(0) - p).norm(), 1e-12);
  EXPECT_LT((b.velocity(0) - v).norm(), 1e-12);
  EXPECT_LT((b.acceleration(0) - a).norm(), 1e-12);
  // The same three points at the end of a spline give the end state.
  b.control_points = {Vec3d(4, 4, 4), Vec3d(5, 5, 5), s[0], s[1], s[2]};
  EXPECT_LT((b.position(b.duration()) - p).norm(), 1e-12);
  EXPECT_LT((b.velocity(b.duration()) - v).norm(), 1e-12);
  EXPECT_LT((b.acceleration(b.duration()) - a).norm(), 1e-12);
}

TEST(TrajBspline, DerivativesMatchFiniteDifferences) {
  const UniformBspline b = random_spline(9, 0.25, 7);
  const double h = 1e-5;
  for (double t = 0.01; t < b.duration() - 0.01; t += 0.0371) {  // off the knots
    const Vec3d fd_v = (b.position(t + h) - b.position(t - h)) / (2 * h);
    const Vec3d fd_a = (b.velocity(t + h) - b.velocity(t - h)) / (2 * h);
    EXPECT_LT((fd_v - b.velocity(t)).norm(), 1e-5);
    EXPECT_LT((fd_a - b.acceleration(t)).norm(), 1e-4);
  }
  // C² at the knots.
  for (int j = 1; j < b.num_spans(); ++j) {
    const double t = j * b.dt;
    EXPECT_LT((b.acceleration(t - 1e-9) - b.acceleration(t + 1e-9)).norm(), 1e-5);
  }
}

TEST(TrajBspline, EvenlySpacedCollinearPointsFlyAtConstantVelocity) {
  UniformBspline b;
  b.dt = 0.2;
  const Vec3d v(1.5, 0.5, 0);
  for (int i = 0; i < 8; ++i) b.control_points.push_back(Vec3d(1, 1, 1) + i * b.dt * v);
  for (double t = 0; t <= b.duration(); t += 0.05) {
    EXPECT_LT((b.velocity(t) - v).norm(), 1e-12);
    EXPECT_LT(b.acceleration(t).norm(), 1e-9);
  }
}

TEST(TrajBspline, ControlPointBoundsHoldEverywhere) {
  const UniformBspline b = random_spline(12, 0.5, 11);
  double vmax = 0, amax = 0;
  for (double t = 0; t <= b.duration(); t += 0.001) {
    vmax = std::max(vmax, b.velocity(t).norm());
    amax = std::max(amax, b.acceleration(t).norm());
  }
  EXPECT_LE(vmax, b.max_velocity_bound() + 1e-9);
  EXPECT_LE(amax, b.max_acceleration_bound() + 1e-9);
  // The acceleration is piecewise linear through its control points: the bound is attained.
  EXPECT_NEAR(amax, b.max_acceleration_bound(), 1e-6 * b.max_acceleration_bound() + 1e-3);
}

}  // namespace
}  // namespace sweepmap::traj
