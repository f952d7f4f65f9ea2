// Gap views along a route: their short passes turn to run the way the drone is going.
#include <sweepmap/pipeline/mission.hpp>

#include <gtest/gtest.h>

#include <cmath>

namespace sweepmap {
namespace {

sweep::Sweep gap_view_at(const Vec3d& c, const Vec3d& axis, double look_yaw_deg) {
  sweep::Sweep s;
  s.cluster = -1;  // a gap view
  s.centroid_m = c;
  s.entry_m = c - axis;
  s.exit_m = c + axis;
  s.axis = axis;
  s.camera_yaw_deg = look_yaw_deg;
  s.gimbal_yaw_deg = look_yaw_deg - rad2deg(std::atan2(axis.y(), axis.x()));
  return s;
}

sweep::Sweep sweep_between(const Vec3d& a, const Vec3d& b) {
  sweep::Sweep s;
  s.cluster = 0;
  s.entry_m = a;
  s.exit_m = b;
  s.axis = (b - a).normalized();
  return s;
}

const RunRoom anywhere = [](const Vec3d&, const Vec3d&, double) { return true; };

TEST(GapViewAlign, PassRunsFromThePreviousEndTowardsTheNextStart) {
  // depot (−10, 0) → view at the origin (pass along y) → sweep starting at (10, 10).
  std::vector<sweep::Sweep> sweeps{gap_view_at({0, 0, 5}, Vec3d::UnitY(), 30.0),
                                   sweep_between({10, 10, 5}, {20, 10, 5})};
  const std::vector<vrp::DirectedSweep> route{{0, false}, {1, false}};
  align_gap_views(route, sweeps, Vec3d(-10, 0, 5), {1.0, 2.0}, anywhere);
  const sweep::Sweep& v = sweeps[0];
  const Vec3d want = Vec3d(20, 10, 0).normalized();
  EXPECT_LT((v.exit_m - v.entry_m).normalized().cross(want).norm(), 1e-9);
  EXPECT_GT((v.exit_m - v.entry_m).dot(want), 0.0) << "flown entry → exit, towards the next";
  EXPECT_NEAR(v.length_m(), 2.0, 1e-9);
  EXPECT_LT((0.5 * (v.entry_m + v.exit_m) - Vec3d(0, 0, 5)).norm(), 1e-9);
  EXPECT_NEAR(v.entry_m.z(), 5.0, 1e-12);
  // The camera keeps its world yaw: gimbal yaw is relative to the new axis.
  EXPECT_NEAR(v.gimbal_yaw_deg, 30.0 - rad2deg(std::atan2(want.y(), want.x())), 1e-9);
  // The cluster sweep is left alone.
  EXPECT_EQ(sweeps[1].entry_m, Vec3d(10, 10, 5));
}

TEST(GapViewAlign, ReversedViewIsFlownTheSameWayAndChainsOfViewsUseCentres) {
  // depot (0, −10) → view A at (0, 0) flown reversed → view B at (10, 0) → home.
  std::vector<sweep::Sweep> sweeps{gap_view_at({0, 0, 3}, Vec3d::UnitX(), 0.0),
                                   gap_view_at({10, 0, 3}, Vec3d::UnitY(), 0.0)};
  const std::vector<vrp::DirectedSweep> route{{0, true}, {1, false}};
  const Vec3d depot(0, -10, 3);
  align_gap_views(route, sweeps, depot, {1.0, 1.0}, anywhere);
  // A: the drone comes from the depot and goes to B's centre; reversed, it flies exit → entry.
  const Vec3d a_flown = (sweeps[0].entry_m - sweeps[0].exit_m).normalized();
  EXPECT_LT((a_flown - Vec3d(10, 10, 0).normalized()).norm(), 1e-9);
  // B: from where A ended (its entry) towards the depot.
  const Vec3d b_want = Vec3d(depot - sweeps[0].entry_m).cwiseProduct(Vec3d(1, 1, 0)).normalized();
  const Vec3d b_flown = (sweeps[1].exit_m - sweeps[1].entry_m).normalized();
  EXPECT_LT((b_flown - b_want).norm(), 1e-9);
}

TEST(GapViewAlign, NoRoomKeepsThePass) {
  std::vector<sweep::Sweep> sweeps{gap_view_at({0, 0, 5}, Vec3d::UnitY(), 0.0)};
  const sweep::Sweep before = sweeps[0];
  const RunRoom nowhere = [](const Vec3d&, const Vec3d&, double) { return false; };
  align_gap_views({{0, false}}, sweeps, Vec3d(-10, 0, 5), {1.0}, nowhere);
  EXPECT_EQ(sweeps[0].entry_m, before.entry_m);
  EXPECT_EQ(sweeps[0].exit_m, before.exit_m);
  // Straight above the depot and back: no level heading to follow.
  align_gap_views({{0, false}}, sweeps, Vec3d(0, 0, 50), {1.0}, anywhere);
  EXPECT_EQ(sweeps[0].entry_m, before.entry_m);
}

}  // namespace
}  // namespace sweepmap
