#include <sweepmap/core/error.hpp>
#include <sweepmap/map/esdf.hpp>
#include <sweepmap/recon/descent.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

namespace sweepmap::recon {

std::vector<bool> unseen_columns(const map::TsdfMap& map, const Area& area, double cell_m, int& nx,
                                 int& ny) {
  const Vec2d ext = area.max_xy - area.min_xy;
  nx = std::max(1, static_cast<int>(std::ceil(ext.x() / cell_m)));
  ny = std::max(1, static_cast<int>(std::ceil(ext.y() / cell_m)));
  const std::size_t cells = static_cast<std::size_t>(nx) * ny;
  std::vector<char> surface(cells, 0);
  std::vector<double> lowest_free(cells, std::numeric_limits<double>::infinity());
  const auto& layer = map.layer();
  const double v = map.voxel_size();
  for (const auto& [b, block] : layer.blocks()) {
    for (int i = 0; i < map::kBlockVoxels; ++i) {
      const map::TsdfVoxel& voxel = block->at(i);
      if (!voxel.observed()) continue;
      const Vec3d c = layer.voxel_center(layer.global_voxel(b, i));
      const int cx = static_cast<int>(std::floor((c.x() - area.min_xy.x()) / cell_m));
      const int cy = static_cast<int>(std::floor((c.y() - area.min_xy.y()) / cell_m));
      if (cx < 0 || cy < 0 || cx >= nx || cy >= ny) continue;
      const std::size_t k = static_cast<std::size_t>(cy) * nx + cx;
      if (std::abs(voxel.distance_m) < v) {
        surface[k] = 1;
      } else if (voxel.distance_m > 0.f) {
        lowest_free[k] = std::min(lowest_free[k], c.z());
      }
    }
  }
  // A column seen free down to the ground holds nothing to find either (beside the scene).
  const double ground = area.ground_z_m + 2.0 * v;
  std::vector<bool> unseen(cells);
  for (std::size_t k = 0; k < cells; ++k) unseen[k] = !surface[k] && lowest_free[k] > ground;
  return unseen;
}

namespace {

/// Min-max split of n items (in order) into at most k contiguous shares; cost(m, i, j) is the
/// finishing time of share m when it holds items i..j−1. Returns the share boundaries
/// (0 = b0 < … < bm = n).
template <typename Cost>
std::vector<int> split_min_max(int n, int k, const Cost& cost) {
  std::vector<std::vector<std::vector<double>>> c(
      k, std::vector<std::vector<double>>(n + 1, std::vector<double>(n + 1, 0.0)));
  for (int m = 0; m < k; ++m)
    for (int i = 0; i < n; ++i)
      for (int j = i + 1; j <= n; ++j) c[m][i][j] = cost(m, i, j);
  const double inf = std::numeric_limits<double>::infinity();
  // best[m][j]: the least makespan of items 0..j−1 in m shares; from[m][j] the last share's start.
  std::vector<std::vector<double>> best(k + 1, std::vector<double>(n + 1, inf));
  std::vector<std::vector<int>> from(k + 1, std::vector<int>(n + 1, 0));
  best[0][0] = 0.0;
  for (int m = 1; m <= k; ++m) {
    for (int j = 1; j <= n; ++j) {
      for (int i = m - 1; i < j; ++i) {
        const double v = std::max(best[m - 1][i], c[m - 1][i][j]);
        if (v < best[m][j] - 1e-9) {
          best[m][j] = v;
          from[m][j] = i;
        }
      }
    }
  }
  int m_best = 1;
  for (int m = 1; m <= std::min(k, n); ++m)
    if (best[m][n] < best[m_best][n] - 1e-9) m_best = m;
  std::vector<int> cuts{n};
  for (int m = m_best, j = n; m > 0; --m) {
    j = from[m][j];
    cuts.push_back(j);
  }
  std::reverse(cuts.begin(), cuts.end());
  return cuts;
}

}  // namespace

DescentLayer plan_descent_layer(const map::TsdfMap& map, const Area& area, const ReconPlan& top,
                                double altitude_m, double depth_range_m, int drones,
                                const ReconParams& grid, const DescentParams& dp,
                                const DescentFleet& fleet) {
  if ((!fleet.busy_s.empty() && static_cast<int>(fleet.busy_s.size()) != drones) ||
      (!fleet.position_m.empty() && static_cast<int>(fleet.position_m.size()) != drones)) {
    throw InputError("recon descent: one busy time and position per drone expected");
  }
  if (!(dp.clearance_m > 0.0) || !(dp.cell_m > 0.0) || !(dp.min_stretch_m >= 0.0)) {
    throw InputError("recon descent: clearance and cell size must be positive");
  }
  DescentLayer layer;
  layer.altitude_m = altitude_m;
  layer.waypoints.assign(drones, {});
  const double v = map.voxel_size();

  // Clearance from surfaces and from unknown space, in the prior.
  map::EsdfParams ep;
  ep.unknown_is_surface = true;
  ep.max_distance_voxels = std::ceil(dp.clearance_m / v) + 2.0;
  const map::Esdf esdf(map, ep);
  auto clear = [&](const Vec3d& p) {
    const auto q = esdf.query(p);
    return q && q->distance_m >= dp.clearance_m;
  };
  auto clear_segment = [&](const Vec3d& a, const Vec3d& b) {
    const int n = std::max(1, static_cast<int>(std::ceil((b - a).norm() / (0.5 * v))));
    for (int i = 0; i <= n; ++i)
      if (!clear(a + (b - a) * (static_cast<double>(i) / n))) return false;
    return true;
  };
  const double top_z = top.altitude_m;
  auto column_clear = [&](const Vec3d& p) { return clear_segment(p, Vec3d(p.x(), p.y(), top_z)); };

  int nx = 0, ny = 0;
  const std::vector<bool> unseen = unseen_columns(map, area, dp.cell_m, nx, ny);
  auto unseen_at = [&](double x, double y) {
    const int cx = static_cast<int>(std::floor((x - area.min_xy.x()) / dp.cell_m));
    const int cy = static_cast<int>(std::floor((y - area.min_xy.y()) / dp.cell_m));
    if (cx < 0 || cy < 0 || cx >= nx || cy >= ny) return false;
    return static_cast<bool>(unseen[static_cast<std::size_t>(cy) * nx + cx]);
  };

  // The footprint at the distance the layer is meant to see to: the ground, or the depth range.
  const double reach = std::min(altitude_m - area.ground_z_m, 0.8 * depth_range_m);
  const double across = 2.0 * reach * std::tan(0.5 * deg2rad(grid.camera.hfov_deg));
  const double along = 2.0 * reach * std::tan(0.5 * deg2rad(grid.camera.vfov_deg));
  layer.lane_spacing_m = across * (1.0 - grid.side_overlap);
  layer.trigger_spacing_m = along * (1.0 - grid.front_overlap);
  if (!(layer.lane_spacing_m > 0.0) || !(layer.trigger_spacing_m > 0.0)) return layer;

  const int u = top.lanes_along_x ? 0 : 1, w = 1 - u;
  const double width = area.max_xy[w] - area.min_xy[w];
  const int lanes = std::max(1, static_cast<int>(std::ceil(width / layer.lane_spacing_m)));
  const double lane_step = width / lanes;
  const double ds = std::max(0.5 * v, 0.25);
  const int samples = static_cast<int>(std::ceil((area.max_xy[u] - area.min_xy[u]) / ds));
  for (int li = 0; li < lanes; ++li) {
    const double wc = area.min_xy[w] + (li + 0.5) * lane_step;
    std::vector<char> ok(samples + 1), useful(samples + 1);
    std::vector<Vec3d> pts(samples + 1);
    for (int s = 0; s <= samples; ++s) {
      Vec3d p;
      p[u] = std::min(area.min_xy[u] + s * ds, area.max_xy[u]);
      p[w] = wc;
      p.z() = altitude_m;
      pts[s] = p;
      ok[s] = clear(p);
      // Useful: an unseen column under the lane's strip here.
      bool any = false;
      for (double o = -0.5 * lane_step; o <= 0.5 * lane_step + 1e-9 && !any; o += dp.cell_m) {
        Vec2d q = p.head<2>();
        q[w] += o;
        any = unseen_at(q.x(), q.y());
      }
      useful[s] = any;
    }
    std::vector<DescentStretch> in_lane;
    for (int s = 0; s <= samples;) {
      if (!ok[s]) {
        ++s;
        continue;
      }
      int e = s;
      while (e + 1 <= samples && ok[e + 1]) ++e;
      // The run s..e is clear; photograph from a half footprint before its first useful sample
      // to a half footprint after its last.
      int first = -1, last = -1;
      for (int k = s; k <= e; ++k) {
        if (!useful[k]) continue;
        if (first < 0) first = k;
        last = k;
      }
      if (first >= 0) {
        const int pad = static_cast<int>(std::ceil(0.5 * along / ds));
        int a = std::max(s, first - pad), b = std::min(e, last + pad);
        // Reached and left straight down from / up to the first grid's altitude.
        while (a < b && !column_clear(pts[a])) ++a;
        while (b > a && !column_clear(pts[b])) --b;
        if ((pts[b] - pts[a]).norm() >= std::max(dp.min_stretch_m, ds)) {
          in_lane.push_back({pts[a], pts[b]});
        }
      }
      s = e + 1;
    }
    if (li % 2) {
      std::reverse(in_lane.begin(), in_lane.end());
      for (auto& st : in_lane) std::swap(st.start, st.end);
    }
    layer.stretches.insert(layer.stretches.end(), in_lane.begin(), in_lane.end());
  }
  if (layer.stretches.empty()) return layer;
  // Long stretches are cut into pieces so that the split below can share a lane among drones
  // (a layer may hold only a few long lanes); a piece that continues the previous one is flown
  // as one leg with it when both fall in the same share.
  std::vector<char> continues;
  {
    double total = 0.0;
    for (const auto& st : layer.stretches) total += (st.end - st.start).norm();
    const double piece = std::max(2.0 * dp.min_stretch_m, total / (4.0 * std::max(1, drones)));
    std::vector<DescentStretch> cut;
    for (const auto& st : layer.stretches) {
      const double len = (st.end - st.start).norm();
      const int k = std::max(1, static_cast<int>(std::floor(len / piece)));
      for (int i = 0; i < k; ++i) {
        cut.push_back({st.start + (st.end - st.start) * (static_cast<double>(i) / k),
                       st.start + (st.end - st.start) * (static_cast<double>(i + 1) / k)});
        continues.push_back(i > 0);
      }
    }
    layer.stretches = std::move(cut);
  }

  // A share's waypoints: from the drone's position (the depot, or the first grid's altitude) to
  // above its first stretch, down, stretch to stretch (straight when clear at the layer's
  // altitude, else up, across and down), back up, and to the depot if asked.
  const Vec3d depot = top.depot;
  auto above = [&](const Vec3d& p) { return Vec3d(p.x(), p.y(), top_z); };
  const int n = static_cast<int>(layer.stretches.size());
  std::vector<char> direct(n, 0);  // direct[i]: stretch i−1's end → stretch i's start is clear
  for (int i = 1; i < n; ++i)
    direct[i] = clear_segment(layer.stretches[i - 1].end, layer.stretches[i].start);
  auto share = [&](int i0, int i1, const Vec3d& from) {
    std::vector<sim::Waypoint> wps;
    wps.push_back({from, false});
    for (int i = i0; i < i1; ++i) {
      const DescentStretch& st = layer.stretches[i];
      if (i > i0 && continues[i]) {
        wps.back() = {st.end, true};  // the same lane, on
        continue;
      }
      if (i == i0 || !direct[i]) {
        if (i > i0) wps.push_back({above(layer.stretches[i - 1].end), false});
        wps.push_back({above(st.start), false});
      }
      wps.push_back({st.start, false});
      wps.push_back({st.end, true});
    }
    wps.push_back({above(layer.stretches[i1 - 1].end), false});
    if (fleet.return_to_depot) wps.push_back({depot, false});
    return wps;
  };
  // The drones from the least busy (ties by id); share m (in flying order) is for the m-th.
  std::vector<int> order(drones);
  std::iota(order.begin(), order.end(), 0);
  const auto busy = [&](int d) { return fleet.busy_s.empty() ? 0.0 : fleet.busy_s[d]; };
  const auto at = [&](int d) { return fleet.position_m.empty() ? depot : fleet.position_m[d]; };
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return busy(a) < busy(b); });
  const std::vector<int> cuts = split_min_max(n, drones, [&](int m, int i, int j) {
    return busy(order[m]) + stop_and_go_time_s(share(i, j, at(order[m])), grid);
  });
  for (std::size_t c = 0; c + 1 < cuts.size(); ++c) {
    const int d = order[c];
    layer.waypoints[d] = share(cuts[c], cuts[c + 1], at(d));
  }
  return layer;
}

}  // namespace sweepmap::recon
