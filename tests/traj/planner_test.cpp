// End-to-end trajectories on small box scenes, audited against the true mesh.
#include <sweepmap/core/error.hpp>
#include <sweepmap/eval/trajectory_audit.hpp>
#include <sweepmap/sim/camera_model.hpp>
#include <sweepmap/traj/planner.hpp>

#include <gtest/gtest.h>

#include "traj/box_scene.hpp"

namespace sweepmap::traj {
namespace {

using eval::validate;
using eval::Validation;
using eval::validation_params;
using eval::ValidationParams;

using testing::box;
using testing::BoxScene;

TrajParams test_params(double safety_m) {
  TrajParams p;
  p.safety_radius_m = safety_m;
  return p;
}

/// Audits a trajectory: collision-free with the safety radius, limits held, sensible timing.
Validation expect_valid(const DroneTrajectory& traj, const BoxScene& scene, const TrajParams& p) {
  EXPECT_TRUE(traj.ok) << (traj.warnings.empty() ? "" : traj.warnings.front());
  EXPECT_GT(traj.samples.size(), 10u);
  const Validation v = validate(traj, *scene.caster, validation_params(p));
  EXPECT_EQ(v.clearance_violations, 0) << "min clearance " << v.min_clearance_m;
  EXPECT_EQ(v.crossings, 0);
  EXPECT_GE(v.min_clearance_m, p.safety_radius_m);
  EXPECT_EQ(v.speed_violations, 0) << "max speed " << v.max_speed_mps;
  EXPECT_EQ(v.accel_violations, 0) << "max accel " << v.max_accel_mps2;
  EXPECT_GE(v.efficiency, 0.999);
  // Samples at 20 Hz, from rest at the depot to rest at the end.
  for (std::size_t k = 1; k < traj.samples.size(); ++k)
    EXPECT_LE(traj.samples[k].t_s - traj.samples[k - 1].t_s, 0.05 + 1e-9);
  EXPECT_NEAR(traj.samples.back().t_s, traj.duration_s, 1e-9);
  EXPECT_LT(traj.samples.front().v.norm(), 1e-6);
  EXPECT_LT(traj.samples.back().v.norm(), 1e-6);
  return v;
}

TEST(TrajPlanner, StraightCorridorIsFlownThroughQuickly) {
  // A 40 m tunnel, 4 m wide and 8 m high: the straight way through it is the short one.
  const BoxScene scene({box({-20, 2, 0}, {20, 3, 8}), box({-20, -3, 0}, {20, -2, 8}),
                        box({-20, -3, 8}, {20, 3, 9})});
  const TrajParams p = test_params(0.8);
  DroneTask task;
  task.depot_m = {-26, 0, 3};
  task.end_m = Vec3d(26, 0, 3);
  const DroneTrajectory traj = plan_drone(scene.field, task, p);
  const Validation v = expect_valid(traj, scene, p);
  EXPECT_LT(traj.length_m, 53.0);
  EXPECT_LE(v.efficiency, 1.15);
  for (const auto& s : traj.samples) {
    if (std::abs(s.p.x()) < 20) {
      EXPECT_LT(std::abs(s.p.y()), 1.3);
    }
  }
}

TEST(TrajPlanner, FliesAroundAWall) {
  const BoxScene scene({box({-1, -12, 0}, {1, 12, 14})});
  const TrajParams p = test_params(1.0);
  DroneTask task;
  task.depot_m = {-12, 0, 3};
  task.end_m = Vec3d(12, 0, 3);
  const DroneTrajectory traj = plan_drone(scene.field, task, p);
  expect_valid(traj, scene, p);
}

TEST(TrajPlanner, FliesUnderAnArch) {
  // A wall wider and taller than the search box, with one 6 × 6 m opening at the bottom.
  const BoxScene scene({box({-0.5, -60, 0}, {0.5, -3, 60}), box({-0.5, 3, 0}, {0.5, 60, 60}),
                        box({-0.5, -3, 6}, {0.5, 3, 60})});
  const TrajParams p = test_params(0.8);
  DroneTask task;
  task.depot_m = {-10, 4, 2.5};
  task.end_m = Vec3d(10, -4, 2.5);
  const DroneTrajectory traj = plan_drone(scene.field, task, p);
  expect_valid(traj, scene, p);
  bool crossed = false;
  for (std::size_t k = 1; k < traj.samples.size(); ++k) {
    const Vec3d a = traj.samples[k - 1].p, b = traj.samples[k].p;
    if (a.x() < 0.0 && b.x() >= 0.0) {
      crossed = true;
      EXPECT_LT(std::abs(b.y()), 3.0 - 0.8);
      EXPECT_LT(b.z(), 6.0 - 0.8);
    }
  }
  EXPECT_TRUE(crossed);
}

TEST(TrajPlanner, SweepsAlongFacadesStraightAtConstantSpeedFacingTheWall) {
  const BoxScene scene({box({0, 0, 0}, {20, 15, 12})});
  const TrajParams p = test_params(1.0);
  const double v_s = sweep_speed_mps(5.0, TriggerParams{}, p.v_max_mps);
  ASSERT_GT(v_s, 1.0);
  DroneTask task;
  task.depot_m = {-8, -14, 2};
  task.sweeps.push_back({{2, -5, 6}, {18, -5, 6}, {0, -1, 0}, v_s});  // south facade
  task.sweeps.push_back({{25, 2, 8}, {25, 13, 8}, {1, 0, 0}, v_s});   // east facade
  task.sweeps.push_back({{18, 20, 4}, {2, 20, 4}, {0, 1, 0}, 0.0});   // north, at v_max
  const DroneTrajectory traj = plan_drone(scene.field, task, p);
  expect_valid(traj, scene, p);

  std::vector<int> on_sweep(task.sweeps.size(), 0);
  for (const TrajSample& s : traj.samples) {
    if (s.sweep < 0) continue;
    const Sweep& sw = task.sweeps[s.sweep];
    ++on_sweep[s.sweep];
    const Vec3d dir = (sw.exit_m - sw.entry_m).normalized();
    const Vec3d off = s.p - sw.entry_m;
    EXPECT_LT((off - off.dot(dir) * dir).norm(), 0.05);  // on the line
    const double want = sw.speed_mps > 0 ? sw.speed_mps : p.v_max_mps;
    EXPECT_NEAR(s.v.norm(), want, 0.02 * want);
    EXPECT_GT(s.v.normalized().dot(dir), 0.9999);
    sim::CameraPose pose;
    pose.body_yaw_deg = s.yaw_deg;
    pose.gimbal_yaw_deg = s.gimbal_yaw_deg;
    pose.gimbal_pitch_deg = s.gimbal_pitch_deg;
    const double angle = rad2deg(std::acos(std::clamp(pose.forward().dot(-sw.normal), -1.0, 1.0)));
    EXPECT_LT(angle, 2.0);
  }
  for (std::size_t i = 0; i < task.sweeps.size(); ++i) {
    const Sweep& sw = task.sweeps[i];
    const double want = sw.speed_mps > 0 ? sw.speed_mps : p.v_max_mps;
    EXPECT_NEAR(on_sweep[i], (sw.exit_m - sw.entry_m).norm() / want * p.sample_hz, 2.0);
  }
  // The continuing search: the drone never stops between sweeps.
  double min_speed = 1e9;
  for (const TrajSample& s : traj.samples)
    if (s.t_s > 5.0 && s.t_s < traj.duration_s - 5.0) min_speed = std::min(min_speed, s.v.norm());
  EXPECT_GT(min_speed, 0.2);
}

}  // namespace
}  // namespace sweepmap::traj

