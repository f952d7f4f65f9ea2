// Property test on random box scenes: a trajectory the planner calls ok passes the ground-truth
// audit (clearance, crossings, limits) and is within 15 % of the time-optimal bound.
#include <sweepmap/eval/trajectory_audit.hpp>
#include <sweepmap/traj/planner.hpp>

#include <gtest/gtest.h>

#include <random>

#include "traj/box_scene.hpp"

namespace sweepmap::traj {
namespace {

using eval::validate;
using eval::Validation;
using eval::validation_params;
using eval::ValidationParams;

TEST(TrajRandomScenes, WhatThePlannerCallsOkPassesTheAudit) {
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  int ok = 0;
  const int trials = 8;
  for (int trial = 0; trial < trials; ++trial) {
    std::vector<Aabb> boxes;
    for (int i = 0; i < 12; ++i) {
      const Vec3d lo(u(rng) * 50 - 25, u(rng) * 50 - 25, 0);
      const Vec3d size(1 + u(rng) * 8, 1 + u(rng) * 8, 2 + u(rng) * 15);
      boxes.push_back(testing::box(lo, lo + size));
    }
    const testing::BoxScene scene(boxes);
    TrajParams p;
    p.safety_radius_m = 0.5 + u(rng);
    auto free_point = [&]() {
      for (;;) {
        const Vec3d q(u(rng) * 60 - 30, u(rng) * 60 - 30, 1.5 + u(rng) * 10);
        if (scene.field.query(q)->distance_m > p.safety_radius_m + 0.5) return q;
      }
    };
    DroneTask task;
    task.depot_m = free_point();
    for (int k = 0; k < 3; ++k) {
      const Vec3d a = free_point();
      const Vec3d dir = Vec3d(u(rng) - 0.5, u(rng) - 0.5, 0).normalized();
      const Vec3d b = a + dir * (3 + u(rng) * 8);
      bool line_free = true;
      for (int i = 0; i <= 20 && line_free; ++i)
        line_free = scene.field.query(a + (b - a) * (i / 20.0))->distance_m >
                    p.safety_radius_m + 2.0;  // room to brake at the ends
      if (line_free) task.sweeps.push_back({a, b, Vec3d(-dir.y(), dir.x(), 0), 0.5 + u(rng)});
    }
    const DroneTrajectory t = plan_drone(scene.field, task, p);
    const Validation v = validate(t, *scene.caster, validation_params(p));
    if (!t.ok) continue;
    ++ok;
    EXPECT_TRUE(v.ok()) << "trial " << trial << ": clearance " << v.min_clearance_m
                        << " (r = " << p.safety_radius_m << "), |v| " << v.max_speed_mps << ", |a| "
                        << v.max_accel_mps2;
    EXPECT_LE(v.efficiency, 1.15) << "trial " << trial;
  }
  EXPECT_GE(ok, trials - 1);
}

}  // namespace
}  // namespace sweepmap::traj
