// ESDF build time for the whole map of a 200 m × 200 m box city at v_s = 0.5 m, integrated from
// a nadir grid (the TSDF is built once, outside the timing).
#include <sweepmap/map/esdf.hpp>
#include <sweepmap/scene/procedural.hpp>
#include <sweepmap/sim/camera.hpp>

#include <benchmark/benchmark.h>

namespace {

using namespace sweepmap;

/// A 7 × 7 block city (≈ 202 m square) seen from a nadir grid at 34 m, mapped at 0.5 m.
const map::TsdfMap& city_map() {
  static const map::TsdfMap map = [] {
    scene::CityParams city;
    city.rows = city.cols = 7;
    const scene::TriangleMesh mesh = scene::make_box_city(city);
    const sim::RayCaster caster(mesh);
    map::TsdfParams params;
    params.voxel_size_m = 0.5;
    map::TsdfMap m(params);
    const Aabb box = mesh.bounds();
    for (double y = box.min.y(); y <= box.max.y() + 1e-9; y += 20.0) {
      for (double x = box.min.x(); x <= box.max.x() + 1e-9; x += 30.0) {
        sim::CameraPose p;
        p.position_m = Vec3d(x, y, 34.0);
        p.gimbal_pitch_deg = -90.0;
        m.integrate(sim::render(caster, sim::CameraIntrinsics{}, p));
      }
    }
    return m;
  }();
  return map;
}

void BM_EsdfCity200m(benchmark::State& state) {
  const auto& tsdf = city_map();
  std::size_t known = 0, sites = 0;
  for (auto _ : state) {
    const map::Esdf esdf(tsdf);
    known = esdf.stats().voxels_known;
    sites = esdf.stats().sites;
    benchmark::DoNotOptimize(known);
  }
  state.counters["voxels_known"] = static_cast<double>(known);
  state.counters["sites"] = static_cast<double>(sites);
  state.counters["blocks"] = static_cast<double>(tsdf.layer().num_blocks());
}
BENCHMARK(BM_EsdfCity200m)->Unit(benchmark::kMillisecond)->Iterations(3);

void BM_EsdfQuery(benchmark::State& state) {
  const map::Esdf esdf(city_map());
  std::size_t i = 0, hits = 0;
  for (auto _ : state) {
    const double t = 0.618034 * static_cast<double>(i++);
    const Vec3d p(90.0 * std::sin(t), 90.0 * std::cos(1.3 * t), 2.0 + 20.0 * std::fmod(t, 1.0));
    hits += esdf.query(p).has_value();
  }
  benchmark::DoNotOptimize(hits);
  state.counters["known_fraction"] =
      static_cast<double>(hits) / static_cast<double>(state.iterations());
}
BENCHMARK(BM_EsdfQuery);

}  // namespace

BENCHMARK_MAIN();
