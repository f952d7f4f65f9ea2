// The view-planning baseline (stop-and-go, in the spirit of Kompis et al. and structural-
// inspection planners): candidate views facing the prior's targets, a small set chosen by greedy
// weighted set cover with visibility checked on the prior (its marching-cubes surface for
// occlusion), ordered by our min-max VRP, and a hover at every view.
#include <sweepmap/baselines/baselines.hpp>
#include <sweepmap/map/mesh.hpp>
#include <sweepmap/scene/mesh.hpp>
#include <sweepmap/sim/raycaster.hpp>
#include <sweepmap/vrp/sweeps.hpp>

#include "common.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <queue>
#include <unordered_map>

namespace sweepmap::baselines {
namespace {

using namespace detail;

/// Targets grouped by cell and by the dominant axis of their normal (so the faces of a corner
/// stay apart): mean position, mean normal, member count.
struct Group {
  Vec3d p = Vec3d::Zero();
  Vec3d n = Vec3d::Zero();
  double weight = 0.0;
};

std::vector<Group> group_targets(const std::vector<Vec3d>& positions,
                                 const std::vector<Vec3d>& normals,
                                 const std::vector<double>& weights, double cell) {
  std::map<std::array<int, 4>, Group> groups;  // ordered: deterministic
  for (std::size_t i = 0; i < positions.size(); ++i) {
    const Vec3d& n = normals[i];
    int axis = 0;
    n.cwiseAbs().maxCoeff(&axis);
    const int face = axis * 2 + (n[axis] < 0 ? 1 : 0);
    const std::array<int, 4> key{static_cast<int>(std::floor(positions[i].x() / cell)),
                                 static_cast<int>(std::floor(positions[i].y() / cell)),
                                 static_cast<int>(std::floor(positions[i].z() / cell)), face};
    Group& g = groups[key];
    g.p += positions[i] * weights[i];
    g.n += n * weights[i];
    g.weight += weights[i];
  }
  std::vector<Group> out;
  for (auto& [key, g] : groups) {
    g.p /= g.weight;
    if (g.n.norm() < 1e-9) continue;
    g.n.normalize();
    out.push_back(g);
  }
  return out;
}

struct View {
  sim::CameraPose pose;
  std::vector<int> sees;  ///< target groups it sees well
};

/// A hash grid over points, cell size `cell`.
class PointGrid {
 public:
  PointGrid(const std::vector<Group>& g, double cell) : cell_(cell) {
    for (std::size_t i = 0; i < g.size(); ++i) cells_[key(g[i].p)].push_back(static_cast<int>(i));
  }
  template <class F>
  void near(const Vec3d& p, F&& f) const {
    const auto k = key(p);
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dz = -1; dz <= 1; ++dz) {
          auto it = cells_.find({k[0] + dx, k[1] + dy, k[2] + dz});
          if (it == cells_.end()) continue;
          for (int i : it->second) f(i);
        }
  }

 private:
  struct Hash {
    std::size_t operator()(const std::array<int, 3>& k) const {
      return (static_cast<std::size_t>(k[0]) * 73856093u) ^
             (static_cast<std::size_t>(k[1]) * 19349663u) ^
             (static_cast<std::size_t>(k[2]) * 83492791u);
    }
  };
  std::array<int, 3> key(const Vec3d& p) const {
    return {static_cast<int>(std::floor(p.x() / cell_)),
            static_cast<int>(std::floor(p.y() / cell_)),
            static_cast<int>(std::floor(p.z() / cell_))};
  }
  double cell_;
  std::unordered_map<std::array<int, 3>, std::vector<int>, Hash> cells_;
};

}  // namespace

