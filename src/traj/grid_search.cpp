// Lattice A* with line-of-sight pruning over the distance field.
#include <sweepmap/traj/grid_search.hpp>
#include <sweepmap/traj/kinodynamic_astar.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <queue>
#include <unordered_map>

namespace sweepmap::traj {

bool grid_segment_clear(const map::DistanceField& field, const Vec3d& a, const Vec3d& b,
                        const Vec3d& start, const Vec3d& goal, const TrajParams& params,
                        double margin_m) {
  const double len = (b - a).norm();
  const int n = std::max(1, static_cast<int>(std::ceil(len / 0.1)));
  for (int i = 0; i <= n; ++i) {
    const Vec3d p = a + (b - a) * (static_cast<double>(i) / n);
    if (p.z() < params.ground_z_m + params.safety_radius_m - 1e-9 &&
        p.z() < std::min(start.z(), goal.z()) - 1e-9) {
      return false;
    }
    const auto q = field.query(p);
    if (!q || q->distance_m < required_clearance(p, start, goal, params.safety_radius_m, margin_m))
      return false;
  }
  return true;
}

GridPath grid_search(const map::DistanceField& field, const Vec3d& start, const Vec3d& goal,
                     const TrajParams& params, const GridSearchParams& gp) {
  GridPath out;
  const double h = gp.cell_m;
  Vec3d lo = start.cwiseMin(goal) - Vec3d::Constant(gp.search_margin_m);
  const Vec3d hi = start.cwiseMax(goal) + Vec3d::Constant(gp.search_margin_m);
  lo.z() = std::max(
      lo.z(), std::min(params.ground_z_m + params.safety_radius_m, std::min(start.z(), goal.z())));
  const Vec3i dims = ((hi - lo) / h).array().ceil().cast<int>() + 1;
  auto cell_of = [&](const Vec3d& p) -> Vec3i {
    return ((p - lo) / h).array().round().cast<int>().cwiseMax(0).cwiseMin(dims.array() - 1);
  };
  auto key = [&](const Vec3i& c) {
    return (static_cast<std::int64_t>(c.z()) * dims.y() + c.y()) * dims.x() + c.x();
  };
  auto center = [&](const Vec3i& c) -> Vec3d { return lo + c.cast<double>() * h; };
  // Per-cell state: dense arrays when the box is small enough, else hash maps.
  const std::int64_t total = static_cast<std::int64_t>(dims.x()) * dims.y() * dims.z();
  const bool dense = total <= (std::int64_t{1} << 23);
  constexpr std::uint8_t kUnknown = 0, kFree = 1, kBlocked = 2, kClosed = 4;
  std::vector<std::uint8_t> state_v(dense ? static_cast<std::size_t>(total) : 0, kUnknown);
  std::vector<float> g_v(dense ? static_cast<std::size_t>(total) : 0,
                         std::numeric_limits<float>::infinity());
  std::vector<std::int64_t> parent_v(dense ? static_cast<std::size_t>(total) : 0, -1);
  std::unordered_map<std::int64_t, std::uint8_t> state_h;
  std::unordered_map<std::int64_t, float> g_h;
  std::unordered_map<std::int64_t, std::int64_t> parent_h;
  auto state = [&](std::int64_t k) -> std::uint8_t& {
    return dense ? state_v[static_cast<std::size_t>(k)] : state_h[k];
  };
  auto g_of = [&](std::int64_t k) {
    if (dense) return g_v[static_cast<std::size_t>(k)];
    const auto it = g_h.find(k);
    return it == g_h.end() ? std::numeric_limits<float>::infinity() : it->second;
  };
  auto set_g = [&](std::int64_t k, float g, std::int64_t parent) {
    if (dense) {
      g_v[static_cast<std::size_t>(k)] = g;
      parent_v[static_cast<std::size_t>(k)] = parent;
    } else {
      g_h[k] = g;
      parent_h[k] = parent;
    }
  };
  auto parent_of = [&](std::int64_t k) {
    return dense ? parent_v[static_cast<std::size_t>(k)] : parent_h[k];
  };
  // Cell validity, computed once per cell.
  auto cell_free = [&](std::int64_t k, const Vec3i& c) {
    std::uint8_t& st = state(k);
    if (st & (kFree | kBlocked)) return (st & kFree) != 0;
    const Vec3d p = center(c);
    bool ok = p.z() >= params.ground_z_m + params.safety_radius_m - 1e-9;
    if (ok) {
      const auto q = field.query(p);
      ok = q &&
           q->distance_m >= required_clearance(p, start, goal, params.safety_radius_m, gp.margin_m);
    }
    st |= ok ? kFree : kBlocked;
    return ok;
  };
  const Vec3i c0 = cell_of(start), c1 = cell_of(goal);
  // The ends connect to their cells by straight segments (they may sit off the lattice).
  struct Entry {
    float f;
    std::int64_t k;
    bool operator>(const Entry& o) const { return f > o.f; }
  };
  std::priority_queue<Entry, std::vector<Entry>, std::greater<>> open;
  auto decode = [&](std::int64_t k) {
    const int x = static_cast<int>(k % dims.x());
    const int y = static_cast<int>((k / dims.x()) % dims.y());
    const int z = static_cast<int>(k / (static_cast<std::int64_t>(dims.x()) * dims.y()));
    return Vec3i(x, y, z);
  };
  const std::int64_t k0 = key(c0), k1 = key(c1);
  if (!grid_segment_clear(field, start, center(c0), start, goal, params, gp.margin_m) ||
      !grid_segment_clear(field, center(c1), goal, start, goal, params, gp.margin_m)) {
    return out;
  }
  set_g(k0, 0.f, -1);
  open.push({static_cast<float>((center(c0) - center(c1)).norm()), k0});
  bool reached = false;
  const Vec3d goal_c = center(c1);
  while (!open.empty() && out.expanded < gp.max_cells) {
    const Entry e = open.top();
    open.pop();
    std::uint8_t& st = state(e.k);
    if (st & kClosed) continue;
    st |= kClosed;
    ++out.expanded;
    if (e.k == k1) {
      reached = true;
      break;
    }
    const Vec3i c = decode(e.k);
    const float gc = g_of(e.k);
    for (int dz = -1; dz <= 1; ++dz) {
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dx = -1; dx <= 1; ++dx) {
          if (!dx && !dy && !dz) continue;
          const Vec3i n = c + Vec3i(dx, dy, dz);
          if ((n.array() < 0).any() || (n.array() >= dims.array()).any()) continue;
          const std::int64_t nk = key(n);
          if (state(nk) & kClosed) continue;
          if (!cell_free(nk, n)) continue;
          const float gn =
              gc +
              static_cast<float>(h * std::sqrt(static_cast<double>(dx * dx + dy * dy + dz * dz)));
          if (g_of(nk) <= gn) continue;
          set_g(nk, gn, e.k);
          open.push({gn + static_cast<float>((center(n) - goal_c).norm()), nk});
        }
      }
    }
  }
  if (!reached) return out;
  std::vector<Vec3d> cells;
  for (std::int64_t k = k1; k >= 0; k = parent_of(k)) cells.push_back(center(decode(k)));
  std::reverse(cells.begin(), cells.end());
  std::vector<Vec3d> raw;
  raw.push_back(start);
  raw.insert(raw.end(), cells.begin(), cells.end());
  raw.push_back(goal);
  // Line-of-sight pruning: from each kept point, go on while the next point is still visible.
  out.points.push_back(raw.front());
  std::size_t i = 0;
  while (i + 1 < raw.size()) {
    std::size_t j = i + 1;
    while (j + 1 < raw.size() &&
           grid_segment_clear(field, raw[i], raw[j + 1], start, goal, params, gp.margin_m)) {
      ++j;
    }
    out.points.push_back(raw[j]);
    i = j;
  }
  out.found = true;
  return out;
}

}  // namespace sweepmap::traj
