// The lattice A* fallback: finds a clear way through a narrow gap, keeps the clearance, reports
// failure when there is no way; and a transit through the gap is planned safely.
#include <sweepmap/traj/analytic_field.hpp>
#include <sweepmap/traj/grid_search.hpp>
#include <sweepmap/traj/planner.hpp>

#include <gtest/gtest.h>

namespace sweepmap::traj {
namespace {

/// A wall across y = 0 (x from −30 to 30, up to 20 m) with a 4 m wide, 6 m tall gap at x = 10.
BoxField wall_with_gap() {
  BoxField f;
  f.ground_z_m = 0.0;
  f.boxes.push_back({Vec3d(-30, -0.5, 0), Vec3d(8, 0.5, 20)});
  f.boxes.push_back({Vec3d(12, -0.5, 0), Vec3d(30, 0.5, 20)});
  f.boxes.push_back({Vec3d(8, -0.5, 6), Vec3d(12, 0.5, 20)});
  f.known = Aabb(Vec3d(-30, -20, -1), Vec3d(30, 20, 20));
  return f;
}

TrajParams params() {
  TrajParams p;
  p.safety_radius_m = 1.0;
  p.ground_z_m = 0.0;
  return p;
}

TEST(TrajGridSearch, ThroughTheGapWithClearance) {
  const BoxField f = wall_with_gap();
  const TrajParams p = params();
  const Vec3d a(-10, -8, 3), b(-10, 8, 3);
  const GridPath path = grid_search(f, a, b, p);
  ASSERT_TRUE(path.found);
  EXPECT_EQ(path.points.front(), a);
  EXPECT_EQ(path.points.back(), b);
  EXPECT_LE(path.points.size(), 6u);  // pruned to a few corners
  double length = 0.0;
  for (std::size_t i = 0; i + 1 < path.points.size(); ++i) {
    const Vec3d &u = path.points[i], &v = path.points[i + 1];
    length += (v - u).norm();
    for (int k = 0; k <= 100; ++k) {
      const Vec3d x = u + (v - u) * (k / 100.0);
      EXPECT_GE(f.query(x)->distance_m, p.safety_radius_m - 1e-9) << x.transpose();
    }
  }
  // Through the gap (x ≈ 10), not over the 20 m wall: about 2 × √(20² + 8²) ≈ 43 m.
  EXPECT_LT(length, 50.0);
}

TEST(TrajGridSearch, NoWayWhenTheGapIsTooNarrow) {
  BoxField f = wall_with_gap();
  f.boxes.push_back({Vec3d(8, -0.5, 0), Vec3d(10.5, 0.5, 6)});  // the gap is now 1.5 m wide
  const GridPath path = grid_search(f, Vec3d(-10, -8, 3), Vec3d(-10, 8, 3), params());
  EXPECT_FALSE(path.found);
  EXPECT_GT(path.expanded, 0u);
}

TEST(TrajGridSearch, TransitThroughTheGapIsSafe) {
  const BoxField f = wall_with_gap();
  const TrajParams p = params();
  // Leaving a sweep at speed along the wall, entering the next one on the other side.
  const KinoState start{Vec3d(0, -6, 3), Vec3d(1.0, 0, 0)}, goal{Vec3d(0, 6, 3), Vec3d(-1.0, 0, 0)};
  const TransitPlan tp = plan_transit(f, start, goal, p);
  ASSERT_TRUE(tp.ok) << tp.warning;
  EXPECT_TRUE(tp.result.collision_free);
  EXPECT_TRUE(tp.result.feasible);
  EXPECT_GE(tp.result.min_clearance_m, p.safety_radius_m);
}

}  // namespace
}  // namespace sweepmap::traj
