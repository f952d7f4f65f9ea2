// Exact min-max routing for tiny instances: Held–Karp over (task subset, last node) gives the
// cheapest round trip of every subset; a second DP over subsets shares them among K routes.
#include <sweepmap/core/error.hpp>
#include <sweepmap/vrp/solver.hpp>

#include "search.hpp"

#include <algorithm>
#include <chrono>
#include <limits>
#include <string>

namespace sweepmap::vrp {

Solution solve_exact(const Problem& problem) {
  validate_problem(problem);
  const auto t0 = std::chrono::steady_clock::now();
  const detail::Instance in = detail::make_instance(problem, 1);
  const int T = in.tasks();
  if (T > kMaxExactTasks)
    throw InputError("vrp exact mode: " + std::to_string(T) + " tasks, at most " +
                     std::to_string(kMaxExactTasks) + " supported; use the MinMax strategy");
  const int K = problem.vehicles;
  const double inf = std::numeric_limits<double>::infinity();
  const int full = (1 << T) - 1;
  const int slots = 2 * T;  // slot 2t: task t's node, 2t+1: its twin (if any)
  auto node = [&](int slot) {
    const int x = in.task_node[slot / 2];
    return slot % 2 == 0 ? x : in.tw[x];
  };
  auto valid = [&](int slot) { return slot % 2 == 0 || node(slot) != node(slot - 1); };

  // g[S][slot]: cheapest path depot -> ... -> node(slot) through exactly the tasks in S.
  std::vector<double> g(static_cast<std::size_t>(full + 1) * slots, inf);
  std::vector<int> par(static_cast<std::size_t>(full + 1) * slots, -1);
  auto G = [&](int S, int slot) -> double& {
    return g[static_cast<std::size_t>(S) * slots + slot];
  };
  auto P = [&](int S, int slot) -> int& { return par[static_cast<std::size_t>(S) * slots + slot]; };
  for (int s = 0; s < slots; ++s)
    if (valid(s)) G(1 << (s / 2), s) = in.d(in.depot, node(s));
  for (int S = 1; S <= full; ++S)
    for (int s = 0; s < slots; ++s) {
      if (!valid(s) || !(S >> (s / 2) & 1) || G(S, s) == inf) continue;
      for (int s2 = 0; s2 < slots; ++s2) {
        if (!valid(s2) || (S >> (s2 / 2) & 1)) continue;
        const int S2 = S | (1 << (s2 / 2));
        const double v = G(S, s) + in.d(node(s), node(s2));
        if (v < G(S2, s2)) {
          G(S2, s2) = v;
          P(S2, s2) = s;
        }
      }
    }
  std::vector<double> tour(full + 1, inf);
  std::vector<int> tour_end(full + 1, -1);
  tour[0] = 0.0;
  for (int S = 1; S <= full; ++S)
    for (int s = 0; s < slots; ++s)
      if (valid(s) && (S >> (s / 2) & 1) && G(S, s) < inf) {
        const double v = G(S, s) + in.d(node(s), in.depot);
        if (v < tour[S]) {
          tour[S] = v;
          tour_end[S] = s;
        }
      }

  // h[k][S]: smallest makespan serving S with k routes; the route holding S's lowest task is
  // chosen first, so each partition is met once.
  std::vector<std::vector<double>> h(K + 1, std::vector<double>(full + 1, inf));
  std::vector<std::vector<int>> pick(K + 1, std::vector<int>(full + 1, 0));
  for (int k = 0; k <= K; ++k) h[k][0] = 0.0;
  for (int k = 1; k <= K; ++k)
    for (int S = 1; S <= full; ++S) {
      const int low = S & -S, rest = S ^ low;
      for (int sub = rest;; sub = (sub - 1) & rest) {
        const int A = sub | low;
        const double v = std::max(tour[A], h[k - 1][S ^ A]);
        if (v < h[k][S]) {
          h[k][S] = v;
          pick[k][S] = A;
        }
        if (sub == 0) break;
      }
    }

  Solution sol;
  sol.strategy = "exact";
  sol.routes.assign(K, {});
  int S = full;
  for (int k = K; k >= 1 && S != 0; --k) {
    const int A = pick[k][S];
    std::vector<int> route;
    int cur = A, s = tour_end[A];
    while (s >= 0) {
      route.push_back(node(s));
      const int prev = P(cur, s);
      cur ^= 1 << (s / 2);
      s = prev;
    }
    std::reverse(route.begin(), route.end());
    sol.routes[K - k] = std::move(route);
    S ^= A;
  }
  double total = 0.0, makespan = 0.0;
  for (const auto& r : sol.routes) {
    const double c = route_cost(problem, r);
    sol.route_costs.push_back(c);
    total += c;
    makespan = std::max(makespan, c);
  }
  sol.makespan = makespan;
  sol.total_cost = total;
  sol.lower_bound = makespan;
  sol.gap = 0.0;
  sol.proven_optimal = true;
  sol.within_limit = makespan <= problem.route_cost_limit;
  sol.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return sol;
}

}  // namespace sweepmap::vrp
