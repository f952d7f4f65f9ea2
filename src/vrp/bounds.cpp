// Lower bounds on the makespan.
#include <sweepmap/vrp/solver.hpp>

#include "search.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

namespace sweepmap::vrp {
namespace {

/// Held–Karp 1-tree bound on the optimal TSP tour through all nodes (symmetric matrix), by
/// subgradient optimisation of the node penalties.
double held_karp_bound(const detail::Instance& in, int max_iterations) {
  const int n = in.n;
  if (n < 3) return 0.0;
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<double> pi(n, 0.0), key(n), best_key_from(n);
  std::vector<int> parent(n), degree(n);
  std::vector<char> done(n);
  double best = 0.0, step = 0.0;
  // Special node of the 1-tree: the depot.
  const int root = in.depot;
  int since_improved = 0;
  for (int it = 0; it < max_iterations; ++it) {
    // Minimum spanning tree on all nodes but root (Prim, dense).
    std::fill(done.begin(), done.end(), 0);
    std::fill(degree.begin(), degree.end(), 0);
    std::fill(key.begin(), key.end(), inf);
    const int first = root == 0 ? 1 : 0;
    key[first] = 0.0;
    parent[first] = -1;
    done[root] = 1;
    double tree = 0.0;
    for (int cnt = 0; cnt < n - 1; ++cnt) {
      int u = -1;
      for (int v = 0; v < n; ++v)
        if (!done[v] && (u < 0 || key[v] < key[u])) u = v;
      done[u] = 1;
      tree += key[u];
      if (parent[u] >= 0) {
        ++degree[u];
        ++degree[parent[u]];
      }
      for (int v = 0; v < n; ++v) {
        if (done[v]) continue;
        const double w = in.d(u, v) + pi[u] + pi[v];
        if (w < key[v]) {
          key[v] = w;
          parent[v] = u;
        }
      }
    }
    // The root joins by its two cheapest edges.
    double e1 = inf, e2 = inf;
    int a1 = -1, a2 = -1;
    for (int v = 0; v < n; ++v) {
      if (v == root) continue;
      const double w = in.d(root, v) + pi[root] + pi[v];
      if (w < e1) {
        e2 = e1;
        a2 = a1;
        e1 = w;
        a1 = v;
      } else if (w < e2) {
        e2 = w;
        a2 = v;
      }
    }
    degree[root] = 2;
    ++degree[a1];
    ++degree[a2];
    double sum_pi = 0.0;
    for (double p : pi) sum_pi += p;
    const double value = tree + e1 + e2 - 2.0 * sum_pi;
    if (value > best + 1e-12 * std::abs(best)) {
      best = value;
      since_improved = 0;
    } else if (++since_improved > 20) {
      step *= 0.5;
      since_improved = 0;
    }
    double norm = 0.0;
    for (int v = 0; v < n; ++v) norm += (degree[v] - 2) * (degree[v] - 2);
    if (norm == 0) break;  // the 1-tree is a tour: optimal
    if (it == 0) step = 0.01 * value / n;
    if (step < 1e-9 * std::max(1.0, value)) break;
    for (int v = 0; v < n; ++v) pi[v] += step * (degree[v] - 2);
  }
  return best;
}

bool symmetric_metric(const detail::Instance& in) {
  const int n = in.n;
  if (in.has_twins || n > 600) return false;
  for (int i = 0; i < n; ++i)
    for (int j = i + 1; j < n; ++j)
      if (std::abs(in.d(i, j) - in.d(j, i)) > in.eps) return false;
  for (int k = 0; k < n; ++k)
    for (int i = 0; i < n; ++i)
      for (int j = i + 1; j < n; ++j)
        if (in.d(i, j) > in.d(i, k) + in.d(k, j) + 1e-9 * (1.0 + in.d(i, j))) return false;
  return true;
}

/// Cheapest path costs from `source` to every node (forward) or from every node to `source`
/// (backward), dense Dijkstra. A route reaching a node costs at least these, with or without
/// the triangle inequality.
std::vector<double> shortest_paths(const detail::Instance& in, int source, bool forward) {
  const int n = in.n;
  std::vector<double> dist(n, std::numeric_limits<double>::infinity());
  std::vector<char> done(n, 0);
  dist[source] = 0.0;
  for (int it = 0; it < n; ++it) {
    int u = -1;
    for (int v = 0; v < n; ++v)
      if (!done[v] && (u < 0 || dist[v] < dist[u])) u = v;
    if (u < 0) break;
    done[u] = 1;
    for (int v = 0; v < n; ++v) {
      const double w = forward ? in.d(u, v) : in.d(v, u);
      if (!done[v] && dist[u] + w < dist[v]) dist[v] = dist[u] + w;
    }
  }
  return dist;
}

}  // namespace

double makespan_lower_bound(const Problem& problem) {
  validate_problem(problem);
  const detail::Instance in = detail::make_instance(problem, 1);
  const auto to = shortest_paths(in, in.depot, true), back = shortest_paths(in, in.depot, false);
  double lb = 0.0;
  for (int t = 0; t < in.tasks(); ++t) {
    const int x = in.task_node[t], y = in.tw[x];
    lb = std::max(lb, std::min(to[x] + back[x], to[y] + back[y]));
  }
  // Every task is entered once and left once, and some route returns to the depot: the sum of
  // the cheapest ways in (or out) bounds the total cost, whatever the matrix, so / K bounds the
  // makespan. Weak for points, useful for sweeps (it counts every sweep's length).
  if (in.tasks() >= 1) {
    const double inf = std::numeric_limits<double>::infinity();
    double sum_in = 0.0, sum_out = 0.0, depot_in = inf, depot_out = inf;
    for (int t = 0; t < in.tasks(); ++t) {
      double best_in = inf, best_out = inf;
      for (int y : {in.task_node[t], in.tw[in.task_node[t]]})
        for (int x = 0; x < in.n; ++x) {
          if (in.task_of[x] == t) continue;
          best_in = std::min(best_in, in.d(x, y));
          best_out = std::min(best_out, in.d(y, x));
        }
      sum_in += best_in;
      sum_out += best_out;
      const int x = in.task_node[t], y = in.tw[x];
      depot_in = std::min({depot_in, in.d(x, in.depot), in.d(y, in.depot)});
      depot_out = std::min({depot_out, in.d(in.depot, x), in.d(in.depot, y)});
    }
    lb = std::max(
        lb, std::max(sum_in + depot_in, sum_out + depot_out) / problem.vehicles * (1.0 - 1e-12));
  }
  // With the triangle inequality the K routes joined at the depot form one closed walk, which
  // shortcuts to a tour: total >= TSP >= Held–Karp, and makespan >= total / K.
  if (in.tasks() >= 2 && symmetric_metric(in)) {
    const double hk = held_karp_bound(in, 400);
    lb = std::max(lb, hk / problem.vehicles * (1.0 - 1e-9));
  }
  return lb;
}

}  // namespace sweepmap::vrp
