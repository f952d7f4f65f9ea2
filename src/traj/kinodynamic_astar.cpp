// Kinodynamic A* over constant-acceleration motion primitives with an analytic shot to the goal.
#include <sweepmap/traj/kinodynamic_astar.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <queue>
#include <unordered_map>

namespace sweepmap::traj {

Vec3d KinoPath::position(double t) const {
  if (segments.empty()) return Vec3d::Zero();
  for (const auto& s : segments) {
    if (t <= s.duration) return s.position(std::max(t, 0.0));
    t -= s.duration;
  }
  return segments.back().position(segments.back().duration);
}

std::vector<Vec3d> KinoPath::sample(double step_s) const {
  std::vector<Vec3d> out;
  const double total = duration();
  const int n = std::max(1, static_cast<int>(std::ceil(total / step_s)));
  out.reserve(n + 1);
  for (int k = 0; k <= n; ++k) out.push_back(position(total * k / n));
  return out;
}

double required_clearance(const Vec3d& p, const Vec3d& start, const Vec3d& goal, double safety_m,
                          double margin_m) {
  constexpr double kFade_m = 2.0;
  const double near = std::min((p - start).norm(), (p - goal).norm());
  return safety_m + margin_m * std::clamp(near / kFade_m, 0.0, 1.0);
}

namespace {

struct Node {
  KinoState state;
  double g = 0.0;
  int parent = -1;
  KinoSegment from_parent;
};

struct Search {
  const map::DistanceField& field;
  const TrajParams& params;
  KinoState start, goal;
  Aabb box;

