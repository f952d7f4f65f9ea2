// Time-optimal speed profile: trapezoid and triangle on a line, the lateral limit in a turn.
#include <sweepmap/traj/speed_profile.hpp>

#include <gtest/gtest.h>

namespace sweepmap::traj {
namespace {

std::vector<Vec3d> line(double length, int n) {
  std::vector<Vec3d> p;
  for (int i = 0; i <= n; ++i) p.emplace_back(length * i / n, 0, 0);
  return p;
}

TEST(TrajSpeedProfile, TrapezoidOnALongLine) {
  const auto pts = line(20.0, 2000);
  const auto prof = time_optimal_profile(pts, std::vector<double>(pts.size(), 2.0), 0.9, 0, 0);
  EXPECT_NEAR(prof.duration_s(), 20.0 / 2.0 + 2.0 / 0.9, 0.01);
  EXPECT_NEAR(prof.s_m.back(), 20.0, 1e-9);
}

TEST(TrajSpeedProfile, TriangleOnAShortLine) {
  const auto pts = line(2.0, 2000);
  const auto prof = time_optimal_profile(pts, std::vector<double>(pts.size(), 2.0), 0.9, 0, 0);
  EXPECT_NEAR(prof.duration_s(), 2.0 * std::sqrt(2.0 / 0.9), 0.01);
}

TEST(TrajSpeedProfile, FlyingStartAndTheCapsPerPoint) {
  auto pts = line(10.0, 1000);
  std::vector<double> cap(pts.size(), 2.0);
  for (std::size_t i = 500; i < cap.size(); ++i) cap[i] = 1.0;  // second half slow
  const auto prof = time_optimal_profile(pts, cap, 0.9, 2.0, 1.0);
  const double brake = (4.0 - 1.0) / (2 * 0.9);  // distance to slow from 2 to 1 m/s
  const double want = (5.0 - brake) / 2.0 + (2.0 - 1.0) / 0.9 + 5.0 / 1.0;
  EXPECT_NEAR(prof.duration_s(), want, 0.01);
  EXPECT_NEAR(prof.v_mps.front(), 2.0, 1e-9);
}

TEST(TrajSpeedProfile, LateralAccelerationLimitsTheSpeedInATurn) {
  std::vector<Vec3d> pts;
  const double r = 2.0;
  for (int i = 0; i <= 2000; ++i) {
    const double a = 2.0 * kPi * i / 2000;
    pts.emplace_back(r * std::cos(a), r * std::sin(a), 0);
  }
  const auto prof =
      time_optimal_profile(pts, std::vector<double>(pts.size(), 2.0), 0.9, 10.0, 10.0);
  const double v = std::sqrt(0.9 * r);  // 1.34 m/s
  EXPECT_NEAR(prof.v_mps[1000], v, 0.01);
  EXPECT_NEAR(prof.duration_s(), 2.0 * kPi * r / v, 0.05);
  // Position lookup follows the profile.
  EXPECT_LT((prof.position_at(prof.t_s[500]) - prof.points[500]).norm(), 1e-9);
}

}  // namespace
}  // namespace sweepmap::traj
