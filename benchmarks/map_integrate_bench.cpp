// TSDF integration throughput: the same 752×480 depth frames of the bunker scene, rendered once,
// integrated at v_s = 0.2 m into a fresh map per iteration with 1 and 2 TBB threads.
// Counters: ms per frame and updated voxels per second (wall), and the same per CPU second.
// Voxblox's published figure for reference: about 20 ms per 640×480 scan at 0.2 m (fast integrator,
// one core).
#include "bench_common.hpp"

#include <sweepmap/map/tsdf.hpp>
#include <sweepmap/scene/procedural.hpp>
#include <sweepmap/sim/camera.hpp>

#include <benchmark/benchmark.h>

#include <chrono>
#include <cmath>
#include <ctime>

namespace {

using namespace sweepmap;

void BM_IntegrateFrames(benchmark::State& state) {
  const auto& f = bench::bunker_frames();
  map::TsdfParams params;
  params.voxel_size_m = 0.2;
  params.max_threads = static_cast<int>(state.range(0));
  std::size_t updated = 0, frames_done = 0;
  double seconds = 0.0, cpu_seconds = 0.0;
  for (auto _ : state) {
    map::TsdfMap map(params);
    const auto t0 = std::chrono::steady_clock::now();
    const std::clock_t c0 = std::clock();  // CPU time of all threads
    for (const auto& frame : f) updated += map.integrate(frame).voxels_updated;
    cpu_seconds += static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC;
    seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    frames_done += f.size();
    benchmark::DoNotOptimize(map.layer().num_blocks());
  }
  state.counters["ms_per_frame"] = 1e3 * seconds / static_cast<double>(frames_done);
  // CPU of all threads per frame: on a loaded machine wall time hides the real cost.
  state.counters["cpu_ms_per_frame"] = 1e3 * cpu_seconds / static_cast<double>(frames_done);
  state.counters["voxels_per_cpu_s"] = static_cast<double>(updated) / cpu_seconds;
  state.counters["voxels_per_s"] = static_cast<double>(updated) / seconds;
  state.counters["voxels_per_frame"] =
      static_cast<double>(updated) / static_cast<double>(frames_done);
}
// Argument: TBB threads (0: all).
BENCHMARK(BM_IntegrateFrames)
    ->Arg(1)
    ->Arg(2)
    ->Arg(0)
    ->ArgName("threads")
    ->Unit(benchmark::kMillisecond)
    ->MinTime(2.0);

}  // namespace

BENCHMARK_MAIN();
