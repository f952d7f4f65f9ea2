// The recon grid: spacing from the FoV and overlaps, full footprint coverage, balanced split,
// flight limits and trigger spacing.
#include <sweepmap/core/error.hpp>
#include <sweepmap/recon/grid.hpp>

#include <gtest/gtest.h>

#include <cmath>

namespace sweepmap::recon {
namespace {

Area city_area() {
  Area a;
  a.min_xy = Vec2d(-60, -45);
  a.max_xy = Vec2d(60, 45);
  a.ground_z_m = 0.0;
  a.top_z_m = 24.0;
  return a;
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
  EXPECT_NEAR(plan.trigger_spacing_m, 2 * h * std::tan(deg2rad(27.5)) * 0.3, 1e-9);
  EXPECT_LE(plan.lane_spacing_m, plan.footprint_across_m * 0.4 + 1e-9);
  for (const Lane& l : plan.lanes) {
    EXPECT_NEAR(l.start.y(), l.end.y(), 1e-9);  // along x
    EXPECT_NEAR(std::abs(l.end.x() - l.start.x()), 120.0, 1e-9);
  }
  // A tall, narrow area turns the lanes.
  Area tall = area;
  tall.max_xy = Vec2d(-20, 45);
  EXPECT_FALSE(plan_recon(tall, 1, p).lanes_along_x);
}

TEST(ReconGrid, FootprintsCoverTheWholeArea) {
  const Area area = city_area();
  const ReconParams p;
  for (int k : {1, 3}) {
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
    EXPECT_EQ(uncovered, 0) << "K = " << k;
  }
}

TEST(ReconGrid, SplitIsBalancedWithinTenPercent) {
  const Area area = city_area();
  for (int k = 1; k <= 6; ++k) {
    const ReconPlan plan = plan_recon(area, k, {});
    ASSERT_EQ(plan.drones.size(), static_cast<std::size_t>(k));
    double lo = 1e18, hi = 0.0;
    for (const auto& d : plan.drones) {
      ASSERT_GT(d.time_s, 0.0) << "K = " << k << " drone " << d.id << " stays home";
      lo = std::min(lo, d.time_s);
      hi = std::max(hi, d.time_s);
    }
    EXPECT_LE((hi - lo) / hi, 0.10) << "K = " << k << ": " << lo << " .. " << hi;
    EXPECT_NEAR(plan.recon_time_s, hi, 1e-9);
    if (k > 1) {
      const double single = plan_recon(area, 1, {}).recon_time_s;
      EXPECT_LT(plan.recon_time_s, single * (1.0 / k + 0.35)) << "K = " << k;
    }
  }
}

TEST(ReconGrid, FlightLimitsAndTriggerSpacing) {
  ReconParams p;
  p.speed_mps = 6.0;
  p.accel_mps2 = 1.5;
  const ReconPlan plan = plan_recon(city_area(), 2, p);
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
        // Positions agree with the velocities (finite differences).
        const double dt = s[i].t_s - s[i - 1].t_s;
        ASSERT_GT(dt, 0.0);
        EXPECT_LE((s[i].p - s[i - 1].p).norm(), p.speed_mps * dt * 1.001 + 1e-9);
      }
    }
    // Photos along a lane are exactly one trigger spacing apart.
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

TEST(ReconGrid, BadParametersAreInputErrors) {
  Area area = city_area();
  EXPECT_THROW(plan_recon(area, 0, {}), InputError);
  ReconParams p;
  p.altitude_m = 20.0;  // below the 24 m top
  EXPECT_THROW(plan_recon(area, 1, p), InputError);
  p = {};
  p.side_overlap = 1.0;
  EXPECT_THROW(plan_recon(area, 1, p), InputError);
  area.max_xy = area.min_xy;
  EXPECT_THROW(plan_recon(area, 1, {}), InputError);
}

}  // namespace
}  // namespace sweepmap::recon
