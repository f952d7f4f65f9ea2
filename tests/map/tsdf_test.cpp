// TSDF integration on analytic scenes: zero crossings, observation directions, best view,
// weights, unknown space, point clouds, determinism.
#include "map_fixtures.hpp"

#include <sweepmap/core/error.hpp>

#include <gtest/gtest.h>

#include <cstring>
#include <limits>

namespace sweepmap::map {
namespace {

using test::for_each_crossing;
using test::integrate_views;
using test::look_from;

constexpr double kWallX = 10.03;

TsdfParams params(double v) {
  TsdfParams p;
  p.voxel_size_m = v;
  p.max_range_m = 40.0;  // keeps the frusta of these fine maps small
  p.no_hit_range_m = 2.0;
  return p;
}

TEST(Layer, IndexingAcrossNegativeCoordinates) {
  TsdfLayer layer(0.5);
  EXPECT_EQ(layer.voxel_index(Vec3d(-0.01, 0.0, 0.49)), Vec3i(-1, 0, 0));
  EXPECT_EQ(block_of_voxel(Vec3i(-1, -8, -9)), Vec3i(-1, -1, -2));
  EXPECT_EQ(block_of_voxel(Vec3i(7, 8, 0)), Vec3i(0, 1, 0));
  for (const Vec3i& g : {Vec3i(-1, -8, -9), Vec3i(13, 0, -3), Vec3i(-17, 5, 8)}) {
    const Vec3i b = block_of_voxel(g);
    EXPECT_EQ(TsdfLayer::global_voxel(b, local_linear(g)), g);
  }
  EXPECT_EQ(layer.find_voxel(Vec3i(3, 3, 3)), nullptr);
  layer.allocate_block(Vec3i(0, 0, 0)).at(local_linear(3, 3, 3)).weight = 2.f;
  ASSERT_NE(layer.find_voxel(Vec3i(3, 3, 3)), nullptr);
  EXPECT_EQ(layer.find_voxel(Vec3i(3, 3, 3))->weight, 2.f);
  EXPECT_EQ(layer.num_blocks(), 1u);
  EXPECT_GT(layer.memory_bytes(), sizeof(TsdfVoxel) * kBlockVoxels);
  EXPECT_EQ(sizeof(TsdfVoxel), 24u);
}

TEST(Tsdf, FrontalWallZeroCrossingWithinHalfAVoxel) {
  const double v = 0.1;
  TsdfMap map(params(v));
  integrate_views(map, test::make_wall(kWallX, 20.0), {look_from({0, 0, 0}, {1, 0, 0})});
  int n = 0;
  double worst = 0.0;
  for_each_crossing(map, [&](const Vec3d& x, int axis) {
    if (axis != 0 || std::abs(x.y()) > 3.0 || std::abs(x.z()) > 3.0) return;
    worst = std::max(worst, std::abs(x.x() - kWallX));
    ++n;
  });
  EXPECT_GT(n, 1500);
  EXPECT_LT(worst, 0.5 * v);
}

TEST(Tsdf, MeanObservationDirectionOfAFrontalView) {
  const double v = 0.1;
  TsdfMap map(params(v));
  const Vec3d cam(0, 0, 0);
  integrate_views(map, test::make_wall(kWallX, 20.0), {look_from(cam, {1, 0, 0})});
  int n = 0;
  for (const auto& [b, block] : map.layer().blocks()) {
    for (int li = 0; li < kBlockVoxels; ++li) {
      const TsdfVoxel& vox = block->at(li);
      if (!vox.observed() || std::abs(vox.distance_m) >= v) continue;
      const Vec3d x = map.layer().voxel_center(TsdfLayer::global_voxel(b, li));
      if (std::abs(x.y()) > 2.0 || std::abs(x.z()) > 2.0) continue;
      const Vec3d o = vox.mean_direction().cast<double>();
      EXPECT_GT(o.dot((x - cam).normalized()), std::cos(deg2rad(0.5)));
      EXPECT_GT(o.dot(Vec3d::UnitX()), std::cos(deg2rad(16.0)));  // about the camera direction
      EXPECT_LT(vox.direction_spread(), 1e-4f);
      ++n;
    }
  }
  EXPECT_GT(n, 1000);
  // The voxel on the optical axis: its mean direction is the camera's direction.
  const TsdfVoxel* centre = map.observed_voxel_at(Vec3d(kWallX - 0.05, 0.01, 0.01));
  ASSERT_NE(centre, nullptr);
  EXPECT_GT(centre->mean_direction().cast<double>().dot(Vec3d::UnitX()), std::cos(deg2rad(1.0)));
}

/// Best-view cosines of the surface voxels within `radius` of `p` on the wall.
std::vector<float> best_cosines(const TsdfMap& map, const Vec3d& p, double radius,
                                std::vector<float>* ranges = nullptr) {
  std::vector<float> out;
  const double v = map.voxel_size();
  for (const auto& [b, block] : map.layer().blocks()) {
    for (int li = 0; li < kBlockVoxels; ++li) {
      const TsdfVoxel& vox = block->at(li);
      if (!vox.observed() || std::abs(vox.distance_m) >= 0.5 * v) continue;
      const Vec3d x = map.layer().voxel_center(TsdfLayer::global_voxel(b, li));
      if ((x - p).norm() > radius) continue;
      out.push_back(vox.has_best_view() ? vox.best_cos() : -1.f);
      if (ranges) ranges->push_back(vox.best_range_m());
    }
  }
  return out;
}

TEST(Tsdf, BestViewOfAWallSeenFrontally) {
  TsdfMap map(params(0.1));
  integrate_views(map, test::make_wall(kWallX, 20.0), {look_from({0, 0, 0}, {1, 0, 0})});
  std::vector<float> ranges;
  const auto cosines = best_cosines(map, {kWallX, 0, 0}, 1.0, &ranges);
  ASSERT_GT(cosines.size(), 100u);
  for (std::size_t i = 0; i < cosines.size(); ++i) {
    EXPECT_GT(cosines[i], 0.99f);
    EXPECT_NEAR(ranges[i], kWallX, 0.1);
  }
}

TEST(Tsdf, BestViewOfAWallSeenOnlyAt60Degrees) {
  TsdfMap map(params(0.1));
  const Vec3d target(kWallX, 0, 0);
  const Vec3d cam = target + 12.0 * Vec3d(-std::cos(deg2rad(60)), std::sin(deg2rad(60)), 0);
  integrate_views(map, test::make_wall(kWallX, 40.0), {look_from(cam, target)});
  const auto cosines = best_cosines(map, target, 0.4);
  ASSERT_GT(cosines.size(), 10u);
  for (const float c : cosines) EXPECT_NEAR(c, 0.5f, 0.03f);
}

TEST(Tsdf, ViewsBeyondTheResolutionRangeDoNotCount) {
  TsdfParams p = params(0.1);
  p.carve_free_space = false;  // only the surface matters here; keeps the test fast
  TsdfMap map(p);
  const auto wall = test::make_wall(kWallX, 40.0);
  // A frontal view from 28 m (beyond R = 22.4 m) and a 60° view from 12 m.
  const Vec3d target(kWallX, 0, 0);
  integrate_views(map, wall, {look_from(target - Vec3d(28, 0, 0), target)});
  const auto far_only = best_cosines(map, target, 0.4);
  ASSERT_GT(far_only.size(), 10u);
  for (const float c : far_only) EXPECT_EQ(c, -1.f);  // observed, but no view within R
  const Vec3d cam = target + 12.0 * Vec3d(-std::cos(deg2rad(60)), std::sin(deg2rad(60)), 0);
  integrate_views(map, wall, {look_from(cam, target)});
  for (const float c : best_cosines(map, target, 0.4)) EXPECT_NEAR(c, 0.5f, 0.03f);
}

TEST(Tsdf, UnknownSpaceStaysUnknownAndFreeSpaceIsCarved) {
  const double v = 0.1;
  TsdfMap map(params(v));
  integrate_views(map, test::make_wall(kWallX, 20.0), {look_from({0, 0, 0}, {1, 0, 0})});
  const double tau = map.params().truncation_m();
  // Behind the wall beyond the truncation band, behind the camera, outside the frustum.
  for (const Vec3d& p : {Vec3d(kWallX + tau + 2 * v, 0, 0), Vec3d(kWallX + 3.0, 1.0, -1.0),
                         Vec3d(-2.0, 0, 0), Vec3d(5.0, 0, 8.0), Vec3d(5.0, 9.0, 0)}) {
    EXPECT_EQ(map.observed_voxel_at(p), nullptr) << p.transpose();
  }
  // In front of the wall: free (d > v_s, w > 0), all the way from the camera.
  for (const Vec3d& p : {Vec3d(1.0, 0, 0), Vec3d(5.0, 1.0, 0.5), Vec3d(9.0, -2.0, 1.0)}) {
    const TsdfVoxel* vox = map.observed_voxel_at(p);
    ASSERT_NE(vox, nullptr) << p.transpose();
    EXPECT_GT(vox->distance_m, v);
  }
}

TEST(Tsdf, TheWholeFrustumIsCarvedWithoutHoles) {
  // The block selection is conservative: every voxel of the frustum in front of a frontal wall
  // is free, every voxel on the wall is in the band, and no block is kept without an update.
  const double v = 0.1;
  TsdfMap map(params(v));
  const auto stats =
      map.integrate(sim::render(sim::RayCaster(test::make_wall(kWallX, 20.0)),
                                sim::CameraIntrinsics{}, look_from({0, 0, 0}, {1, 0, 0})));
  const sim::CameraIntrinsics k;
  const double tan_x = 0.95 * (0.5 * k.width_px) / k.fx(),
               tan_y = 0.95 * (0.5 * k.height_px) / k.fy();
  const double tau = map.params().truncation_m();
  int n_free = 0, n_band = 0;
  for (double x = 0.5; x < kWallX - tau - v; x += 0.21) {
    for (double y = -tan_x * x; y <= tan_x * x; y += 0.23) {
      for (double z = -tan_y * x; z <= tan_y * x; z += 0.19) {
        const TsdfVoxel* vox = map.observed_voxel_at(Vec3d(x, y, z));
        ASSERT_NE(vox, nullptr) << x << " " << y << " " << z;
        EXPECT_GT(vox->distance_m, v);
        ++n_free;
      }
    }
  }
  const double x = kWallX - 0.05;
  for (double y = -tan_x * x; y <= tan_x * x; y += 0.17) {
    for (double z = -tan_y * x; z <= tan_y * x; z += 0.13) {
      const TsdfVoxel* vox = map.observed_voxel_at(Vec3d(x, y, z));
      ASSERT_NE(vox, nullptr) << x << " " << y << " " << z;
      EXPECT_LT(std::abs(vox->distance_m), 1.5 * v);  // projective: ~0.08 m × the ray's 1/cos
      ++n_band;
    }
  }
  EXPECT_GT(n_free, 50000);
  EXPECT_GT(n_band, 5000);
  std::size_t observed = 0;
  for (const auto& [b, block] : map.layer().blocks()) {
    int in_block = 0;
    for (int li = 0; li < kBlockVoxels; ++li) in_block += block->at(li).observed();
    EXPECT_GT(in_block, 0) << "block " << b.transpose() << " kept without an update";
    observed += static_cast<std::size_t>(in_block);
  }
  EXPECT_EQ(observed, stats.voxels_updated);  // one frame: each voxel updated once
  EXPECT_EQ(stats.blocks_allocated, map.layer().num_blocks());
}

TEST(Tsdf, NoHitRaysCarveDownToTheStatedFloor) {
  // A small tower seen from 20 m above: most pixels see nothing. With a floor at z = 0 those
  // rays carve free space down to it; without one only the short no-hit range is free.
  scene::TriangleMesh tower;
  scene::add_box(tower, Vec3d(-1, -1, 0), Vec3d(1, 1, 6));
  const auto pose = look_from({0, 0, 20}, {0, 0, 0});
  for (const bool floor : {false, true}) {
    TsdfParams p = params(0.25);
    if (floor) p.no_hit_floor_z_m = 0.0;
    TsdfMap map(p);
    integrate_views(map, tower, {pose});
    // Beside the tower at 1 m height: free only with the floor.
    const TsdfVoxel* beside = map.observed_voxel_at(Vec3d(6.0, 0.5, 1.0));
    if (floor) {
      ASSERT_NE(beside, nullptr);
      EXPECT_GT(beside->distance_m, 0.25);
    } else {
      EXPECT_EQ(beside, nullptr);
    }
    // Below the floor: never carved.
    EXPECT_EQ(map.observed_voxel_at(Vec3d(6.0, 0.5, -1.0)), nullptr);
    // The roof is a surface either way.
    const TsdfVoxel* roof = map.observed_voxel_at(Vec3d(0.0, 0.0, 6.0));
    ASSERT_NE(roof, nullptr);
    EXPECT_LT(std::abs(roof->distance_m), 0.25);
  }
}

// A free-only pixel (depth stored negative, −d: what recon::EdgeFill::Free gives where the
// completion cannot tell which side of a depth edge a pixel is on) carves free space to d and puts
// no surface there; the floor for rays with no hit does not apply to it.
TEST(Tsdf, FreeOnlyPixelsCarveToTheirDepthAndPutNoSurface) {
  const double v = 0.1;
  const scene::TriangleMesh wall = test::make_wall(kWallX, 20.0);
  const sim::RayCaster caster(wall);
  TsdfParams p = params(v);
  p.no_hit_floor_z_m = -5.0;
  TsdfMap map(p);
  sim::DepthFrame frame = sim::render(caster, {}, look_from({0, 0, 0}, {1, 0, 0}));
  for (float& z : frame.depth_m)
    if (std::isfinite(z)) z = -z;
  map.integrate(frame);
  const double tau = map.params().truncation_m();
  for (const Vec3d& q :
       {Vec3d(1.0, 0, 0), Vec3d(5.0, 1.0, 0.5), Vec3d(kWallX - tau - 2 * v, 0, 0)}) {
    const TsdfVoxel* vox = map.observed_voxel_at(q);
    ASSERT_NE(vox, nullptr) << q.transpose();
    EXPECT_GT(vox->distance_m, v) << q.transpose();
  }
  // No surface anywhere (the band is not written), and nothing behind the depth is carved.
  std::size_t surface = 0;
  for_each_crossing(map, [&](const Vec3d&, int) { ++surface; });
  EXPECT_EQ(surface, 0u);
  for (const Vec3d& q :
       {Vec3d(kWallX + 0.05, 0, 0), Vec3d(kWallX + 1.0, 0, 0), Vec3d(kWallX + 3.0, 1.0, -1.0)})
    EXPECT_EQ(map.observed_voxel_at(q), nullptr) << q.transpose();
  // The same frame with its depths kept positive: a wall.
  TsdfMap seen(p);
  integrate_views(seen, wall, {look_from({0, 0, 0}, {1, 0, 0})});
  std::size_t crossings = 0;
  for_each_crossing(seen, [&](const Vec3d&, int) { ++crossings; });
  EXPECT_GT(crossings, 100u);
}

TEST(Tsdf, SphereZeroCrossingWithinHalfAVoxel) {
  const double v = 0.1, r = 2.0;
  const Vec3d c(3.0, -1.0, 4.0);
  TsdfMap map(params(v));
  integrate_views(map, test::make_sphere(c, r), test::six_views(c, 7.0));
  int n = 0, bad = 0;
  for_each_crossing(map, [&](const Vec3d& x, int) {
    ++n;
    if (std::abs((x - c).norm() - r) > 0.5 * v) ++bad;
  });
  EXPECT_GT(n, 4000);
  EXPECT_EQ(bad, 0);
}

TEST(Tsdf, BoxZeroCrossingWithinHalfAVoxel) {
  const double v = 0.1;
  const Vec3d lo(-1.5, -1.0, 0.0), hi(1.5, 1.0, 2.0);
  scene::TriangleMesh box;
  scene::add_box(box, lo, hi);
  TsdfMap map(params(v));
  const Vec3d c = 0.5 * (lo + hi);
  integrate_views(map, box, test::six_views(c, 8.0));
  int n = 0, bad = 0;
  for_each_crossing(map, [&](const Vec3d& x, int axis) {
    // Only crossings on a face, at least the truncation distance from its edges: within it a
    // view of the neighbouring face sees these voxels as just behind its surface (the
    // projective TSDF's corner effect, damped by the weight drop-off but not removed).
    const double margin = map.params().truncation_m();
    bool interior = true;
    for (int k = 0; k < 3; ++k) {
      if (k != axis && (x[k] < lo[k] + margin || x[k] > hi[k] - margin)) interior = false;
    }
    if (!interior) return;
    ++n;
    const double face = std::min(std::abs(x[axis] - lo[axis]), std::abs(x[axis] - hi[axis]));
    if (face > 0.5 * v && bad++ < 10) ADD_FAILURE() << x.transpose() << " axis " << axis;
  });
  EXPECT_GT(n, 1000);
  EXPECT_EQ(bad, 0);
}

TEST(Tsdf, WeightModelsAndCap) {
  const auto wall = test::make_wall(kWallX, 20.0);
  const auto pose = look_from({0, 0, 0}, {1, 0, 0});
  const Vec3d probe(kWallX - 0.15, 0.02, 0.02);  // free side of the band: full weight
  TsdfParams p = params(0.1);
  p.incidence_weighting = false;  // exact weights
  TsdfMap constant(p);
  integrate_views(constant, wall, {pose, pose, pose});
  ASSERT_NE(constant.observed_voxel_at(probe), nullptr);
  EXPECT_FLOAT_EQ(constant.observed_voxel_at(probe)->weight, 3.f);

  p.weight_model = WeightModel::InverseSquare;
  TsdfMap inverse(p);
  integrate_views(inverse, wall, {pose, pose, pose});
  const double z = inverse.layer().voxel_center(inverse.layer().voxel_index(probe)).x();
  EXPECT_NEAR(inverse.observed_voxel_at(probe)->weight, 3.0 / (z * z), 1e-5);

  p.weight_model = WeightModel::Constant;
  p.max_weight = 2.0;
  TsdfMap capped(p);
  integrate_views(capped, wall, {pose, pose, pose});
  const TsdfVoxel* vox = capped.observed_voxel_at(probe);
  EXPECT_FLOAT_EQ(vox->weight, 2.f);
  EXPECT_NEAR(vox->direction_sum.norm(), 2.0, 1e-4);  // rescaled with the weight
}

TEST(Tsdf, NoCarvingOnlyUpdatesTheBand) {
  TsdfParams p = params(0.1);
  p.carve_free_space = false;
  TsdfMap map(p);
  integrate_views(map, test::make_wall(kWallX, 20.0), {look_from({0, 0, 0}, {1, 0, 0})});
  EXPECT_EQ(map.observed_voxel_at(Vec3d(5.0, 0, 0)), nullptr);
  ASSERT_NE(map.observed_voxel_at(Vec3d(kWallX - 0.05, 0, 0)), nullptr);
}

TEST(Tsdf, PointCloudWithOriginsMatchesTheSurface) {
  const double v = 0.1;
  TsdfMap map(params(v));
  std::vector<Vec3d> points;
  std::vector<Vec3f> normals;
  for (double y = -3.0; y <= 3.0; y += 0.03) {
    for (double z = -3.0; z <= 3.0; z += 0.03) {
      points.emplace_back(kWallX, y, z);
      normals.emplace_back(-1.f, 0.f, 0.f);
    }
  }
  const std::vector<Vec3d> origin = {Vec3d::Zero()};
  const auto stats = map.integrate_points(points, origin, normals);
  EXPECT_GT(stats.voxels_updated, 100000u);
  int n = 0;
  double worst = 0.0;
  for_each_crossing(map, [&](const Vec3d& x, int axis) {
    if (axis != 0 || std::abs(x.y()) > 2.5 || std::abs(x.z()) > 2.5) return;
    worst = std::max(worst, std::abs(x.x() - kWallX));
    ++n;
  });
  EXPECT_GT(n, 1500);
  EXPECT_LT(worst, 0.5 * v);
  const TsdfVoxel* free_vox = map.observed_voxel_at(Vec3d(5.0, 0.3, 0.3));
  ASSERT_NE(free_vox, nullptr);
  EXPECT_GT(free_vox->distance_m, v);
  EXPECT_EQ(map.observed_voxel_at(Vec3d(kWallX + 1.0, 0, 0)), nullptr);
  const auto cosines = best_cosines(map, {kWallX, 0, 0}, 1.0);
  ASSERT_GT(cosines.size(), 50u);
  for (const float c : cosines) EXPECT_GT(c, 0.99f);
  // One origin per point gives the same map.
  TsdfMap per_point(params(v));
  const std::vector<Vec3d> origins(points.size(), Vec3d::Zero());
  per_point.integrate_points(points, origins, normals);
  EXPECT_EQ(per_point.layer().num_blocks(), map.layer().num_blocks());
  EXPECT_THROW(map.integrate_points(points, std::vector<Vec3d>(3, Vec3d::Zero())), InputError);
  const std::vector<Vec3d> nan_origin = {Vec3d(std::nan(""), 0, 0)};
  EXPECT_THROW(map.integrate_points(points, nan_origin), InputError);
  // Absurdly far points only carve free space along their direction.
  const std::vector<Vec3d> far = {Vec3d(1e300, 0, 0), Vec3d(std::nan(""), 1, 1)};
  EXPECT_NO_THROW(map.integrate_points(far, origin));
}

bool same_voxels(const TsdfMap& a, const TsdfMap& b) {
  if (a.layer().num_blocks() != b.layer().num_blocks()) return false;
  for (const auto& [idx, block] : a.layer().blocks()) {
    const auto* other = b.layer().find_block(idx);
    if (!other) return false;
    for (int li = 0; li < kBlockVoxels; ++li) {
      const TsdfVoxel &x = block->at(li), &y = other->at(li);
      if (x.distance_m != y.distance_m || x.weight != y.weight ||
          x.direction_sum != y.direction_sum || x.best_cos_q != y.best_cos_q ||
          x.best_range_cm != y.best_range_cm) {
        return false;
      }
    }
  }
  return true;
}

TEST(Tsdf, SameResultWithOneAndTwoThreads) {
  const Vec3d c(0, 0, 0);
  const auto sphere = test::make_sphere(c, 2.0, 4);
  TsdfParams p = params(0.15);
  p.max_threads = 1;
  TsdfMap one(p);
  integrate_views(one, sphere, test::six_views(c, 6.0));
  p.max_threads = 2;
  TsdfMap two(p);
  integrate_views(two, sphere, test::six_views(c, 6.0));
  EXPECT_TRUE(same_voxels(one, two));
}

TEST(Tsdf, DepthNormalsOfATiltedWall) {
  const auto wall = test::make_wall(kWallX, 40.0);
  const sim::RayCaster caster(wall);
  const Vec3d target(kWallX, 0, 0);
  const Vec3d cam = target + 12.0 * Vec3d(-std::cos(deg2rad(60)), std::sin(deg2rad(60)), 0);
  const auto frame = sim::render(caster, sim::CameraIntrinsics{}, look_from(cam, target));
  const auto normals = estimate_depth_normals(frame);
  int n = 0;
  for (std::size_t i = 0; i < normals.size(); ++i) {
    if (normals[i].isZero()) continue;
    EXPECT_GT(normals[i].dot(Vec3f(-1, 0, 0)), std::cos(deg2rad(1.0)));
    ++n;
  }
  EXPECT_GT(n, 100000);
}

// A later frame whose depth lies beyond a surface the map holds (the depth completion of a close
// oblique photo overshooting an edge, or a ray grazing the ground) carves it towards free; the
// held obstacles put it back. Both maps see the same frames; only the second restores.
TEST(Tsdf, HeldSurfacesSurviveFramesThatOvershootThem) {
  const double v = 0.1;
  const std::vector<sim::CameraPose> frontal{look_from({0, 0, 0}, {1, 0, 0})};
  // Zero crossings on the wall (within half a voxel of it), and the nearest crossing to the
  // camera in front of it.
  auto on_wall = [&](const TsdfMap& map, double& nearest_x) {
    int n = 0;
    nearest_x = std::numeric_limits<double>::infinity();
    for_each_crossing(map, [&](const Vec3d& x, int axis) {
      if (axis != 0 || std::abs(x.y()) > 3.0 || std::abs(x.z()) > 3.0) return;
      nearest_x = std::min(nearest_x, x.x());
      if (std::abs(x.x() - kWallX) < 0.5 * v) ++n;
    });
    return n;
  };
  TsdfMap eroded(params(v)), kept(params(v));
  for (TsdfMap* m : {&eroded, &kept}) integrate_views(*m, test::make_wall(kWallX, 20.0), frontal);
  double nearest0 = 0.0;
  const int n0 = on_wall(kept, nearest0);
  ASSERT_GT(n0, 1500);
  const auto held = held_obstacles(kept, static_cast<float>(v));
  ASSERT_FALSE(held.empty());
  for (const auto& h : held) ASSERT_LT(h.distance_m, v);
  // Twice the depth of a wall 0.6 m farther back.
  for (int k = 0; k < 2; ++k)
    for (TsdfMap* m : {&eroded, &kept})
      integrate_views(*m, test::make_wall(kWallX + 0.6, 20.0), frontal);
  const RestoreStats st = restore_obstacles(kept, held);
  EXPECT_GT(st.flipped, 1000u);
  EXPECT_GE(st.lowered, st.flipped);

  double nearest_eroded = 0.0, nearest_kept = 0.0;
  const int n_eroded = on_wall(eroded, nearest_eroded);
  const int n_kept = on_wall(kept, nearest_kept);
  // Without the restore the wall is gone from where it stands: free space up to 0.2 m behind it.
  EXPECT_LT(n_eroded, n0 / 10);
  EXPECT_GT(nearest_eroded, kWallX + 0.2);
  // With it, the wall is where it was and nothing in front of it changed.
  EXPECT_GE(n_kept, n0);
  EXPECT_GT(nearest_kept, kWallX - 0.5 * v);
  EXPECT_EQ(restore_obstacles(kept, held).lowered, 0u);  // restoring again changes nothing
}

// A surface first seen within an update (a round's photos: the map held nothing there) and then
// overshot by later frames of the same update: held in batches of one frame it stays; integrated
// plainly, or with both kinds of frame in one batch, it is carved away.
TEST(Tsdf, SurfaceHoldKeepsWhatItsOwnEarlierBatchesSaw) {
  const double v = 0.1;
  const sim::RayCaster near_wall(test::make_wall(kWallX, 20.0));
  const sim::RayCaster far_wall(test::make_wall(kWallX + 0.6, 20.0));
  const sim::CameraIntrinsics k;
  const sim::CameraPose pose = look_from({0, 0, 0}, {1, 0, 0});
  const sim::DepthFrame first = sim::render(near_wall, k, pose);
  const sim::DepthFrame overshoot = sim::render(far_wall, k, pose);
  auto on_wall = [&](const TsdfMap& map) {
    int n = 0;
    for_each_crossing(map, [&](const Vec3d& x, int axis) {
      if (axis == 0 && std::abs(x.y()) < 3.0 && std::abs(x.z()) < 3.0 &&
          std::abs(x.x() - kWallX) < 0.5 * v)
        ++n;
    });
    return n;
  };
  TsdfMap plain(params(v)), batched(params(v)), one_batch(params(v));
  SurfaceHold hold_each(batched, 1), hold_all(one_batch, 3);
  plain.integrate(first);
  hold_each.integrate(first);
  hold_all.integrate(first);
  const int n0 = on_wall(batched);
  ASSERT_GT(n0, 1500);
  for (int i = 0; i < 2; ++i) {
    plain.integrate(overshoot);
    hold_each.integrate(overshoot);
    hold_all.integrate(overshoot);
  }
  hold_each.finish();
  hold_all.finish();
  EXPECT_GE(on_wall(batched), n0);
  EXPECT_GT(hold_each.flipped(), 1000u);
  EXPECT_LT(on_wall(plain), n0 / 10);
  EXPECT_LT(on_wall(one_batch), n0 / 10) << "nothing was held before its only batch";
  EXPECT_EQ(hold_all.flipped(), 0u);
  // Without a batch size it is plain integration.
  TsdfMap unheld(params(v));
  SurfaceHold none(unheld, 0);
  none.integrate(first);
  for (int i = 0; i < 2; ++i) none.integrate(overshoot);
  none.finish();
  EXPECT_EQ(none.flipped(), 0u);
  EXPECT_EQ(on_wall(unheld), on_wall(plain));
}

/// A level square at height z over x in [x0, x1], y in ±half, facing up.
scene::TriangleMesh level_square(double z, double x0, double x1, double half) {
  scene::TriangleMesh m;
  m.vertices = {Vec3f(x0, -half, z), Vec3f(x1, -half, z), Vec3f(x1, half, z), Vec3f(x0, half, z)};
  m.triangles = {Vec3i(0, 1, 2), Vec3i(0, 2, 3)};
  m.compute_face_normals();
  return m;
}

TEST(Tsdf, FreeSpaceBeneathAHeldSurfaceNeedsAFloor) {
  // A roof at 5 m over x in [−10, 10]; a floor at 0 m under its left half only: under the right
  // half the space has no floor, as inside a terrain's open shell.
  const double v = 0.2;
  scene::TriangleMesh world = level_square(5.0, -10.0, 10.0, 10.0);
  const scene::TriangleMesh floor = level_square(0.0, -10.0, 0.0, 10.0);
  const auto base = static_cast<int>(world.vertices.size());
  world.vertices.insert(world.vertices.end(), floor.vertices.begin(), floor.vertices.end());
  for (const Vec3i& t : floor.triangles) world.triangles.push_back(t + Vec3i::Constant(base));
  world.compute_face_normals();
  TsdfMap map(params(v));
  integrate_views(map, world, {look_from({0, 0, 25}, {0.01, 0, 0})});  // the recon, from above
  const auto held = held_obstacles(map, static_cast<float>(v));
  ASSERT_FALSE(held.empty());
  // Photos under the roof: on the left looking down at the floor, on the right looking up at the
  // roof's underside.
  integrate_views(map, world,
                  {look_from({-5, 0, 2.5}, {-5.01, 0, 0}), look_from({5, 0, 2.5}, {5.01, 0, 5})});
  restore_obstacles(map, held);
  auto free_under_roof = [&](double x0, double x1) {
    int n = 0;
    for (const auto& [b, block] : map.layer().blocks()) {
      for (int li = 0; li < kBlockVoxels; ++li) {
        const TsdfVoxel& vox = block->at(li);
        const Vec3d c = map.layer().voxel_center(TsdfLayer::global_voxel(b, li));
        if (vox.observed() && vox.distance_m > v && c.x() > x0 && c.x() < x1 && c.z() > 0.5 &&
            c.z() < 4.5)
          ++n;
      }
    }
    return n;
  };
  const int left0 = free_under_roof(-10, -1), right0 = free_under_roof(1, 10);
  ASSERT_GT(left0, 500);
  ASSERT_GT(right0, 500);
  const std::size_t reset = unobserve_floorless_free(map, held);
  EXPECT_GE(reset, static_cast<std::size_t>(right0));
  EXPECT_EQ(free_under_roof(1, 10), 0) << "no floor under the right half";
  EXPECT_GT(free_under_roof(-10, -1), 0.9 * left0) << "the floor under the left half";
  EXPECT_EQ(unobserve_floorless_free(map, held), 0u);  // once is enough
}

TEST(Tsdf, RejectsBadParameters) {
  TsdfParams p;
  p.voxel_size_m = 0.0;
  EXPECT_THROW(TsdfMap{p}, InputError);
  p.voxel_size_m = 0.2;
  p.truncation_voxels = 0.5;
  EXPECT_THROW(TsdfMap{p}, InputError);
}

}  // namespace
}  // namespace sweepmap::map
