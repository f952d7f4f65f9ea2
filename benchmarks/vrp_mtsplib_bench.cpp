// Min-max VRP solver on mTSPLib instances with a fixed iteration budget (deterministic work),
// so the time per solve is comparable between runs. The makespan and its gap to the published
// best are reported as counters. The full quality benchmark is `sweepmap vrp-bench`.
#include <sweepmap/vrp/solver.hpp>
#include <sweepmap/vrp/tsplib.hpp>

#include <benchmark/benchmark.h>

#include <filesystem>
#include <string>

namespace {

void solve_instance(benchmark::State& state, const std::string& name, int m, int iterations,
                    double best_known) {
  const std::string path = std::string(SWEEPMAP_SHARED_DIR) + "/data/mtsp/" + name + ".tsp";
  if (!std::filesystem::exists(path)) {
    state.SkipWithError(("missing " + path).c_str());
    return;
  }
  const auto problem = sweepmap::vrp::tsplib_problem(sweepmap::vrp::read_tsplib(path), m);
  sweepmap::vrp::SolverOptions o;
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

}  // namespace

BENCHMARK(BM_Eil51_M3)->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK(BM_Eil76_M5)->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK(BM_Rat99_M2)->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK(BM_KroA200_M3)->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK_MAIN();
