// Perception-aware DBSCAN side by side with PCL's pcl::RegionGrowing (normals-based region
// growing) on the same targets M_t: the analysed recon prior of a generated box city, scored
// against facade labels from the generator (each vertical face of each building is one label).
// Target (issue 5): our purity at least PCL's, and ≥ 2× faster.
//
//   build/bin/cluster_pcl_bench --benchmark_min_time=0.3
// Environment: SWEEPMAP_BENCH_CITY=rows (default 4: a 4 × 4 city, 0.25 m voxels).
//
// Both methods get the same positions and the same (analysis) normals. RegionGrowing runs with
// its usual settings (30 nearest neighbours, curvature test off: our normals carry no
// curvature) at several smoothness angles; its kd-tree is built inside the timed region, as our
// neighbour index is. Ours runs with TBB on all cores and also pinned to one thread (PCL's
// RegionGrowing is single-threaded). The summary after the benchmark table gives purity, time and
// the ratio.
#include "bench_common.hpp"

#include <sweepmap/analysis/analysis.hpp>
#include <sweepmap/cluster/dbscan.hpp>
#include <sweepmap/map/esdf.hpp>
#include <sweepmap/recon/run.hpp>
#include <sweepmap/scene/procedural.hpp>
#include <sweepmap/sim/raycaster.hpp>

#include <benchmark/benchmark.h>
#include <pcl/point_types.h>
#include <pcl/search/kdtree.h>
#include <pcl/segmentation/region_growing.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <string>
#include <vector>

using namespace sweepmap;

namespace {

/// Facade labels of the box city from the generator's boxes: the main box of every building
/// (the one covering the whole lot) contributes its four vertical faces; a target gets the label
/// of the nearest such face when it lies within 2.5 m of it, away from the ground (0.8 m), the
/// roof edge (0.6 m), the face's vertical edges (0.5 m), the arcade's floor and within 1 m of no
/// other box (pillars, recessed ground floors, cantilevered slabs: not planar facades).
class CityFacades {
 public:
  CityFacades(const scene::CityParams& p, const Vec3d& origin_m)
      : boxes_(scene::box_city_boxes(p)), origin_(origin_m) {
    for (std::size_t i = 0; i < boxes_.size(); ++i) {
      const Vec3d e = boxes_[i].max - boxes_[i].min;
      main_.push_back(e.x() > p.lot_m - 0.1 && e.y() > p.lot_m - 0.1);
    }
  }
  /// Label of a point in the mesh's local frame (−1: none).
  int label(const Vec3d& local) const {
    const Vec3d q = local + origin_;
    double best = 2.5;
    int label = -1;
    double other = 1e9;  // distance to the nearest non-main box
    for (std::size_t i = 0; i < boxes_.size(); ++i) {
      const Aabb& b = boxes_[i];
      if (!main_[i]) {
        other = std::min(other, box_distance(b, q));
        continue;
      }
      for (int side = 0; side < 4; ++side) {
        const int axis = side / 2;
        Vec3d lo = b.min, hi = b.max;
        lo[axis] = hi[axis] = side % 2 ? b.max[axis] : b.min[axis];
        const Vec3d c = q.cwiseMax(lo).cwiseMin(hi);
        const double d = (q - c).norm();
        if (d < best) {
          best = d;
          const int along = 1 - axis;
          const bool inside = q[along] > b.min[along] + 0.5 && q[along] < b.max[along] - 0.5 &&
                              q.z() > std::max(0.8, b.min.z() + 0.8) && q.z() < b.max.z() - 0.6;
          label = inside ? static_cast<int>(4 * i + side) : -1;
        }
      }
    }
    return other < 1.0 ? -1 : label;
  }

