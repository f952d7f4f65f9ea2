// Kinodynamic A*: analytic shot in open space, detours around obstacles, limits and clearance.
#include <sweepmap/traj/kinodynamic_astar.hpp>

#include <gtest/gtest.h>

#include "traj/box_scene.hpp"

namespace sweepmap::traj {
namespace {

using testing::box;

/// Checks a path's continuity, end states, limits and clearance on dense samples.
void expect_sound(const KinoPath& path, const map::DistanceField& field, const KinoState& start,
                  const KinoState& goal, const TrajParams& p) {
  ASSERT_TRUE(path.found);
  ASSERT_FALSE(path.segments.empty());
  EXPECT_LT((path.segments.front().p0 - start.p).norm(), 1e-9);
  EXPECT_LT((path.segments.front().v0 - start.v).norm(), 1e-9);
  const KinoSegment& last = path.segments.back();
  EXPECT_LT((last.position(last.duration) - goal.p).norm(), 1e-6);
  EXPECT_LT((last.velocity(last.duration) - goal.v).norm(), 1e-6);
  for (std::size_t i = 0; i + 1 < path.segments.size(); ++i) {
    const KinoSegment &a = path.segments[i], &b = path.segments[i + 1];
    EXPECT_LT((a.position(a.duration) - b.p0).norm(), 1e-9);
    EXPECT_LT((a.velocity(a.duration) - b.v0).norm(), 1e-9);
  }
  for (const KinoSegment& s : path.segments) {
    for (double t = 0; t <= s.duration; t += 0.02) {
      EXPECT_LE(s.velocity(t).norm(), p.v_max_mps * 1.001);
      EXPECT_LE(s.acceleration(t).norm(), p.a_max_mps2 * 1.001);
      EXPECT_GE(field.query(s.position(t))->distance_m, p.safety_radius_m - 1e-6);
    }
  }
}

TEST(TrajKinodynamicAstar, OpenSpaceIsOneAnalyticShot) {
  BoxField field;
  field.ground_z_m = 0.0;
  TrajParams p;
  const KinoState start{{0, 0, 3}, {0, 0, 0}}, goal{{30, 10, 5}, {1.5, 0, 0}};
  const KinoPath path = kinodynamic_search(field, start, goal, p);
  expect_sound(path, field, start, goal, p);
  EXPECT_EQ(path.expansions, 1);
  EXPECT_EQ(path.segments.size(), 1u);
}

TEST(TrajKinodynamicAstar, ContinuesFromAMovingStateThroughATurn) {
  // Leaving a sweep at 1.7 m/s heading +X, the next sweep starts behind, heading −X.
  BoxField field;
  field.ground_z_m = 0.0;
  field.boxes = {box({-10, 2, 0}, {10, 12, 10})};
  TrajParams p;
  const KinoState start{{10, -3, 5}, {1.7, 0, 0}}, goal{{10, 17, 5}, {-1.7, 0, 0}};
  const KinoPath path = kinodynamic_search(field, start, goal, p);
  expect_sound(path, field, start, goal, p);
}

TEST(TrajKinodynamicAstar, SearchesAroundAWallAndFailsWhenBoxedIn) {
  BoxField field;
  field.ground_z_m = 0.0;
  field.boxes = {box({-1, -10, 0}, {1, 10, 12})};
  TrajParams p;
  const KinoState start{{-8, 0, 3}, {0, 0, 0}}, goal{{8, 0, 3}, {0, 0, 0}};
  const KinoPath path = kinodynamic_search(field, start, goal, p);
  expect_sound(path, field, start, goal, p);
  EXPECT_GT(path.expansions, 1);
  EXPECT_GT(path.segments.size(), 1u);
  // Unknown space counts as occupied: with the field unknown round the wall's ends and above
  // it, there is no way to the goal.
  field.known = box({-30, -9, -1}, {30, 9, 11});
  p.astar.max_expansions = 3000;
  EXPECT_FALSE(kinodynamic_search(field, start, goal, p).found);
}

}  // namespace
}  // namespace sweepmap::traj
