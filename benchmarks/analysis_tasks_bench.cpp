// Analysis + perception-aware DBSCAN + sweeps on recon priors (the simulated nadir recon with
// sparse + completed depth): the bundled Bunker (0.2 m, the thesis's Bunker voxel), the bundled
// city (0.5 m) and a generated 400 m × 400 m box city at 0.7 m (Zurich-sized).
// Reference (thesis Table II): Bunker analysis 2.22 s, clustering 1.83 s; Zurich 6.96 s, 7.12 s.
// Targets (issue 5): Zurich-sized ≤ 1.4 s in all, Bunker-sized ≤ 0.2 s, on 2 cores.
//
//   build/bin/analysis_tasks_bench --benchmark_min_time=0.5
// Maps are flown once per scene (not timed; the 400 m city takes about a minute).
#include <sweepmap/analysis/analysis.hpp>
#include <sweepmap/cluster/dbscan.hpp>
#include <sweepmap/map/esdf.hpp>
#include <sweepmap/recon/run.hpp>
#include <sweepmap/scene/load.hpp>
#include <sweepmap/scene/procedural.hpp>
#include <sweepmap/sim/raycaster.hpp>
#include <sweepmap/sweep/sweep.hpp>

#include <benchmark/benchmark.h>

#include <ctime>
#include <map>
#include <memory>
#include <string>

using namespace sweepmap;

