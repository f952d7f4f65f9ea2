// The two local-search modes of the min-max search (SolverOptions::focused_search) on problems
// shaped like the planner's: many sweeps with twin directions, a few drones.
#include <sweepmap/vrp/solver.hpp>
#include <sweepmap/vrp/sweeps.hpp>
#include <sweepmap/vrp/tsplib.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <random>
#include <string>

namespace sweepmap::vrp {
namespace {

// `count` random sweeps 8-60 m long in a 240 m square, flown at 2 m/s, transits at 5 m/s.
Problem random_sweeps(int count, int drones, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  std::vector<Sweep> sweeps;
  for (int i = 0; i < count; ++i) {
    const Vec3d c(240 * U(rng), 240 * U(rng), 3 + 30 * U(rng));
    const double len = 8 + 52 * U(rng), heading = 6.283185307179586 * U(rng);
    const Vec3d d(0.5 * len * std::cos(heading), 0.5 * len * std::sin(heading), 0);
    sweeps.push_back({c - d, c + d, len / 2.0});
  }
  return sweep_problem(sweeps, Vec3d::Zero(), drones,
                       [](const Vec3d& a, const Vec3d& b) { return (b - a).norm() / 5; });
}

SolverOptions iterations(std::int64_t n, bool focused) {
  SolverOptions o;
  o.time_limit_s = 0;
  o.max_iterations = n;
  o.focused_search = focused;
  return o;
}

TEST(VrpSearchModes, BothValidAndClose) {
  for (std::uint64_t seed : {1u, 2u}) {
    const Problem p = random_sweeps(80, 4, seed);
    const Solution full = solve(p, iterations(150, false));
    const Solution focused = solve(p, iterations(150, true));
    EXPECT_EQ(check_solution(p, full), "") << "seed " << seed;
    EXPECT_EQ(check_solution(p, focused), "") << "seed " << seed;
    EXPECT_GE(focused.makespan, focused.lower_bound - 1e-9);
    // Measured on 60-250 sweeps: the two modes end within ~0.5 % of each other on average.
    EXPECT_LT(focused.makespan, 1.02 * full.makespan) << "seed " << seed;
    EXPECT_LT(full.makespan, 1.02 * focused.makespan) << "seed " << seed;
  }
}

TEST(VrpSearchModes, IterationsDecideNotTheClock) {
  // With a generous safety cap the cap is never reached: the same iterations give the same
  // routes as without any cap, run after run.
  const Problem p = random_sweeps(60, 3, 5);
  SolverOptions o = iterations(100, true);
  o.seed = 9;
  const Solution a = solve(p, o);
  o.time_limit_s = 600;
  const Solution b = solve(p, o), c = solve(p, o);
  EXPECT_EQ(a.routes, b.routes);
  EXPECT_EQ(b.routes, c.routes);
  EXPECT_EQ(a.makespan, c.makespan);
  EXPECT_EQ(a.iterations, 100);
}

TEST(VrpSearchModes, FocusedReachesThePublishedBestOnEil51) {
  const std::string path = std::string(SWEEPMAP_SHARED_DIR) + "/data/mtsp/eil51.tsp";
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "missing " << path;
  // eil51 with m = 3: 159.57 (He & Hao 2022), reached by both modes within 300 rounds.
  const Problem p = tsplib_problem(read_tsplib(path), 3);
  for (bool focused : {false, true}) {
    const Solution s = solve(p, iterations(300, focused));
    EXPECT_EQ(check_solution(p, s), "");
    EXPECT_NEAR(s.makespan, 159.57, 0.01) << (focused ? "focused" : "full");
  }
}

}  // namespace
}  // namespace sweepmap::vrp
