// Flights: stop-and-go legs and smooth, rounded paths within the limits; the camera trigger.
#include <sweepmap/sim/flight.hpp>

#include <gtest/gtest.h>

#include <cmath>

namespace sweepmap::sim {
namespace {

std::vector<Waypoint> lawnmower() {
  return {{{0, 0, 30}, false}, {{80, 0, 30}, true}, {{80, 20, 30}, false}, {{0, 20, 30}, true}};
}

TEST(Flight, StopAndGoLegsRespectTheLimits) {
  const LegLimits lim{5.0, 2.0, 90.0, 20.0};
  const Flight f = fly_straight_legs(lawnmower(), lim);
  double expected = 0.0;
  for (double len : {80.0, 20.0, 80.0}) expected += leg_time_s(len, 5.0, 2.0);
  expected += 2 * 90.0 / 90.0;  // two 90° turns in place
  EXPECT_NEAR(f.duration_s(), expected, 0.06);
  for (const auto& s : f.samples) {
    EXPECT_LE(s.v.norm(), 5.0 + 1e-9);
    EXPECT_LE(s.a.norm(), 2.0 + 1e-9);
  }
}

TEST(Flight, SmoothPathRoundsTheCornersWithinTheLimits) {
  const LegLimits lim{5.0, 2.0, 90.0, 20.0};
  const Flight smooth = fly_smooth_path(lawnmower(), lim, 10.0);
  const Flight stop = fly_straight_legs(lawnmower(), lim);
  EXPECT_LT(smooth.duration_s(), stop.duration_s());
  EXPECT_NEAR(smooth_path_time_s(lawnmower(), lim, 10.0), smooth.duration_s(), 0.06);
  ASSERT_GT(smooth.samples.size(), 100u);
  EXPECT_LT(smooth.samples.front().v.norm(), 1e-9);
  EXPECT_LT(smooth.samples.back().v.norm(), 0.2);
  EXPECT_NEAR((smooth.samples.back().p - Vec3d(0, 20, 30)).norm(), 0.0, 1e-6);
  double corner_speed = 1e9;
  for (std::size_t i = 1; i < smooth.samples.size(); ++i) {
    const auto& s = smooth.samples[i];
    EXPECT_LE(s.v.norm(), 5.0 * 1.001);
    EXPECT_LE(s.a.norm(), 2.0 * 1.0001) << "t = " << s.t_s;
    const double step = (s.p - smooth.samples[i - 1].p).norm();
    EXPECT_LE(step, 5.0 * (s.t_s - smooth.samples[i - 1].t_s) * 1.01 + 1e-9);
    if (s.p.x() > 70.0 && s.p.y() > 2.0 && s.p.y() < 18.0) {
      corner_speed = std::min(corner_speed, s.v.norm());  // on the cross leg, between turns
    }
  }
  EXPECT_GT(corner_speed, 1.0);  // no stop at the corners
}

// The largest yaw rate between consecutive samples, deg/s.
double max_yaw_rate_dps(const Flight& f) {
  double worst = 0.0;
  for (std::size_t i = 1; i < f.samples.size(); ++i) {
    double d = std::fmod(f.samples[i].yaw_deg - f.samples[i - 1].yaw_deg + 540.0, 360.0) - 180.0;
    const double dt = f.samples[i].t_s - f.samples[i - 1].t_s;
    if (dt > 0) worst = std::max(worst, std::abs(d) / dt);
  }
  return worst;
}

TEST(Flight, SmoothPathRunsOnThroughStraightWaypointsAndKeepsItsRadius) {
  // A lane with a run-on (the grid's overshoot): straight-through waypoints at x = 70, then a
  // U-turn of radius 10 across the 20 m to the next lane, and back.
  const std::vector<Waypoint> w = {
      {{0, 0, 30}, false},   {{35, 0, 30}, false},  {{70, 0, 30}, true}, {{80, 0, 30}, false},
      {{80, 20, 30}, false}, {{70, 20, 30}, false}, {{0, 20, 30}, true}};
  const LegLimits lim{5.0, 2.0, 90.0, 20.0};
  const Flight f = fly_smooth_path(w, lim, 10.0);
  EXPECT_NEAR(smooth_path_time_s(w, lim, 10.0), f.duration_s(), 0.06);
  double turn_speed = 1e9, max_x = -1e9;
  for (const auto& s : f.samples) {
    max_x = std::max(max_x, s.p.x());
    EXPECT_LE(s.v.norm(), 5.0 * 1.0001);
    EXPECT_LE(s.a.norm(), 2.0 * 1.0001) << "t = " << s.t_s;
    if (s.p.x() <= 70.0) {
      // Straight over the lanes: the turn starts only past x = 70.
      EXPECT_TRUE(std::abs(s.p.y()) < 1e-9 || std::abs(s.p.y() - 20.0) < 1e-9) << s.p.transpose();
    } else {
      turn_speed = std::min(turn_speed, s.v.norm());
      EXPECT_FALSE(s.capture);
    }
    // Through the straight-through waypoint at full speed.
    if (std::abs(s.p.x() - 35.0) < 0.3 && std::abs(s.p.y()) < 1e-9) {
      EXPECT_GT(s.v.norm(), 5.0 * 0.999);
    }
  }
  EXPECT_LE(max_x, 80.0 + 1e-6);  // the semicircle of radius 10 ends at the run-on's end
  EXPECT_GT(max_x, 79.9);
  // The whole radius is used: sqrt(a · r) = 4.47 m/s on the arcs.
  EXPECT_GT(turn_speed, std::sqrt(2.0 * 10.0) * 0.99);
  EXPECT_LE(max_yaw_rate_dps(f), 90.0 * 1.01);
}

TEST(Flight, SmoothPathHonoursTheYawRateOnTightTurns) {
  // Radius 1 m: the friction circle alone would allow 1.4 m/s (82 deg/s); 30 deg/s allows 0.52.
  const LegLimits lim{5.0, 2.0, 30.0, 50.0};
  const std::vector<Waypoint> w = {
      {{0, 0, 10}, false}, {{20, 0, 10}, false}, {{20, 2, 10}, false}, {{0, 2, 10}, false}};
  const Flight f = fly_smooth_path(w, lim, 1.0);
  EXPECT_LE(max_yaw_rate_dps(f), 30.0 * 1.02);
  for (const auto& s : f.samples) EXPECT_LE(s.a.norm(), 2.0 * 1.0001);
  EXPECT_NEAR(smooth_path_time_s(w, lim, 1.0), f.duration_s(), 0.03);
}

TEST(Flight, SmoothPathFliesShortLegsBetweenStops) {
  // A 0.1 m leg between the start and a reversal: flown, not jumped.
  const std::vector<Waypoint> w = {
      {{0, 0, 10}, false}, {{0.1, 0, 10}, false}, {{-5, 0, 10}, false}};
  const LegLimits lim{5.0, 2.0, 90.0, 20.0};
  const Flight f = fly_smooth_path(w, lim, 5.0);
  ASSERT_GT(f.samples.size(), 20u);
  for (std::size_t i = 1; i < f.samples.size(); ++i) {
    const double dt = f.samples[i].t_s - f.samples[i - 1].t_s;
    EXPECT_LE((f.samples[i].p - f.samples[i - 1].p).norm(), 5.0 * dt * 1.01 + 1e-9);
  }
  EXPECT_NEAR((f.samples.back().p - Vec3d(-5, 0, 10)).norm(), 0.0, 1e-6);
  // The planning estimate counts the reversal's turn in place (2 s at 90 deg/s) once.
  EXPECT_NEAR(smooth_path_time_s(w, lim, 5.0), f.duration_s(), 0.06);
}

TEST(Flight, TriggerByDistanceAndTime) {
  const Flight f = fly_straight_legs(lawnmower(), {5.0, 2.0, 90.0, 20.0});
  const auto by_distance = trigger_by_distance(f, 10.0);
  ASSERT_GE(by_distance.size(), 16u);  // two 80 m capture legs
  EXPECT_NEAR((by_distance[1].pose.position_m - by_distance[0].pose.position_m).norm(), 10.0, 1e-6);
  const auto by_time = trigger_by_time(f, 2.0);
  for (std::size_t i = 1; i < by_time.size(); ++i) {
    EXPECT_GE(by_time[i].t_s - by_time[i - 1].t_s, 2.0 - 1e-9);
  }
  EXPECT_THROW(trigger_by_distance(f, 0.0), std::exception);
}

}  // namespace
}  // namespace sweepmap::sim