namespace {

struct Prior {
  std::unique_ptr<map::TsdfMap> tsdf;
  std::unique_ptr<map::Esdf> esdf;
  analysis::Targets targets;
  double range_m = 22.4;
};

Prior fly(const scene::TriangleMesh& mesh, double voxel_m, int drones) {
  const sim::RayCaster world(mesh);
  Aabb box;
  for (const auto& v : mesh.vertices) box.extend(v.cast<double>());
  const recon::Area area = recon::area_from_bounds(box, box.min.z());
  recon::ReconRunParams p;
  p.tsdf.voxel_size_m = voxel_m;
  recon::ReconRun run = recon::run_recon(world, area, drones, p);
  Prior prior;
  prior.range_m = run.plan.range_m;
  prior.tsdf = std::make_unique<map::TsdfMap>(std::move(run.map));
  prior.esdf = std::make_unique<map::Esdf>(*prior.tsdf);
  analysis::AnalysisParams ap;
  ap.range_m = prior.range_m;
  // Leave the outer 5 m (the scene's edge) out, as an operator's area of interest would.
  ap.region.extend(box.min + Vec3d(5, 5, -10));
  ap.region.extend(box.max - Vec3d(5, 5, -10));
  prior.targets = analysis::targets_of(analysis::analyse(*prior.tsdf, *prior.esdf, ap));
  return prior;
}

const Prior& prior(const std::string& name) {
  static std::map<std::string, Prior> cache;
  auto it = cache.find(name);
  if (it != cache.end()) return it->second;
  if (name == "bunker") {
    const auto s = scene::load_scene(std::string(SWEEPMAP_DATA_DIR) + "/scenes/bunker.obj");
    it = cache.emplace(name, fly(s.mesh, 0.2, 2)).first;
  } else if (name == "city") {
    const auto s = scene::load_scene(std::string(SWEEPMAP_DATA_DIR) + "/scenes/city.obj");
    it = cache.emplace(name, fly(s.mesh, 0.5, 2)).first;
  } else {
    scene::CityParams cp;
    cp.rows = cp.cols = 15;  // 15 × 26 m − 10 m + 2 × 15 m margin ≈ 400 m
    cp.seed = 7;
    it = cache.emplace(name, fly(scene::make_box_city(cp), 0.7, 4)).first;
  }
  return it->second;
}

const char* kScenes[] = {"bunker", "city", "city400"};

/// CPU seconds of the whole process (all threads): on a loaded machine the wall time says little,
/// and Google Benchmark's CPU column counts the main thread only.
double process_cpu_s() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

void BM_Analysis(benchmark::State& state) {
  const Prior& p = prior(kScenes[state.range(0)]);
  analysis::AnalysisParams ap;
  ap.range_m = p.range_m;
  ap.rule = state.range(1) ? analysis::PoorRule::MeanDirection : analysis::PoorRule::BestView;
  std::size_t targets = 0;
  double cpu = 0.0;
  for (auto _ : state) {
    const double c0 = process_cpu_s();
    const auto a = analysis::analyse(*p.tsdf, *p.esdf, ap);
    cpu += process_cpu_s() - c0;
    targets = a.targets();
    benchmark::DoNotOptimize(targets);
  }
  state.counters["process_cpu_s"] = cpu / static_cast<double>(state.iterations());
  state.SetLabel(std::string(kScenes[state.range(0)]) +
                 (state.range(1) ? " mean-direction" : " best-view"));
  state.counters["targets"] = static_cast<double>(targets);
  state.counters["voxel_m"] = p.tsdf->voxel_size();
}

void BM_Esdf(benchmark::State& state) {
  const Prior& p = prior(kScenes[state.range(0)]);
  for (auto _ : state) {
    const map::Esdf e(*p.tsdf);
    benchmark::DoNotOptimize(e.stats().sites);
  }
  state.SetLabel(kScenes[state.range(0)]);
}

void BM_Clustering(benchmark::State& state) {
  const Prior& p = prior(kScenes[state.range(0)]);
  cluster::DbscanParams cp;
  const cluster::NeighbourIndex indexes[] = {cluster::NeighbourIndex::VoxelLattice,
                                             cluster::NeighbourIndex::VoxelGrid,
                                             cluster::NeighbourIndex::PclKdTree};
  const char* names[] = {" voxel-lattice", " voxel-grid", " pcl-kdtree"};
  cp.index = indexes[state.range(1)];
  std::size_t clusters = 0;
  double cpu = 0.0;
  for (auto _ : state) {
    const double c0 = process_cpu_s();
    const auto c = cluster::perception_dbscan(p.targets.positions, p.targets.normals,
                                              p.targets.voxel_size_m, cp);
    cpu += process_cpu_s() - c0;
    clusters = c.clusters.size();
    benchmark::DoNotOptimize(clusters);
  }
  state.counters["process_cpu_s"] = cpu / static_cast<double>(state.iterations());
  state.SetLabel(std::string(kScenes[state.range(0)]) + names[state.range(1)]);
  state.counters["targets"] = static_cast<double>(p.targets.size());
  state.counters["clusters"] = static_cast<double>(clusters);
}

void BM_Sweeps(benchmark::State& state) {
  const Prior& p = prior(kScenes[state.range(0)]);
  const auto c =
      cluster::perception_dbscan(p.targets.positions, p.targets.normals, p.targets.voxel_size_m);
  std::size_t sweeps = 0;
  double in_view = 0.0, cpu = 0.0;
  for (auto _ : state) {
    const double c0 = process_cpu_s();
    const auto s = sweep::make_sweeps(c, p.targets.positions, p.targets.normals,
                                      p.targets.voxel_size_m, *p.esdf);
    cpu += process_cpu_s() - c0;
    sweeps = s.sweeps.size();
    in_view = s.targets_in_view;
    benchmark::DoNotOptimize(sweeps);
  }
  state.SetLabel(kScenes[state.range(0)]);
  state.counters["sweeps"] = static_cast<double>(sweeps);
  state.counters["process_cpu_s"] = cpu / static_cast<double>(state.iterations());
  state.counters["targets_in_view"] = in_view;
}

}  // namespace

BENCHMARK(BM_Esdf)->DenseRange(0, 2)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Analysis)->ArgsProduct({{0, 1, 2}, {0, 1}})->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Clustering)->ArgsProduct({{0, 1, 2}, {0, 1, 2}})->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Sweeps)->DenseRange(0, 2)->Unit(benchmark::kMillisecond);
BENCHMARK_MAIN();
