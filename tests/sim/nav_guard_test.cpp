// The navigation reflex: a path planned too close to a block is pushed clear of it by what the
// sensor sees, smoothly and only ahead of the drone; a clear path is left exactly as it was.
#include <sweepmap/scene/procedural.hpp>
#include <sweepmap/sim/nav_guard.hpp>
#include <sweepmap/sim/raycaster.hpp>

#include <gtest/gtest.h>

#include <algorithm>

namespace sweepmap::sim {
namespace {

scene::TriangleMesh ground_and_block() {
  scene::TriangleMesh m;
  scene::add_ground(m, {-60, -60, 0}, {60, 60, 0});
  scene::add_box(m, {10, -2, 0}, {14, 2, 6});
  return m;
}

/// A level line at constant speed, sampled at 20 Hz.
traj::DroneTrajectory line(const Vec3d& from, const Vec3d& to, double speed_mps) {
  traj::DroneTrajectory t;
  const double length = (to - from).norm();
  const Vec3d v = (to - from) / length * speed_mps;
  const int n = static_cast<int>(length / speed_mps * 20.0);
  for (int k = 0; k <= n; ++k) {
    traj::TrajSample s;
    s.t_s = k / 20.0;
    s.p = from + v * s.t_s;
    s.v = v;
    t.samples.push_back(s);
  }
  t.duration_s = t.samples.back().t_s;
  t.length_m = (t.samples.back().p - from).norm();
  return t;
}

double min_clearance(const traj::DroneTrajectory& t, const RayCaster& world) {
  double d = 1e9;
  for (const auto& s : t.samples)
    d = std::min<double>(d, world.closest_point(s.p.cast<float>(), 50.f).distance_m);
  return d;
}

TEST(NavGuard, APathTooCloseToABlockIsPushedClearOfIt) {
  const RayCaster world(ground_and_block());
  // 1 m beside the block's side at 3 m: the prior put the block's face 1 m too far away.
  traj::DroneTrajectory t = line({-20, 3, 3}, {40, 3, 3}, 2.0);
  const traj::DroneTrajectory planned = t;
  ASSERT_NEAR(min_clearance(planned, world), 1.0, 1e-3);
  NavGuardParams gp;
  gp.safety_radius_m = 1.5;
  gp.margin_m = 0.3;
  gp.a_max_mps2 = 0.9;
  const NavGuardReport r = guard_trajectory(t, world, gp);
  EXPECT_GT(r.pushes, 0);
  EXPECT_EQ(r.unresolved, 0);
  EXPECT_GT(r.points, 100u);
  EXPECT_GE(min_clearance(t, world), 1.7) << r.pushes << " pushes, " << r.max_shift_m << " m";
  EXPECT_LT(r.max_shift_m, 1.6);
  ASSERT_EQ(t.samples.size(), planned.samples.size());
  double max_added_accel = 0.0, max_speed = 0.0;
  for (std::size_t k = 0; k < t.samples.size(); ++k) {
    const auto &a = t.samples[k], &b = planned.samples[k];
    EXPECT_EQ(a.t_s, b.t_s);
    // Far from the block (the start, and beyond it) nothing moves.
    if (a.p.x() < -5.0 || a.p.x() > 32.0) {
      EXPECT_EQ(a.p, b.p) << "t = " << a.t_s;
    }
    max_added_accel = std::max(max_added_accel, (a.a - b.a).norm());
    max_speed = std::max(max_speed, a.v.norm());
    // The velocity and acceleration go with the new positions (central differences).
    if (k > 0 && k + 1 < t.samples.size()) {
      const Vec3d v_fd = (t.samples[k + 1].p - t.samples[k - 1].p) * 10.0;
      EXPECT_NEAR((v_fd - a.v).norm(), 0.0, 0.02) << "t = " << a.t_s;
    }
  }
  // Each bump's ramps keep its extra acceleration within 0.3 a_max; the few that overlap here stay
  // within a_max (measured: 4 pushes, 0.87 m/s², moved 1.36 m at most).
  EXPECT_LE(max_added_accel, 0.9) << r.pushes << " pushes, max shift " << r.max_shift_m;
  EXPECT_LT(max_speed, 2.2);
  EXPECT_NEAR(t.length_m, planned.length_m, 0.5);
  EXPECT_GT(t.length_m, planned.length_m);
}

TEST(NavGuard, AClearPathIsLeftAsItWas) {
  const RayCaster world(ground_and_block());
  traj::DroneTrajectory t = line({-20, 8, 4}, {40, 8, 4}, 2.0);
  const traj::DroneTrajectory planned = t;
  const NavGuardReport r = guard_trajectory(t, world, {});
  EXPECT_EQ(r.pushes, 0);
  EXPECT_GT(r.scans, 50);
  EXPECT_GT(r.points, 100u);  // the ground and the block, seen
  for (std::size_t k = 0; k < t.samples.size(); ++k)
    EXPECT_EQ(t.samples[k].p, planned.samples[k].p);
}

TEST(NavGuard, WhatTheSensorHasNotSeenCannotMoveThePath) {
  // The same close pass, with a sensor that reaches 0.5 m: the block is never within reach in
  // time (the pass is 1 m from it), so the reflex has nothing to act on. It does not peek.
  const RayCaster world(ground_and_block());
  traj::DroneTrajectory t = line({-20, 3, 3}, {40, 3, 3}, 2.0);
  NavGuardParams gp;
  gp.range_m = 0.5;
  const NavGuardReport r = guard_trajectory(t, world, gp);
  EXPECT_EQ(r.pushes, 0);
  EXPECT_EQ(r.points, 0u);
  EXPECT_NEAR(min_clearance(t, world), 1.0, 1e-3);
}

}  // namespace
}  // namespace sweepmap::sim
