// Ground-truth sampling: density, uniformity, determinism, and the observable test of DESIGN §4.
#include <sweepmap/eval/surface_samples.hpp>
#include <sweepmap/scene/procedural.hpp>

#include <gtest/gtest.h>

namespace sweepmap::eval {
namespace {

double total_area(const scene::TriangleMesh& m) {
  double a = 0.0;
  for (std::size_t t = 0; t < m.num_triangles(); ++t) a += m.area(t);
  return a;
}

TEST(Sampling, DensityWithinThreePercentEverywhere) {
  const auto city = scene::make_box_city({});
  const SamplingParams params{10.0, 3};
  const auto samples = sample_surface(city, params);
  EXPECT_NEAR(samples.size() / total_area(city), 10.0, 0.3);
  // Locally too: count the samples per triangle against the triangle's area (large ones only).
  std::vector<int> per_tri(city.num_triangles(), 0);
  for (const auto& s : samples) ++per_tri[s.triangle];
  for (std::size_t t = 0; t < city.num_triangles(); ++t) {
    const double expected = city.area(t) * 10.0;
    if (expected < 20000) continue;  // the ground quads: ~10^5 samples each
    EXPECT_NEAR(per_tri[t] / expected, 1.0, 0.03) << "triangle " << t;
  }
}

TEST(Sampling, UniformOverAPlaneAndOnTheSurface) {
  scene::TriangleMesh plane;
  scene::add_ground(plane, {0, 0, 0}, {100, 100, 0});
  const auto samples = sample_surface(plane, {4.0, 9});
  ASSERT_EQ(samples.size(), 40000u);
  int cells[4][4] = {};
  for (const auto& s : samples) {
    EXPECT_NEAR(s.position.z(), 0.f, 1e-5f);
    ASSERT_GE(s.position.x(), 0.f);
    ASSERT_LE(s.position.x(), 100.f);
    ++cells[std::min(3, static_cast<int>(s.position.x() / 25))]
           [std::min(3, static_cast<int>(s.position.y() / 25))];
  }
  for (auto& row : cells) {
    for (int c : row) EXPECT_NEAR(c, 2500, 2500 * 0.06);
  }
}

TEST(Sampling, DeterministicForASeed) {
  const auto bunker = scene::make_bunker({});
  const auto a = sample_surface(bunker, {5.0, 42});
  const auto b = sample_surface(bunker, {5.0, 42});
  const auto c = sample_surface(bunker, {5.0, 43});
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) ASSERT_EQ(a[i].position, b[i].position);
  ASSERT_EQ(a.size(), c.size());
  EXPECT_NE(a[10].position, c[10].position);
}

/// Fraction of the samples on triangles [first, last) that are observable.
double observable_fraction(const scene::TriangleMesh& mesh, std::size_t first, std::size_t last,
                           double density = 20.0) {
  const sim::RayCaster caster(mesh);
  const auto samples = sample_surface(mesh, {density, 1});
  const auto flags = observable(caster, samples);
  std::size_t n = 0, seen = 0;
  for (std::size_t i = 0; i < samples.size(); ++i) {
    if (samples[i].triangle < first || samples[i].triangle >= last) continue;
    ++n;
    seen += flags[i];
  }
  EXPECT_GT(n, 0u);
  return n ? static_cast<double>(seen) / n : 0.0;
}

TEST(Observability, OpenRoofAndWallsAreObservable) {
  scene::TriangleMesh m;
  scene::add_ground(m, {-30, -30, 0}, {30, 30, 0});  // triangles 0-1
  scene::add_box(m, {-5, -5, 0}, {5, 5, 8});         // 2-13: bottom 2-3, top 4-5, sides 6-13
  EXPECT_GT(observable_fraction(m, 4, 6), 0.999);    // roof
  EXPECT_GT(observable_fraction(m, 6, 14), 0.99);    // walls
  EXPECT_GT(observable_fraction(m, 0, 2), 0.95);     // the ground's top (not under the box)
}

TEST(Observability, GroundUndersideIsNot) {
  // A ground slab: its bottom face lies on the scene's bottom.
  scene::TriangleMesh m;
  scene::add_box(m, {-30, -30, -1}, {30, 30, 0});  // bottom = triangles 0-1, top = 2-3
  scene::add_box(m, {-3, -3, 0}, {3, 3, 5});
  EXPECT_LT(observable_fraction(m, 0, 2), 0.001);
  EXPECT_GT(observable_fraction(m, 2, 4), 0.95);
}

TEST(Observability, InsideOfAClosedBoxIsNot) {
  scene::TriangleMesh m;
  scene::add_ground(m, {-30, -30, 0}, {30, 30, 0});
  scene::add_box(m, {-6, -6, 0}, {6, 6, 6});          // closed shell
  scene::add_ground(m, {-2, -2, 0}, {2, 2, 0}, 2.0);  // a floor inside it: triangles 14-15
  EXPECT_LT(observable_fraction(m, 14, 16), 0.001);
}

TEST(Observability, BuriedFaceIsNot) {
  scene::TriangleMesh m;
  scene::add_ground(m, {-30, -30, 0}, {30, 30, 0});
  scene::add_box(m, {-4, -4, 0}, {4, 4, 4});
  // A face buried in the block: a quad just below its roof, inside the solid.
  scene::add_ground(m, {-3, -3, 0}, {3, 3, 0}, 3.9);  // triangles 14-15
  EXPECT_LT(observable_fraction(m, 14, 16), 0.001);
}

TEST(Observability, BridgeDeckUndersideIs) {
  const auto bridge = scene::make_bridge({});
  // Locate the deck's bottom: the downward faces at the deck's clearance height.
  const sim::RayCaster caster(bridge);
  const auto samples = sample_surface(bridge, {10.0, 1});
  const auto flags = observable(caster, samples);
  // Also seen from open sky beside the deck, within the default range R.
  ObservabilityParams with_sky;
  with_sky.open_sky_range_m = 22.4;
  const auto sky_flags = observable(caster, samples, with_sky);
  std::size_t n = 0, seen = 0, seen_sky = 0;
  for (std::size_t i = 0; i < samples.size(); ++i) {
    const auto& s = samples[i];
    if (std::abs(s.position.z() - 8.f) > 1e-3f || s.normal.z() > -0.99f) continue;
    ++n;
    seen += flags[i];
    seen_sky += sky_flags[i];
  }
  ASSERT_GT(n, 100u);
  EXPECT_GT(static_cast<double>(seen) / n, 0.98);
  EXPECT_GT(static_cast<double>(seen_sky) / n, 0.98);
}

// A hill modelled the way scene kits build them: an open shell (a roof slab and a skirt round
// its rim, no bottom) standing on a base terrain that runs on beneath it, with a gap under the
// skirt. Rays from the buried ground under the shell's middle slip out through the gap, so the
// box-exit test counts it; no point of open sky within the range sees it.
TEST(Observability, GroundUnderAnOpenShellNeedsOpenSkyWithinRange) {
  scene::TriangleMesh m;
  scene::add_ground(m, {-100, -100, 0}, {100, 100, 0});  // triangles 0-1
  scene::add_box(m, {-30, -30, 7.8}, {30, 30, 8});       // the shell's roof
  scene::add_box(m, {-30, -30, 6}, {30, -29.8, 7.8});    // its skirt, 6 m above the ground
  scene::add_box(m, {-30, 29.8, 6}, {30, 30, 7.8});
  scene::add_box(m, {-30, -29.8, 6}, {-29.8, 29.8, 7.8});
  scene::add_box(m, {29.8, -29.8, 6}, {30, 29.8, 7.8});
  const sim::RayCaster caster(m);
  const auto samples = sample_surface(m, {0.5, 1});
  ObservabilityParams with_sky;
  with_sky.open_sky_range_m = 22.4;
  const auto box_rule = observability(caster, samples);
  const auto sky_rule = observability(caster, samples, with_sky);
  std::size_t middle = 0, middle_box = 0, middle_sky = 0, rim = 0, rim_sky = 0, open = 0,
              open_sky = 0;
  for (std::size_t i = 0; i < samples.size(); ++i) {
    EXPECT_LE(box_rule[i], 1);                      // no range: 0 or 1 only
    EXPECT_EQ(box_rule[i] != 0, sky_rule[i] != 0);  // the range only splits the observable
    if (samples[i].triangle >= 2) continue;         // the ground only
    const Vec3f p = samples[i].position;
    const float r = std::max(std::abs(p.x()), std::abs(p.y()));
    if (r < 5.f) {
      ++middle;
      middle_box += box_rule[i] == 1;
      middle_sky += sky_rule[i] == 1;
    } else if (r > 25.f && r < 29.f) {
      ++rim;
      rim_sky += sky_rule[i] == 1;
    } else if (r > 40.f) {
      ++open;
      open_sky += sky_rule[i] == 1;
    }
  }
  ASSERT_GT(middle, 20u);
  ASSERT_GT(rim, 50u);
  EXPECT_GT(middle_box, middle * 9 / 10);  // the box-exit test lets the buried middle through
  EXPECT_EQ(middle_sky, 0u);               // no open sky within 22.4 m of it
  EXPECT_GT(rim_sky, rim * 9 / 10);        // the gap's open sky is near the rim
  EXPECT_EQ(open_sky, open);               // open ground is unchanged
}

}  // namespace
}  // namespace sweepmap::eval