namespace sweepmap::traj {
namespace {

TEST(TrajPlanner, DeterministicSmoothAndTheSameInParallel) {
  const testing::BoxScene scene({testing::box({0, 0, 0}, {12, 10, 9})});
  TrajParams p;
  DroneTask a;
  a.depot_m = {-6, -6, 2};
  a.sweeps.push_back({{1, -4, 4}, {11, -4, 4}, {0, -1, 0}, 1.2});
  a.sweeps.push_back({{16, 1, 6}, {16, 9, 6}, {1, 0, 0}, 1.2});
  DroneTask b;
  b.depot_m = {20, 20, 2};
  b.sweeps.push_back({{11, 14, 5}, {1, 14, 5}, {0, 1, 0}, 1.5});
  const DroneTrajectory ta = plan_drone(scene.field, a, p);
  const auto both = plan_drones(scene.field, {a, b}, p);
  ASSERT_EQ(both.size(), 2u);
  ASSERT_EQ(both[0].samples.size(), ta.samples.size());
  for (std::size_t k = 0; k < ta.samples.size(); ++k)
    EXPECT_EQ(both[0].samples[k].p, ta.samples[k].p);
  EXPECT_TRUE(both[1].ok);
  // Position, velocity and acceleration are continuous, also where sweeps and transits join.
  for (const DroneTrajectory* t : {&ta, &both[1]}) {
    for (std::size_t k = 1; k < t->samples.size(); ++k) {
      const TrajSample &u = t->samples[k - 1], &w = t->samples[k];
      const double dt = w.t_s - u.t_s;
      EXPECT_LT((w.p - u.p).norm(), 2.0 * dt + 1e-9);
      EXPECT_LT((w.v - u.v).norm(), 1.0 * dt + 1e-9);
      EXPECT_LT((w.a - u.a).norm(), 0.6) << "acceleration jump at t = " << w.t_s;
    }
  }
  for (std::size_t i = 1; i < ta.pieces.size(); ++i)
    EXPECT_NEAR(ta.pieces[i].t0_s, ta.pieces[i - 1].t1_s, 1e-12);
}

TEST(TrajPlanner, ReportsATransitThatCannotBePlanned) {
  // The end point lies inside a box: no collision-free transit exists. (That A* itself reports
  // failure is tested with unknown space in kinodynamic_astar_test.)
  const testing::BoxScene scene({testing::box({5, -2, 0}, {9, 2, 6})});
  TrajParams p;
  p.astar.max_expansions = 2000;
  DroneTask task;
  task.depot_m = {-5, 0, 3};
  task.end_m = Vec3d(7, 0, 3);
  const DroneTrajectory t = plan_drone(scene.field, task, p);
  EXPECT_FALSE(t.ok);
  ASSERT_FALSE(t.warnings.empty());
  EXPECT_NE(t.warnings.front().find("within the safety radius"), std::string::npos);
  EXPECT_FALSE(validate(t, *scene.caster, validation_params(p)).ok());
}

}  // namespace
}  // namespace sweepmap::traj

