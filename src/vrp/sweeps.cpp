#include <sweepmap/core/error.hpp>
#include <sweepmap/vrp/sweeps.hpp>

#include <cmath>
#include <string>

namespace sweepmap::vrp {

Problem sweep_problem(const std::vector<Sweep>& sweeps, const Vec3d& depot, int drones,
                      const TransitCost& transit, bool symmetric_transit) {
  const int S = static_cast<int>(sweeps.size());
  for (int i = 0; i < S; ++i)
    if (!std::isfinite(sweeps[i].length) || sweeps[i].length < 0 || !sweeps[i].a.allFinite() ||
        !sweeps[i].b.allFinite())
      throw InputError("vrp sweeps: sweep " + std::to_string(i) +
                       " has a non-finite entrance or a negative length");
  // Points: 0 = depot, 1 + 2i = sweep i's a, 2 + 2i = its b.
  const int P = 1 + 2 * S;
  std::vector<Vec3d> pts(P);
  pts[0] = depot;
  for (int i = 0; i < S; ++i) {
    pts[1 + 2 * i] = sweeps[i].a;
    pts[2 + 2 * i] = sweeps[i].b;
  }
  auto move = [&](const Vec3d& p, const Vec3d& q) {
    const double c = transit ? transit(p, q) : (q - p).norm();
    if (!std::isfinite(c) || c < 0)
      throw InputError("vrp sweeps: the transit cost from (" + std::to_string(p.x()) + ", " +
                       std::to_string(p.y()) + ", " + std::to_string(p.z()) + ") is " +
                       std::to_string(c) + "; it must be finite and non-negative");
    return c;
  };
  Eigen::MatrixXd T = Eigen::MatrixXd::Zero(P, P);
  for (int i = 0; i < P; ++i)
    for (int j = symmetric_transit ? i + 1 : 0; j < P; ++j) {
      if (i == j) continue;
      T(i, j) = move(pts[i], pts[j]);
      if (symmetric_transit) T(j, i) = T(i, j);
    }
  // Node n: depot (0) or sweep (n - 1) / 2 flown forward (odd n) or backward (even n).
  // Node n (matrix index) and point n coincide for the entry: node 1 + 2i enters at point
  // 1 + 2i (a), node 2 + 2i at point 2 + 2i (b).
  auto entry_pt = [](int n) { return n; };
  auto exit_pt = [](int n) { return n == 0 ? 0 : (n % 2 == 1 ? n + 1 : n - 1); };
  // Forward node 1 + 2i enters at a (point 1 + 2i) and leaves at b (point 2 + 2i); backward
  // node 2 + 2i enters at b (point 2 + 2i) and leaves at a (point 1 + 2i).
  Problem prob;
  const int N = P;
  prob.cost = Eigen::MatrixXd::Zero(N, N);
  prob.twin.resize(N);
  prob.twin[0] = 0;
  for (int n = 1; n < N; ++n) prob.twin[n] = n % 2 == 1 ? n + 1 : n - 1;
  for (int x = 0; x < N; ++x)
    for (int y = 0; y < N; ++y) {
      if (x == y) continue;
      const double len = y == 0 ? 0.0 : sweeps[(y - 1) / 2].length;
      prob.cost(x, y) = T(exit_pt(x), entry_pt(y)) + len;
    }
  prob.depot = 0;
  prob.vehicles = drones;
  return prob;
}

SweepRouting route_sweeps(const std::vector<Sweep>& sweeps, const Vec3d& depot, int drones,
                          const TransitCost& transit, const SweepRoutingOptions& options) {
  if (drones < 1)
    throw InputError("vrp sweeps: drones must be at least 1 (got " + std::to_string(drones) + ")");
  const Problem prob = sweep_problem(sweeps, depot, drones, transit, options.symmetric_transit);
  SweepRouting out;
  out.solution = solve(prob, options.solver);
  for (std::size_t k = 0; k < out.solution.routes.size(); ++k) {
    std::vector<DirectedSweep> d;
    for (int n : out.solution.routes[k]) d.push_back(DirectedSweep{(n - 1) / 2, n % 2 == 0});
    out.drones_used += !d.empty();
    out.drones.push_back(std::move(d));
  }
  out.drone_costs = out.solution.route_costs;
  out.makespan = out.solution.makespan;
  out.lower_bound = out.solution.lower_bound;
  out.gap = out.solution.gap;
  return out;
}

}  // namespace sweepmap::vrp
