// The ground-truth audit flags what it should: collisions, crossings, limit breaches; and the
// efficiency of a time-optimal straight flight is 1.
#include <sweepmap/eval/trajectory_audit.hpp>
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

/// A straight flight along +X from rest to rest with the trapezoidal profile.
DroneTrajectory trapezoid(double length, double vmax, double amax, double z, double hz = 20) {
  DroneTrajectory t;
  const double ta = vmax / amax, da = 0.5 * amax * ta * ta;
  const double tc = (length - 2 * da) / vmax, total = 2 * ta + tc;
  for (int k = 0; k * (1 / hz) <= total + 1e-9; ++k) {
    const double s = k / hz;
    TrajSample x;
    x.t_s = s;
    double pos, vel, acc;
    if (s < ta) {
      pos = 0.5 * amax * s * s, vel = amax * s, acc = amax;
    } else if (s < ta + tc) {
      pos = da + vmax * (s - ta), vel = vmax, acc = 0;
    } else {
      const double r = std::max(0.0, total - s);
      pos = length - 0.5 * amax * r * r, vel = amax * r, acc = -amax;
    }
    x.p = {pos - 0.5 * length, 0, z};
    x.v = {vel, 0, 0};
    x.a = {acc, 0, 0};
    t.samples.push_back(x);
  }
  t.duration_s = t.samples.back().t_s;
  return t;
}

TEST(TrajValidate, TimeOptimalStraightFlightHasEfficiencyOne) {
  const testing::BoxScene scene(std::vector<Aabb>{});
  const DroneTrajectory t = trapezoid(40.0, 2.0, 0.9, 5.0);
  ValidationParams vp;
  const Validation v = validate(t, *scene.caster, vp);
  EXPECT_TRUE(v.ok());
  EXPECT_NEAR(v.min_clearance_m, 5.0, 1e-4);
  EXPECT_NEAR(v.efficiency, 1.0, 0.01);
  EXPECT_NEAR(v.time_bound_s, 40.0 / 2.0 + 2.0 / 0.9, 0.05);
}

TEST(TrajValidate, FlagsCollisionsCrossingsAndLimits) {
  // A thin wall across the straight flight.
  const testing::BoxScene scene({box({-0.01, -5, 0}, {0.01, 5, 10})});
  DroneTrajectory t = trapezoid(40.0, 2.0, 0.9, 5.0);
  ValidationParams vp;
  Validation v = validate(t, *scene.caster, vp);
  EXPECT_FALSE(v.ok());
  EXPECT_GT(v.clearance_violations, 0);
  EXPECT_EQ(v.crossings, 1);
  EXPECT_LT(v.min_clearance_m, 0.06);
  // Too fast and too hard for tighter limits.
  vp.v_max_mps = 1.5;
  vp.a_max_mps2 = 0.5;
  v = validate(t, *scene.caster, vp);
  EXPECT_GT(v.speed_violations, 0);
  EXPECT_GT(v.accel_violations, 0);
}

TEST(TrajValidate, MeshOffsetShiftsSamplesIntoTheMeshFrame) {
  const testing::BoxScene scene(std::vector<Aabb>{});
  const DroneTrajectory t = trapezoid(10.0, 2.0, 0.9, 5.0);
  ValidationParams vp;
  vp.mesh_offset_m = {0, 0, -4.5};
  const Validation v = validate(t, *scene.caster, vp);
  EXPECT_NEAR(v.min_clearance_m, 0.5, 1e-4);
  EXPECT_GT(v.clearance_violations, 0);
}

}  // namespace
}  // namespace sweepmap::traj
