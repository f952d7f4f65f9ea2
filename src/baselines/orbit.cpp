// The "point of interest" baseline: structures found in the prior map (surface voxels above the
// ground, clustered on a footprint grid), each circled at two heights with the camera aimed at
// its centre; the structures shared among the drones by the min-max VRP.
#include <sweepmap/baselines/baselines.hpp>
#include <sweepmap/vrp/sweeps.hpp>

#include "common.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>

namespace sweepmap::baselines {
namespace {

using namespace detail;

struct Structure {
  Vec2d centre = Vec2d::Zero();
  double radius_m = 0.0;  ///< footprint radius around the centre
  double top_z_m = 0.0;
  double base_z_m = 0.0;  ///< the local ground under it
  int cells = 0;
};

/// Connected footprints (8-neighbourhood) of the prior's surface voxels above the local ground.
std::vector<Structure> find_structures(const analysis::Analysis& a, const recon::Area& area,
                                       const BaselineParams& bp, double tile_m) {
  const double cell = bp.orbit_cell_m;
  // The local ground: per footprint cell the lowest prior surface, then the minimum over the
  // window (a separable min filter), so terrain counts as ground and only what stands on it
  // as a structure.
  const Vec2d lo = area.min_xy;
  const int nx = std::max(1, static_cast<int>(std::ceil((area.max_xy.x() - lo.x()) / cell)));
  const int ny = std::max(1, static_cast<int>(std::ceil((area.max_xy.y() - lo.y()) / cell)));
  auto index_of = [&](const Vec3d& p) {
    const int ix = std::clamp(static_cast<int>(std::floor((p.x() - lo.x()) / cell)), 0, nx - 1);
    const int iy = std::clamp(static_cast<int>(std::floor((p.y() - lo.y()) / cell)), 0, ny - 1);
    return std::pair<int, int>{ix, iy};
  };
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<double> lowest(static_cast<std::size_t>(nx) * ny, inf);
  for (const auto& p : a.positions) {
    const auto [ix, iy] = index_of(p);
    double& l = lowest[static_cast<std::size_t>(iy) * nx + ix];
    l = std::min(l, p.z());
  }
  const int w = std::max(0, static_cast<int>(std::ceil(0.5 * bp.orbit_ground_window_m / cell)));
  std::vector<double> rows(lowest.size(), inf), ground(lowest.size(), inf);
  for (int iy = 0; iy < ny; ++iy) {
    for (int ix = 0; ix < nx; ++ix) {
      double m = inf;
      for (int k = std::max(0, ix - w); k <= std::min(nx - 1, ix + w); ++k)
        m = std::min(m, lowest[static_cast<std::size_t>(iy) * nx + k]);
      rows[static_cast<std::size_t>(iy) * nx + ix] = m;
    }
  }
  for (int iy = 0; iy < ny; ++iy) {
    for (int ix = 0; ix < nx; ++ix) {
      double m = inf;
      for (int k = std::max(0, iy - w); k <= std::min(ny - 1, iy + w); ++k)
        m = std::min(m, rows[static_cast<std::size_t>(k) * nx + ix]);
      ground[static_cast<std::size_t>(iy) * nx + ix] = std::isfinite(m) ? m : area.ground_z_m;
    }
  }

  struct Cell {
    double top = -1e300, sum_x = 0.0, sum_y = 0.0, ground = 0.0;
    int n = 0, label = -1;
  };
  std::map<std::pair<int, int>, Cell> cells;  // ordered: deterministic labels
  for (const auto& p : a.positions) {
    const auto key = index_of(p);
    const double g = ground[static_cast<std::size_t>(key.second) * nx + key.first];
    if (p.z() < g + bp.orbit_min_height_m) continue;
    Cell& c = cells[key];
    c.ground = g;
    c.top = std::max(c.top, p.z());
    c.sum_x += p.x();
    c.sum_y += p.y();
    ++c.n;
  }
  std::vector<Structure> out;
  for (auto& [key, c] : cells) {
    if (c.label >= 0) continue;
    const int label = static_cast<int>(out.size());
    std::vector<std::pair<int, int>> stack{key}, members;
    c.label = label;
    while (!stack.empty()) {
      const auto k = stack.back();
      stack.pop_back();
      members.push_back(k);
      for (int dx = -1; dx <= 1; ++dx) {
        for (int dy = -1; dy <= 1; ++dy) {
          auto it = cells.find({k.first + dx, k.second + dy});
          if (it == cells.end() || it->second.label >= 0) continue;
          it->second.label = label;
          stack.push_back(it->first);
        }
      }
    }
    // A footprint wider than a tile (a city block of joined buildings) is orbited tile by tile,
    // as a point-of-interest pilot circles each building rather than the whole block.
    int x0 = members.front().first, x1 = x0, y0 = members.front().second, y1 = y0;
    for (const auto& k : members) {
      x0 = std::min(x0, k.first);
      x1 = std::max(x1, k.first);
      y0 = std::min(y0, k.second);
      y1 = std::max(y1, k.second);
    }
    const int tile = std::max(1, static_cast<int>(std::floor(tile_m / cell)));
    std::map<std::pair<int, int>, std::vector<std::pair<int, int>>> parts;
    for (const auto& k : members) {
      const bool whole = x1 - x0 < tile && y1 - y0 < tile;
      parts[whole ? std::pair<int, int>{0, 0}
                  : std::pair<int, int>{(k.first - x0) / tile, (k.second - y0) / tile}]
          .push_back(k);
    }
    for (const auto& [tile_key, part] : parts) {
      Structure s;
      s.top_z_m = -inf;
      s.base_z_m = inf;
      double n = 0.0;
      for (const auto& k : part) {
        const Cell& m = cells[k];
        s.centre += Vec2d(m.sum_x, m.sum_y);
        n += m.n;
        s.top_z_m = std::max(s.top_z_m, m.top);
        s.base_z_m = std::min(s.base_z_m, m.ground);
      }
      s.centre /= n;
      for (const auto& k : part) {
        const Vec2d corner0 = lo + Vec2d(k.first * cell, k.second * cell);
        for (int corner = 0; corner < 4; ++corner) {
          const Vec2d q = corner0 + Vec2d((corner & 1) * cell, (corner >> 1) * cell);
          s.radius_m = std::max(s.radius_m, (q - s.centre).norm());
        }
      }
      s.cells = static_cast<int>(part.size());
      out.push_back(s);
    }
  }
  std::vector<Structure> kept;
  for (const auto& s : out) {
    if (s.cells >= bp.orbit_min_cells) kept.push_back(s);
  }
  return kept;
}

/// One circle: its vertices (first = start, the circle closes back on it) and its aim point.
struct Orbit {
  std::vector<Vec3d> vertices;
  double radius_m = 0.0;
  Vec3d aim = Vec3d::Zero();
  double length_m() const { return 2.0 * kPi * radius_m; }
};

/// The circle at height z closest in radius to `radius` (1 m steps within [min_radius,
/// max_radius]) whose legs keep the clearance on the prior; nullopt when none does.
std::optional<Orbit> free_orbit(const map::DistanceField& field, const Vec2d& centre, double z,
                                double radius, double min_radius, double max_radius,
                                double start_angle, double clearance, double step, double leg_m,
                                double free_z) {
  std::vector<double> radii{radius};
  for (double k = 1.0; radius - k >= min_radius || radius + k <= max_radius; k += 1.0) {
    if (radius - k >= min_radius) radii.push_back(radius - k);
    if (radius + k <= max_radius) radii.push_back(radius + k);
  }
  for (const double r : radii) {
    const int n = std::max(8, static_cast<int>(std::ceil(2.0 * kPi * r / leg_m)));
    Orbit o;
    o.radius_m = r;
    for (int i = 0; i < n; ++i) {
      const double a = start_angle + 2.0 * kPi * i / n;
      o.vertices.emplace_back(centre.x() + r * std::cos(a), centre.y() + r * std::sin(a), z);
    }
    bool ok = true;
    for (int i = 0; i < n && ok; ++i) {
      ok = segment_free(field, o.vertices[i], o.vertices[(i + 1) % n], clearance, step, free_z);
    }
    if (ok) return o;
  }
  return std::nullopt;
}

}  // namespace

BaselineResult plan_orbit(const PlanningInput& in, const BaselineParams& bp) {
  const auto t0 = Clock::now();
  check_input(in);
  const PipelineParams& p = in.params;
  BaselineResult r;
  r.method = "orbit";
  r.flown_params = p;
  analysis::Analysis storage;
  const analysis::Analysis& an = analysis_of(in, storage);
  const double range = range_m(p);
  const double standoff = bp.orbit_standoff_m > 0.0 ? bp.orbit_standoff_m : 0.5 * range;
  const double tile = bp.orbit_max_size_m > 0.0 ? bp.orbit_max_size_m : 4.0 * standoff;
  const std::vector<Structure> structures = find_structures(an, in.area, bp, tile);
  // The same margin from the prior as ours: the prior's error is the same for every planner.
  const double clearance = plan_radius_m(p), step = 0.5 * p.voxel_m;
  const double top_z = transit_z_m(in);
  const Vec3d depot = in.recon->plan.depot;
  // Circles keep what our sweep lines keep on top of that (room to fly them at speed).
  const double circle_clearance = clearance + 0.5;
  const double free_z = in.area.top_z_m + clearance;  // the operator's stated top
  const Transits transits(*in.esdf, clearance, step, top_z, p.v_max_mps, p.a_max_mps2, free_z);

  // Two circles per structure: at half its height looking level at its middle, and one stand-off
  // above its top looking at the top's centre (the roof edge at about 45°).
  std::vector<std::vector<Orbit>> orbits;
  for (const auto& s : structures) {
    const double base = s.base_z_m, height = s.top_z_m - base;
    const double start = std::atan2(depot.y() - s.centre.y(), depot.x() - s.centre.x());
    const double r0 = s.radius_m + standoff, r_min = s.radius_m + 0.5 * standoff,
                 r_max = s.radius_m + 2.0 * standoff;
    const double z_low = std::max(base + 0.5 * height, base + p.safety_radius_m + 1.0);
    const double z_high = std::min(s.top_z_m + standoff, top_z);
    std::vector<Orbit> mine;
    // The low circle from half height up, the high one from a stand-off above the top down,
    // each at the first height where a circle is free on the prior.
    double z_found = -std::numeric_limits<double>::infinity();
    for (double z = z_low; z <= z_high - 2.0 + 1e-9; z += 1.0) {
      if (auto o = free_orbit(*in.esdf, s.centre, z, r0, r_min, r_max, start, circle_clearance,
                              step, bp.orbit_leg_m, free_z)) {
        o->aim = Vec3d(s.centre.x(), s.centre.y(), base + 0.5 * height);
        mine.push_back(*o);
        z_found = z;
        break;
      }
    }
    for (double z = z_high; z >= std::max(z_low, z_found + 2.0) - 1e-9; z -= 1.0) {
      if (auto o = free_orbit(*in.esdf, s.centre, z, r0, r_min, r_max, start, circle_clearance,
                              step, bp.orbit_leg_m, free_z)) {
        o->aim = Vec3d(s.centre.x(), s.centre.y(), s.top_z_m);
        mine.push_back(*o);
        break;
      }
    }
    if (mine.empty()) {
      r.warnings.push_back("orbit: no free circle around the structure at (" +
                           std::to_string(s.centre.x()) + ", " + std::to_string(s.centre.y()) +
                           ")");
      continue;
    }
    orbits.push_back(std::move(mine));
  }

  // Share the circles among the drones: each is a closed "sweep" from and back to its start.
  // A circle the drones cannot reach from the depot on the prior (and come back from) is dropped.
  std::vector<const Orbit*> circles;
  for (const auto& mine : orbits) {
    for (const auto& o : mine) {
      if (transits.path(depot, o.vertices[0]) && transits.path(o.vertices[0], depot)) {
        circles.push_back(&o);
      } else {
        r.warnings.push_back("orbit: a circle around (" + std::to_string(o.aim.x()) + ", " +
                             std::to_string(o.aim.y()) +
                             ") is not reachable from the depot on the prior; dropped");
      }
    }
  }
  std::vector<vrp::Sweep> tasks;
  for (const Orbit* o : circles) {
    tasks.push_back({o->vertices[0], o->vertices[0], o->length_m() / p.v_max_mps});
  }
  std::vector<sim::Flight> flights(p.drones);
  if (!tasks.empty()) {
    vrp::SweepRoutingOptions vo;
    vo.solver.seed = p.seed;
    vo.solver.max_iterations = p.vrp_iterations;
    vo.solver.time_limit_s = p.vrp_time_limit_s;
    const vrp::TransitCost cost = [&](const Vec3d& a, const Vec3d& b) {
      return transits.time_s(a, b);
    };
    const vrp::SweepRouting routing = vrp::route_sweeps(tasks, depot, p.drones, cost, vo);
    for (int d = 0; d < p.drones && d < static_cast<int>(routing.drones.size()); ++d) {
      if (routing.drones[d].empty()) continue;
      FlightBuilder fb(depot, flight_limits(p));
      bool ok = true;
      Aim aim = Aim::fixed(90.0, 0.0);
      auto go = [&](const Vec3d& to) {
        const auto path = transits.path(fb.position(), to);
        if (!path) return false;
        fb.legs(*path, aim);
        return true;
      };
      for (const auto& ds : routing.drones[d]) {
        const Orbit& o = *circles[ds.sweep];
        aim = Aim::at(o.aim);
        if (!go(o.vertices[0])) {
          ok = false;
          break;
        }
        std::vector<Vec3d> loop(o.vertices.begin() + 1, o.vertices.end());
        loop.push_back(o.vertices[0]);
        fb.smooth(loop, aim, o.radius_m);
      }
      if (ok) ok = go(depot);
      if (!ok) {
        r.warnings.push_back("orbit: drone " + std::to_string(d) +
                             " has a transit that is not free on the prior; it stays home");
        continue;
      }
      flights[d] = fb.flight();
    }
    r.counts["drones_used"] = routing.drones_used;
  }
  r.counts["structures"] = static_cast<double>(orbits.size());
  r.counts["orbits"] = static_cast<double>(circles.size());
  finish(r, in, flights, t0);
  return r;
}

}  // namespace sweepmap::baselines
