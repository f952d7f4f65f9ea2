// Peak memory of a big map: a 400 m × 400 m city with buildings up to 60 m, observed from a
// nadir grid at 70 m, mapped at v_s = 0.7 m, then its ESDF. Target: peak RSS under 1.5 GB for
// the whole run (scene, ray caster, frames, TSDF and ESDF).
#include <sweepmap/map/esdf.hpp>
#include <sweepmap/map/map_file.hpp>
#include <sweepmap/scene/procedural.hpp>
#include <sweepmap/sim/camera.hpp>

#include <benchmark/benchmark.h>

#include <sys/resource.h>

#include <chrono>

namespace {

using namespace sweepmap;

double peak_rss_mb() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return usage.ru_maxrss / 1024.0;  // kB on Linux
}

void BM_BigCityPeakMemory(benchmark::State& state) {
  for (auto _ : state) {
    scene::CityParams city;
    city.rows = city.cols = 15;  // 15 · 26 m − 10 m + 2 · 15 m margin = 410 m
    city.max_height_m = 60.0;
    const scene::TriangleMesh mesh = scene::make_box_city(city);
    const sim::RayCaster caster(mesh);
    map::TsdfParams params;
    params.voxel_size_m = 0.7;
    map::TsdfMap tsdf(params);
    const Aabb box = mesh.bounds();
    sim::DepthFrame frame;
    std::size_t frames = 0;
    const auto t0 = std::chrono::steady_clock::now();
    for (double y = box.min.y(); y <= box.max.y() + 1e-9; y += 30.0) {
      for (double x = box.min.x(); x <= box.max.x() + 1e-9; x += 45.0) {
        sim::CameraPose p;
        p.position_m = Vec3d(x, y, 70.0);
        p.gimbal_pitch_deg = -90.0;
        sim::RenderOptions options;
        options.normals = false;
        sim::render(caster, sim::CameraIntrinsics{}, p, frame, options);
        tsdf.integrate(frame);
        ++frames;
      }
    }
    const double integrate_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const double after_tsdf = peak_rss_mb();
    const auto t1 = std::chrono::steady_clock::now();
    const map::Esdf esdf(tsdf);
    const double esdf_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count();
    const map::MapStats s = map::compute_stats(tsdf);
    state.counters["frames"] = static_cast<double>(frames);
    state.counters["integrate_s"] = integrate_s;
    state.counters["esdf_s"] = esdf_s;
    state.counters["blocks"] = static_cast<double>(s.blocks);
    state.counters["voxels_observed"] = static_cast<double>(s.voxels_observed);
    state.counters["tsdf_MB"] = s.bytes / 1e6;
    state.counters["esdf_MB"] = esdf.layer().memory_bytes() / 1e6;
    state.counters["peak_rss_after_tsdf_MB"] = after_tsdf;
    state.counters["peak_rss_MB"] = peak_rss_mb();
  }
}
BENCHMARK(BM_BigCityPeakMemory)->Unit(benchmark::kSecond)->Iterations(1);

}  // namespace

BENCHMARK_MAIN();
