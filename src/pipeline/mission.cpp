// The mission: recon → prior map → analysis → clusters → sweeps → min-max VRP → trajectories →
// execution in the simulator → scoring.
#include <sweepmap/core/error.hpp>
#include <sweepmap/map/mesh.hpp>
#include <sweepmap/pipeline/mission.hpp>
#include <sweepmap/scene/stats.hpp>
#include <sweepmap/sim/camera.hpp>
#include <sweepmap/sweep/views.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <optional>
#include <queue>
#include <span>

namespace sweepmap {
namespace {

using Clock = std::chrono::steady_clock;
/// Half the length of a gap view's pass.
constexpr double kGapPassHalf_m = 1.0;
double since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

void say(bool quiet, const char* fmt, double a = 0, double b = 0, double c = 0) {
  if (quiet) return;
  std::fprintf(stderr, fmt, a, b, c);
}

/// Is the straight segment a → b at least `clearance` from every surface in the prior (unknown
/// space counts as blocked)?
bool segment_free(const map::DistanceField& field, const Vec3d& a, const Vec3d& b, double clearance,
                  double step) {
  const double len = (b - a).norm();
  const int n = std::max(1, static_cast<int>(std::ceil(len / step)));
  for (int i = 0; i <= n; ++i) {
    const auto s = field.query(a + (b - a) * (static_cast<double>(i) / n));
    if (!s || s->distance_m < clearance) return false;
  }
  return true;
}

map::EsdfParams planning_esdf_params() {
  map::EsdfParams e;
  e.unknown_is_surface = true;
  return e;
}

/// Appends `b` (times from its own start) to `a`, starting at `start_s` (the drone waits at the
/// depot until then).
void append_trajectory(traj::DroneTrajectory& a, const traj::DroneTrajectory& b, double start_s) {
  const int sweep_offset = static_cast<int>(std::count_if(
      a.pieces.begin(), a.pieces.end(), [](const traj::Piece& pc) { return pc.sweep >= 0; }));
  if (!a.samples.empty() && start_s > a.samples.back().t_s + 1e-9) {
    traj::TrajSample wait = a.samples.back();
    wait.t_s = start_s;
    wait.v = wait.a = Vec3d::Zero();
    wait.sweep = -1;
    a.samples.push_back(wait);
  }
  for (auto pc : b.pieces) {
    pc.t0_s += start_s;
    pc.t1_s += start_s;
    if (pc.sweep >= 0) pc.sweep += sweep_offset;
    a.pieces.push_back(std::move(pc));
  }
  for (auto smp : b.samples) {
    smp.t_s += start_s;
    if (smp.sweep >= 0) smp.sweep += sweep_offset;
    if (!a.samples.empty() && smp.t_s <= a.samples.back().t_s + 1e-9) continue;
    a.samples.push_back(smp);
  }
  a.length_m += b.length_m;
  a.duration_s = a.samples.empty() ? 0.0 : a.samples.back().t_s;
  a.ok = a.ok && b.ok;
  a.warnings.insert(a.warnings.end(), b.warnings.begin(), b.warnings.end());
}

/// What the prior says the photos of a task would see: the targets in groups, the camera, and
/// lines of sight on the planning field, where what the prior never saw (inside buildings,
/// under roofs) is opaque, so no task is credited with seeing through it.
struct TaskCoverage {
  std::vector<sweep::TargetGroup> groups;
  sweep::ViewParams vp;
  sweep::SightTest sight;
  /// The candidate single views' lines of sight (PipelineParams::gap_view_unknown_sight_m).
  sweep::SightTest view_sight;
  double trigger_hz = 1.0;

  /// The camera poses of a sweep: one every photo period (at `speed_mps`), both ends included.
  void add_poses(const sweep::Sweep& s, double speed_mps, std::vector<sim::CameraPose>& out) const {
    const double spacing = std::max(0.1, speed_mps / trigger_hz);
    const int n = std::max(2, static_cast<int>(std::ceil(s.length_m() / spacing)) + 1);
    for (int i = 0; i < n; ++i) {
      sim::CameraPose pose;
      pose.position_m = s.entry_m + (s.exit_m - s.entry_m) * (static_cast<double>(i) / (n - 1));
      pose.body_yaw_deg = s.camera_yaw_deg;
      pose.gimbal_pitch_deg = s.gimbal_pitch_deg;
      out.push_back(pose);
    }
  }

