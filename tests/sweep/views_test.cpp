// Views by set cover (sweep/views.hpp): target groups, the visibility test, candidates, the
// greedy cover, and lines of sight on a recon prior.
#include "analysis/recon_fixture.hpp"

#include <sweepmap/map/esdf.hpp>
#include <sweepmap/sweep/views.hpp>
#include <sweepmap/traj/analytic_field.hpp>

#include <gtest/gtest.h>

#include <cmath>

namespace sweepmap::sweep {
namespace {

ViewParams params() {
  ViewParams p;
  p.camera = sim::CameraIntrinsics{};  // 752×480 px, 80°×55°
  p.range_m = 22.4;
  p.theta_t_deg = 45.0;
  p.near_m = 0.3;
  p.standoffs_m = {10.0, 5.0};
  return p;
}

const SightTest always_clear = [](const Vec3d&, const Vec3d&) { return true; };

TEST(Views, GroupsKeepTheFacesOfACornerApart) {
  // One cell, two faces: four points facing +x, two facing +y.
  const std::vector<Vec3d> p{{0.1, 0.1, 0.1}, {0.3, 0.1, 0.1}, {0.1, 0.3, 0.1},
                             {0.3, 0.3, 0.1}, {0.2, 0.2, 0.5}, {0.4, 0.2, 0.5}};
  const std::vector<Vec3d> n{Vec3d::UnitX(), Vec3d::UnitX(), Vec3d::UnitX(),
                             Vec3d::UnitX(), Vec3d::UnitY(), Vec3d::UnitY()};
  const auto g = group_targets(p, n, {}, 1.0);
  ASSERT_EQ(g.size(), 2u);
  EXPECT_DOUBLE_EQ(g[0].weight, 4.0);
  EXPECT_TRUE(g[0].normal.isApprox(Vec3d::UnitX()));
  EXPECT_TRUE(g[0].position_m.isApprox(Vec3d(0.2, 0.2, 0.1)));
  EXPECT_DOUBLE_EQ(g[1].weight, 2.0);
  EXPECT_TRUE(g[1].normal.isApprox(Vec3d::UnitY()));
  // Regrouped in a coarser cell, only the +y face: one seed carrying its weight.
  const std::vector<std::uint8_t> only{0, 1};
  const auto seeds = regroup(g, 5.0, only);
  ASSERT_EQ(seeds.size(), 1u);
  EXPECT_DOUBLE_EQ(seeds[0].weight, 2.0);
  EXPECT_TRUE(seeds[0].position_m.isApprox(Vec3d(0.3, 0.2, 0.5)));
}

TEST(Views, SeesWellChecksRangeIncidenceImageAndSight) {
  const ViewParams vp = params();
  TargetGroup wall;
  wall.position_m = Vec3d(0, 0, 5);
  wall.normal = Vec3d::UnitX();
  // Candidates look back along the normal: the wall is in the image centre.
  const auto views =
      candidate_views(std::vector<TargetGroup>{wall}, vp, [](const Vec3d&) { return true; });
  ASSERT_EQ(views.size(), 1u);
  const sim::CameraPose& pose = views[0].pose;
  EXPECT_TRUE(pose.position_m.isApprox(Vec3d(10, 0, 5)));
  EXPECT_TRUE(sees_well(pose, wall, vp, always_clear));
  // Occluded.
  EXPECT_FALSE(sees_well(pose, wall, vp, [](const Vec3d&, const Vec3d&) { return false; }));
  // Beyond R.
  sim::CameraPose far = pose;
  far.position_m = Vec3d(23, 0, 5);
  EXPECT_FALSE(sees_well(far, wall, vp, always_clear));
  // Grazing: 60° off the normal, looking at the target.
  sim::CameraPose grazing;
  grazing.gimbal_pitch_deg = 0.0;
  grazing.position_m =
      wall.position_m + Vec3d(std::cos(deg2rad(60.0)), std::sin(deg2rad(60.0)), 0) * 8.0;
  grazing.body_yaw_deg = 60.0 + 180.0;
  EXPECT_FALSE(sees_well(grazing, wall, vp, always_clear));
  grazing.position_m =
      wall.position_m + Vec3d(std::cos(deg2rad(30.0)), std::sin(deg2rad(30.0)), 0) * 8.0;
  grazing.body_yaw_deg = 30.0 + 180.0;
  EXPECT_TRUE(sees_well(grazing, wall, vp, always_clear));
  // Looking away: behind the camera.
  sim::CameraPose away = pose;
  away.body_yaw_deg += 180.0;
  EXPECT_FALSE(sees_well(away, wall, vp, always_clear));
  // The second stand-off is used when the first is not admissible.
  const auto near = candidate_views(std::vector<TargetGroup>{wall}, vp,
                                    [](const Vec3d& c) { return c.x() < 7.0; });
  ASSERT_EQ(near.size(), 1u);
  EXPECT_TRUE(near[0].pose.position_m.isApprox(Vec3d(5, 0, 5)));
  EXPECT_TRUE(candidate_views(std::vector<TargetGroup>{wall}, vp, [](const Vec3d&) {
                return false;
              }).empty());
}

TEST(Views, ALowWallsViewIsRaisedUntilItKeepsTheLowestHeight) {
  ViewParams vp = params();
  vp.min_z_m = 3.0;
  TargetGroup wall;  // the foot of a wall, 1 m up, facing +x
  wall.position_m = Vec3d(0, 0, 1);
  wall.normal = Vec3d::UnitX();
  const std::vector<TargetGroup> seeds{wall};
  const auto anywhere = [](const Vec3d&) { return true; };
  // Along the normal every stand-off is below 3 m: no view.
  EXPECT_TRUE(candidate_views(seeds, vp, anywhere).empty());
  // Raised 15°: 10 m out is 3.59 m up, the first stand-off at the first raise that keeps 3 m.
  vp.lifts_deg = {0.0, 15.0, 30.0};
  auto views = candidate_views(seeds, vp, anywhere);
  ASSERT_EQ(views.size(), 1u);
  const double c15 = std::cos(deg2rad(15.0)), s15 = std::sin(deg2rad(15.0));
  EXPECT_TRUE(views[0].pose.position_m.isApprox(Vec3d(10 * c15, 0, 1 + 10 * s15), 1e-9));
  EXPECT_NEAR(views[0].pose.gimbal_pitch_deg, -15.0, 1e-9);
  EXPECT_NEAR(std::abs(views[0].pose.body_yaw_deg), 180.0, 1e-9);
  EXPECT_TRUE(sees_well(views[0].pose, wall, vp, always_clear));  // 15° off the normal
  // Only x < 7 m admissible: 5 m out at 15° is 2.29 m up, too low, so it is 5 m at 30°.
  views = candidate_views(seeds, vp, [](const Vec3d& c) { return c.x() < 7.0; });
  ASSERT_EQ(views.size(), 1u);
  EXPECT_TRUE(views[0].pose.position_m.isApprox(
      Vec3d(5 * std::cos(deg2rad(30.0)), 0, 1 + 5 * std::sin(deg2rad(30.0))), 1e-9));
  // A roof (vertical normal) is not raised: its views are the same with or without raises.
  TargetGroup roof;
  roof.position_m = Vec3d(0, 0, 1);
  roof.normal = Vec3d::UnitZ();
  const auto up = candidate_views(std::vector<TargetGroup>{roof}, vp, anywhere);
  ASSERT_EQ(up.size(), 1u);
  EXPECT_TRUE(up[0].pose.position_m.isApprox(Vec3d(0, 0, 11)));
}

TEST(Views, ALevelPassNeedsRoomAlongItsWayNotAboveAndBelow) {
  // A slab from z = 5 to 6 over the ground (z = 0): 5 m of room under it. A pass 1 m each way
  // keeping 2 m fits at mid-height, where a ball of 2 + 1 m around its centre does not.
  traj::BoxField f;
  f.ground_z_m = 0.0;
  f.boxes.push_back(Aabb{Vec3d(-20, -20, 5), Vec3d(20, 20, 6)});
  const Vec3d mid(0, 0, 2.5);
  EXPECT_LT(f.query(mid)->distance_m, 2.0 + 1.0);
  EXPECT_TRUE(level_pass_clear(f, mid, 1.0, 2.0));
  EXPECT_FALSE(level_pass_clear(f, mid, 1.0, 2.3));                     // 2.5 m is not 2.3 + 0.25
  EXPECT_FALSE(level_pass_clear(f, mid + Vec3d(0, 0, 0.5), 1.0, 2.0));  // 2.0 m from the slab
  // A pillar whose face is 2.8 m from the centre: free at the centre by 2.8, but a pass towards
  // it ends 1.8 m away, and the passes run every way.
  f.boxes.push_back(Aabb{Vec3d(2.8, -0.5, 0), Vec3d(3.8, 0.5, 5)});
  EXPECT_GE(f.query(mid)->distance_m, 2.5);
  EXPECT_FALSE(level_pass_clear(f, mid, 1.0, 2.0));
  // ... and one off the diagonal, its corner 1.9 m along x and y (2.69 m away): a pass at 45°
  // comes within 1.69 m, one along x or y keeps 2.10 m, so only a test of every way sees it.
  f.boxes.back() = Aabb{Vec3d(1.9, 1.9, 0), Vec3d(2.9, 2.9, 5)};
  EXPECT_FALSE(level_pass_clear(f, mid, 1.0, 1.8));
  // Unknown space anywhere along the way fails it too.
  f.boxes.pop_back();
  f.known = Aabb{Vec3d(-0.5, -20, -1), Vec3d(20, 20, 10)};
  EXPECT_FALSE(level_pass_clear(f, mid, 1.0, 2.0));
  f.known = Aabb{Vec3d(-20, -20, -1), Vec3d(20, 20, 10)};
  EXPECT_TRUE(level_pass_clear(f, mid, 1.0, 2.0));
}

TEST(Views, GreedyCoverPicksTheLargestGainFirstAndHonoursWhatIsCovered) {
  std::vector<TargetGroup> groups(6);
  for (auto& g : groups) g.weight = 1.0;
  groups[5].weight = 4.0;
  std::vector<CandidateView> views(4);
  views[0].sees = {0, 1, 2};
  views[1].sees = {2, 3};
  views[2].sees = {3, 4};
  views[3].sees = {5};  // one heavy group outweighs three light ones
  std::vector<std::uint8_t> covered;
  CoverParams cp;
  cp.goal_fraction = 1.0;
  cp.min_gain = 0.0;
  Cover c = greedy_cover(views, groups, covered, cp);
  ASSERT_EQ(c.chosen.size(), 3u);
  EXPECT_EQ(c.chosen[0], 3);
  EXPECT_EQ(c.chosen[1], 0);
  EXPECT_EQ(c.chosen[2], 2);
  EXPECT_DOUBLE_EQ(c.total, 9.0);
  EXPECT_DOUBLE_EQ(c.got, 9.0);
  for (auto x : covered) EXPECT_EQ(x, 1);
  // Already covered groups count for nothing; a minimum gain stops the cover.
  std::vector<std::uint8_t> pre{1, 1, 1, 0, 0, 1};
  cp.min_gain_weight = 1.5;
  c = greedy_cover(views, groups, pre, cp);
  ASSERT_EQ(c.chosen.size(), 1u);
  EXPECT_EQ(c.chosen[0], 2);
  EXPECT_DOUBLE_EQ(c.total, 2.0);
  // The goal stops it early.
  std::vector<std::uint8_t> none;
  cp.min_gain_weight = 0.0;
  cp.goal_fraction = 0.4;
  c = greedy_cover(views, groups, none, cp);
  EXPECT_EQ(c.chosen.size(), 1u);
}

TEST(Views, LinesOfSightOnARecon) {
  // The block scene's block spans x ∈ [−10, 10], y ∈ [−6, 6], z ∈ [0, 8]; the recon is nadir.
  const test::Prior prior = test::recon_prior(test::block_scene(), 0.3, 1);
  // The prior's mesh: the roof it saw well blocks, open air does not.
  const PriorOccluder occ(*prior.tsdf);
  EXPECT_TRUE(occ.clear(Vec3d(-15, 0, 12), Vec3d(15, 0, 12), 0.5));
  EXPECT_FALSE(occ.clear(Vec3d(0, 0, 20), Vec3d(0, 0, 2), 0.5));
  // To the roof's own surface: the end gap leaves the target's own voxel out.
  EXPECT_TRUE(occ.clear(Vec3d(0, 0, 20), Vec3d(0, 0, 8), 0.5));
  // The planning field (unknown = surface) also stops sight through the unseen interior.
  const map::Esdf plan(*prior.tsdf, [] {
    map::EsdfParams e;
    e.unknown_is_surface = true;
    return e;
  }());
  const SightTest sight = field_sight(plan, 0.15, 0.5);
  EXPECT_TRUE(sight(Vec3d(-15, 0, 12), Vec3d(15, 0, 12)));
  EXPECT_FALSE(sight(Vec3d(-15, 0, 4), Vec3d(15, 0, 4)));
  EXPECT_FALSE(sight(Vec3d(0, 0, 20), Vec3d(0, 0, 2)));
  EXPECT_TRUE(sight(Vec3d(0, 0, 20), Vec3d(0, 0, 8)));
  EXPECT_TRUE(sight(Vec3d(20, 0, 12), Vec3d(10, 0, 8)));
}

TEST(Views, TheLastMetresOfASightMayCrossUnseenSpaceButNotASeenSurface) {
  // Known space ends at x = `edge`: beyond it the planning field has a surface (unknown counts
  // as one there) and the surfaces' field has nothing to say.
  const Vec3d camera(-10, 0, 0), target(0, 0, 0);
  auto fields = [](double edge, bool plate) {
    std::pair<traj::BoxField, traj::BoxField> f;  // planning, surfaces
    for (traj::BoxField* b : {&f.first, &f.second}) {
      b->known.min = Vec3d(-30, -10, -10);
      b->known.max = Vec3d(edge, 10, 10);
      b->horizon_m = 5.0;
      if (plate) b->boxes.push_back({Vec3d(-0.7, -5, -5), Vec3d(-0.5, 5, 5)});
    }
    f.first.boxes.push_back({Vec3d(edge, -10, -10), Vec3d(30, 10, 10)});
    return f;
  };
  {  // The last metre before the target is unseen.
    const auto [plan, surf] = fields(-1.0, false);
    EXPECT_FALSE(field_sight(plan, 0.1, 0.3)(camera, target));
    EXPECT_FALSE(field_sight_near_unknown(plan, surf, 0.1, 0.3, 0.3)(camera, target));
    EXPECT_TRUE(field_sight_near_unknown(plan, surf, 0.1, 0.3, 2.0)(camera, target));
  }
  {  // Unseen space farther out than that still blocks.
    const auto [plan, surf] = fields(-3.0, false);
    EXPECT_FALSE(field_sight_near_unknown(plan, surf, 0.1, 0.3, 2.0)(camera, target));
  }
  {  // A plate the prior saw, 0.5 m before the target, blocks however long the unseen stretch.
    const auto [plan, surf] = fields(-0.45, true);
    EXPECT_FALSE(field_sight_near_unknown(plan, surf, 0.1, 0.3, 2.0)(camera, target));
    // An end gap past it leaves it out, as the target's own surface.
    EXPECT_TRUE(field_sight_near_unknown(plan, surf, 0.1, 0.8, 2.0)(camera, target));
  }
}

}  // namespace
}  // namespace sweepmap::sweep