namespace sweepmap::traj {
namespace {

TEST(TrajPlanner, PlansOnAVoxelisedTruncatedField) {
  // The same facade job on an ESDF-like field (0.3 m voxels, trilinear, truncated at 3 m,
  // unknown outside its box), audited against the exact mesh.
  const testing::BoxScene scene({testing::box({0, 0, 0}, {20, 15, 12})});
  Aabb region;
  region.min = {-14, -20, -0.5};
  region.max = {32, 30, 20};
  const testing::VoxelField esdf(scene.field, region, 0.3, 3.0);
  TrajParams p;
  p.safety_radius_m = 1.0;
  DroneTask task;
  task.depot_m = {-8, -14, 2};
  Sweep s1{{2, -5, 6}, {18, -5, 6}, {0, -1, 0}, 0.0, 5.0};
  Sweep s2{{25, 2, 8}, {25, 13, 8}, {1, 0, 0}, 0.0, 5.0};
  task.sweeps = {s1, s2};
  const DroneTrajectory traj = plan_drone(esdf, task, p);
  expect_valid(traj, scene, p);
  // Speed from the trigger: 1 Hz, 80 % overlap, 80° along-track at 5 m → 1.68 m/s.
  const double want = sweep_speed_mps(5.0, p.trigger, p.v_max_mps);
  EXPECT_NEAR(want, 1.678, 0.001);
  for (const TrajSample& s : traj.samples) {
    if (s.sweep >= 0) {
      EXPECT_NEAR(s.v.norm(), want, 1e-9);
    }
  }
}

TEST(TrajPlanner, RejectsBadInputWithAMessage) {
  BoxField field;
  TrajParams p;
  DroneTask task;
  task.sweeps.push_back({{0, 0, 3}, {5, 0, 3}, {0, 0, 0}, 1.0});
  EXPECT_THROW(plan_drone(field, task, p), InputError);
  task.sweeps.clear();
  p.v_max_mps = 0.0;
  EXPECT_THROW(plan_drone(field, task, p), InputError);
}

}  // namespace
}  // namespace sweepmap::traj

namespace sweepmap::traj {
namespace {

TEST(TrajPlanner, JoinsSweepsThatShareAnEndPoint) {
  const testing::BoxScene scene({testing::box({0, 0, 0}, {20, 15, 12})});
  TrajParams p;
  DroneTask task;
  task.depot_m = {-8, -8, 3};
  // Same line, same speed: no transit in between. Then faster on the same line, then a
  // right-angle turn at the building's corner without stopping.
  task.sweeps.push_back({{0, -5, 6}, {10, -5, 6}, {0, -1, 0}, 1.0});
  task.sweeps.push_back({{10, -5, 6}, {18, -5, 6}, {0, -1, 0}, 1.0});
  task.sweeps.push_back({{18, -5, 6}, {22, -5, 6}, {0, -1, 0}, 1.5});
  task.sweeps.push_back({{22, -5, 6}, {25, -2, 6}, {1, -1, 0}, 1.5});
  const DroneTrajectory traj = plan_drone(scene.field, task, p);
  expect_valid(traj, scene, p);
  int transits = 0;
  for (const Piece& pc : traj.pieces) transits += pc.sweep < 0 ? 1 : 0;
  EXPECT_EQ(transits, 4);  // depot → first, 1.0 → 1.5 m/s, the turn, last → depot
}

}  // namespace
}  // namespace sweepmap::traj
