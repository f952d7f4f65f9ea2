// Coverage scoring: footprint, range, incidence and occlusion rules, and coverage over time.
#include <sweepmap/eval/coverage.hpp>
#include <sweepmap/scene/procedural.hpp>

#include <gtest/gtest.h>

namespace sweepmap::eval {
namespace {

SurfaceSample sample(const Vec3f& p, const Vec3f& n) {
  return {p, n, 0};
}

sim::Capture nadir(const Vec3d& at, double t = 0.0) {
  sim::Capture c;
  c.t_s = t;
  c.pose.position_m = at;
  c.pose.gimbal_pitch_deg = -90.0;
  return c;
}

TEST(Coverage, FootprintAndRange) {
  scene::TriangleMesh plane;
  scene::add_ground(plane, {-100, -100, 0}, {100, 100, 0});
  const sim::RayCaster world(plane);
  // Along x (image y, vfov 55°) the footprint at 10 m reaches ±5.2 m; along y ±8.4 m.
  const std::vector<SurfaceSample> s = {
      sample({0, 0, 0}, {0, 0, 1}),    sample({4.5f, 0, 0}, {0, 0, 1}),
      sample({6.0f, 0, 0}, {0, 0, 1}), sample({0, 8.0f, 0}, {0, 0, 1}),
      sample({0, 9.0f, 0}, {0, 0, 1}),
  };
  const std::vector<sim::Capture> caps = {nadir({0, 0, 10})};
  CoverageParams p;
  p.range_m = 22.4;
  auto r = score_coverage(world, s, {{&caps, 0.0}}, p);
  EXPECT_EQ(r.covered, (std::vector<std::uint8_t>{1, 1, 0, 1, 0}));
  EXPECT_EQ(r.covered_count, 3u);
  p.range_m = 9.0;  // the camera is 10 m above: too far
  r = score_coverage(world, s, {{&caps, 0.0}}, p);
  EXPECT_EQ(r.covered_count, 0u);
}

TEST(Coverage, IncidenceBelowFortyFiveDegrees) {
  scene::TriangleMesh wall;
  scene::add_box(wall, {-20, 10, 0}, {20, 11, 20});
  const sim::RayCaster world(wall);
  const std::vector<SurfaceSample> s = {sample({0, 10, 5}, {0, -1, 0})};
  for (const auto& [angle_deg, expect] : {std::pair{30.0, 1}, std::pair{60.0, 0}}) {
    sim::Capture c;
    const double a = deg2rad(angle_deg);
    c.pose.position_m = Vec3d(-8.0 * std::sin(a), 10.0 - 8.0 * std::cos(a), 5.0);
    c.pose.body_yaw_deg = 90.0 - angle_deg;  // looking at the sample
    c.pose.gimbal_pitch_deg = 0.0;
    const std::vector<sim::Capture> caps = {c};
    EXPECT_EQ(score_coverage(world, s, {{&caps, 0.0}}, {}).covered_count,
              static_cast<std::size_t>(expect))
        << angle_deg;
  }
  // Face orientation does not matter: the same sample with its normal flipped.
  sim::Capture c;
  c.pose.position_m = Vec3d(0, 2, 5);
  c.pose.body_yaw_deg = 90.0;
  c.pose.gimbal_pitch_deg = 0.0;
  const std::vector<sim::Capture> caps = {c};
  const std::vector<SurfaceSample> flipped = {sample({0, 10, 5}, {0, 1, 0})};
  EXPECT_EQ(score_coverage(world, flipped, {{&caps, 0.0}}, {}).covered_count, 1u);
}

TEST(Coverage, OccludedSamplesAreNotCovered) {
  scene::TriangleMesh m;
  scene::add_ground(m, {-50, -50, 0}, {50, 50, 0});
  scene::add_box(m, {-2, -2, 5}, {2, 2, 6});  // a slab hovering between camera and ground
  const sim::RayCaster world(m);
  const std::vector<SurfaceSample> s = {sample({0, 0, 0}, {0, 0, 1}), sample({0, 0, 6}, {0, 0, 1})};
  const std::vector<sim::Capture> caps = {nadir({0, 0, 12})};
  const auto r = score_coverage(world, s, {{&caps, 0.0}}, {});
  EXPECT_EQ(r.covered, (std::vector<std::uint8_t>{0, 1}));
}

TEST(Coverage, EarliestTimeOfCoverage) {
  scene::TriangleMesh plane;
  scene::add_ground(plane, {-100, -100, 0}, {100, 100, 0});
  const sim::RayCaster world(plane);
  const std::vector<SurfaceSample> s = {sample({0, 0, 0}, {0, 0, 1}),
                                        sample({30, 0, 0}, {0, 0, 1})};
  const std::vector<sim::Capture> recon = {nadir({0, 0, 10}, 5.0)};
  const std::vector<sim::Capture> plan = {nadir({30, 0, 10}, 2.0), nadir({0, 0, 10}, 1.0)};
  const auto r = score_coverage(world, s, {{&recon, 0.0}, {&plan, 100.0}}, {});
  EXPECT_FLOAT_EQ(r.first_covered_s[0], 5.0f);    // the recon saw it first
  EXPECT_FLOAT_EQ(r.first_covered_s[1], 102.0f);  // the plan's photo, offset by the recon
  EXPECT_DOUBLE_EQ(r.fraction_at(50.0), 0.5);
  EXPECT_DOUBLE_EQ(r.fraction_at(200.0), 1.0);
}

}  // namespace
}  // namespace sweepmap::eval
