// How much of a scene any safe plan could cover: an estimate of the coverage ceiling that the
// scoring rules (DESIGN §4) and a safety radius leave, to read a plan's coverage against.
//
//   build/bin/eval_coverable_bench SCENE [RADIUS_M ...] [--voxel V] [--samples N]
//
// The observable samples are drawn as `sweepmap plan` draws them (density 4 / v², seed 1, seen from
// open sky within R: eval/surface_samples.hpp); N of them (default 40 000, chosen at random with a
// fixed seed) are tested. A sample counts as coverable when a camera position exists that would see
// it well and keeps the radius from the mesh: along one of 289 directions inside the 45° incidence
// cone (either side of the surface), unoccluded from the sample, within R = 22.4 m, every 0.1 m, a
// point whose closest mesh point (Embree) is at least the radius away and that lies at least the
// radius above the scene's lowest vertex. The camera's aim and image bounds are free (the gimbal
// turns), and whether the position can be reached is not checked: space enclosed by one-sided
// meshes (the void under raised terrain) counts, so the figure can only overestimate what a plan
// can do. Checked on bunker K = 4: 9 of the 199 193 samples our plan covers are not found coverable
// (the directions are a grid), against 211 047 observable.
#include <sweepmap/eval/surface_samples.hpp>
#include <sweepmap/scene/load.hpp>
#include <sweepmap/sim/raycaster.hpp>

#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <limits>
#include <random>
#include <string>
#include <vector>

namespace {

using namespace sweepmap;

/// Unit directions in the cone of half angle `theta` around +z: the axis and 8 rings.
std::vector<Vec3d> cone_directions(double theta) {
  std::vector<Vec3d> out{Vec3d::UnitZ()};
  constexpr int kRings = 8;
  for (int ring = 1; ring <= kRings; ++ring) {
    const double a = theta * ring / kRings * 0.999;
    const int k = 8 * ring;
    for (int i = 0; i < k; ++i) {
      const double phi = 2.0 * M_PI * (i + 0.5 * ring) / k;
      out.emplace_back(std::sin(a) * std::cos(phi), std::sin(a) * std::sin(phi), std::cos(a));
    }
  }
  return out;
}

bool coverable(const sim::RayCaster& world, const eval::SurfaceSample& s,
               const std::vector<Vec3d>& cone, double radius, double range, double floor_z) {
  const Vec3d x = s.position.cast<double>();
  for (const int side : {1, -1}) {
    const Vec3d n = side * s.normal.cast<double>().normalized();
    const Vec3d t1 =
        (std::abs(n.z()) < 0.9 ? n.cross(Vec3d::UnitZ()) : n.cross(Vec3d::UnitX())).normalized();
    const Vec3d t2 = n.cross(t1);
    for (const Vec3d& c : cone) {
      const Vec3d u = c.x() * t1 + c.y() * t2 + c.z() * n;
      const auto hit =
          world.intersect((x + 1e-3 * u).cast<float>(), u.cast<float>(), 0.f, float(range));
      const double free = hit.hit() ? static_cast<double>(hit.distance_m) : range;
      for (double d = radius; d <= free - radius + 1e-9; d += 0.1) {
        const Vec3d q = x + d * u;
        if (q.z() < floor_z) continue;
        if (world.closest_point(q.cast<float>(), float(radius)).distance_m >= radius) return true;
      }
    }
  }
  return false;
}

}  // namespace

int main(int argc, char** argv) {
  std::string scene_path;
  std::vector<double> radii;
  double voxel = 0.2;
  std::size_t wanted = 40000;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--voxel" && i + 1 < argc) {
      voxel = std::atof(argv[++i]);
    } else if (a == "--samples" && i + 1 < argc) {
      wanted = static_cast<std::size_t>(std::max(0L, std::atol(argv[++i])));
    } else if (scene_path.empty()) {
      scene_path = a;
    } else {
      radii.push_back(std::atof(a.c_str()));
    }
  }
  if (scene_path.empty() || !(voxel > 0.0) || wanted == 0) {
    std::fprintf(stderr,
                 "usage: eval_coverable_bench SCENE [RADIUS_M ...] [--voxel V] "
                 "[--samples N]\n");
    return 2;
  }
  if (radii.empty()) radii = {1.5};
  for (const double r : radii)
    if (!(r > 0.0)) {
      std::fprintf(stderr, "eval_coverable_bench: radii must be positive metres\n");
      return 2;
    }
  try {
    const auto loaded = scene::load_scene(scene_path);
    const sim::RayCaster world(loaded.mesh);
    eval::SamplingParams sp;
    sp.density_per_m2 = 4.0 / (voxel * voxel);
    sp.seed = 1;
    eval::ObservabilityParams op;
    op.open_sky_range_m = 22.4;
    auto samples = eval::observable_samples(world, eval::sample_surface(loaded.mesh, sp), op);
    std::mt19937 rng(1);
    std::shuffle(samples.begin(), samples.end(), rng);
    const std::size_t n = std::min(samples.size(), wanted);
    double zmin = std::numeric_limits<double>::infinity();
    for (const auto& v : loaded.mesh.vertices) zmin = std::min(zmin, static_cast<double>(v.z()));
    const auto cone = cone_directions(M_PI / 4.0);
    for (const double r : radii) {
      std::atomic<std::size_t> ok{0};
      tbb::parallel_for(std::size_t{0}, n, [&](std::size_t i) {
        if (coverable(world, samples[i], cone, r, 22.4, zmin + r)) ++ok;
      });
      std::printf("%s: radius %.2f m: %.2f %% of %zu tested (of %zu observable) coverable\n",
                  scene_path.c_str(), r, 100.0 * static_cast<double>(ok) / static_cast<double>(n),
                  n, samples.size());
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "eval_coverable_bench: %s\n", e.what());
    return 1;
  }
  return 0;
}
