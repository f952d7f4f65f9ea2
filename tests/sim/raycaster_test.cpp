// Ray casts against analytic geometry: depth within 1 mm, occlusion, batches, closest points.
#include <sweepmap/scene/procedural.hpp>
#include <sweepmap/sim/raycaster.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace sweepmap::sim {
namespace {

scene::TriangleMesh plane_and_box() {
  scene::TriangleMesh m;
  scene::add_ground(m, {-50, -50, 0}, {50, 50, 0});
  scene::add_box(m, {10, -2, 0}, {14, 2, 6});
  return m;
}

TEST(RayCaster, PlaneDistanceWithinOneMillimetre) {
  const RayCaster caster(plane_and_box());
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> angle(-1.2f, 1.2f), height(1.f, 40.f);
  for (int i = 0; i < 200; ++i) {
    const float h = height(rng), ax = angle(rng), ay = angle(rng);
    const Vec3f origin(-20.f, 0.f, h);
    // Aim into the half-space x < 0 so the box never gets in the way.
    const Vec3f dir = Vec3f(-std::abs(std::tan(ax)), std::tan(ay), -1.f).normalized();
    const Hit hit = caster.intersect(origin, dir);
    const float expected = h / -dir.z();
    const Vec3f p = origin + dir * hit.distance_m;
    if (std::abs(p.x()) > 49.f || std::abs(p.y()) > 49.f) continue;  // off the plane's edge
    ASSERT_TRUE(hit.hit());
    EXPECT_NEAR(hit.distance_m, expected, 1e-3f);
  }
}

TEST(RayCaster, BoxFacesAndTriangleIds) {
  const auto mesh = plane_and_box();
  const RayCaster caster(mesh);
  // Towards +X at 3 m height: the box's -X face at x = 10.
  const Hit side = caster.intersect({0, 0.5f, 3}, {1, 0, 0});
  ASSERT_TRUE(side.hit());
  EXPECT_NEAR(side.distance_m, 10.f, 1e-3f);
  EXPECT_NEAR(mesh.face_normals[side.triangle].x(), -1.f, 1e-5f);
  // Straight down onto the roof at z = 6.
  const Hit roof = caster.intersect({12, 0.3f, 20}, {0, 0, -1});
  ASSERT_TRUE(roof.hit());
  EXPECT_NEAR(roof.distance_m, 14.f, 1e-3f);
  EXPECT_NEAR(mesh.face_normals[roof.triangle].z(), 1.f, 1e-5f);
  // Misses: upwards, and beyond tmax.
  EXPECT_FALSE(caster.intersect({0, 0, 1}, {0, 0, 1}).hit());
  EXPECT_FALSE(caster.intersect({0, 0.5f, 3}, {1, 0, 0}, 0.f, 9.f).hit());
}

TEST(RayCaster, OcclusionMatchesIntersection) {
  const RayCaster caster(plane_and_box());
  EXPECT_TRUE(caster.occluded({0, 0, 3}, {1, 0, 0}, 0.f, 20.f));
  EXPECT_FALSE(caster.occluded({0, 0, 3}, {1, 0, 0}, 0.f, 9.9f));
  EXPECT_FALSE(caster.occluded({0, 0, 3}, {-1, 0, 0}));
}

TEST(RayCaster, BatchesEqualSingleRays) {
  const RayCaster caster(plane_and_box());
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  std::vector<Ray> rays(1003);  // not a multiple of 16
  for (auto& r : rays) {
    r.origin = Vec3f(20 * u(rng), 20 * u(rng), 10 + 5 * u(rng));
    r.direction = Vec3f(u(rng), u(rng), -1.f).normalized();
    r.tmax = 30.f;
  }
  std::vector<Hit> hits(rays.size());
  caster.intersect(rays, hits);
  std::vector<std::uint8_t> blocked(rays.size());
  caster.occluded(rays, blocked);
  for (std::size_t i = 0; i < rays.size(); ++i) {
    const Hit one = caster.intersect1_plain(rays[i]);
    ASSERT_EQ(one.triangle, hits[i].triangle) << i;
    if (one.hit()) {
      EXPECT_FLOAT_EQ(one.distance_m, hits[i].distance_m);
    }
    EXPECT_EQ(blocked[i] != 0, one.hit()) << i;
  }
}

TEST(RayCaster, ClosestPoint) {
  const RayCaster caster(plane_and_box());
  const ClosestPoint above = caster.closest_point({-5, 3, 7});
  EXPECT_NEAR(above.distance_m, 7.f, 1e-4f);
  EXPECT_NEAR(above.point.z(), 0.f, 1e-4f);
  // Near the box's -X wall, 1.5 m away and 4 m up: the wall is closer than the ground.
  const ClosestPoint wall = caster.closest_point({8.5f, 0, 4});
  EXPECT_NEAR(wall.distance_m, 1.5f, 1e-4f);
  EXPECT_NEAR(wall.point.x(), 10.f, 1e-4f);
  // Off the box's top edge: the closest point is on the edge.
  const ClosestPoint edge = caster.closest_point({15, 0, 7});
  EXPECT_NEAR(edge.distance_m, std::sqrt(2.f), 1e-4f);
  // A search radius smaller than the distance finds nothing.
  EXPECT_FALSE(std::isfinite(caster.closest_point({-5, 3, 7}, 2.f).distance_m));
}

TEST(RayCaster, EmptyMeshIsHarmless) {
  const RayCaster caster(scene::TriangleMesh{});
  EXPECT_FALSE(caster.intersect({0, 0, 0}, {0, 0, 1}).hit());
  EXPECT_FALSE(caster.occluded({0, 0, 0}, {0, 0, 1}));
  EXPECT_FALSE(std::isfinite(caster.closest_point({0, 0, 0}).distance_m));
}

}  // namespace
}  // namespace sweepmap::sim
