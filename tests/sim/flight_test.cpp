// Flights: stop-and-go legs and smooth, rounded paths within the limits; the camera trigger.
#include <sweepmap/sim/flight.hpp>

#include <gtest/gtest.h>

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
    EXPECT_LE(s.a.norm(), 2.0 * 1.05) << "t = " << s.t_s;
    const double step = (s.p - smooth.samples[i - 1].p).norm();
    EXPECT_LE(step, 5.0 * (s.t_s - smooth.samples[i - 1].t_s) * 1.01 + 1e-9);
    if (s.p.x() > 70.0 && s.p.y() > 2.0 && s.p.y() < 18.0) {
      corner_speed = std::min(corner_speed, s.v.norm());  // on the cross leg, between turns
    }
  }
  EXPECT_GT(corner_speed, 1.0);  // no stop at the corners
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