  /// Which groups the photos of `s` (at `speed_mps`) would see: a flag per group.
  std::vector<std::uint8_t> seen_by(const sweep::Sweep& s, double speed_mps) const {
    std::vector<sim::CameraPose> poses;
    add_poses(s, speed_mps, poses);
    std::vector<std::uint8_t> seen;
    sweep::mark_seen(poses, groups, vp, sight, seen);
    return seen;
  }
};

TaskCoverage task_coverage(const PipelineParams& p, const recon::ReconRun& recon,
                           const map::DistanceField& field, const map::DistanceField& surfaces,
                           const recon::Area& area, const analysis::Targets& targets,
                           double clearance) {
  TaskCoverage m;
  const sim::CameraIntrinsics camera = camera_of(p);
  const double range = p.gsd_m * camera.fx();
  std::vector<Vec3d> normals(targets.size());
  for (std::size_t i = 0; i < targets.size(); ++i) normals[i] = targets.normals[i].cast<double>();
  m.groups = sweep::group_targets(targets.positions, normals, {}, std::max(1.0, 2.5 * p.voxel_m));
  m.vp.camera = camera;
  m.vp.range_m = range;
  // The planner's own reckoning keeps a margin from the scoring's θ_t: the prior's normals are
  // only estimates (PipelineParams::view_incidence_margin_deg).
  m.vp.theta_t_deg = p.theta_t_deg - p.view_incidence_margin_deg;
  m.vp.lifts_deg = view_lifts_deg(p);
  m.vp.near_m = 1.5 * p.voxel_m;
  m.vp.standoffs_m.clear();
  for (const double f : {0.5, 0.35, 0.7, 0.25, 0.15})
    m.vp.standoffs_m.push_back(std::max(f * range, clearance + 1.0));
  m.vp.min_z_m = area.ground_z_m + clearance + 0.5;
  m.vp.max_z_m = recon.plan.altitude_m;
  m.sight = sweep::field_sight(field, 0.5 * p.voxel_m, m.vp.near_m);
  m.view_sight = sweep::field_sight_near_unknown(field, surfaces, 0.5 * p.voxel_m, m.vp.near_m,
                                                 p.gap_view_unknown_sight_m);
  m.trigger_hz = p.trigger_hz;
  return m;
}

/// Candidate single views facing the target groups flagged in `eligible` (all when empty), with
/// what each sees well on the prior among those groups; each admissible for a short pass
/// (gap_pass).
std::vector<sweep::CandidateView> view_candidates(const PipelineParams& p, const TaskCoverage& m,
                                                  const map::DistanceField& field,
                                                  std::span<const std::uint8_t> eligible,
                                                  double clearance) {
  if (m.groups.empty()) return {};
  // Free for the whole short pass, whichever way it runs (it is level: gap_pass).
  std::vector<sweep::CandidateView> views = sweep::candidate_views(
      sweep::regroup(m.groups, std::max(2.0, 5.0 * p.voxel_m), eligible), m.vp,
      [&](const Vec3d& c) { return sweep::level_pass_clear(field, c, kGapPassHalf_m, clearance); });
  sweep::compute_visibility(views, m.groups, m.vp, m.view_sight, eligible);
  return views;
}

/// A chosen view flown as a task: a short slow pass (2 m in two photo periods, so the
/// time-triggered camera shoots there), level, along the surface it faces.
sweep::Sweep gap_pass(const PipelineParams& p, const TaskCoverage& m,
                      const sweep::CandidateView& view, double clearance, int id) {
  const sim::CameraPose& pose = view.pose;
  const Vec3d look = pose.rotation().col(2);
  // Along the surface, level; any level direction when looking straight up or down.
  const double h = std::hypot(look.x(), look.y());
  const Vec3d axis = h > 0.1 ? Vec3d(-look.y() / h, look.x() / h, 0.0) : Vec3d(1.0, 0.0, 0.0);
  sweep::Sweep s;
  s.id = id;
  s.cluster = -1;
  s.entry_m = pose.position_m - axis * kGapPassHalf_m;
  s.exit_m = pose.position_m + axis * kGapPassHalf_m;
  s.axis = axis;
  s.view_dir = look;
  s.normal = -look;
  s.centroid_m = pose.position_m;
  s.half_length_m = kGapPassHalf_m;
  double targets_seen = 0.0, dist = 0.0;
  for (const int g : view.sees) {
    targets_seen += m.groups[g].weight;
    dist += (m.groups[g].position_m - pose.position_m).norm() * m.groups[g].weight;
  }
  s.standoff_m = targets_seen > 0.0 ? dist / targets_seen : 0.0;
  s.gimbal_pitch_deg = pose.gimbal_pitch_deg;
  s.camera_yaw_deg = pose.world_yaw_deg();
  s.gimbal_yaw_deg = pose.world_yaw_deg() - rad2deg(std::atan2(s.axis.y(), s.axis.x()));
  s.targets = static_cast<std::size_t>(std::lround(targets_seen));
  s.targets_in_view = 1.0;
  s.min_clearance_m = clearance;
  s.speed_mps = (2.0 * kGapPassHalf_m) / (2.0 / p.trigger_hz);  // the pass in two photo periods
  return s;
}

/// Gap views (PipelineParams::gap_views): the target groups that no sweep's photos would see on
/// the prior (`seen`: a flag per group of `m`) get single views by greedy set cover, each flown as
/// a short slow pass (gap_pass).
std::vector<sweep::Sweep> gap_views(const PipelineParams& p, const TaskCoverage& m,
                                    const map::DistanceField& field,
                                    const std::vector<std::uint8_t>& seen, double clearance,
                                    int first_id) {
  if (m.groups.empty()) return {};
  std::vector<std::uint8_t> unseen(m.groups.size());
  for (std::size_t i = 0; i < m.groups.size(); ++i) unseen[i] = seen[i] ? 0 : 1;
  const std::vector<sweep::CandidateView> views = view_candidates(p, m, field, unseen, clearance);
  sweep::CoverParams cp;
  cp.min_gain = p.gap_view_min_gain;
  std::vector<std::uint8_t> covered = seen;
  const sweep::Cover cover = sweep::greedy_cover(views, m.groups, covered, cp);
  std::vector<sweep::Sweep> out;
  for (const int v : cover.chosen)
    out.push_back(gap_pass(p, m, views[v], clearance, first_id + static_cast<int>(out.size())));
  return out;
}

/// Which groups of `m` the photos of `sweeps` would see, per sweep (indices, ascending).
std::vector<std::vector<std::uint32_t>> seen_lists(
    const TaskCoverage& m, const std::vector<sweep::Sweep>& sweeps,
    const std::function<double(const sweep::Sweep&)>& speed_of) {
  std::vector<std::vector<std::uint32_t>> out(sweeps.size());
  for (std::size_t i = 0; i < sweeps.size(); ++i) {
    const std::vector<std::uint8_t> seen = m.seen_by(sweeps[i], speed_of(sweeps[i]));
    for (std::size_t g = 0; g < seen.size(); ++g)
      if (seen[g]) out[i].push_back(static_cast<std::uint32_t>(g));
  }
  return out;
}

/// Leaves out redundant sweeps (PipelineParams::prune_unique_fraction): while some sweep sees
/// (on the prior; `sees`: seen_lists of `sweeps`) less than `fraction` of its seen target weight
/// that no other kept sweep sees, the one with the least such weight per second of flight (its
/// time plus `overhead_s`) goes. A sweep the prior credits with nothing is kept: the model cannot
/// judge it. Returns the sweeps left out; `sweeps` and `sees` keep the others.
std::vector<sweep::Sweep> prune_redundant(
    const TaskCoverage& m, std::vector<sweep::Sweep>& sweeps,
    std::vector<std::vector<std::uint32_t>>& sees,
    const std::function<double(const sweep::Sweep&)>& speed_of, double fraction,
    double overhead_s) {
  const std::size_t n = sweeps.size();
  std::vector<double> total(n, 0.0), cost(n, 0.0);
  std::vector<int> count(m.groups.size(), 0);
  for (std::size_t i = 0; i < n; ++i) {
    for (const auto g : sees[i]) {
      total[i] += m.groups[g].weight;
      ++count[g];
    }
    cost[i] = sweeps[i].length_m() / speed_of(sweeps[i]) + overhead_s;
  }
  std::vector<std::uint8_t> kept(n, 1);
  for (;;) {
    int worst = -1;
    double worst_rate = std::numeric_limits<double>::infinity();
    for (std::size_t i = 0; i < n; ++i) {
      if (!kept[i] || total[i] <= 0.0) continue;
      double unique = 0.0;
      for (const auto g : sees[i])
        if (count[g] == 1) unique += m.groups[g].weight;
      if (unique >= fraction * total[i]) continue;
      const double rate = unique / cost[i];
      if (rate < worst_rate) {
        worst_rate = rate;
        worst = static_cast<int>(i);
      }
    }
    if (worst < 0) break;
    kept[worst] = 0;
    for (const auto g : sees[worst]) --count[g];
  }
  std::vector<sweep::Sweep> out, left_out;
  std::vector<std::vector<std::uint32_t>> out_sees;
  for (std::size_t i = 0; i < n; ++i) {
    if (!kept[i]) {
      left_out.push_back(sweeps[i]);
      continue;
    }
    out.push_back(sweeps[i]);
    out_sees.push_back(std::move(sees[i]));
  }
  sweeps = std::move(out);
  sees = std::move(out_sees);
  return left_out;
}

/// Cost-effective task choice (PipelineParams::task_selection "cover"): the sweeps and the
/// candidate views' passes (every task with `sees`, what its photos would see on the prior, as
/// seen_lists gives) compete in one lazy greedy set cover on the target weight each adds per
/// second of flight: its own time plus `overhead_s` (turning into and out of it). A task is left
/// out once it would add less than gap_view_min_gain of all targets; a sweep the prior credits
/// with nothing is kept (the model cannot judge it). Returns the indices chosen, in `tasks`'s
/// order.
std::vector<int> cover_tasks(const PipelineParams& p, const TaskCoverage& m,
                             const std::vector<sweep::Sweep>& tasks,
                             const std::vector<std::vector<std::uint32_t>>& sees,
                             const std::function<double(const sweep::Sweep&)>& speed_of,
                             double overhead_s) {
  const std::size_t n = tasks.size();
  double total = 0.0;
  for (const auto& g : m.groups) total += g.weight;
  const double min_gain = p.gap_view_min_gain * total;
  std::vector<std::uint8_t> covered(m.groups.size(), 0), chosen(n, 0);
  // A group seen once more still counts for p.task_second_view of its weight: the prior's
  // prediction of what a photo sees is not certain.
  const double second = p.task_second_view;
  auto gain_of = [&](std::size_t i) {
    double g = 0.0;
    for (const auto k : sees[i])
      g += covered[k] == 0   ? m.groups[k].weight
           : covered[k] == 1 ? second * m.groups[k].weight
                             : 0.0;
    return g;
  };
  std::vector<double> cost(n);
  std::priority_queue<std::pair<double, int>> queue;  // (gain per second, −index)
  for (std::size_t i = 0; i < n; ++i) {
    cost[i] = tasks[i].length_m() / speed_of(tasks[i]) + overhead_s;
    if (sees[i].empty() && !tasks[i].gap_view()) chosen[i] = 1;
    const double g = gain_of(i);
    if (g > 0.0) queue.push({g / cost[i], -static_cast<int>(i)});
  }
  while (!queue.empty()) {
    const auto [stale, neg] = queue.top();
    queue.pop();
    const auto i = static_cast<std::size_t>(-neg);
    const double g = gain_of(i);
    if (g < min_gain || g <= 0.0) continue;  // a gain only drops: this task is out for good
    if (g / cost[i] < stale - 1e-12) {
      queue.push({g / cost[i], neg});
      continue;
    }
    chosen[i] = 1;
    for (const auto k : sees[i])
      covered[k] = static_cast<std::uint8_t>(std::min(2, covered[k] + 1));
  }
  std::vector<int> out;
  for (std::size_t i = 0; i < n; ++i)
    if (chosen[i]) out.push_back(static_cast<int>(i));
  return out;
}

/// One planning round on the current map: analysis → clusters → sweeps → VRP → trajectories.
struct Round {
  analysis::Analysis analysis;
  analysis::Targets targets;
  cluster::Clustering clustering;
  sweep::SweepSet sweeps;
  vrp::SweepRouting routing;
  std::vector<traj::DroneTrajectory> trajs;
  std::vector<std::string> warnings;
  std::map<std::string, double> stage_seconds;
};

/// `esdf` serves the analysis (distances to surfaces); `plan_field` the sweeps, the VRP and the
/// trajectories: it also counts unknown space as a surface, so nothing is planned into it.
Round plan_round(const PipelineParams& p, const recon::ReconRun& recon, const map::Esdf& esdf,
                 const map::Esdf& plan_field, const recon::Area& area, bool quiet) {
  Round r;
  const sim::CameraIntrinsics camera = camera_of(p);
  // The prior is coarse: a corner or a thin edge can lie up to about a voxel closer than its
  // distance field says. Planning keeps this much more than the safety radius, so that the
  // flown clearance to the true scene stays at least the safety radius.
  const double plan_radius = plan_radius_m(p);
  // ---- Analysis, clustering, sweeps: on the map alone.
  auto t0 = Clock::now();
  r.analysis = analysis::analyse(recon.map, esdf, analysis_params_for(p, area));
  r.targets = analysis::targets_of(r.analysis);
  r.stage_seconds["analysis"] = since(t0);
  say(quiet, "[analysis] %.0f targets (%.0f under shadows) of %.0f surface voxels\n",
      static_cast<double>(r.targets.size()), static_cast<double>(r.analysis.shadowed),
      static_cast<double>(r.analysis.surface));

  t0 = Clock::now();
  r.clustering = cluster::perception_dbscan(r.targets.positions, r.targets.normals, p.voxel_m);
  r.stage_seconds["clustering"] = since(t0);

  t0 = Clock::now();
  sweep::SweepParams sp;
  sp.camera = camera;
  sp.gsd_m = p.gsd_m;
  sp.theta_t_deg = p.theta_t_deg;
  // Sweeps keep room to manoeuvre: the trajectory must reach them at speed from any side.
  sp.safety_radius_m = plan_radius + 0.5;
  sp.inflation_voxels = p.sweep_inflation_voxels;
  r.sweeps = sweep::make_sweeps(r.clustering, r.targets.positions, r.targets.normals, p.voxel_m,
                                plan_field, sp);
  r.stage_seconds["sweeps"] = since(t0);
  say(quiet, "[sweeps] %.0f clusters, %.0f sweeps\n",
      static_cast<double>(r.clustering.clusters.size()),
      static_cast<double>(r.sweeps.sweeps.size()));

  // ---- Min-max VRP over the sweeps, in seconds of flight.
  t0 = Clock::now();
  traj::TrajParams tp;
  tp.v_max_mps = p.v_max_mps;
  tp.a_max_mps2 = p.a_max_mps2;
  tp.safety_radius_m = plan_radius;
  tp.ground_z_m = area.ground_z_m;
  tp.trigger.trigger_hz = p.trigger_hz;
  tp.trigger.front_overlap = p.front_overlap;
  tp.trigger.along_track_fov_deg = p.hfov_deg;
  const map::DistanceField& field = plan_field;
  auto speed_of = [&](const sweep::Sweep& s) {
    const double v = s.speed_mps > 0.0
                         ? s.speed_mps
                         : traj::sweep_speed_mps(s.standoff_m, tp.trigger, p.v_max_mps);
    return std::max(v, tp.min_sweep_speed_mps);
  };
  // A sweep is flown at speed through both entrances, so the drone needs room to run in and to
  // brake beyond each end: known free space at the safety radius, one braking distance long
  // (the search keeps its own margin beyond the safety radius away from the end points).
  const double run_margin = plan_radius + tp.astar.clearance_margin_m;
  const RunRoom room = [&](const Vec3d& end, const Vec3d& outward, double speed) {
    const double run = speed * speed / (2.0 * p.a_max_mps2) + 1.0;
    const auto q = field.query(end);
    return q && q->distance_m >= plan_radius &&
           segment_free(field, end + outward * 0.5 * run, end + outward * run, run_margin,
                        p.voxel_m) &&
           segment_free(field, end, end + outward * run, plan_radius, p.voxel_m);
  };
  // An end without that room is pulled inwards; a sweep left shorter than a metre is not flown,
  // nor one whose ends are not safely reachable at all.
  auto fit_ends = [&](std::vector<sweep::Sweep> sweeps) {
    std::vector<sweep::Sweep> kept;
    const double pull_step = std::max(0.25, p.voxel_m);
    for (auto s : sweeps) {
      const double speed = speed_of(s);
      bool ok = s.length_m() > 1e-6;
      while (ok) {
        const Vec3d dir = (s.exit_m - s.entry_m).normalized();
        const bool entry_ok = room(s.entry_m, -dir, speed), exit_ok = room(s.exit_m, dir, speed);
        if (entry_ok && exit_ok) break;
        if (!entry_ok) s.entry_m += dir * pull_step;
        if (!exit_ok) s.exit_m -= dir * pull_step;
        ok = s.length_m() >= 1.0 && (s.exit_m - s.entry_m).dot(dir) > 0.0;
      }
      if (ok) {
        kept.push_back(s);
      } else if (!s.gap_view()) {
        r.sweeps.unplaced.push_back({s.cluster, s.pass, "no safe run-in and run-out room"});
      }
    }
    return kept;
  };
  r.sweeps.sweeps = fit_ends(std::move(r.sweeps.sweeps));
  // What each sweep's photos would see on the prior: the pruning and the gap views both use it.
  std::optional<TaskCoverage> model;
  std::vector<std::vector<std::uint32_t>> sees;
  const bool cover = p.task_selection == "cover";
  // Single views are flown slowly (gap_pass): they keep the planning distance plus their own
  // room (PipelineParams::gap_view_room_m), not the sweeps' room to run in at speed.
  const double view_clear = plan_radius + p.gap_view_room_m;
  if (cover || p.gap_views || p.prune_unique_fraction > 0.0)
    model = task_coverage(p, recon, field, esdf, area, r.targets, view_clear);
  const double task_overhead_s = p.vrp_dynamics ? 2.0 * p.v_max_mps / p.a_max_mps2 : 0.0;
  if (cover) {
    // One choice over the sweeps and single views facing every target group (cover_tasks).
    t0 = Clock::now();
    sees = seen_lists(*model, r.sweeps.sweeps, speed_of);
    std::vector<sweep::Sweep> tasks = r.sweeps.sweeps;
    const std::size_t swept = tasks.size();
    int next_id = 0;
    for (const auto& s : tasks) next_id = std::max(next_id, s.id + 1);
    const std::vector<sweep::CandidateView> views =
        view_candidates(p, *model, field, {}, view_clear);
    for (const auto& v : views) {
      auto fitted = fit_ends({gap_pass(p, *model, v, view_clear, 0)});
      if (fitted.empty()) continue;
      tasks.push_back(fitted.front());
      sees.emplace_back(v.sees.begin(), v.sees.end());
    }
    const std::vector<int> chosen =
        cover_tasks(p, *model, tasks, sees, speed_of, task_overhead_s + p.task_transit_s);
    std::vector<sweep::Sweep> kept;
    std::vector<std::vector<std::uint32_t>> kept_sees;
    std::vector<std::uint8_t> in(tasks.size(), 0);
    for (const int i : chosen) {
      in[i] = 1;
      kept.push_back(tasks[i]);
      if (kept.back().gap_view()) kept.back().id = next_id++;
      kept_sees.push_back(std::move(sees[i]));
    }
    for (std::size_t i = 0; i < swept; ++i) {
      if (!in[i])
        r.sweeps.unplaced.push_back(
            {tasks[i].cluster, tasks[i].pass, "views or other sweeps see its targets for less"});
    }
    if (p.prune_unique_fraction > 0.0) {
      const auto left_out = prune_redundant(*model, kept, kept_sees, speed_of,
                                            p.prune_unique_fraction, task_overhead_s);
      for (const auto& s : left_out) {
        if (!s.gap_view())
          r.sweeps.unplaced.push_back(
              {s.cluster, s.pass, "redundant: other sweeps see most of it"});
      }
    }
    const auto views_kept = static_cast<std::size_t>(std::count_if(
        kept.begin(), kept.end(), [](const sweep::Sweep& s) { return s.gap_view(); }));
    r.sweeps.sweeps = std::move(kept);
    sees = std::move(kept_sees);
    say(quiet, "[tasks] %.0f sweeps and %.0f views chosen of %.0f candidates\n",
        static_cast<double>(r.sweeps.sweeps.size() - views_kept), static_cast<double>(views_kept),
        static_cast<double>(tasks.size()));
    r.stage_seconds["task_cover"] = since(t0);
  }
  if (!cover && p.prune_unique_fraction > 0.0) {
    t0 = Clock::now();
    sees = seen_lists(*model, r.sweeps.sweeps, speed_of);
    const auto left_out = prune_redundant(*model, r.sweeps.sweeps, sees, speed_of,
                                          p.prune_unique_fraction, task_overhead_s);
    for (const auto& s : left_out)
      r.sweeps.unplaced.push_back({s.cluster, s.pass, "redundant: other sweeps see most of it"});
    say(quiet, "[sweeps] %.0f redundant sweeps left out\n", static_cast<double>(left_out.size()));
    r.stage_seconds["prune"] = since(t0);
  }
  if (!cover && p.gap_views) {
    t0 = Clock::now();
    if (p.prune_unique_fraction <= 0.0) sees = seen_lists(*model, r.sweeps.sweeps, speed_of);
    std::vector<std::uint8_t> seen(model->groups.size(), 0);
    for (const auto& list : sees)
      for (const auto g : list) seen[g] = 1;
    int next_id = 0;
    for (const auto& s : r.sweeps.sweeps) next_id = std::max(next_id, s.id + 1);
    const auto views = fit_ends(gap_views(p, *model, field, seen, view_clear, next_id));
    r.sweeps.sweeps.insert(r.sweeps.sweeps.end(), views.begin(), views.end());
    say(quiet, "[gap views] %.0f views for targets no sweep sees\n",
        static_cast<double>(views.size()));
    r.stage_seconds["gap_views"] = since(t0);
  }
  std::vector<vrp::Sweep> vrp_sweeps;
  std::vector<double> sweep_speed;
  for (const auto& s : r.sweeps.sweeps) {
    const double speed = speed_of(s);
    sweep_speed.push_back(speed);
    vrp_sweeps.push_back({s.entry_m, s.exit_m, s.length_m() / speed, speed});
  }
  const double top = recon.plan.altitude_m;
  const double clearance = plan_radius, step = p.voxel_m;
  const vrp::TransitCost transit = [&](const Vec3d& a, const Vec3d& b) {
    if (segment_free(field, a, b, clearance, step)) return (b - a).norm() / p.v_max_mps;
    // Over the top (thesis §4.4): climb to the recon altitude, cross, descend.
    const double up = std::max(0.0, top - a.z()), down = std::max(0.0, top - b.z());
    return (up + (b - a).head<2>().norm() + down) / p.v_max_mps;
  };
  const Vec3d depot = recon.plan.depot;
  std::vector<traj::DroneTask> tasks;
  std::vector<traj::DroneTrajectory>& trajs = r.trajs;
  trajs.assign(p.drones, {});
  double vrp_seconds = 0.0, traj_seconds = 0.0;
  // Route and plan; a sweep the trajectory stage cannot reach safely on the prior is taken out
  // and the remaining sweeps routed again, so the drones stay balanced (up to three rounds).
  std::vector<bool> flyable(r.sweeps.sweeps.size(), true);
  for (int round = 0; round < 3; ++round) {
    auto t_vrp = Clock::now();
    std::vector<int> active;
    std::vector<vrp::Sweep> input;
    for (std::size_t i = 0; i < vrp_sweeps.size(); ++i) {
      if (!flyable[i]) continue;
      active.push_back(static_cast<int>(i));
      input.push_back(vrp_sweeps[i]);
    }
    if (!input.empty()) {
      vrp::SweepRoutingOptions vo;
      vo.solver.seed = p.seed;
      vo.solver.max_iterations = p.vrp_iterations;
      vo.solver.time_limit_s = p.vrp_time_limit_s;
      if (p.vrp_dynamics) vo.dynamics = {p.v_max_mps, p.a_max_mps2};
      r.routing = vrp::route_sweeps(input, depot, p.drones, transit, vo);
      for (auto& route : r.routing.drones) {
        for (auto& ds : route) ds.sweep = active[ds.sweep];  // back to r.sweeps indices
      }
    } else {
      r.routing = {};
      r.routing.drones.assign(p.drones, {});
    }
    r.routing.drones.resize(p.drones);
    // A gap view's pass may run whichever way the drone goes (align_gap_views).
    for (const auto& route : r.routing.drones)
      align_gap_views(route, r.sweeps.sweeps, depot, sweep_speed, room);
    vrp_seconds += since(t_vrp);

    auto t_traj = Clock::now();
    tasks.clear();
    std::vector<traj::DroneTask> busy;
    std::vector<int> index;
    for (int d = 0; d < p.drones; ++d) {
      traj::DroneTask task;
      task.depot_m = depot;
      for (const auto& ds : r.routing.drones[d]) {
        traj::Sweep ts = r.sweeps.sweeps[ds.sweep].to_traj(sweep_speed[ds.sweep]);
        if (ds.reversed) std::swap(ts.entry_m, ts.exit_m);
        task.sweeps.push_back(ts);
      }
      if (!task.sweeps.empty()) {
        busy.push_back(task);
        index.push_back(d);
      }
      tasks.push_back(std::move(task));
    }
    say(quiet, "[trajectory] planning %.0f drones (attempt %.0f)\n",
        static_cast<double>(busy.size()), round + 1.0);
    const auto planned = traj::plan_drones(field, busy, tp);
    trajs.assign(p.drones, {});
    for (std::size_t i = 0; i < planned.size(); ++i) trajs[index[i]] = planned[i];
    traj_seconds += since(t_traj);
    bool dropped = false;
    for (int d = 0; d < p.drones; ++d) {
      if (!trajs[d].failed_transits.empty()) {
        for (const auto& w : trajs[d].warnings) {
          r.warnings.push_back("round " + std::to_string(round + 1) + ", drone " +
                               std::to_string(d) + ": " + w + " (its sweep is taken out)");
        }
      }
      for (int k : trajs[d].failed_transits) {
        const int at = std::min(k, static_cast<int>(r.routing.drones[d].size()) - 1);
        if (at < 0) continue;
        flyable[r.routing.drones[d][at].sweep] = false;
        dropped = true;
      }
    }
    if (!dropped) break;
  }
  if (vrp_sweeps.empty()) r.warnings.push_back("no sweeps: the prior shows no surface to sweep");
  r.stage_seconds["vrp"] = vrp_seconds;
  t0 = Clock::now();
  // A transit the planner could not make safe on the prior is never flown: drop the sweep it
  // leads to (or the last one, for the way home) and plan that drone again.
  for (int d = 0; d < p.drones; ++d) {
    const int rounds = static_cast<int>(tasks[d].sweeps.size());
    for (int round = 0; round < rounds && !trajs[d].ok && !tasks[d].sweeps.empty(); ++round) {
      // The sweep the first failed transit leads to; for the way home, the last sweep.
      int culprit = -1;
      if (!trajs[d].failed_transits.empty()) {
        culprit = std::min(trajs[d].failed_transits.front(),
                           static_cast<int>(tasks[d].sweeps.size()) - 1);
      }
      if (culprit < 0) break;  // not ok for another reason (e.g. limits): keep and report
      r.warnings.push_back("drone " + std::to_string(d) + ": dropped a sweep whose transit " +
                           "could not be made safe on the prior");
      tasks[d].sweeps.erase(tasks[d].sweeps.begin() + culprit);
      r.routing.drones[d].erase(r.routing.drones[d].begin() + culprit);
      trajs[d] =
          tasks[d].sweeps.empty() ? traj::DroneTrajectory{} : traj::plan_drone(field, tasks[d], tp);
    }
    if (!trajs[d].ok && !tasks[d].sweeps.empty()) {
      // Still not safe on the prior: this drone stays home rather than fly a risky plan.
      r.warnings.push_back("drone " + std::to_string(d) +
                           ": no safe trajectory on the prior; it stays home");
      tasks[d].sweeps.clear();
      r.routing.drones[d].clear();
      trajs[d] = {};
    }
  }
  r.stage_seconds["trajectory"] = traj_seconds + since(t0);

  return r;
}

}  // namespace

void align_gap_views(const std::vector<vrp::DirectedSweep>& route,
                     std::vector<sweep::Sweep>& sweeps, const Vec3d& depot,
                     const std::vector<double>& speeds, const RunRoom& room) {
  auto start_of = [&](std::size_t k) {
    const auto& ds = route[k];
    const sweep::Sweep& s = sweeps[ds.sweep];
    if (s.gap_view()) return s.centroid_m;
    return ds.reversed ? s.exit_m : s.entry_m;
  };
  Vec3d prev = depot;
  for (std::size_t k = 0; k < route.size(); ++k) {
    const auto& ds = route[k];
    sweep::Sweep& s = sweeps[ds.sweep];
    if (s.gap_view()) {
      const Vec3d next = k + 1 < route.size() ? start_of(k + 1) : depot;
      Vec3d dir = next - prev;
      dir.z() = 0.0;
      const double half = 0.5 * s.length_m();
      if (dir.norm() > 0.5 && half > 1e-6) {
        dir.normalize();
        // Flown entry → exit, or exit → entry when the route reverses it.
        const Vec3d flown = ds.reversed ? Vec3d(-dir) : dir;
        const Vec3d a = s.centroid_m - flown * half, b = s.centroid_m + flown * half;
        const double v = speeds[ds.sweep];
        if (room(a, -flown, v) && room(b, flown, v)) {
          s.entry_m = a;
          s.exit_m = b;
          s.axis = flown;
          s.gimbal_yaw_deg = s.camera_yaw_deg - rad2deg(std::atan2(flown.y(), flown.x()));
        }
      }
    }
    prev = ds.reversed ? s.entry_m : s.exit_m;
  }
}

analysis::AnalysisParams analysis_params_for(const PipelineParams& p, const recon::Area& area) {
  analysis::AnalysisParams ap;
  ap.theta_t_deg = p.theta_t_deg;
  ap.range_m = p.gsd_m * camera_of(p).fx();
  const double border = std::max(2.0, 4.0 * p.voxel_m);
  ap.region.min = Vec3d(area.min_xy.x() + border, area.min_xy.y() + border, area.ground_z_m - 1.0);
  ap.region.max = Vec3d(area.max_xy.x() - border, area.max_xy.y() - border, area.top_z_m + 1.0);
  // The recon's rays that hit nothing carve down to the area's ground height.
  ap.open_floor_z_m = area.ground_z_m;
  ap.open_column_border_m = border;
  if (p.shadow_undersides) ap.shadow_depth_m = p.shadow_depth_m;
  return ap;
}

recon::Area mission_area(const scene::TriangleMesh& mesh, double survey_margin_m) {
  const scene::SceneStats stats = scene::compute_stats(mesh);
  recon::Area a =
      recon::area_from_bounds(stats.bounds_local, stats.ground_height_m - mesh.origin_m.z());
  a.min_xy -= Vec2d::Constant(survey_margin_m);
  a.max_xy += Vec2d::Constant(survey_margin_m);
  return a;
}

recon::ReconRunParams recon_run_params(const PipelineParams& p, const scene::TriangleMesh& mesh) {
  const sim::CameraIntrinsics camera = camera_of(p);
  recon::ReconRunParams rp;
  rp.grid.gsd_m = p.gsd_m;
  rp.grid.camera = camera;
  if (p.recon_altitude_m != 0.0) rp.grid.altitude_m = p.recon_altitude_m - mesh.origin_m.z();
  rp.grid.side_overlap = p.recon_side_overlap;
  rp.grid.front_overlap = p.recon_front_overlap;
  rp.grid.speed_mps = p.recon_speed_mps;
  rp.grid.accel_mps2 = p.recon_accel_mps2;
  rp.grid.safety_margin_m = std::max(5.0, p.safety_radius_m);
  rp.depth = recon::parse_prior_depth(p.prior_depth);
  rp.sparse.seed = p.seed;
  rp.sparse.edge_fill = recon::parse_edge_fill(p.recon_edge_fill);
  rp.seed = p.seed;
  rp.follower_lag_s = p.follower_lag_s;
  rp.tsdf.voxel_size_m = p.voxel_m;
  // The prior's depth range: beyond it the completed depth's error (noise growing with the
  // range squared, structures between sparse samples smoothed away) outgrows the planning
  // margin, and plans on that prior flew into the castle (see PipelineParams::recon_max_range_m).
  rp.tsdf.max_range_m =
      p.recon_max_range_m > 0.0 ? p.recon_max_range_m : 2.0 * p.gsd_m * camera.fx();
  rp.descent.max_layers = p.recon_descent_layers;
  rp.hold_every_frames = p.recon_hold_every_frames;
  rp.descent.clearance_m = p.recon_descent_clearance_m > 0.0
                               ? p.recon_descent_clearance_m
                               : std::max(5.0, plan_radius_m(p) + 1.0);
  return rp;
}

PipelineParams params_for_prior(PipelineParams p, const recon::ReconRun& run) {
  if (!run.descent.empty())
    p.plan_inflation_min_m = std::max(p.plan_inflation_min_m, p.recon_descent_inflation_min_m);
  return p;
}

PipelineParams resolve_params(PipelineParams p, double extent_m) {
  validate_params(p);
  if (p.voxel_m <= 0.0) p.voxel_m = recon::default_voxel_m(extent_m);
  if (p.safety_radius_m <= 0.0) p.safety_radius_m = std::max(1.5, 4.0 * p.voxel_m);
  return p;
}

Mission::Mission(PipelineParams params, bool quiet) : params_(std::move(params)), quiet_(quiet) {
  validate_params(params_);
}

MissionResult Mission::run(const scene::TriangleMesh& world_mesh) const {
  MissionResult r;
  const scene::SceneStats stats = scene::compute_stats(world_mesh);
  if (stats.triangles == 0) throw InputError("the scene has no triangles");
  r.params = resolve_params(params_, stats.bounds_local.size().head<2>().maxCoeff());
  const PipelineParams& p = r.params;
  const sim::CameraIntrinsics camera = camera_of(p);

  // The simulator's view of the world: only the cameras and the scorer use it.
  const sim::RayCaster world(world_mesh);

  // ---- Recon and prior map (what an operator knows: the area, the ground, the top).
  const recon::Area area = mission_area(world_mesh, p.recon_survey_margin_m);
  const recon::ReconRunParams rp = recon_run_params(p, world_mesh);
  auto t0 = Clock::now();
  {
    const recon::ReconPlan preview = recon::plan_recon(area, p.drones, rp.grid);
    std::size_t frames = 0;
    for (const auto& d : preview.drones) frames += d.captures.size();
    Progress progress("recon flight + prior map", frames, quiet_);
    r.recon = recon::run_recon(world, area, p.drones, rp, &progress);
  }
  r.recon.map.origin_m = world_mesh.origin_m;
  r.params = params_for_prior(r.params, r.recon);  // `p` refers to it
  r.esdf = std::make_shared<map::Esdf>(r.recon.map);
  r.plan_esdf = std::make_shared<map::Esdf>(r.recon.map, planning_esdf_params());
  r.stage_seconds["map"] = since(t0);

  // ---- Planning rounds. Round 1 plans on the recon's prior. When more rounds are asked for,
  // every drone's photos of the round are turned into depth the same way as the recon's
  // (sparse + completed: what a real drone's camera gives) and integrated into the map, which
  // then shows what is still poorly observed and the free space the drones saw (under
  // overhangs, between buildings); the next round plans for that, after every drone is back.
  if (p.sweep_rounds > 1 && !p.nav_guard) {
    // Measured in session 12, 4 drones, 2 rounds: on cpr at seed 2 a plateau's top lies 1.1 m
    // lower in the prior than in truth (the completion flattens a bump small against the
    // recon's range). Round 1's flights did not come near it; round 2's transit, when its route
    // went there, passed it at 1.43–1.45 m (radius 1.5 m).
    const std::string w =
        "plan.sweep_rounds > 1 without sim.nav_guard is not safe on every scene: later rounds "
        "fly where round 1 did not and can pass closer than the safety radius where the prior is "
        "off by more than the planning margin (cpr_inspection_world, seed 2: a plateau 1.1 m "
        "lower in the prior, passed at 1.43 m of 1.5 m); check collisions and safety_violations "
        "before flying such a plan";
    r.warnings.push_back(w);
    std::fprintf(stderr, "warning: %s\n", w.c_str());
  }
  std::vector<traj::DroneTrajectory> trajs(p.drones);
  std::vector<std::vector<int>> flown_sweeps(p.drones);  // sweep ids per drone
  double round_start = 0.0, previous_start = 0.0;
  for (int round = 0; round < p.sweep_rounds; ++round) {
    std::size_t put_back = 0;
    if (round > 0) {
      t0 = Clock::now();
      std::size_t frames = 0;
      for (const auto& t : trajs) frames += t.samples.empty() ? 0 : 1;
      Progress progress("map update from the round's photos", frames, quiet_);
      sim::RenderOptions ro;
      ro.max_range_m = static_cast<float>(rp.tsdf.max_range_m);
      sim::DepthFrame frame;
      std::uint64_t frame_id = 0;
      // What the map holds as surface or inside stays so (map::restore_obstacles). The round's
      // depth is the recon's kind (sparse corners, completed), and at a sweep's close range its
      // completion overshoots edges and grazes the ground: on bunker it carved 97 720 of the
      // 166 962 surface and inside voxels to free (3 484 with the rendering's exact depth), and
      // round 2 then flew into the terrain on cpr (53 collisions) before this was put back.
      const auto held =
          map::held_obstacles(r.recon.map, static_cast<float>(r.recon.map.voxel_size()));
      // Oblique photos see the sky: carving their empty rays down to the ground would sweep
      // huge volumes. Only the short no-hit range applies to them.
      const double floor_z = r.recon.map.params().no_hit_floor_z_m;
      r.recon.map.params().no_hit_floor_z_m = -std::numeric_limits<double>::infinity();
      // Within the update, the surfaces its own earlier frames added are held too, every
      // plan.round_hold_every_frames frames (what the map held before it always is, at the end).
      map::SurfaceHold hold(r.recon.map, p.round_hold_every_frames);
      for (int d = 0; d < p.drones; ++d) {
        if (trajs[d].samples.empty()) continue;
        DronePlan probe;
        // Only the last round's part of the flight.
        for (const auto& smp : trajs[d].samples)
          if (smp.t_s >= previous_start - 1e-9) probe.trajectory.samples.push_back(smp);
        execute(probe, world, p);
        for (const auto& c : probe.captures) {
          sim::render(world, camera, c.pose, frame, ro);
          const sim::DepthFrame depth = recon::prior_depth(
              frame, rp.depth, rp.sparse,
              p.seed * 7919ull + static_cast<std::uint64_t>(round) * 1000003ull + frame_id++);
          hold.integrate(depth);
        }
        progress.advance();
      }
      progress.finish();
      r.recon.map.params().no_hit_floor_z_m = floor_z;
      hold.finish();
      put_back = hold.flipped() + map::restore_obstacles(r.recon.map, held).flipped;
      say(quiet_,
          "[map update] %.0f carved surface and inside voxels put back (the photos' depth had "
          "carved them to free; %.0f held before the update)\n",
          static_cast<double>(put_back), static_cast<double>(held.size()));
      const std::size_t floorless = map::unobserve_floorless_free(r.recon.map, held);
      say(quiet_, "[map update] %.0f free voxels beneath a held surface without a floor reset\n",
          static_cast<double>(floorless));
      r.esdf = std::make_shared<map::Esdf>(r.recon.map);
      r.plan_esdf = std::make_shared<map::Esdf>(r.recon.map, planning_esdf_params());
      r.stage_seconds["map"] += since(t0);
    }
    say(quiet_, "[round %.0f of %.0f]\n", round + 1.0, static_cast<double>(p.sweep_rounds));
    Round next = plan_round(p, r.recon, *r.esdf, *r.plan_esdf, area, quiet_);
    for (const auto& [k, v] : next.stage_seconds) r.stage_seconds[k] += v;
    for (auto& w : next.warnings)
      r.warnings.push_back("round " + std::to_string(round + 1) + ": " + w);
    // Sweep ids stay unique across rounds.
    const int id_offset = static_cast<int>(r.sweeps.sweeps.size());
    bool any = false;
    double longest = 0.0;
    for (int d = 0; d < p.drones; ++d) {
      const auto& t = next.trajs[d];
      if (t.samples.empty()) continue;
      any = true;
      longest = std::max(longest, t.duration_s);
      for (const auto& ds : next.routing.drones[d])
        flown_sweeps[d].push_back(next.sweeps.sweeps[ds.sweep].id + id_offset);
      append_trajectory(trajs[d], t, round_start);
    }
    for (auto s2 : next.sweeps.sweeps) {
      s2.id += id_offset;
      r.sweeps.sweeps.push_back(s2);
    }
    for (const auto& u : next.sweeps.unplaced) r.sweeps.unplaced.push_back(u);
    if (round == 0) {
      r.analysis = std::move(next.analysis);
      r.targets = std::move(next.targets);
      r.clustering = std::move(next.clustering);
      r.routing = next.routing;
    } else {
      r.routing.drones_used = std::max(r.routing.drones_used, next.routing.drones_used);
      r.routing.makespan += next.routing.makespan;
      r.routing.lower_bound += next.routing.lower_bound;
    }
    r.rounds.push_back({round_start, longest, static_cast<int>(next.sweeps.sweeps.size()),
                        static_cast<int>(next.sweeps.unplaced.size()), put_back});
    if (!any) break;
    previous_start = round_start;
    round_start += longest;
  }

  // ---- Execution in the simulator and scoring.
  t0 = Clock::now();
  for (int d = 0; d < p.drones; ++d) {
    DronePlan dp;
    dp.id = d;
    dp.sweeps = flown_sweeps[d];
    dp.trajectory = std::move(trajs[d]);
    for (const auto& w : dp.trajectory.warnings) {
      r.warnings.push_back("drone " + std::to_string(d) + ": " + w);
    }
    execute(dp, world, p);
    if (dp.nav.unresolved > 0) {
      const std::string w = "drone " + std::to_string(d) + ": the navigation reflex left " +
                            std::to_string(dp.nav.unresolved) +
                            " look-aheads closer than the safety radius + sim.nav_margin_m to "
                            "what its scans saw; check collisions and safety_violations";
      r.warnings.push_back(w);
      std::fprintf(stderr, "warning: %s\n", w.c_str());
    }
    r.longest_drone_s = std::max(r.longest_drone_s, dp.trajectory.duration_s);
    r.drones.push_back(std::move(dp));
  }
  r.mission_time_s = r.recon.plan.recon_time_s + r.longest_drone_s;

  std::vector<eval::TimedCaptures> recon_photos, all_photos;
  for (const auto& d : r.recon.plan.drones) {
    recon_photos.push_back({&d.captures, 0.0});
    all_photos.push_back({&d.captures, 0.0});
  }
  for (const auto& d : r.drones) all_photos.push_back({&d.captures, r.recon.plan.recon_time_s});
  r.scores = score_photos(world_mesh, world, p, recon_photos, all_photos, r.mission_time_s, quiet_);
  r.recon_audit = audit_recon(r.recon.plan, world, p);
  add_audits(r.scores, r.drones, r.recon_audit);
  r.stage_seconds["evaluate"] = since(t0);
  return r;
}

}  // namespace sweepmap
