// Min-max VRP solver with a fixed iteration budget (deterministic work), so the time per solve is
// comparable between runs: mTSPLib instances (the makespan and its gap to the published best are
// counters) and random sweep sets shaped like the planner's (twin nodes, 3000 iterations as in
// pipeline::Params::vrp_iterations). The full quality benchmark is `sweepmap vrp-bench`.
//
// Before/after comparisons: run this program twice in one script, once with LD_LIBRARY_PATH on
// a libsweepmap built from the older sources (the public API is the same), with one filter, e.g.
// `--benchmark_filter='Eil|Rat|Kro|Sweeps/120'`: the makespan counters must match or improve,
// the CPU time should drop. Measured 2026-12-12 (2 loaded cores, CPU time): 500 rounds eil51
// m = 3 267 -> 121 ms, eil76 m = 5 679 -> 298 ms, rat99 m = 2 393 -> 240 ms; 120 sweeps x 4
// drones x 3000 rounds 8.8 -> 5.2 s, the same makespans (focused search: 4.6 s).
#include <sweepmap/vrp/solver.hpp>
#include <sweepmap/vrp/sweeps.hpp>
#include <sweepmap/vrp/tsplib.hpp>

#include <benchmark/benchmark.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

namespace {

void run_solve(benchmark::State& state, const sweepmap::vrp::Problem& problem, int iterations,
               double best_known, bool focused = false) {
  sweepmap::vrp::SolverOptions o;
  o.focused_search = focused;
  o.time_limit_s = 0;
  o.max_iterations = iterations;
  double makespan = 0;
  for (auto _ : state) {
    const auto sol = sweepmap::vrp::solve(problem, o);
    // (Not DoNotOptimize(makespan): its "+r" constraint on a double miscompiles with GCC -O3.)
    makespan = sol.makespan;
    benchmark::ClobberMemory();
  }
  state.counters["makespan"] = makespan;
  if (best_known > 0) state.counters["gap_pct"] = 100.0 * (makespan - best_known) / best_known;
}

void solve_instance(benchmark::State& state, const std::string& name, int m, int iterations,
                    double best_known) {
  const std::string path = std::string(SWEEPMAP_SHARED_DIR) + "/data/mtsp/" + name + ".tsp";
  if (!std::filesystem::exists(path)) {
    state.SkipWithError(("missing " + path).c_str());
    return;
  }
  run_solve(state, sweepmap::vrp::tsplib_problem(sweepmap::vrp::read_tsplib(path), m), iterations,
            best_known);
}

// `count` sweeps shaped like facade and ground passes of a 240 m x 240 m city block (fixed seed):
// 8-60 m long, flown at 2 m/s, transits at 5 m/s straight or over the top (a climb to 40 m) when
// the straight line crosses the central block; costs in seconds, depot at a corner.
sweepmap::vrp::Problem random_sweeps(int count, int drones, std::uint64_t seed) {
  using sweepmap::Vec3d;
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  std::vector<sweepmap::vrp::Sweep> sweeps;
  for (int i = 0; i < count; ++i) {
    const Vec3d c(240 * U(rng), 240 * U(rng), 3 + 30 * U(rng));
    const double len = 8 + 52 * U(rng), heading = 6.283185307179586 * U(rng);
    const bool vertical = U(rng) < 0.3;
    const Vec3d d = vertical
                        ? Vec3d(0, 0, 0.5 * len)
                        : Vec3d(0.5 * len * std::cos(heading), 0.5 * len * std::sin(heading), 0);
    sweepmap::vrp::Sweep s{c - d, c + d, len / 2.0};
    sweeps.push_back(s);
  }
  const double top = 40.0, v = 5.0;
  auto transit = [&](const Vec3d& a, const Vec3d& b) {
    // The central block (80..160 m) blocks the straight line below 30 m: fly over it.
    const Vec3d mid = 0.5 * (a + b);
    const bool blocked = mid.x() > 80 && mid.x() < 160 && mid.y() > 80 && mid.y() < 160 &&
                         std::max(a.z(), b.z()) < 30;
    if (!blocked) return (b - a).norm() / v;
    return (std::max(0.0, top - a.z()) + (b - a).head<2>().norm() + std::max(0.0, top - b.z())) / v;
  };
  return sweepmap::vrp::sweep_problem(sweeps, Vec3d(0, 0, 0), drones, transit);
}

void BM_Eil51_M3(benchmark::State& s) {
  solve_instance(s, "eil51", 3, 500, 159.57);
}
void BM_Eil76_M5(benchmark::State& s) {
  solve_instance(s, "eil76", 5, 500, 150.30);
}
void BM_Rat99_M2(benchmark::State& s) {
  solve_instance(s, "rat99", 2, 500, 728.71);
}
void BM_KroA200_M3(benchmark::State& s) {
  solve_instance(s, "kroA200", 3, 200, 0.0);
}

// The quality table: every mTSPLib instance with a published best, m = 2, 3, 5, 7, 2000
// iterations (a few seconds each before the speed-up).
void BM_Mtsp(benchmark::State& s) {
  static const char* names[] = {"eil51", "berlin52", "eil76", "rat99"};
  static const double best[4][4] = {{222.73, 159.57, 118.13, 112.07},
                                    {4110.21, 3244.37, 2440.92, 2440.92},
                                    {280.85, 197.34, 150.30, 127.56},
                                    {728.71, 587.17, 469.25, 443.91}};
  static const int ms[] = {2, 3, 5, 7};
  const int i = static_cast<int>(s.range(0)), k = static_cast<int>(s.range(1));
  s.SetLabel(std::string(names[i]) + " m=" + std::to_string(ms[k]));
  solve_instance(s, names[i], ms[k], 2000, best[i][k]);
}

// The planner's case: ~120 sweeps x 4 drones, 3000 iterations (pipeline default).
void BM_Sweeps(benchmark::State& s) {
  const int count = static_cast<int>(s.range(0)), drones = static_cast<int>(s.range(1));
  const auto problem = random_sweeps(count, drones, 42);
  run_solve(s, problem, 3000, 0.0);
}

// The same with SolverOptions::focused_search.
void BM_SweepsFocused(benchmark::State& s) {
  const int count = static_cast<int>(s.range(0)), drones = static_cast<int>(s.range(1));
  run_solve(s, random_sweeps(count, drones, 42), 3000, 0.0, true);
}

}  // namespace

BENCHMARK(BM_Eil51_M3)->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK(BM_Eil76_M5)->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK(BM_Rat99_M2)->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK(BM_KroA200_M3)->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK(BM_Mtsp)
    ->ArgsProduct({{0, 1, 2, 3}, {0, 1, 2, 3}})
    ->Unit(benchmark::kMillisecond)
    ->Iterations(1);
BENCHMARK(BM_Sweeps)
    ->Args({60, 4})
    ->Args({120, 4})
    ->Args({250, 4})
    ->Unit(benchmark::kMillisecond)
    ->Iterations(1);
BENCHMARK(BM_SweepsFocused)->Args({120, 4})->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK_MAIN();