 private:
  static double box_distance(const Aabb& b, const Vec3d& q) {
    return (q - q.cwiseMax(b.min).cwiseMin(b.max)).norm();
  }
  std::vector<Aabb> boxes_;
  std::vector<bool> main_;
  Vec3d origin_;
};

struct Fixture {
  analysis::Targets targets;
  std::vector<int> truth;
  std::size_t labelled = 0;
  int rows = 4;
  Fixture() {
    if (const char* e = std::getenv("SWEEPMAP_BENCH_CITY")) rows = std::max(1, std::atoi(e));
    scene::CityParams cp;
    cp.rows = cp.cols = rows;
    cp.seed = 3;
    scene::TriangleMesh mesh = scene::make_box_city(cp);
    const sim::RayCaster world(mesh);
    Aabb box;
    for (const auto& v : mesh.vertices) box.extend(v.cast<double>());
    recon::ReconRunParams p;
    p.tsdf.voxel_size_m = 0.25;
    const recon::ReconRun run = recon::run_recon(world, recon::area_from_bounds(box, 0.0), 2, p);
    const map::Esdf esdf(run.map);
    analysis::AnalysisParams ap;
    ap.range_m = run.plan.range_m;
    ap.region.extend(box.min + Vec3d(5, 5, -10));
    ap.region.extend(box.max - Vec3d(5, 5, -10));
    targets = analysis::targets_of(analysis::analyse(run.map, esdf, ap));
    const CityFacades facades(cp, mesh.origin_m);
    truth.resize(targets.size());
    for (std::size_t i = 0; i < targets.size(); ++i) {
      truth[i] = facades.label(targets.positions[i]);
      labelled += truth[i] >= 0;
    }
  }
};

const Fixture& fixture() {
  static const Fixture f;
  return f;
}

/// Scores of a segmentation (clusters as member lists) against the facade labels.
struct Score {
  double purity = 0.0;    ///< majority label share per cluster, over labelled members
  double complete = 0.0;  ///< share of labelled targets in the largest cluster of their facade
  std::size_t clusters = 0, spanning = 0;  ///< clusters with ≥ 10 % of a second facade
  double seconds = 0.0, cpu_seconds = 0.0;
};

Score score(const std::vector<std::vector<std::uint32_t>>& clusters,
            const std::vector<int>& truth) {
  Score s;
  s.clusters = clusters.size();
  std::size_t agree = 0, total = 0;
  std::map<int, std::map<std::size_t, std::size_t>> by_facade;
  for (std::size_t k = 0; k < clusters.size(); ++k) {
    std::map<int, std::size_t> count;
    std::size_t n = 0;
    for (const auto m : clusters[k]) {
      if (truth[m] < 0) continue;
      ++count[truth[m]];
      ++by_facade[truth[m]][k];
      ++n;
    }
    std::vector<std::size_t> c;
    for (const auto& [l, v] : count) c.push_back(v);
    std::sort(c.rbegin(), c.rend());
    if (!c.empty()) agree += c[0];
    if (c.size() > 1 && c[1] * 10 >= n) ++s.spanning;
    total += n;
  }
  s.purity = total ? static_cast<double>(agree) / static_cast<double>(total) : 0.0;
  std::size_t in_best = 0, labelled = 0;
  for (const int t : truth) labelled += t >= 0;
  for (const auto& [f, per] : by_facade) {
    std::size_t b = 0;
    for (const auto& [k, v] : per) b = std::max(b, v);
    in_best += b;
  }
  s.complete = labelled ? static_cast<double>(in_best) / static_cast<double>(labelled) : 0.0;
  return s;
}

std::map<std::string, Score> g_results;

void record(benchmark::State& state, const std::string& name, Score s, double seconds, double cpu,
            std::size_t runs) {
  s.seconds = seconds / static_cast<double>(runs);
  s.cpu_seconds = cpu / static_cast<double>(runs);
  g_results[name] = s;
  state.counters["purity"] = s.purity;
  state.counters["complete"] = s.complete;
  state.counters["clusters"] = static_cast<double>(s.clusters);
  state.counters["spanning"] = static_cast<double>(s.spanning);
  state.counters["targets"] = static_cast<double>(fixture().targets.size());
  state.SetLabel(name);
}

void BM_PerceptionDbscan(benchmark::State& state) {
  const Fixture& f = fixture();
  const int threads = static_cast<int>(state.range(0));
  std::unique_ptr<tbb::global_control> limit;
  if (threads > 0)
    limit = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism,
                                                  threads);
  cluster::Clustering c;
  double wall = 0.0, cpu = 0.0;
  std::size_t runs = 0;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    const double c0 = bench::cpu_now();
    c = cluster::perception_dbscan(f.targets.positions, f.targets.normals, f.targets.voxel_size_m);
    cpu += bench::cpu_now() - c0;
    wall += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    ++runs;
    benchmark::DoNotOptimize(c.clusters.size());
  }
  std::vector<std::vector<std::uint32_t>> members;
  for (const auto& cl : c.clusters) members.push_back(cl.members);
  record(state, threads > 0 ? "ours, 1 thread" : "ours, all cores", score(members, f.truth), wall,
         cpu, runs);
}

