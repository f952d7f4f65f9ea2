#include <sweepmap/core/error.hpp>
#include <sweepmap/vrp/sweeps.hpp>

#include <cmath>
#include <string>

namespace sweepmap::vrp {

namespace {

/// Minimum time along a line of length d from speed s0 to s1 (negative: moving backwards), with
/// |speed| <= v and |acceleration| <= a.
double line_time(double d, double s0, double s1, double v, double a) {
  double t = 0.0;
  if (s0 < 0.0) {  // brake first, then cover the ground lost
    t += -s0 / a;
    d += s0 * s0 / (2.0 * a);
    s0 = 0.0;
  }
  if (s1 < 0.0) {
    t += -s1 / a;
    d += s1 * s1 / (2.0 * a);
    s1 = 0.0;
  }
  s0 = std::min(s0, v);
  s1 = std::min(s1, v);
  if (d < std::abs(s1 * s1 - s0 * s0) / (2.0 * a)) {
    // Too short to change speed fully: the mean speed over it.
    return t + (s0 + s1 > 0.0 ? 2.0 * d / (s0 + s1) : 0.0);
  }
  const double peak = std::min(v, std::sqrt(a * d + 0.5 * (s0 * s0 + s1 * s1)));
  const double ramps = (2.0 * peak * peak - s0 * s0 - s1 * s1) / (2.0 * a);
  t += (peak - s0) / a + (peak - s1) / a;
  if (peak > 0.0) t += std::max(0.0, d - ramps) / peak;
  return t;
}

}  // namespace

double transit_overhead_s(const Vec3d& delta, const Vec3d& v_exit, const Vec3d& v_entry,
                          const TransitDynamics& dyn) {
  if (!dyn.enabled()) return 0.0;
  const double d = delta.norm();
  Vec3d u;
  if (d > 1e-6) {
    u = delta / d;
  } else if (v_exit.norm() > 1e-9) {
    u = v_exit.normalized();
  } else if (v_entry.norm() > 1e-9) {
    u = v_entry.normalized();
  } else {
    return 0.0;
  }
  const double s0 = v_exit.dot(u), s1 = v_entry.dot(u);
  const double across = (v_exit - s0 * u).norm() + (v_entry - s1 * u).norm();
  const double t =
      line_time(d, s0, s1, dyn.v_max_mps, dyn.a_max_mps2) + 0.5 * across / dyn.a_max_mps2;
  return std::max(0.0, t - d / dyn.v_max_mps);
}

Problem sweep_problem(const std::vector<Sweep>& sweeps, const Vec3d& depot, int drones,
                      const TransitCost& transit, bool symmetric_transit,
                      const TransitDynamics& dynamics) {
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
  // Velocity of node n's sweep (the same at entry and exit: a straight pass); 0 at the depot.
  auto velocity = [&](int n) -> Vec3d {
    if (n == 0) return Vec3d::Zero();
    const Sweep& s = sweeps[(n - 1) / 2];
    const Vec3d dir = n % 2 == 1 ? Vec3d(s.b - s.a) : Vec3d(s.a - s.b);
    const double len = dir.norm();
    return len > 1e-9 ? Vec3d(dir * (s.speed_mps / len)) : Vec3d::Zero();
  };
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
      const double extra = dynamics.enabled()
                               ? transit_overhead_s(pts[entry_pt(y)] - pts[exit_pt(x)], velocity(x),
                                                    velocity(y), dynamics)
                               : 0.0;
      prob.cost(x, y) = T(exit_pt(x), entry_pt(y)) + extra + len;
    }
  prob.depot = 0;
  prob.vehicles = drones;
  return prob;
}

SweepRouting route_sweeps(const std::vector<Sweep>& sweeps, const Vec3d& depot, int drones,
                          const TransitCost& transit, const SweepRoutingOptions& options) {
  if (drones < 1)
    throw InputError("vrp sweeps: drones must be at least 1 (got " + std::to_string(drones) + ")");
  const Problem prob =
      sweep_problem(sweeps, depot, drones, transit, options.symmetric_transit, options.dynamics);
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