BaselineResult plan_nbv(const PlanningInput& in, const BaselineParams& bp) {
  const auto t0 = Clock::now();
  check_input(in);
  const PipelineParams& p = in.params;
  BaselineResult r;
  r.method = "nbv";
  r.flown_params = p;
  analysis::Analysis storage;
  const analysis::Analysis& an = analysis_of(in, storage);
  const analysis::Targets targets = analysis::targets_of(an);
  const double range = range_m(p);
  const double standoff = bp.nbv_standoff_m > 0.0 ? bp.nbv_standoff_m : 0.5 * range;
  const double clearance = p.safety_radius_m + 0.3, step = 0.5 * p.voxel_m;
  const double top_z = transit_z_m(in);
  const double free_z = in.area.top_z_m + clearance;  // the operator's stated top
  const Vec3d depot = in.recon->plan.depot;
  const sim::CameraIntrinsics camera = camera_of(p);
  const double cos_t = std::cos(deg2rad(p.theta_t_deg));

  std::vector<Vec3d> pos(targets.size()), nor(targets.size());
  std::vector<double> ones(targets.size(), 1.0);
  for (std::size_t i = 0; i < targets.size(); ++i) {
    pos[i] = targets.positions[i];
    nor[i] = targets.normals[i].cast<double>();
  }
  const double target_cell =
      bp.nbv_target_cell_m > 0.0 ? bp.nbv_target_cell_m : std::max(1.0, 2.5 * p.voxel_m);
  const double candidate_cell =
      bp.nbv_candidate_cell_m > 0.0 ? bp.nbv_candidate_cell_m : std::max(2.0, 5.0 * p.voxel_m);
  const std::vector<Group> groups = group_targets(pos, nor, ones, target_cell);
  // Candidates: one per coarser cell and face, looking back along its mean normal.
  std::vector<Vec3d> gp, gn;
  std::vector<double> gw;
  for (const auto& g : groups) {
    gp.push_back(g.p);
    gn.push_back(g.n);
    gw.push_back(g.weight);
  }
  const std::vector<Group> seeds = group_targets(gp, gn, gw, candidate_cell);

  std::vector<View> views;
  const double min_z = in.area.ground_z_m + p.safety_radius_m + 0.5;
  for (const auto& s : seeds) {
    for (const double f : {1.0, 0.7, 1.4, 0.45}) {
      const Vec3d c = s.p + s.n * (standoff * f);
      if (c.z() < min_z || c.z() > top_z) continue;
      const auto q = in.esdf->query(c);
      if (!q || q->distance_m < clearance + 0.2) continue;
      // Reachable over the top: the climb to the transit altitude must be free.
      if (!segment_free(*in.esdf, c, Vec3d(c.x(), c.y(), top_z), clearance, step, free_z)) {
        continue;
      }
      View v;
      v.pose.position_m = c;
      const Vec3d look = -s.n;
      v.pose.body_yaw_deg =
          look.head<2>().norm() > 1e-6 ? rad2deg(std::atan2(look.y(), look.x())) : 0.0;
      v.pose.gimbal_yaw_deg = 0.0;
      v.pose.gimbal_pitch_deg = std::clamp(rad2deg(std::asin(std::clamp(look.z(), -1.0, 1.0))),
                                           bp.nbv_min_pitch_deg, bp.nbv_max_pitch_deg);
      views.push_back(v);
      break;
    }
  }

  // Visibility on the prior: range, incidence, image, and occlusion by the prior's surface.
  const map::SurfaceMesh surface = map::extract_mesh(in.recon->map);
  scene::TriangleMesh prior_mesh;
  prior_mesh.vertices = surface.vertices;
  prior_mesh.triangles = surface.triangles;
  for (const auto& t : surface.triangles) {
    const Vec3f a = surface.vertices[t[0]], b = surface.vertices[t[1]], c = surface.vertices[t[2]];
    const Vec3f n = (b - a).cross(c - a);
    prior_mesh.face_normals.push_back(n.norm() > 0.f ? Vec3f(n.normalized()) : Vec3f::UnitZ());
  }
  std::optional<sim::RayCaster> prior;
  if (!prior_mesh.triangles.empty()) prior.emplace(prior_mesh);
  const PointGrid grid(groups, range);
  const double near_m = 1.5 * p.voxel_m;
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, views.size()), [&](const auto& rg) {
    for (std::size_t v = rg.begin(); v != rg.end(); ++v) {
      View& view = views[v];
      const Vec3d c = view.pose.position_m;
      grid.near(c, [&](int i) {
        const Vec3d d = groups[i].p - c;
        const double dist = d.norm();
        if (dist > range || dist <= near_m) return;
        if (-d.dot(groups[i].n) / dist < cos_t) return;
        double u, w, depth;
        if (!sim::project(camera, view.pose, groups[i].p, u, w, depth) ||
            !sim::inside_image(camera, u, w)) {
          return;
        }
        if (prior && prior->occluded(c.cast<float>(), (d / dist).cast<float>(), 0.f,
                                     static_cast<float>(dist - near_m))) {
          return;
        }
        view.sees.push_back(i);
      });
    }
  });

  // Greedy weighted set cover (lazy: a view's gain only drops as targets get covered).
  double total = 0.0, coverable = 0.0;
  for (const auto& g : groups) total += g.weight;
  {
    std::vector<std::uint8_t> seen(groups.size(), 0);
    for (const auto& v : views)
      for (int i : v.sees) seen[i] = 1;
    for (std::size_t i = 0; i < groups.size(); ++i) coverable += seen[i] ? groups[i].weight : 0.0;
  }
  std::vector<std::uint8_t> covered(groups.size(), 0);
  auto gain_of = [&](const View& v) {
    double g = 0.0;
    for (int i : v.sees) g += covered[i] ? 0.0 : groups[i].weight;
    return g;
  };
  std::priority_queue<std::pair<double, int>> queue;  // (gain, -index): ties to the lower index
  for (std::size_t v = 0; v < views.size(); ++v)
    queue.push({gain_of(views[v]), -static_cast<int>(v)});
  std::vector<int> chosen;
  double got = 0.0;
  while (!queue.empty() && static_cast<int>(chosen.size()) < bp.nbv_max_views &&
         got < bp.nbv_goal_fraction * coverable) {
    const auto [stale, neg] = queue.top();
    queue.pop();
    const int v = -neg;
    const double g = gain_of(views[v]);
    if (g < stale - 1e-9) {
      queue.push({g, neg});
      continue;
    }
    if (g < bp.nbv_min_gain * total || g <= 0.0) break;
    chosen.push_back(v);
    for (int i : views[v].sees) covered[i] = 1;
    got += g;
  }

  // Order the views with the min-max VRP; transits straight or over the top on the prior.
  std::vector<Vec3d> points{depot};
  for (int v : chosen) points.push_back(views[v].pose.position_m);
  const Transits transits(*in.esdf, clearance, step, top_z, p.v_max_mps, p.a_max_mps2, free_z);
  std::map<std::array<double, 3>, int> index;
  for (std::size_t i = 0; i < points.size(); ++i)
    index.emplace(std::array<double, 3>{points[i].x(), points[i].y(), points[i].z()}, i);
  std::map<std::pair<int, int>, double> cache;
  const vrp::TransitCost cost = [&](const Vec3d& a, const Vec3d& b) {
    const auto ia = index.find({a.x(), a.y(), a.z()}), ib = index.find({b.x(), b.y(), b.z()});
    if (ia == index.end() || ib == index.end()) return transits.time_s(a, b);
    const std::pair<int, int> key{std::min(ia->second, ib->second),
                                  std::max(ia->second, ib->second)};
    auto it = cache.find(key);
    if (it == cache.end()) it = cache.emplace(key, transits.time_s(a, b)).first;
    return it->second;
  };
  std::vector<vrp::Sweep> tasks;
  for (int v : chosen) {
    tasks.push_back({views[v].pose.position_m, views[v].pose.position_m, bp.nbv_hover_s});
  }
  std::vector<sim::Flight> flights(p.drones);
  if (!tasks.empty()) {
    vrp::SweepRoutingOptions vo;
    vo.solver.seed = p.seed;
    vo.solver.max_iterations = p.vrp_iterations;
    vo.solver.time_limit_s = p.vrp_time_limit_s;
    const vrp::SweepRouting routing = vrp::route_sweeps(tasks, depot, p.drones, cost, vo);
    r.counts["drones_used"] = routing.drones_used;
    for (int d = 0; d < p.drones && d < static_cast<int>(routing.drones.size()); ++d) {
      if (routing.drones[d].empty()) continue;
      FlightBuilder fb(depot, flight_limits(p));
      bool ok = true;
      Aim aim = Aim::fixed(90.0, 0.0);
      for (const auto& ds : routing.drones[d]) {
        const View& v = views[chosen[ds.sweep]];
        aim = Aim::fixed(v.pose.world_yaw_deg(), v.pose.gimbal_pitch_deg);
        aim.min_pitch_deg = bp.nbv_min_pitch_deg;
        aim.max_pitch_deg = bp.nbv_max_pitch_deg;
        const auto path = transits.path(fb.position(), v.pose.position_m);
        if (!path) {
          ok = false;
          break;
        }
        fb.legs(*path, aim);
        fb.hover(bp.nbv_hover_s, aim);
      }
      const auto home = ok ? transits.path(fb.position(), depot) : std::nullopt;
      if (!home) {
        r.warnings.push_back("nbv: drone " + std::to_string(d) +
                             " has a transit that is not free on the prior; it stays home");
        continue;
      }
      fb.legs(*home, aim);
      flights[d] = fb.flight();
    }
  }
  r.counts["targets"] = static_cast<double>(targets.size());
  r.counts["target_groups"] = static_cast<double>(groups.size());
  r.counts["candidates"] = static_cast<double>(views.size());
  r.counts["views"] = static_cast<double>(chosen.size());
  r.counts["coverable_fraction"] = total > 0.0 ? coverable / total : 0.0;
  r.counts["chosen_fraction"] = total > 0.0 ? got / total : 0.0;
  finish(r, in, flights, t0);
  return r;
}

}  // namespace sweepmap::baselines
