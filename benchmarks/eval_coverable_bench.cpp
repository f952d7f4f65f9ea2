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
// turns). Three figures per radius:
// - "anywhere": such a position exists at all. Space enclosed by one-sided meshes (the void under
//   raised terrain, between overlapping rock shells) counts, so this overestimates.
// - "reachable": the position can also be reached from the open air above the scene while keeping
//   the radius: outside the mesh's box around it, or in a cell of a grid over the box (cell c =
//   radius / 4, coarser when the grid would pass 80 M cells) that a 6-connected flood fill reaches
//   from the grid's top through cells whose centre is at least radius − c·√3/2 from the mesh. The
//   slack keeps passages narrower than a cell open, and positions beside the box count, so this
//   too can only overestimate what a plan can do; it no longer counts the void under one-sided
//   terrain or inside overlapping rock shells, which no drone can enter from the air.
// - "from open sky": the reachable position also has nothing above it (a ray straight up hits
//   nothing). Positions under a canopy, an eave, a bridge or a rock shelf do not count: this is
//   what a plan can do without flying under cover, which the nadir prior leaves unknown.
// Checked on bunker K = 4: 9 of the 199 193 samples our plan covers are not found coverable
// (the directions are a grid), against 211 047 observable.
#include <sweepmap/eval/surface_samples.hpp>
#include <sweepmap/scene/load.hpp>
#include <sweepmap/sim/raycaster.hpp>

#include <tbb/blocked_range3d.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <deque>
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

/// The cells of a grid around the mesh that a drone keeping `radius` from it can reach from the
/// open air (see the file's header).
class Reachable {
 public:
  Reachable(const sim::RayCaster& world, const scene::TriangleMesh& mesh, double radius) {
    Vec3d lo = Vec3d::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
    for (const auto& v : mesh.vertices) {
      lo = lo.cwiseMin(v.cast<double>());
      hi = hi.cwiseMax(v.cast<double>());
    }
    cell_ = 0.25 * radius;
    auto dims = [&] {
      const Vec3d span = hi - lo;
      // The mesh's box from the floor up, and two cells above the radius over the top.
      return Eigen::Vector3i(static_cast<int>(std::ceil(span.x() / cell_)),
                             static_cast<int>(std::ceil(span.y() / cell_)),
                             static_cast<int>(std::ceil(span.z() / cell_)) + 2);
    };
    while (static_cast<double>(dims().cast<double>().prod()) > 8e7) cell_ *= 1.25;
    n_ = dims();
    origin_ = Vec3d(lo.x(), lo.y(), lo.z() + radius);
    const std::size_t total = static_cast<std::size_t>(n_.x()) * n_.y() * n_.z();
    std::vector<std::uint8_t> free(total, 0);
    const float need = static_cast<float>(radius - cell_ * std::sqrt(3.0) / 2.0);
    tbb::parallel_for(tbb::blocked_range3d<int>(0, n_.z(), 0, n_.y(), 0, n_.x()),
                      [&](const auto& r) {
                        for (int k = r.pages().begin(); k < r.pages().end(); ++k)
                          for (int j = r.rows().begin(); j < r.rows().end(); ++j)
                            for (int i = r.cols().begin(); i < r.cols().end(); ++i) {
                              const Vec3d c = centre(i, j, k);
                              free[index(i, j, k)] =
                                  world.closest_point(c.cast<float>(), need).distance_m >= need;
                            }
                      });
    reached_.assign(total, 0);
    std::deque<std::size_t> queue;
    auto seed = [&](int i, int j, int k) {
      const std::size_t id = index(i, j, k);
      if (free[id] && !reached_[id]) {
        reached_[id] = 1;
        queue.push_back(id);
      }
    };
    for (int j = 0; j < n_.y(); ++j)
      for (int i = 0; i < n_.x(); ++i) seed(i, j, n_.z() - 1);
    const std::size_t sx = 1, sy = static_cast<std::size_t>(n_.x()),
                      sz = static_cast<std::size_t>(n_.x()) * n_.y();
    while (!queue.empty()) {
      const std::size_t id = queue.front();
      queue.pop_front();
      const int i = static_cast<int>(id % sy), j = static_cast<int>((id / sy) % n_.y()),
                k = static_cast<int>(id / sz);
      auto visit = [&](bool inside, std::size_t next) {
        if (inside && free[next] && !reached_[next]) {
          reached_[next] = 1;
          queue.push_back(next);
        }
      };
      visit(i > 0, id - sx);
      visit(i + 1 < n_.x(), id + sx);
      visit(j > 0, id - sy);
      visit(j + 1 < n_.y(), id + sy);
      visit(k > 0, id - sz);
      visit(k + 1 < n_.z(), id + sz);
    }
    for (const auto r : reached_) count_ += r;
  }

