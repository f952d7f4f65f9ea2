#pragma once
// Internal search engine of the VRP solver: route state with prefix costs, segment
// concatenation, granular local search, ruin-and-recreate, iterated local search.
#include <sweepmap/vrp/solver.hpp>

#include <chrono>
#include <cstdint>
#include <random>
#include <vector>

namespace sweepmap::vrp::detail {
// (Hidden: internal to the library, so calls between these functions can be inlined in the
// -fPIC build; default visibility would make each an interposable call.)
#pragma GCC visibility push(hidden)

/// The problem as the search sees it: flat cost matrix, twins, tasks and neighbour lists.
struct Instance {
  int n = 0;  // matrix size
  int depot = 0;
  int vehicles = 1;
  std::vector<double> c;  // n*n, row-major
  std::vector<int> tw;    // twin of each node (itself when none)
  bool has_twins = false;
  std::vector<int> task_node;           // task -> its first node
  std::vector<int> task_of;             // node -> task, -1 for the depot
  std::vector<std::vector<int>> neigh;  // task -> nearest other tasks
  double eps = 1e-9;                    // absolute tolerance on costs

  double d(int i, int j) const { return c[static_cast<std::size_t>(i) * n + j]; }
  int tasks() const { return static_cast<int>(task_node.size()); }
};

Instance make_instance(const Problem& problem, int neighbours);

/// One route: s = [depot, ..., depot]; F[k] = cost from s[0] to s[k]; R[k] = cost of running
/// s[0..k] backwards with every node replaced by its twin.
struct Route {
  std::vector<int> s;
  std::vector<double> F, R;
  double cost() const { return F.back(); }
  int size() const { return static_cast<int>(s.size()) - 2; }
};

struct State {
  std::vector<Route> r;
  std::vector<int> route_of, pos_of, node_of;  // per task
  void init(const Instance& in, int routes);
  void rebuild(const Instance& in, int k);
  void rebuild_all(const Instance& in);
  double makespan() const;
  double total() const;
};

/// What the search minimises. MinMax: (makespan, routes at the makespan, total cost),
/// lexicographic. CapTotal: (cost above the cap summed over routes, total cost).
struct Objective {
  enum Kind { MinMax, CapTotal } kind = MinMax;
  double cap = 0.0;
};

struct Score {
  double a = 0.0;
  int cnt = 0;
  double b = 0.0;
};

Score score_of(const Instance& in, const State& st, const Objective& obj);
bool better(const Score& x, const Score& y, double eps);

/// Granular local search to a local optimum. Returns the number of improving moves applied.
/// `focus` (one flag per task) = null: every pass scans every task. Otherwise only the flagged
/// tasks are scanned at first, and then those a move gave a new predecessor or successor (and
/// the tasks of a new makespan route): the local optimum is then one around the changes only,
/// which is what a ruin-and-recreate step needs at a fraction of the cost.
int local_search(const Instance& in, State& st, const Objective& obj, std::mt19937_64& rng,
                 int max_passes = 1000, const std::vector<char>* focus = nullptr);

/// Flags the tasks whose node, predecessor or successor differ between `before` and `after`
/// (a task missing from one of them counts as changed).
std::vector<char> changed_tasks(const Instance& in, const State& before, const State& after);

/// Removes `tasks` from their routes.
void remove_tasks(const Instance& in, State& st, const std::vector<int>& tasks);

/// Inserts every task at its cheapest position, penalising routes pushed above `cap`.
/// `strict`: only positions keeping the route at or below cap; returns false if one failed
/// (the remaining tasks are then not inserted).
bool insert_tasks(const Instance& in, State& st, const std::vector<int>& tasks, double cap,
                  bool strict, std::mt19937_64& rng);

/// A giant tour improved by local search, split optimally into at most `routes` pieces.
State construct(const Instance& in, int routes, std::mt19937_64& rng);

struct Limits {
  std::chrono::steady_clock::time_point deadline = std::chrono::steady_clock::time_point::max();
  std::int64_t max_iterations = -1;
  double stop_at = -1e300;  // stop when score.a <= stop_at (MinMax: makespan)
  bool focused = false;     // SolverOptions::focused_search
};

/// Iterated local search with ruin-and-recreate and a simulated-annealing acceptance whose
/// temperature starts at `start_temperature` x the initial objective and falls 100-fold.
State iterated_local_search(const Instance& in, const State& start, const Objective& obj,
                            const Limits& limits, std::uint64_t seed, std::int64_t& iterations,
                            double start_temperature = 0.01);

/// Empties the cheapest routes while the others absorb their tasks with a makespan growth of at
/// most `tolerance` (fraction).
void send_drones_home(const Instance& in, State& st, double tolerance, std::mt19937_64& rng);

std::uint64_t mix_seed(std::uint64_t seed, std::uint64_t stream);

#pragma GCC visibility pop
}  // namespace sweepmap::vrp::detail
