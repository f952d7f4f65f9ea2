// ESDF from the TSDF: distances within one voxel of the truth, signs, unknown space, queries,
// normals.
#include "map_fixtures.hpp"

#include <sweepmap/map/esdf.hpp>

#include <gtest/gtest.h>

namespace sweepmap::map {
namespace {

TsdfParams params(double v) {
  TsdfParams p;
  p.voxel_size_m = v;
  p.max_range_m = 40.0;
  p.no_hit_range_m = 2.0;
  return p;
}

constexpr double kR = 2.0;
const Vec3d kC(3.0, -1.0, 4.0);

/// A sphere seen from six sides at 0.1 m, shared by the tests below.
const TsdfMap& sphere_map() {
  static const TsdfMap map = [] {
    TsdfMap m(params(0.1));
    test::integrate_views(m, test::make_sphere(kC, kR), test::six_views(kC, 6.0));
    return m;
  }();
  return map;
}

TEST(Esdf, SphereDistancesWithinOneVoxelOfTheTruth) {
  const TsdfMap& tsdf = sphere_map();
  const Esdf esdf(tsdf);
  const double v = tsdf.voxel_size(), max_d = esdf.max_distance_m();
  EXPECT_DOUBLE_EQ(max_d, 20 * v);
  std::size_t n = 0, negative = 0, bad = 0;
  double worst = 0.0;
  for (const auto& [b, block] : esdf.layer().blocks()) {
    for (int li = 0; li < kBlockVoxels; ++li) {
      const EsdfVoxel& e = block->at(li);
      if (!e.known()) continue;
      const Vec3d x = esdf.layer().voxel_center(EsdfLayer::global_voxel(b, li));
      const double truth = std::clamp((x - kC).norm() - kR, -max_d, max_d);
      const double err = std::abs(e.distance_m - truth);
      worst = std::max(worst, err);
      if (err > v) ++bad;
      if (e.distance_m < 0.f) ++negative;
      ++n;
    }
  }
  EXPECT_GT(n, 50000u);
  EXPECT_GT(negative, 5000u);  // inside the sphere (the truncation band behind its surface)
  EXPECT_EQ(bad, 0u) << "worst error " << worst << " m";
  EXPECT_GT(esdf.stats().sites, 5000u);
}

TEST(Esdf, FullNeighbourhoodGivesTheSameDistances) {
  EsdfParams p;
  p.full_neighbourhood = true;
  p.through_unknown = true;
  const Esdf full(sphere_map(), p);
  const Esdf faces(sphere_map());
  std::size_t n = 0;
  for (const auto& [b, block] : faces.layer().blocks()) {
    for (int li = 0; li < kBlockVoxels; ++li) {
      if (!block->at(li).known()) continue;
      const auto d = full.voxel_distance(EsdfLayer::global_voxel(b, li));
      ASSERT_TRUE(d.has_value());
      EXPECT_NEAR(*d, block->at(li).distance_m, sphere_map().voxel_size());
      ++n;
    }
  }
  EXPECT_GT(n, 50000u);
}

TEST(Esdf, WallDistancesAcrossBlockBorders) {
  const double v = 0.2;
  TsdfMap tsdf(params(v));
  const double x0 = 10.03;
  test::integrate_views(tsdf, test::make_wall(x0, 30.0), {test::look_from({0, 0, 0}, {1, 0, 0})});
  const Esdf esdf(tsdf);
  int n = 0;
  for (double x = 6.1; x < x0 + 0.4; x += 0.037) {
    for (double y = -2.0; y <= 2.0; y += 0.53) {
      const Vec3i g = esdf.layer().voxel_index({x, y, 0.3});
      const auto d = esdf.voxel_distance(g);
      ASSERT_TRUE(d.has_value()) << x;
      const double truth = x0 - esdf.layer().voxel_center(g).x();
      EXPECT_NEAR(*d, std::min(truth, esdf.max_distance_m()), v) << x;
      ++n;
    }
  }
  EXPECT_GT(n, 500);
}

TEST(Esdf, UnknownSpaceCanCountAsASurface) {
  // One view of a far wall: the carved frustum is known, everything beside it unknown. Near the
  // frustum's side the plain field only knows the wall (far); the planning field also knows
  // that unknown space begins there.
  const double v = 0.2;
  TsdfMap tsdf(params(v));
  test::integrate_views(tsdf, test::make_wall(10.03, 30.0),
                        {test::look_from({0, 0, 0}, {1, 0, 0})});
  EsdfParams ep;
  ep.unknown_is_surface = true;
  const Esdf plain(tsdf), planning(tsdf, ep);
  // The frustum (80° × 55°) at x = 5: half-width 4.2 m in y. A point 0.5 m inside its side.
  const Vec3d p(5.0, 5.0 * std::tan(deg2rad(40.0)) - 0.5, 0.0);
  const auto a = plain.query(p), b = planning.query(p);
  ASSERT_TRUE(a.has_value());
  ASSERT_TRUE(b.has_value());
  EXPECT_GT(a->distance_m, 3.0);  // the wall, 5 m away (the horizon is 4 m)
  EXPECT_LT(b->distance_m, 1.0);
  EXPECT_GT(b->distance_m, 0.0);
  // In the middle of the frustum, the wall is still the nearest thing for both.
  const Vec3d mid(8.0, 0.0, 0.0);
  EXPECT_NEAR(planning.query(mid)->distance_m, plain.query(mid)->distance_m, 1e-6);
}

TEST(Esdf, UnknownStaysUnknown) {
  const Esdf esdf(sphere_map());
  // Deep inside the sphere (never observed) and far from every camera.
  EXPECT_FALSE(esdf.query(kC).has_value());
  EXPECT_FALSE(esdf.query(kC + Vec3d(0.5, 0.3, -0.2)).has_value());
  EXPECT_FALSE(esdf.query(kC + Vec3d(50, 0, 0)).has_value());
  EXPECT_FALSE(esdf.voxel_distance(esdf.layer().voxel_index(kC)).has_value());
  // Free space next to the sphere is known.
  EXPECT_TRUE(esdf.query(kC + Vec3d(0, 0, kR + 1.0)).has_value());
}

TEST(Esdf, TrilinearQueriesGiveDistanceAndGradient) {
  const Esdf esdf(sphere_map());
  const DistanceField& field = esdf;  // the planners' interface
  const double v = sphere_map().voxel_size();
  int n = 0, tilted = 0;
  for (int i = 0; i < 200; ++i) {
    // Points on a shell 1 m outside the surface, and some just inside it.
    const double a = 0.7 * i, b = 0.31 * i;
    const Vec3d dir(std::cos(a) * std::cos(b), std::sin(a) * std::cos(b), std::sin(b));
    for (const double offset : {1.0, 0.45, -0.12}) {
      const auto s = field.query(kC + (kR + offset) * dir);
      if (!s) continue;
      EXPECT_NEAR(s->distance_m, offset, v);
      // Quasi-Euclidean propagation over the 6-neighbourhood: all within 15°, most within 10°.
      EXPECT_GT(s->gradient.dot(dir), std::cos(deg2rad(15.0)));
      if (s->gradient.dot(dir) < std::cos(deg2rad(10.0))) ++tilted;
      EXPECT_NEAR(s->gradient.norm(), 1.0, 1e-9);
      ++n;
    }
  }
  EXPECT_GT(n, 250);
  EXPECT_LT(tilted, n / 30) << tilted << " of " << n;
  EXPECT_DOUBLE_EQ(field.max_distance_m(), 20 * v);
}

TEST(Esdf, NormalsWithinTenDegreesOfTheSphere) {
  const Esdf esdf(sphere_map());
  const double v = sphere_map().voxel_size();
  for (const int radius : {0, 1}) {
    int n = 0, bad = 0;
    for (const auto& [b, block] : esdf.layer().blocks()) {
      for (int li = 0; li < kBlockVoxels; ++li) {
        const EsdfVoxel& e = block->at(li);
        if (!e.known() || std::abs(e.distance_m) >= v) continue;
        const Vec3i g = EsdfLayer::global_voxel(b, li);
        const auto normal = esdf.normal(g, radius);
        if (!normal) continue;
        const Vec3d radial = (esdf.layer().voxel_center(g) - kC).normalized();
        if (normal->dot(radial) < std::cos(deg2rad(10.0))) ++bad;
        ++n;
      }
    }
    EXPECT_GT(n, 4000) << radius;
    // Raw gradients: a few voxels seen only obliquely by three cameras tilt by up to ~12°;
    // smoothed over the 3×3×3 neighbourhood every one is within 10°.
    if (radius == 0) {
      EXPECT_LT(bad, n / 100) << bad << " of " << n;
    } else {
      EXPECT_EQ(bad, 0) << bad << " of " << n;
    }
  }
}

TEST(Esdf, ConfigurableHorizon) {
  EsdfParams p;
  p.max_distance_voxels = 5.0;
  const Esdf esdf(sphere_map(), p);
  EXPECT_DOUBLE_EQ(esdf.max_distance_m(), 0.5);
  const auto far = esdf.query(kC + Vec3d(0, 0, kR + 1.5));
  ASSERT_TRUE(far.has_value());
  EXPECT_DOUBLE_EQ(far->distance_m, 0.5);
  EXPECT_TRUE(far->gradient.isZero());
}

}  // namespace
}  // namespace sweepmap::map
