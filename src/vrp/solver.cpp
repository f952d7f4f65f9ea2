// The solver's entry points: validation, the MinMax search, the thesis's bisection scheme.
#include <sweepmap/core/error.hpp>
#include <sweepmap/vrp/solver.hpp>

#include "search.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <string>
#include <thread>

namespace sweepmap::vrp {

using Clock = std::chrono::steady_clock;

template <class P>
static Problem euclidean_impl(const std::vector<P>& points, int depot, int vehicles) {
  Problem p;
  const int n = static_cast<int>(points.size());
  p.cost.resize(n, n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) p.cost(i, j) = (points[i] - points[j]).norm();
  p.depot = depot;
  p.vehicles = vehicles;
  return p;
}

Problem euclidean_problem(const std::vector<Vec2d>& points, int depot, int vehicles) {
  return euclidean_impl(points, depot, vehicles);
}
Problem euclidean_problem(const std::vector<Vec3d>& points, int depot, int vehicles) {
  return euclidean_impl(points, depot, vehicles);
}

void validate_problem(const Problem& p) {
  const auto n = p.cost.rows();
  if (n == 0 || p.cost.cols() != n)
    throw InputError("vrp: the cost matrix must be square and non-empty (got " +
                     std::to_string(p.cost.rows()) + "x" + std::to_string(p.cost.cols()) + ")");
  if (p.depot < 0 || p.depot >= n)
    throw InputError("vrp: depot index " + std::to_string(p.depot) + " is outside 0.." +
                     std::to_string(n - 1));
  if (p.vehicles < 1)
    throw InputError("vrp: vehicles must be at least 1 (got " + std::to_string(p.vehicles) + ")");
  for (Eigen::Index i = 0; i < n; ++i)
    for (Eigen::Index j = 0; j < n; ++j) {
      if (i == j) continue;
      const double c = p.cost(i, j);
      if (!std::isfinite(c) || c < 0)
        throw InputError("vrp: cost(" + std::to_string(i) + ", " + std::to_string(j) +
                         ") = " + std::to_string(c) + "; costs must be finite and non-negative");
    }
  if (!p.twin.empty()) {
    if (static_cast<Eigen::Index>(p.twin.size()) != n)
      throw InputError("vrp: twin has " + std::to_string(p.twin.size()) +
                       " entries, the matrix has " + std::to_string(n) + " nodes");
    for (Eigen::Index i = 0; i < n; ++i) {
      const int t = p.twin[i];
      if (t < 0 || t >= n || p.twin[t] != i)
        throw InputError("vrp: twin[" + std::to_string(i) + "] = " + std::to_string(t) +
                         " is not a valid pairing (need twin[twin[i]] == i)");
    }
    if (p.twin[p.depot] != p.depot) throw InputError("vrp: the depot cannot have a twin");
  }
  if (std::isnan(p.route_cost_limit) || p.route_cost_limit <= 0)
    throw InputError("vrp: route_cost_limit must be positive (+inf for none)");
}

double route_cost(const Problem& p, const std::vector<int>& route) {
  if (route.empty()) return 0.0;
  double c = p.cost(p.depot, route.front()) + p.cost(route.back(), p.depot);
  for (std::size_t k = 0; k + 1 < route.size(); ++k) c += p.cost(route[k], route[k + 1]);
  return c;
}

std::string check_solution(const Problem& p, const Solution& s) {
  const int n = static_cast<int>(p.cost.rows());
  if (static_cast<int>(s.routes.size()) != p.vehicles)
    return "expected " + std::to_string(p.vehicles) + " routes, got " +
           std::to_string(s.routes.size());
  if (s.route_costs.size() != s.routes.size()) return "route_costs and routes differ in size";
  std::vector<int> seen(n, 0);
  double makespan = 0.0;
  for (std::size_t k = 0; k < s.routes.size(); ++k) {
    for (int x : s.routes[k]) {
      if (x < 0 || x >= n) return "route " + std::to_string(k) + " has node " + std::to_string(x);
      if (x == p.depot) return "route " + std::to_string(k) + " passes through the depot";
      const int t = p.twin.empty() ? x : std::min(x, p.twin[x]);
      if (seen[t]++) return "node " + std::to_string(x) + " (or its twin) is visited twice";
    }
    const double c = route_cost(p, s.routes[k]);
    if (std::abs(c - s.route_costs[k]) > 1e-6 * std::max(1.0, c))
      return "route " + std::to_string(k) + " costs " + std::to_string(c) + ", reported " +
             std::to_string(s.route_costs[k]);
    makespan = std::max(makespan, c);
  }
  for (int x = 0; x < n; ++x) {
    if (x == p.depot) continue;
    const int t = p.twin.empty() ? x : std::min(x, p.twin[x]);
    if (t == x && seen[t] == 0) return "node " + std::to_string(x) + " is not visited";
  }
  if (std::abs(makespan - s.makespan) > 1e-6 * std::max(1.0, makespan))
    return "makespan " + std::to_string(s.makespan) + " but the longest route costs " +
           std::to_string(makespan);
  return "";
}

namespace {

Solution to_solution(const Problem& p, const detail::State& st, double lb) {
  Solution sol;
  for (const auto& r : st.r) {
    std::vector<int> route(r.s.begin() + 1, r.s.end() - 1);
    const double c = route_cost(p, route);
    sol.routes.push_back(std::move(route));
    sol.route_costs.push_back(c);
    sol.total_cost += c;
    sol.makespan = std::max(sol.makespan, c);
  }
  sol.lower_bound = std::min(lb, sol.makespan);
  sol.gap = sol.lower_bound > 0 ? (sol.makespan - sol.lower_bound) / sol.lower_bound : 0.0;
  sol.proven_optimal = sol.makespan <= lb * (1 + 1e-9) + 1e-12;
  sol.within_limit = sol.makespan <= p.route_cost_limit;
  return sol;
}

/// Runs `threads` independent searches from `start`; the best by score (then thread index).
detail::State parallel_search(const detail::Instance& in, const detail::State& start,
                              const detail::Objective& obj, const detail::Limits& limits,
                              std::uint64_t seed, int threads, std::int64_t& iterations) {
  std::vector<detail::State> out(threads);
  std::vector<std::int64_t> iters(threads, 0);
  auto work = [&](int t) {
    // A small portfolio: odd threads anneal hotter (measured: 0.03 escapes the rat99 m = 2 and
    // eil76 m = 5 basins more often, 0.01 does better on berlin52 m = 3).
    out[t] = detail::iterated_local_search(in, start, obj, limits, detail::mix_seed(seed, t + 1),
                                           iters[t], t % 2 == 0 ? 0.01 : 0.03);
  };
  if (threads == 1) {
    work(0);
  } else {
    std::vector<std::thread> pool;
    for (int t = 0; t < threads; ++t) pool.emplace_back(work, t);
    for (auto& th : pool) th.join();
  }
  int best = 0;
  for (int t = 1; t < threads; ++t)
    if (detail::better(detail::score_of(in, out[t], obj), detail::score_of(in, out[best], obj),
                       in.eps))
      best = t;
  for (auto i : iters) iterations += i;
  return std::move(out[best]);
}

Solution solve_minmax(const Problem& p, const SolverOptions& o, const detail::Instance& in,
                      double lb, Clock::time_point t0) {
  std::mt19937_64 rng(detail::mix_seed(o.seed, 0));
  detail::State st = detail::construct(in, p.vehicles, rng);
  detail::Limits lim;
  if (o.time_limit_s > 0)
    lim.deadline = t0 + std::chrono::duration_cast<Clock::duration>(
                            std::chrono::duration<double>(o.time_limit_s));
  lim.max_iterations = o.max_iterations;
  lim.stop_at = std::max(lb, o.target_makespan);
  lim.focused = o.focused_search;
  std::int64_t iterations = 0;
  st =
      parallel_search(in, st, detail::Objective{}, lim, o.seed, std::max(1, o.threads), iterations);
  detail::send_drones_home(in, st, o.stay_home_tolerance, rng);
  Solution sol = to_solution(p, st, lb);
  sol.iterations = iterations;
  sol.strategy = "minmax";
  return sol;
}

// Thesis scheme (4.15–4.16): minimise the total cost with every route under a cap; bisect the
// cap between the lower bound and the best feasible makespan.
Solution solve_bisection(const Problem& p, const SolverOptions& o, const detail::Instance& in,
                         double lb, Clock::time_point t0) {
  std::mt19937_64 rng(detail::mix_seed(o.seed, 0));
  detail::State best = detail::construct(in, p.vehicles, rng);
  detail::local_search(in, best, detail::Objective{}, rng);
  double hi = best.makespan(), lo = lb;
  const int steps = std::max(1, o.bisection_steps);
  std::int64_t iterations = 0;
  for (int step = 0; step < steps; ++step) {
    if (hi - lo <= 1e-9 * std::max(1.0, hi)) break;
    const double cap =
        (step == 0 && p.route_cost_limit < hi) ? p.route_cost_limit : 0.5 * (lo + hi);
    detail::Objective obj{detail::Objective::CapTotal, cap};
    detail::Limits lim;
    if (o.time_limit_s > 0) {
      const double left = o.time_limit_s - std::chrono::duration<double>(Clock::now() - t0).count();
      if (left <= 0) break;
      lim.deadline = Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                        std::chrono::duration<double>(left / (steps - step)));
    }
    if (o.max_iterations >= 0)
      lim.max_iterations = std::max<std::int64_t>(1, o.max_iterations / steps);
    lim.focused = o.focused_search;
    detail::State res = parallel_search(in, best, obj, lim, detail::mix_seed(o.seed, 100 + step),
                                        std::max(1, o.threads), iterations);
    if (detail::score_of(in, res, obj).a <= in.eps) {
      const double width = hi - lo;
      hi = std::min(cap, res.makespan());
      if (res.makespan() < best.makespan()) best = std::move(res);
      // A cap that failed earlier was not infeasible after all: reopen the interval below.
      if (hi <= lo) lo = std::max(lb, hi - width);
    } else {
      lo = cap;
    }
  }
  detail::send_drones_home(in, best, o.stay_home_tolerance, rng);
  Solution sol = to_solution(p, best, lb);
  sol.iterations = iterations;
  sol.strategy = "bisection";
  return sol;
}

}  // namespace

Solution solve(const Problem& p, const SolverOptions& o) {
  validate_problem(p);
  const auto t0 = Clock::now();
  if (o.strategy == Strategy::Exact) return solve_exact(p);
  if (o.time_limit_s <= 0 && o.max_iterations < 0)
    throw InputError("vrp: set a time limit or an iteration budget, else the search never stops");
  const detail::Instance in = detail::make_instance(p, o.neighbours);
  const double lb = makespan_lower_bound(p);
  Solution sol = o.strategy == Strategy::CapBisection ? solve_bisection(p, o, in, lb, t0)
                                                      : solve_minmax(p, o, in, lb, t0);
  sol.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  return sol;
}

}  // namespace sweepmap::vrp