  bool point_clear(const Vec3d& p) const {
    if (!box.contains(p)) return false;
    const auto q = field.query(p);
    if (!q) return false;
    return q->distance_m >= required_clearance(p, start.p, goal.p, params.safety_radius_m,
                                               params.astar.clearance_margin_m);
  }
  /// Samples the segment about every 0.2 m (and at least every 0.1 s).
  bool segment_clear(const KinoSegment& s) const {
    const double speed = std::max(s.v0.norm(), s.velocity(s.duration).norm());
    const double len =
        speed * s.duration + 0.5 * s.acceleration(0).norm() * s.duration * s.duration;
    const int n = std::max(
        {2, static_cast<int>(std::ceil(len / 0.2)), static_cast<int>(std::ceil(s.duration / 0.1))});
    for (int k = 1; k <= n; ++k)
      if (!point_clear(s.position(s.duration * k / n))) return false;
    return true;
  }
  double heuristic(const Vec3d& p) const {
    return params.astar.heuristic_weight * params.astar.time_weight * (goal.p - p).norm() /
           params.v_max_mps;
  }
  /// The cheapest feasible cubic from `from` to the goal state, if any.
  bool shot(const KinoState& from, KinoSegment& out) const {
    const Vec3d dp = goal.p - from.p;
    const double rho = params.astar.time_weight;
    const double vmax = params.v_max_mps * 1.0001, amax = params.a_max_mps2 * 1.0001;
    const double t_lb = std::max(dp.norm() / params.v_max_mps, 0.2);
    double best = std::numeric_limits<double>::infinity();
    for (double T = t_lb; T < 6.0 * t_lb + 20.0; T *= 1.12) {
      KinoSegment s;
      s.p0 = from.p;
      s.v0 = from.v;
      s.duration = T;
      const Vec3d d = dp - from.v * T, e = goal.v - from.v;
      s.c3 = (e * T - 2.0 * d) / (T * T * T);
      s.c2 = (3.0 * d - e * T) / (T * T);
      const Vec3d a0 = s.acceleration(0), a1 = s.acceleration(T);
      if (a0.norm() > amax || a1.norm() > amax) continue;
      bool ok = true;
      for (int k = 1; k < 16 && ok; ++k) ok = s.velocity(T * k / 16).norm() <= vmax;
      if (!ok) continue;
      // ∫|a|² for a linear a(t) = a0 + (a1 − a0) t / T.
      const Vec3d da = a1 - a0;
      const double effort = T * (a0.squaredNorm() + a0.dot(da) + da.squaredNorm() / 3.0);
      const double cost = rho * T + effort;
      if (cost < best) {
        best = cost;
        out = s;
      }
    }
    return std::isfinite(best);
  }
  std::int64_t key(const Vec3d& p) const {
    const double r = params.astar.resolution_m;
    const auto ix = static_cast<std::int64_t>(std::floor((p.x() - box.min.x()) / r));
    const auto iy = static_cast<std::int64_t>(std::floor((p.y() - box.min.y()) / r));
    const auto iz = static_cast<std::int64_t>(std::floor((p.z() - box.min.z()) / r));
    constexpr std::int64_t kMask = (std::int64_t{1} << 21) - 1;  // 21 bits per axis
    return ((ix & kMask) << 42) | ((iy & kMask) << 21) | (iz & kMask);
  }
};

}  // namespace

KinoPath kinodynamic_search(const map::DistanceField& field, const KinoState& start,
                            const KinoState& goal, const TrajParams& params) {
  Search s{field, params, start, goal, {}};
  s.box.extend(start.p);
  s.box.extend(goal.p);
  s.box.min -= Vec3d::Constant(params.astar.search_margin_m);
  s.box.max += Vec3d::Constant(params.astar.search_margin_m);
  s.box.min.z() = std::max(s.box.min.z(), params.ground_z_m + params.safety_radius_m);
  s.box.min.z() = std::min(s.box.min.z(), std::min(start.p.z(), goal.p.z()));

  // The acceleration set: a lattice with |a| ≤ a_max.
  std::vector<Vec3d> accels;
  const int L = std::max(1, params.astar.accel_levels);
  for (int i = -L; i <= L; ++i)
    for (int j = -L; j <= L; ++j)
      for (int k = -L; k <= L; ++k) {
        const Vec3d a = Vec3d(i, j, k) * (params.a_max_mps2 / L);
        if (a.norm() <= params.a_max_mps2 * 1.0001) accels.push_back(a);
      }
  const double tau = params.astar.primitive_s, rho = params.astar.time_weight;

  KinoPath path;
  std::vector<Node> nodes;
  nodes.push_back({start, 0.0, -1, {}});
  using Entry = std::pair<double, int>;
  std::priority_queue<Entry, std::vector<Entry>, std::greater<>> open;
  open.push({s.heuristic(start.p), 0});
  std::unordered_map<std::int64_t, double> best_g;  // lowest g pushed per voxel
  std::unordered_map<std::int64_t, bool> closed;
  best_g[s.key(start.p)] = 0.0;

  int goal_node = -1;
  KinoSegment final_shot;
  while (!open.empty() && path.expansions < params.astar.max_expansions) {
    const int idx = open.top().second;
    open.pop();
    const Node cur = nodes[idx];
    const std::int64_t ck = s.key(cur.state.p);
    if (idx != 0 && closed[ck]) continue;
    closed[ck] = true;
    ++path.expansions;
    KinoSegment sh;
    if (s.shot(cur.state, sh) && s.segment_clear(sh)) {
      goal_node = idx;
      final_shot = sh;
      break;
    }
    for (const Vec3d& a : accels) {
      KinoSegment seg;
      seg.p0 = cur.state.p;
      seg.v0 = cur.state.v;
      seg.c2 = 0.5 * a;
      seg.duration = tau;
      const Vec3d v1 = seg.velocity(tau);
      if (v1.norm() > params.v_max_mps) continue;
      const Vec3d p1 = seg.position(tau);
      const std::int64_t k1 = s.key(p1);
      if (k1 == ck) continue;
      if (auto c = closed.find(k1); c != closed.end() && c->second) continue;
      const double g1 = cur.g + (a.squaredNorm() + rho) * tau;
      if (auto b = best_g.find(k1); b != best_g.end() && b->second <= g1) continue;
      if (!s.segment_clear(seg)) continue;
      best_g[k1] = g1;
      nodes.push_back({{p1, v1}, g1, idx, seg});
      open.push({g1 + s.heuristic(p1), static_cast<int>(nodes.size()) - 1});
    }
  }
  if (goal_node < 0) return path;
  for (int i = goal_node; nodes[i].parent >= 0; i = nodes[i].parent)
    path.segments.push_back(nodes[i].from_parent);
  std::reverse(path.segments.begin(), path.segments.end());
  path.segments.push_back(final_shot);
  path.found = true;
  return path;
}

}  // namespace sweepmap::traj