  /// Whether `p` lies in a reached cell. Outside the mesh's box around it or over the top counts as
  /// open air; so the fill starts from the top alone, and the void under one-sided terrain cut off
  /// at the box's sides is not entered from the side.
  bool operator()(const Vec3d& p) const {
    const Vec3d g = (p - origin_) / cell_;
    const int i = static_cast<int>(std::floor(g.x())), j = static_cast<int>(std::floor(g.y())),
              k = static_cast<int>(std::floor(g.z()));
    if (k < 0) return false;
    if (i < 0 || j < 0 || i >= n_.x() || j >= n_.y() || k >= n_.z()) return true;
    return reached_[index(i, j, k)] != 0;
  }

  double cell_m() const { return cell_; }
  std::size_t cells() const { return reached_.size(); }
  std::size_t reached() const { return count_; }

 private:
  std::size_t index(int i, int j, int k) const {
    return (static_cast<std::size_t>(k) * n_.y() + j) * n_.x() + i;
  }
  Vec3d centre(int i, int j, int k) const {
    return origin_ + cell_ * Vec3d(i + 0.5, j + 0.5, k + 0.5);
  }

  double cell_ = 0.0;
  Eigen::Vector3i n_ = Eigen::Vector3i::Zero();
  Vec3d origin_ = Vec3d::Zero();
  std::vector<std::uint8_t> reached_;
  std::size_t count_ = 0;
};

/// What `coverable` found for one sample, in increasing order.
enum class Coverable : std::uint8_t { No, Anywhere, Reachable, OpenSky };

Coverable coverable(const sim::RayCaster& world, const eval::SurfaceSample& s,
                    const std::vector<Vec3d>& cone, double radius, double range, double floor_z,
                    const Reachable& reachable) {
  const Vec3d x = s.position.cast<double>();
  Coverable best = Coverable::No;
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
        if (world.closest_point(q.cast<float>(), float(radius)).distance_m < radius) continue;
        if (!reachable(q)) {
          best = std::max(best, Coverable::Anywhere);
          continue;
        }
        if (!world.occluded(q.cast<float>(), Vec3f::UnitZ(), 0.f,
                            std::numeric_limits<float>::infinity()))
          return Coverable::OpenSky;
        best = Coverable::Reachable;
      }
    }
  }
  return best;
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
      const Reachable reachable(world, loaded.mesh, r);
      std::atomic<std::size_t> anywhere{0}, reached{0}, open{0};
      tbb::parallel_for(std::size_t{0}, n, [&](std::size_t i) {
        const Coverable c = coverable(world, samples[i], cone, r, 22.4, zmin + r, reachable);
        if (c >= Coverable::Anywhere) ++anywhere;
        if (c >= Coverable::Reachable) ++reached;
        if (c == Coverable::OpenSky) ++open;
      });
      const double pct = 100.0 / static_cast<double>(n);
      std::printf(
          "%s: radius %.2f m: coverable %.2f %% anywhere, %.2f %% from reachable air, %.2f %% "
          "from open sky, of %zu tested (of %zu observable); grid %.3f m, %zu of %zu cells "
          "reached\n",
          scene_path.c_str(), r, pct * static_cast<double>(anywhere),
          pct * static_cast<double>(reached), pct * static_cast<double>(open), n, samples.size(),
          reachable.cell_m(), reachable.reached(), reachable.cells());
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "eval_coverable_bench: %s\n", e.what());
    return 1;
  }
  return 0;
}