void BM_PclRegionGrowing(benchmark::State& state) {
  const Fixture& f = fixture();
  const double angle_deg = static_cast<double>(state.range(0));
  auto cloud = std::make_shared<pcl::PointCloud<pcl::PointXYZ>>();
  auto normals = std::make_shared<pcl::PointCloud<pcl::Normal>>();
  for (std::size_t i = 0; i < f.targets.size(); ++i) {
    const Vec3d& p = f.targets.positions[i];
    const Vec3f& n = f.targets.normals[i];
    cloud->push_back(pcl::PointXYZ(static_cast<float>(p.x()), static_cast<float>(p.y()),
                                   static_cast<float>(p.z())));
    normals->push_back(pcl::Normal(n.x(), n.y(), n.z()));
  }
  std::vector<pcl::PointIndices> out;
  double wall = 0.0, cpu = 0.0;
  std::size_t runs = 0;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    const double c0 = bench::cpu_now();
    auto tree = std::make_shared<pcl::search::KdTree<pcl::PointXYZ>>();
    pcl::RegionGrowing<pcl::PointXYZ, pcl::Normal> rg;
    rg.setMinClusterSize(40);  // our min_cluster_size
    rg.setMaxClusterSize(std::numeric_limits<pcl::uindex_t>::max());
    rg.setSearchMethod(tree);
    rg.setNumberOfNeighbours(30);
    rg.setInputCloud(cloud);
    rg.setInputNormals(normals);
    rg.setSmoothnessThreshold(static_cast<float>(deg2rad(angle_deg)));
    rg.setCurvatureTestFlag(false);
    rg.setResidualTestFlag(false);
    out.clear();
    rg.extract(out);
    cpu += bench::cpu_now() - c0;
    wall += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    ++runs;
    benchmark::DoNotOptimize(out.size());
  }
  std::vector<std::vector<std::uint32_t>> members;
  for (const auto& pi : out) {
    members.emplace_back();
    for (const auto j : pi.indices) members.back().push_back(static_cast<std::uint32_t>(j));
  }
  record(state, "PCL RegionGrowing " + std::to_string(state.range(0)) + " deg",
         score(members, f.truth), wall, cpu, runs);
}

}  // namespace

BENCHMARK(BM_PerceptionDbscan)
    ->Arg(0)
    ->Arg(1)
    ->ArgName("one_thread")
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_PclRegionGrowing)
    ->Arg(5)
    ->Arg(10)
    ->Arg(15)
    ->Arg(20)
    ->Arg(30)
    ->ArgName("angle_deg")
    ->Unit(benchmark::kMillisecond);

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  if (g_results.empty()) return 0;
  const Fixture& f = fixture();
  std::printf("\n%d x %d box city, 0.25 m: %zu targets, %zu with a facade label\n", f.rows, f.rows,
              f.targets.size(), f.labelled);
  std::printf("%-26s %8s %9s %9s %9s %10s %10s\n", "method", "purity", "complete", "clusters",
              "spanning", "wall_ms", "cpu_ms");
  for (const auto& [name, s] : g_results)
    std::printf("%-26s %8.4f %9.4f %9zu %9zu %10.2f %10.2f\n", name.c_str(), s.purity, s.complete,
                s.clusters, s.spanning, 1e3 * s.seconds, 1e3 * s.cpu_seconds);
  // The ratio against PCL's best-purity setting (and its fastest), ours pinned to one thread
  // and on all cores.
  const Score* pcl_best = nullptr;
  std::string pcl_name;
  for (const auto& [name, s] : g_results)
    if (name.rfind("PCL", 0) == 0 && (!pcl_best || s.purity > pcl_best->purity)) {
      pcl_best = &s;
      pcl_name = name;
    }
  for (const char* ours : {"ours, 1 thread", "ours, all cores"}) {
    const auto it = g_results.find(ours);
    if (!pcl_best || it == g_results.end()) continue;
    std::printf(
        "%s vs %s (PCL's best purity): purity %.4f vs %.4f, %.2fx faster (wall), %.2fx "
        "(CPU)\n",
        ours, pcl_name.c_str(), it->second.purity, pcl_best->purity,
        pcl_best->seconds / it->second.seconds, pcl_best->cpu_seconds / it->second.cpu_seconds);
  }
  return 0;
}
