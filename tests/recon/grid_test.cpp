// The recon grid: spacing from the FoV and overlaps, full footprint coverage, balanced split,
// flight limits and trigger spacing.
#include <sweepmap/core/error.hpp>
#include <sweepmap/recon/grid.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <string>

namespace sweepmap::recon {
namespace {

/// A rectangle over ground at z = 0 with its highest point at `top_z`.
Area area_of(const Vec2d& min_xy, const Vec2d& max_xy, double top_z) {
  Area a;
  a.min_xy = min_xy;
  a.max_xy = max_xy;
  a.ground_z_m = 0.0;
  a.top_z_m = top_z;
  return a;
}

Area city_area() {
  return area_of(Vec2d(-60, -45), Vec2d(60, 45), 24.0);
}

TEST(ReconGrid, AltitudeSpacingAndOrientation) {
  const Area area = city_area();
  const ReconParams p;
  const ReconPlan plan = plan_recon(area, 1, p);
  EXPECT_NEAR(plan.range_m, 0.05 * p.camera.fx(), 1e-9);
  EXPECT_NEAR(plan.altitude_m, std::max(0.8 * plan.range_m, 24.0 + 5.0), 1e-9);  // 29 m
  EXPECT_TRUE(plan.lanes_along_x);  // 120 m along x > 90 m along y
  const double h = plan.altitude_m;
  EXPECT_NEAR(plan.footprint_across_m, 2 * h * std::tan(deg2rad(40.0)), 1e-9);
  // 29 m is above R (22.4 m): photos and lanes are spaced for the footprint at depth R, where
  // the highest surfaces in resolution are (the ground lies beyond it).
  const double spaced = std::min(h, plan.range_m);
  EXPECT_NEAR(plan.trigger_spacing_m, 2 * spaced * std::tan(deg2rad(27.5)) * 0.3, 1e-9);
  EXPECT_NEAR(plan.resolved_across_m, 2 * spaced * std::tan(deg2rad(40.0)), 1e-9);
  EXPECT_LE(plan.lane_spacing_m, plan.resolved_across_m * 0.4 + 1e-9);
  for (const Lane& l : plan.lanes) {
    EXPECT_NEAR(l.start.y(), l.end.y(), 1e-9);  // along x
    EXPECT_NEAR(std::abs(l.end.x() - l.start.x()), 120.0, 1e-9);
  }
  // A tall, narrow area turns the lanes.
  Area tall = area;
  tall.max_xy = Vec2d(-20, 45);
  EXPECT_FALSE(plan_recon(tall, 1, p).lanes_along_x);
}

TEST(ReconGrid, HighTerrainGetsLanesSpacedForItsOwnDepth) {
  // Hills reaching 100 m over ground at 0: the grid flies at 105 m, where the ground's footprint
  // (176 m across) says nothing about the hill tops a few metres below. The lanes are spaced for
  // depth R, so any surface within R of the grid lies in some photo.
  const Area area = area_of(Vec2d(-150, -120), Vec2d(150, 120), 100.0);
  const ReconParams p;
  const ReconPlan plan = plan_recon(area, 4, p);
  EXPECT_NEAR(plan.altitude_m, 105.0, 1e-9);
  const double at_r = 2.0 * plan.range_m * std::tan(deg2rad(40.0));
  EXPECT_NEAR(plan.resolved_across_m, at_r, 1e-9);
  EXPECT_LE(plan.lane_spacing_m, at_r * (1.0 - p.side_overlap) + 1e-9);
  EXPECT_GE(plan.lanes.size(), static_cast<std::size_t>(std::ceil((240.0 - at_r) / (0.4 * at_r))));
  EXPECT_LE(plan.trigger_spacing_m,
            2.0 * plan.range_m * std::tan(deg2rad(0.5 * p.camera.vfov_deg)) * 0.3 + 1e-9);
  // Without the resolution rule the ground's footprint spaces them, as before.
  ReconParams ground = p;
  ground.lanes_for_resolution = false;
  EXPECT_LT(plan_recon(area, 4, ground).lanes.size(), plan.lanes.size() / 3);
}

TEST(ReconGrid, LanesSeeTheWholeGroundAtResolutionWhenLowEnough) {
  // 40 m × 40 m at 18 m: the image is 30 m wide on the ground, but only ±13.4 m of it lies
  // within R = 22.4 m; the lanes are spaced so every ground point is within that of a lane.
  const Area area = area_of(Vec2d(-20, -20), Vec2d(20, 20), 5.0);
  ReconParams p;
  p.altitude_m = 18.0;
  const ReconPlan plan = plan_recon(area, 1, p);
  const double reach = std::sqrt(plan.range_m * plan.range_m - 18.0 * 18.0);
  EXPECT_NEAR(plan.resolved_across_m, 2.0 * reach, 1e-9);
  EXPECT_LT(plan.resolved_across_m, plan.footprint_across_m);
  const int w = plan.lanes_along_x ? 1 : 0;
  for (double c = -20.0; c <= 20.0; c += 0.5) {
    double nearest = 1e9;
    for (const Lane& l : plan.lanes) nearest = std::min(nearest, std::abs(l.start[w] - c));
    EXPECT_LE(nearest, reach + 1e-9) << c;
  }
  // Spaced on the whole image instead, the edges are out of reach.
  p.lanes_for_resolution = false;
  const ReconPlan wide = plan_recon(area, 1, p);
  EXPECT_LT(wide.lanes.size(), plan.lanes.size());
}

ReconParams stop_and_go() {
  ReconParams p;
  p.max_turn_radius_m = 0.0;
  return p;
}

TEST(ReconGrid, FootprintsCoverTheWholeArea) {
  const Area area = city_area();
  for (const ReconParams& p : {ReconParams{}, stop_and_go()})
    for (int k : {1, 3, 6}) {
      const ReconPlan plan = plan_recon(area, k, p);
      std::vector<sim::Capture> all;
      for (const auto& d : plan.drones) all.insert(all.end(), d.captures.begin(), d.captures.end());
      ASSERT_GT(all.size(), 20u);
      int uncovered = 0;
      // Every point of the area (1 cm inside its border, where footprint edges lie exactly).
      const Vec2d lo = area.min_xy + Vec2d(0.01, 0.01),
                  span = area.max_xy - area.min_xy - Vec2d(0.02, 0.02);
      for (int i = 0; i <= 48; ++i) {
        for (int j = 0; j <= 36; ++j) {
          const double x = lo.x() + span.x() * i / 48, y = lo.y() + span.y() * j / 36;
          bool seen = false;
          for (const auto& c : all) {
            double u, v, depth;
            if (sim::project(p.camera, c.pose, Vec3d(x, y, 0.0), u, v, depth) &&
                sim::inside_image(p.camera, u, v)) {
              seen = true;
              break;
            }
          }
          uncovered += seen ? 0 : 1;
        }
      }
      EXPECT_EQ(uncovered, 0) << "K = " << k << ", turn radius " << plan.turn_radius_m;
    }
}

TEST(ReconGrid, SplitIsBalancedWithinTenPercent) {
  const Area area = city_area();
  for (const ReconParams& p : {ReconParams{}, stop_and_go()})
    for (int k = 1; k <= 6; ++k) {
      const ReconPlan plan = plan_recon(area, k, p);
      ASSERT_EQ(plan.drones.size(), static_cast<std::size_t>(k));
      double lo = 1e18, hi = 0.0;
      for (const auto& d : plan.drones) {
        ASSERT_GT(d.time_s, 0.0) << "K = " << k << " drone " << d.id << " stays home";
        lo = std::min(lo, d.time_s);
        hi = std::max(hi, d.time_s);
      }
      EXPECT_LE((hi - lo) / hi, 0.10)
          << "K = " << k << ", turn radius " << plan.turn_radius_m << ": " << lo << " .. " << hi;
      EXPECT_NEAR(plan.recon_time_s, hi, 1e-9);
      if (k > 1) {
        const double single = plan_recon(area, 1, p).recon_time_s;
        EXPECT_LT(plan.recon_time_s, single * (1.0 / k + 0.35)) << "K = " << k;
      }
    }
}

TEST(ReconGrid, FlightLimitsAndTriggerSpacing) {
  ReconParams smooth;
  smooth.speed_mps = 6.0;
  smooth.accel_mps2 = 1.5;
  smooth.yaw_rate_dps = 40.0;
  ReconParams stop = smooth;
  stop.max_turn_radius_m = 0.0;
  for (bool rounded : {true, false}) {
    const ReconParams& p = rounded ? smooth : stop;
    const ReconPlan plan = plan_recon(city_area(), 2, p);
    EXPECT_EQ(plan.turn_radius_m > 0.0, rounded);
    for (const auto& d : plan.drones) {
      const auto& s = d.flight.samples;
      ASSERT_GT(s.size(), 100u);
      EXPECT_NEAR((s.front().p - plan.depot).norm(), 0.0, 1e-9);
      EXPECT_NEAR((s.back().p - plan.depot).norm(), 0.0, 1e-9);
      for (std::size_t i = 0; i < s.size(); ++i) {
        EXPECT_LE(s[i].v.norm(), p.speed_mps * 1.0001);
        EXPECT_LE(s[i].a.norm(), p.accel_mps2 * 1.0001);
        EXPECT_NEAR(s[i].p.z(), plan.altitude_m, 1e-9);
        if (i > 0) {
          // Positions agree with the velocities (finite differences); yaw rate within its limit.
          const double dt = s[i].t_s - s[i - 1].t_s;
          ASSERT_GT(dt, 0.0);
          EXPECT_LE((s[i].p - s[i - 1].p).norm(), p.speed_mps * dt * 1.001 + 1e-9);
          const double dyaw = std::fmod(s[i].yaw_deg - s[i - 1].yaw_deg + 540.0, 360.0) - 180.0;
          EXPECT_LE(std::abs(dyaw) / dt, p.yaw_rate_dps * 1.01);
        }
      }
      // Photos along a lane are exactly one trigger spacing apart, straight down.
      int checked = 0;
      for (std::size_t i = 1; i < d.captures.size(); ++i) {
        const Vec3d a = d.captures[i - 1].pose.position_m, b = d.captures[i].pose.position_m;
        const bool same_lane = std::abs(a.y() - b.y()) < 1e-6;
        if (!same_lane) continue;
        EXPECT_NEAR((b - a).norm(), plan.trigger_spacing_m, 1e-6);
        EXPECT_NEAR(d.captures[i].pose.gimbal_pitch_deg, -90.0, 1e-9);
        ++checked;
      }
      EXPECT_GT(checked, 10);
    }
  }
}

TEST(ReconGrid, RoundedTurnsRunOnOutsideTheAreaWithinTheMargin) {
  const Area area = city_area();
  for (double margin : {10.0, 3.0, 0.0}) {
    ReconParams p;
    p.area_margin_m = margin;
    const ReconPlan plan = plan_recon(area, 3, p);
    EXPECT_NEAR(plan.turn_radius_m, std::min({margin, 10.0, 0.5 * plan.lane_spacing_m}), 1e-9);
    std::vector<double> lane_y;
    for (const Lane& l : plan.lanes) lane_y.push_back(l.start.y());
    double max_out = 0.0;
    for (const auto& d : plan.drones) {
      for (const auto& s : d.flight.samples) {
        const Vec2d xy = s.p.head<2>();
        const Vec2d out = (area.min_xy - xy).cwiseMax(xy - area.max_xy).cwiseMax(0.0);
        max_out = std::max(max_out, out.maxCoeff());
        if (!s.capture) continue;
        // Every photo-taking sample is on a lane's straight line, inside the area.
        bool on_lane = false;
        for (double y : lane_y) on_lane = on_lane || std::abs(s.p.y() - y) < 1e-9;
        EXPECT_TRUE(on_lane) << s.p.transpose();
        EXPECT_GE(s.p.x(), area.min_xy.x() - 1e-9);
        EXPECT_LE(s.p.x(), area.max_xy.x() + 1e-9);
      }
      for (const auto& c : d.captures) {
        EXPECT_NEAR(std::abs(std::remainder(c.pose.body_yaw_deg, 180.0)), 0.0, 1e-6);
      }
    }
    // Every lane is photographed from its very start (the turn lies beyond it).
    for (const Lane& l : plan.turn_radius_m > 0.0 ? plan.lanes : std::vector<Lane>{}) {
      bool first = false;
      for (const auto& d : plan.drones) {
        for (const auto& c : d.captures)
          first = first || (c.pose.position_m - l.start).norm() < 1e-6;
      }
      EXPECT_TRUE(first) << "margin " << margin << ": no photo at " << l.start.transpose();
    }
    // The lanes run on by the radius: the flight reaches it, never beyond.
    EXPECT_LE(max_out, plan.turn_radius_m + 1e-6) << "margin " << margin;
    EXPECT_GE(max_out, plan.turn_radius_m - 0.05) << "margin " << margin;
  }
}

TEST(ReconGrid, RoundedTurnsAreFasterThanStopAndGo) {
  const Area area = city_area();
  for (int k : {1, 4}) {
    const double smooth = plan_recon(area, k, {}).recon_time_s;
    const double stop = plan_recon(area, k, stop_and_go()).recon_time_s;
    EXPECT_LT(smooth, stop) << "K = " << k;
  }
}

TEST(ReconGrid, BadParametersAreInputErrors) {
  Area area = city_area();
  EXPECT_THROW(plan_recon(area, 0, {}), InputError);
  try {
    plan_recon(area, 1001, {});
    ADD_FAILURE() << "1001 drones accepted";
  } catch (const InputError& e) {
    // Library code names the quantity, not a command-line flag (the CLI checks its own first).
    EXPECT_EQ(std::string(e.what()).find("--"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("1001 drones"), std::string::npos) << e.what();
  }
  ReconParams p;
  p.altitude_m = 20.0;  // below the 24 m top
  EXPECT_THROW(plan_recon(area, 1, p), InputError);
  p = {};
  p.side_overlap = 1.0;
  EXPECT_THROW(plan_recon(area, 1, p), InputError);
  p = {};
  p.area_margin_m = -1.0;
  EXPECT_THROW(plan_recon(area, 1, p), InputError);
  area.max_xy = area.min_xy;
  EXPECT_THROW(plan_recon(area, 1, {}), InputError);
}

}  // namespace
}  // namespace sweepmap::recon
