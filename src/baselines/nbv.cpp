// The view-planning baseline (stop-and-go, in the spirit of Kompis et al. and structural-
// inspection planners): candidate views facing the prior's targets, a small set chosen by greedy
// weighted set cover with visibility checked on the prior (its marching-cubes surface for
// occlusion), ordered by our min-max VRP, and a hover at every view.
#include <sweepmap/baselines/baselines.hpp>
#include <sweepmap/sweep/views.hpp>
#include <sweepmap/vrp/sweeps.hpp>

#include "common.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <map>

namespace sweepmap::baselines {

using namespace detail;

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
  // The same margin from the prior as ours: the prior's error is the same for every planner.
  const double clearance = plan_radius_m(p), step = 0.5 * p.voxel_m;
  const double top_z = transit_z_m(in);
  const double free_z = in.area.top_z_m + clearance;  // the operator's stated top
  const Vec3d depot = in.recon->plan.depot;
  const sim::CameraIntrinsics camera = camera_of(p);

  std::vector<Vec3d> pos(targets.size()), nor(targets.size());
  for (std::size_t i = 0; i < targets.size(); ++i) {
    pos[i] = targets.positions[i];
    nor[i] = targets.normals[i].cast<double>();
  }
  const double target_cell =
      bp.nbv_target_cell_m > 0.0 ? bp.nbv_target_cell_m : std::max(1.0, 2.5 * p.voxel_m);
  const double candidate_cell =
      bp.nbv_candidate_cell_m > 0.0 ? bp.nbv_candidate_cell_m : std::max(2.0, 5.0 * p.voxel_m);
  const std::vector<sweep::TargetGroup> groups = sweep::group_targets(pos, nor, {}, target_cell);
  // Candidates: one per coarser cell and face, looking back along its mean normal.
  const std::vector<sweep::TargetGroup> seeds = sweep::regroup(groups, candidate_cell);
  sweep::ViewParams vp;
  vp.camera = camera;
  vp.range_m = range;
  vp.theta_t_deg = p.theta_t_deg;
  vp.near_m = 1.5 * p.voxel_m;
  vp.standoffs_m = {standoff, 0.7 * standoff, 1.4 * standoff, 0.45 * standoff};
  vp.min_z_m = in.area.ground_z_m + p.safety_radius_m + 0.5;
  vp.max_z_m = top_z;
  vp.min_pitch_deg = bp.nbv_min_pitch_deg;
  vp.max_pitch_deg = bp.nbv_max_pitch_deg;
  vp.lifts_deg = view_lifts_deg(p);
  std::vector<sweep::CandidateView> views = sweep::candidate_views(seeds, vp, [&](const Vec3d& c) {
    const auto q = in.esdf->query(c);
    // Reachable over the top: the climb to the transit altitude must be free.
    return q && q->distance_m >= clearance + 0.2 &&
           segment_free(*in.esdf, c, Vec3d(c.x(), c.y(), top_z), clearance, step, free_z);
  });

  // Visibility on the prior: range, incidence, image, and occlusion by the prior's surface.
  const sweep::PriorOccluder prior(in.recon->map);
  sweep::compute_visibility(views, groups, vp, prior.sight_test(vp.near_m));

  std::vector<std::uint8_t> covered;
  sweep::CoverParams cp;
  cp.goal_fraction = bp.nbv_goal_fraction;
  cp.min_gain = bp.nbv_min_gain;
  cp.max_views = bp.nbv_max_views;
  const sweep::Cover cover = sweep::greedy_cover(views, groups, covered, cp);
  const std::vector<int>& chosen = cover.chosen;
  const double total = cover.total, coverable = cover.coverable, got = cover.got;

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
        const sweep::CandidateView& v = views[chosen[ds.sweep]];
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
