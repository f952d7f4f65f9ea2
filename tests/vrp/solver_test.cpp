#include <sweepmap/core/error.hpp>
#include <sweepmap/vrp/solver.hpp>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <numeric>
#include <random>

namespace sweepmap::vrp {
namespace {

Problem random_problem(std::mt19937_64& rng, int nodes, int vehicles, bool asymmetric,
                       bool twins = false) {
  std::uniform_real_distribution<double> U(0.0, 100.0);
  std::vector<Vec2d> pts(nodes);
  for (auto& p : pts) p = Vec2d(U(rng), U(rng));
  Problem p = euclidean_problem(pts, 0, vehicles);
  if (asymmetric)
    for (int i = 0; i < nodes; ++i)
      for (int j = 0; j < nodes; ++j)
        if (i != j) p.cost(i, j) += 0.3 * U(rng);
  if (twins) {  // pair nodes 1-2, 3-4, ...; the twin is the same place with other costs
    p.twin.resize(nodes);
    std::iota(p.twin.begin(), p.twin.end(), 0);
    for (int i = 1; i + 1 < nodes; i += 2) {
      p.twin[i] = i + 1;
      p.twin[i + 1] = i;
    }
  }
  return p;
}

// Brute force: every assignment of tasks (and twin choice) to vehicles, every order.
double brute_force(const Problem& p) {
  const int n = static_cast<int>(p.cost.rows());
  std::vector<std::vector<int>> tasks;  // alternatives per task
  for (int i = 0; i < n; ++i) {
    if (i == p.depot) continue;
    const int t = p.twin.empty() ? i : p.twin[i];
    if (t < i) continue;
    tasks.push_back(t == i ? std::vector<int>{i} : std::vector<int>{i, t});
  }
  const int T = static_cast<int>(tasks.size()), K = p.vehicles;
  double best = std::numeric_limits<double>::infinity();
  std::vector<int> assign(T, 0), pick(T, 0);
  std::function<void(int)> rec = [&](int k) {
    if (k == T) {
      double makespan = 0;
      for (int v = 0; v < K; ++v) {
        std::vector<int> route;
        for (int t = 0; t < T; ++t)
          if (assign[t] == v) route.push_back(tasks[t][pick[t]]);
        std::sort(route.begin(), route.end());
        double r = std::numeric_limits<double>::infinity();
        do r = std::min(r, route_cost(p, route));
        while (std::next_permutation(route.begin(), route.end()));
        makespan = std::max(makespan, r);
      }
      best = std::min(best, makespan);
      return;
    }
    for (int v = 0; v < K; ++v)
      for (int c = 0; c < static_cast<int>(tasks[k].size()); ++c) {
        assign[k] = v;
        pick[k] = c;
        rec(k + 1);
      }
  };
  rec(0);
  return best;
}

TEST(VrpExact, MatchesBruteForceOnTinyInstances) {
  std::mt19937_64 rng(7);
  for (int trial = 0; trial < 30; ++trial) {
    const bool twins = trial % 3 == 2;
    const int nodes = twins ? 2 + 2 * static_cast<int>(rng() % 3) + 1 : 2 + rng() % 6;
    const int K = 1 + static_cast<int>(rng() % 3);
    const Problem p = random_problem(rng, nodes, K, trial % 2 == 1, twins);
    const Solution s = solve_exact(p);
    EXPECT_EQ(check_solution(p, s), "") << "trial " << trial;
    EXPECT_NEAR(s.makespan, brute_force(p), 1e-9) << "trial " << trial;
    EXPECT_GE(s.makespan, makespan_lower_bound(p) - 1e-9);
  }
}

TEST(VrpExact, RejectsTooManyTasks) {
  std::mt19937_64 rng(1);
  const Problem p = random_problem(rng, kMaxExactTasks + 2, 2, false);
  EXPECT_THROW(solve_exact(p), InputError);
}

TEST(VrpHeuristic, EqualsExactOnFiftyNineNodeInstances) {
  std::mt19937_64 rng(2024);
  int at_bound = 0;
  for (int trial = 0; trial < 50; ++trial) {
    const int K = 2 + trial % 3;
    const Problem p = random_problem(rng, 9, K, trial % 5 == 4);
    const Solution exact = solve_exact(p);
    SolverOptions o;
    o.time_limit_s = 0;
    o.max_iterations = 400;
    o.seed = trial;
    o.target_makespan = exact.makespan + 1e-9;
    const Solution s = solve(p, o);
    EXPECT_EQ(check_solution(p, s), "") << "trial " << trial;
    EXPECT_NEAR(s.makespan, exact.makespan, 1e-7) << "trial " << trial << " K " << K;
    EXPECT_GE(s.makespan, s.lower_bound - 1e-9);
    if (s.proven_optimal) ++at_bound;
  }
  RecordProperty("stopped_at_lower_bound", at_bound);
}

TEST(VrpHeuristic, EqualsExactWithTwinsAndAsymmetricCosts) {
  std::mt19937_64 rng(99);
  for (int trial = 0; trial < 15; ++trial) {
    const Problem p = random_problem(rng, 11, 2 + trial % 2, true, true);
    const Solution exact = solve_exact(p);
    SolverOptions o;
    o.time_limit_s = 0;
    o.max_iterations = 400;
    o.seed = trial;
    o.target_makespan = exact.makespan + 1e-9;
    const Solution s = solve(p, o);
    EXPECT_EQ(check_solution(p, s), "") << "trial " << trial;
    EXPECT_NEAR(s.makespan, exact.makespan, 1e-7) << "trial " << trial;
  }
}

TEST(VrpHeuristic, NeverBelowLowerBoundAndRoutesValid) {
  std::mt19937_64 rng(5);
  for (int trial = 0; trial < 12; ++trial) {
    const int n = 15 + static_cast<int>(rng() % 30), K = 1 + trial % 6;
    const Problem p = random_problem(rng, n, K, trial % 4 == 3);
    SolverOptions o;
    o.time_limit_s = 0;
    o.max_iterations = 60;
    o.seed = trial;
    o.strategy = trial % 2 ? Strategy::CapBisection : Strategy::MinMax;
    const Solution s = solve(p, o);
    EXPECT_EQ(check_solution(p, s), "") << "trial " << trial;
    EXPECT_GE(s.makespan, s.lower_bound - 1e-9);
    EXPECT_GE(s.makespan, makespan_lower_bound(p) - 1e-9);
    EXPECT_GE(s.gap, 0.0);
  }
}

TEST(VrpHeuristic, DeterministicForSeedAndThreads) {
  std::mt19937_64 rng(11);
  const Problem p = random_problem(rng, 40, 3, false);
  for (int threads : {1, 2}) {
    SolverOptions o;
    o.time_limit_s = 0;
    o.max_iterations = 50;
    o.seed = 42;
    o.threads = threads;
    const Solution a = solve(p, o), b = solve(p, o);
    EXPECT_EQ(a.routes, b.routes) << threads << " threads";
    EXPECT_EQ(a.makespan, b.makespan);
  }
}

TEST(VrpHeuristic, UselessDroneStaysHome) {
  // Tasks on a ray from the depot: a second drone cannot shorten the longest flight.
  std::vector<Vec2d> pts{{0, 0}, {10, 0}, {10.5, 0}, {11, 0}};
  const Problem p = euclidean_problem(pts, 0, 3);
  SolverOptions o;
  o.time_limit_s = 0;
  o.max_iterations = 20;
  const Solution s = solve(p, o);
  EXPECT_EQ(check_solution(p, s), "");
  EXPECT_NEAR(s.makespan, 22.0, 1e-9);
  int used = 0;
  for (const auto& r : s.routes) used += !r.empty();
  EXPECT_EQ(used, 1);
}

TEST(VrpHeuristic, ReportsRouteCostLimit) {
  std::vector<Vec2d> pts{{0, 0}, {10, 0}, {-10, 0}};
  Problem p = euclidean_problem(pts, 0, 2);
  p.route_cost_limit = 15.0;
  SolverOptions o;
  o.time_limit_s = 0;
  o.max_iterations = 5;
  EXPECT_FALSE(solve(p, o).within_limit);
  p.route_cost_limit = 25.0;
  EXPECT_TRUE(solve(p, o).within_limit);
}

TEST(VrpProblem, RejectsBadInput) {
  Problem p;
  EXPECT_THROW(validate_problem(p), InputError);
  p.cost = Eigen::MatrixXd::Ones(3, 3);
  p.depot = 3;
  EXPECT_THROW(validate_problem(p), InputError);
  p.depot = 0;
  p.vehicles = 0;
  EXPECT_THROW(validate_problem(p), InputError);
  p.vehicles = 1;
  p.cost(1, 2) = std::nan("");
  EXPECT_THROW(validate_problem(p), InputError);
  p.cost(1, 2) = 1;
  p.twin = {0, 2, 2};
  EXPECT_THROW(validate_problem(p), InputError);
  p.twin = {0, 2, 1};
  EXPECT_NO_THROW(validate_problem(p));
  SolverOptions o;
  o.time_limit_s = 0;
  EXPECT_THROW(solve(p, o), InputError);
}

}  // namespace
}  // namespace sweepmap::vrp
