#pragma once
/// \file
/// Min-max vehicle routing (thesis §4.4, eqs 4.13–4.16): K drones leave one depot and come back
/// to it, every task is visited once, and the longest route (the makespan) is minimised.
///
/// The problem is a cost matrix, so anything can be routed: points (Euclidean), sweeps with a
/// transit callback (see sweeps.hpp), or a user's own costs. Costs may be asymmetric. A task may
/// have a *twin* node (the same sweep flown the other way): the solver visits exactly one node
/// of every {node, twin} pair and chooses which.
///
/// Strategies: `MinMax` (giant tour + optimal min-max split, then iterated local search:
/// ruin-and-recreate seeded half of the time on the makespan route, granular local search with
/// relocate / swap / 2-opt / or-opt / 2-opt* under the lexicographic objective (makespan, routes
/// at the makespan, total cost), alternating with "squeeze" rounds that push every route below
/// a cap just under the makespan; simulated-annealing acceptance), `CapBisection` (the thesis's
/// scheme: minimise the total cost under a per-route cap, bisection on the cap), `Exact`
/// (dynamic programming, at most kMaxExactTasks tasks). Results are deterministic for a given seed
/// and thread count when the search is stopped by `max_iterations` (a time limit stops after
/// however much work the machine did: give one only as a safety net well above the time the
/// iterations take; benchmarks/vrp_mtsplib_bench.cpp has figures).

#include <sweepmap/core/types.hpp>

#include <Eigen/Core>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

namespace sweepmap::vrp {

/// Largest number of tasks (non-depot nodes, a twin pair counting once) the exact mode accepts.
inline constexpr int kMaxExactTasks = 12;

/// A routing problem over a cost matrix.
struct Problem {
  /// cost(i, j): cost of going from node i to node j, including any work done at j (4.14).
  /// Square, finite, non-negative. The diagonal is ignored.
  Eigen::MatrixXd cost;
  /// Index of the depot node (every route starts and ends there).
  int depot = 0;
  /// Number of vehicles (drones), K >= 1. Routes may stay empty.
  int vehicles = 1;
  /// Per-route cost limit (battery), same unit as `cost`; +inf = none. MinMax reports whether
  /// the makespan meets it; CapBisection never lets the cap above it.
  double route_cost_limit = std::numeric_limits<double>::infinity();
  /// Optional: twin[i] is node i served the other way (twin[twin[i]] == i, twin[depot] ==
  /// depot, twin[i] == i for a node without one). Empty = no twins. Exactly one node of each
  /// pair is visited.
  std::vector<int> twin;
};

/// Problem with Euclidean (real-valued, not rounded) costs between 2D or 3D points.
Problem euclidean_problem(const std::vector<Vec2d>& points, int depot, int vehicles);
Problem euclidean_problem(const std::vector<Vec3d>& points, int depot, int vehicles);

enum class Strategy {
  MinMax,        ///< minimise the longest route directly (default)
  CapBisection,  ///< thesis: minimise total cost under a route cap, bisection on the cap
  Exact,         ///< optimal by dynamic programming, <= kMaxExactTasks tasks
};

struct SolverOptions {
  Strategy strategy = Strategy::MinMax;
  /// Wall-clock limit in seconds (0 or negative = none; then max_iterations must be set).
  double time_limit_s = 10.0;
  /// Search iterations per thread (ruin-recreate-improve rounds); -1 = no limit. With a limit
  /// and no time limit the result depends only on the seed and the thread count.
  std::int64_t max_iterations = -1;
  std::uint64_t seed = 1;
  /// Independent search threads (1 = the calling thread only).
  int threads = 1;
  /// Stop as soon as the makespan is at or below this value (the lower bound always stops).
  double target_makespan = -std::numeric_limits<double>::infinity();
  /// CapBisection: number of bisection steps; the time limit is shared between them.
  int bisection_steps = 12;
  /// After the search, a drone stays home when the other routes can absorb its tasks without
  /// the makespan growing by more than this fraction (0 = only if it does not grow at all).
  double stay_home_tolerance = 0.0;
  /// Neighbour list length of the granular local search.
  int neighbours = 16;
  /// The local search after each ruin-and-recreate round. false (default): a full search
  /// every round; the same results as the solver had before this option, ~1.7-1.9x faster than
  /// it (move costs built as the pieces are added, moves between two routes neither of which
  /// changed since they were last rejected skipped). true: the squeeze rounds search every task,
  /// the search on the objective scans only the tasks that ruin, recreate and squeeze moved
  /// (then those its own moves touch), and a candidate good enough to be kept (better than the
  /// best, or accepted by the annealing) is polished by a full search: ~10 % faster again on
  /// 120 sweeps, makespans better on random sweep sets on average over seeds but worse on some
  /// mTSPLib seeds (eil76 m = 5), so not the default (benchmarks/vrp_mtsplib_bench.cpp).
  bool focused_search = false;
};

struct Solution {
  /// One route per vehicle: the visited nodes in order, depot excluded (empty = stays home).
  std::vector<std::vector<int>> routes;
  /// Cost of each route, depot to depot.
  std::vector<double> route_costs;
  double makespan = 0.0;        ///< longest route cost
  double total_cost = 0.0;      ///< sum of the route costs
  double lower_bound = 0.0;     ///< no solution has a smaller makespan
  double gap = 0.0;             ///< (makespan - lower_bound) / lower_bound, 0 when the bound is 0
  bool proven_optimal = false;  ///< exact mode, or makespan reached the lower bound
  bool within_limit = true;     ///< makespan <= Problem::route_cost_limit
  double seconds = 0.0;         ///< wall time of the solve
  std::int64_t iterations = 0;  ///< search iterations summed over threads
  std::string strategy;         ///< "minmax", "bisection" or "exact"
};

/// Checks the problem (square finite non-negative matrix, depot and twins valid, K >= 1);
/// throws InputError naming the field otherwise.
void validate_problem(const Problem& problem);

/// Solves with the chosen strategy.
Solution solve(const Problem& problem, const SolverOptions& options = {});

/// Exact min-max optimum by dynamic programming; throws InputError above kMaxExactTasks tasks.
Solution solve_exact(const Problem& problem);

/// A lower bound on the makespan: the farthest task's cheapest round trip, and for symmetric
/// matrices without twins a Held–Karp (Lagrangian K-tree) bound on the total cost divided by K.
double makespan_lower_bound(const Problem& problem);

/// Cost of one route (depot excluded from `route`), depot to depot; 0 for an empty route.
double route_cost(const Problem& problem, const std::vector<int>& route);

/// Empty string when `solution` is a valid answer to `problem` (K routes, every task once via
/// one node of its twin pair, no depot inside a route, costs consistent); else what is wrong.
std::string check_solution(const Problem& problem, const Solution& solution);

}  // namespace sweepmap::vrp
