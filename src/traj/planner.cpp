// One drone's flight: transits (kinodynamic A* + B-spline optimisation) between straight sweeps.
#include <sweepmap/traj/planner.hpp>

#include <sweepmap/core/error.hpp>
#include <sweepmap/traj/grid_search.hpp>
#include <sweepmap/traj/speed_profile.hpp>

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

namespace sweepmap::traj {
namespace {

constexpr double kAstarSampleStep_s = 0.05;

std::string fmt_vec(const Vec3d& p) {
  std::ostringstream os;
  os.precision(2);
  os << std::fixed << "(" << p.x() << ", " << p.y() << ", " << p.z() << ")";
  return os.str();
}

double wrap_deg(double a) {
  a = std::fmod(a + 180.0, 360.0);
  if (a < 0.0) a += 360.0;
  return a - 180.0;
}

/// A straight cubic from start to goal state, used when the search fails.
KinoPath straight_fallback(const KinoState& start, const KinoState& goal, double v_max) {
  KinoPath p;
  KinoSegment s;
  const double T = std::max(1.0, 1.5 * (goal.p - start.p).norm() / v_max + 1.0);
  const Vec3d d = goal.p - start.p - start.v * T, e = goal.v - start.v;
  s.p0 = start.p;
  s.v0 = start.v;
  s.c3 = (e * T - 2.0 * d) / (T * T * T);
  s.c2 = (3.0 * d - e * T) / (T * T);
  s.duration = T;
  p.segments.push_back(s);
  return p;
}

/// Fills yaw and gimbal angles of the samples (positions, velocities and sweep flags set).
void aim(DroneTrajectory& traj, const TrajParams& params) {
  auto& smp = traj.samples;
  // Body yaw along the horizontal velocity, held while (nearly) hovering.
  std::vector<double> yaw(smp.size(), std::numeric_limits<double>::quiet_NaN());
  for (std::size_t i = 0; i < smp.size(); ++i)
    if (smp[i].v.head<2>().norm() > 0.05) yaw[i] = rad2deg(std::atan2(smp[i].v.y(), smp[i].v.x()));
  // Before the first move: the first heading; afterwards the last one, held.
  const auto first = std::find_if(yaw.begin(), yaw.end(), [](double y) { return !std::isnan(y); });
  double held = first == yaw.end() ? 0.0 : *first;
  for (double& y : yaw) {
    if (std::isnan(y)) y = held;
    held = y;
  }
  // Sweep time windows, for the gimbal blend.
  struct Window {
    double t0, t1;
    Vec3d look;
  };
  std::vector<Window> win;
  for (const Piece& pc : traj.pieces)
    if (pc.sweep >= 0) win.push_back({pc.t0_s, pc.t1_s, -pc.normal.normalized()});
  const double blend = std::max(params.gimbal_blend_s, 1e-6);
  for (std::size_t i = 0; i < smp.size(); ++i) {
    TrajSample& s = smp[i];
    s.yaw_deg = yaw[i];
    const double by = deg2rad(yaw[i]);
    const Vec3d ahead(std::cos(by), std::sin(by), 0.0);
    Vec3d look = ahead;
    double best_w = 0.0;
    for (const Window& w : win) {
      const double gap = s.t_s < w.t0 ? w.t0 - s.t_s : (s.t_s > w.t1 ? s.t_s - w.t1 : 0.0);
      const double wt = std::clamp(1.0 - gap / blend, 0.0, 1.0);
      if (wt > best_w) {
        best_w = wt;
        const Vec3d mix = (1.0 - wt) * ahead + wt * w.look;
        look = mix.norm() > 1e-3 ? Vec3d(mix.normalized()) : w.look;
      }
    }
    s.gimbal_pitch_deg = rad2deg(std::asin(std::clamp(look.z(), -1.0, 1.0)));
    const double world_yaw =
        look.head<2>().norm() > 1e-6 ? rad2deg(std::atan2(look.y(), look.x())) : yaw[i];
    s.gimbal_yaw_deg = wrap_deg(world_yaw - yaw[i]);
  }
}

void check_params(const TrajParams& p) {
  auto positive = [](double x, const char* name) {
    if (!(x > 0.0) || !std::isfinite(x))
      throw InputError(std::string("trajectory parameter ") + name + " = " + std::to_string(x) +
                       ": must be a positive number");
  };
  positive(p.v_max_mps, "v_max_mps");
  positive(p.a_max_mps2, "a_max_mps2");
  positive(p.sample_hz, "sample_hz");
  positive(p.astar.resolution_m, "astar.resolution_m");
  positive(p.astar.primitive_s, "astar.primitive_s");
  positive(p.optimizer.knot_s, "optimizer.knot_s");
  positive(p.min_sweep_speed_mps, "min_sweep_speed_mps");
  if (!(p.safety_radius_m >= 0.0))
    throw InputError("trajectory parameter safety_radius_m must be ≥ 0");
}

void check_task(const DroneTask& t) {
  auto finite = [](const Vec3d& v, const std::string& what) {
    if (!v.allFinite()) throw InputError("drone task: " + what + " is not a finite point");
  };
  finite(t.depot_m, "depot");
  if (t.end_m) finite(*t.end_m, "end point");
  for (std::size_t i = 0; i < t.sweeps.size(); ++i) {
    const std::string n = "sweep " + std::to_string(i);
    finite(t.sweeps[i].entry_m, n + " entry");
    finite(t.sweeps[i].exit_m, n + " exit");
    if (!t.sweeps[i].normal.allFinite() || t.sweeps[i].normal.norm() < 1e-9)
      throw InputError("drone task: " + n + " has no usable normal (give a unit vector)");
  }
}

}  // namespace

/// The fallback where the kinodynamic search (or its optimised spline) fails: brake to a stop
/// along the current velocity, follow a lattice A* path, accelerate into the goal along its
/// velocity; the polyline is timed with the time-optimal profile and smoothed by the optimiser.
bool grid_fallback(const map::DistanceField& field, const KinoState& start, const KinoState& goal,
                   const TrajParams& params, TransitResult& result) {
  const double a_brake = 0.8 * params.a_max_mps2;
  const double margin = params.astar.clearance_margin_m;
  auto lead = [&](const KinoState& s, double sign) {
    const double v = s.v.norm();
    if (v < 1e-6) return s.p;
    const Vec3d end = s.p + sign * s.v / v * (v * v / (2.0 * a_brake) + 0.3);
    return grid_segment_clear(field, s.p, end, start.p, goal.p, params, margin) ? end : s.p;
  };
  const Vec3d a = lead(start, 1.0), b = lead(goal, -1.0);
  GridSearchParams gp;
  gp.margin_m = margin;
  gp.search_margin_m = params.astar.search_margin_m;
  GridPath gpath = grid_search(field, a, b, params, gp);
  if (!gpath.found) {
    gp.cell_m = 0.25;  // a finer lattice for tight gaps
    gpath = grid_search(field, a, b, params, gp);
  }
  if (!gpath.found) return false;
  std::vector<Vec3d> corners;
  auto push = [&](const Vec3d& p) {
    if (corners.empty() || (corners.back() - p).norm() > 1e-6) corners.push_back(p);
  };
  push(start.p);
  for (const Vec3d& p : gpath.points) push(p);
  push(goal.p);
  // Dense points so the profile sees the corners' curvature and slows down there.
  std::vector<Vec3d> dense;
  for (std::size_t i = 0; i + 1 < corners.size(); ++i) {
    const double len = (corners[i + 1] - corners[i]).norm();
    const int n = std::max(1, static_cast<int>(std::ceil(len / 0.2)));
    for (int k = 0; k < n; ++k) dense.push_back(corners[i] + (corners[i + 1] - corners[i]) * k / n);
  }
  dense.push_back(corners.back());
  if (dense.size() < 2) return false;
  const std::vector<double> cap(dense.size(), 0.9 * params.v_max_mps);
  const SpeedProfile prof =
      time_optimal_profile(dense, cap, a_brake, start.v.norm(), goal.v.norm());
  const double total = prof.duration_s();
  if (!(total > 0.0)) return false;
  const int n = std::max(2, static_cast<int>(std::ceil(total / kAstarSampleStep_s)));
  std::vector<Vec3d> path;
  for (int k = 0; k <= n; ++k) path.push_back(prof.position_at(total * k / n));
  result = optimize_transit(field, path, total / n, start, goal, params);
  return result.feasible && result.collision_free;
}

TransitPlan plan_transit(const map::DistanceField& field, const KinoState& start,
                         const KinoState& goal, const TrajParams& params) {
  TransitPlan tp;
  // An end inside the safety radius (or in unknown space) cannot be reached: say so at once.
  for (const Vec3d* end : {&start.p, &goal.p}) {
    const auto q = field.query(*end);
    if (!q || q->distance_m < params.safety_radius_m) {
      tp.search.found = false;
      tp.warning = "transit end " + fmt_vec(*end) +
                   (q ? " lies within the safety radius of a surface" : " lies in unknown space") +
                   "; no path searched, using a straight line";
      const KinoPath guide = straight_fallback(start, goal, params.v_max_mps);
      const std::vector<Vec3d> path = guide.sample(kAstarSampleStep_s);
      tp.result =
          optimize_transit(field, path, guide.duration() / (path.size() - 1), start, goal, params);
      return tp;
    }
  }
  tp.search = kinodynamic_search(field, start, goal, params);
  KinoPath guide = tp.search;
  if (!tp.search.found) {
    tp.warning = "kinodynamic A* found no path from " + fmt_vec(start.p) + " to " +
                 fmt_vec(goal.p) + " after " + std::to_string(tp.search.expansions) +
                 " expansions; using a straight line";
    guide = straight_fallback(start, goal, params.v_max_mps);
  }
  const std::vector<Vec3d> path = guide.sample(kAstarSampleStep_s);
  const double step = guide.duration() / std::max<std::size_t>(1, path.size() - 1);
  tp.result = optimize_transit(field, path, step, start, goal, params);
  tp.ok = tp.search.found && tp.result.feasible && tp.result.collision_free;
  if (!tp.ok) {
    TransitResult alt;
    if (grid_fallback(field, start, goal, params, alt)) {
      tp.result = std::move(alt);
      tp.ok = true;
      tp.used_grid_fallback = true;
      tp.warning.clear();
      return tp;
    }
  }
  if (tp.search.found && !tp.ok) {
    std::ostringstream os;
    os << "transit " << fmt_vec(start.p) << " → " << fmt_vec(goal.p) << ": ";
    if (!tp.result.collision_free)
      os << "clearance " << tp.result.min_clearance_m << " m < safety radius "
         << params.safety_radius_m << " m; ";
    if (!tp.result.feasible)
      os << "limits exceeded (|v| ≤ " << tp.result.max_speed_bound_mps << ", |a| ≤ "
         << tp.result.max_accel_bound_mps2 << ")";
    tp.warning = os.str();
  }
  return tp;
}

TrajSample evaluate(const DroneTrajectory& traj, double t) {
  TrajSample s;
  s.t_s = t;
  if (traj.pieces.empty()) return s;
  t = std::clamp(t, 0.0, traj.pieces.back().t1_s);
  auto it = std::upper_bound(traj.pieces.begin(), traj.pieces.end(), t,
                             [](double x, const Piece& p) { return x < p.t1_s; });
  if (it == traj.pieces.end()) --it;
  const Piece& pc = *it;
  const double tl = std::clamp(t - pc.t0_s, 0.0, pc.t1_s - pc.t0_s);
  s.sweep = pc.sweep;
  if (pc.sweep >= 0) {
    s.p = pc.start_m + tl * pc.velocity;
    s.v = pc.velocity;
    s.a = Vec3d::Zero();
  } else {
    s.p = bspline_eval(pc.control_points, pc.knot_s, tl, 0);
    s.v = bspline_eval(pc.control_points, pc.knot_s, tl, 1);
    s.a = bspline_eval(pc.control_points, pc.knot_s, tl, 2);
  }
  return s;
}

DroneTrajectory plan_drone(const map::DistanceField& field, const DroneTask& task,
                           const TrajParams& params) {
  check_params(params);
  check_task(task);
  DroneTrajectory traj;
  double t = 0.0;
  KinoState cur{task.depot_m, Vec3d::Zero()};
  auto add_transit = [&](const KinoState& goal, int next_sweep) {
    if ((goal.p - cur.p).norm() < 1e-6 && (goal.v - cur.v).norm() < 1e-6) return;
    TransitPlan tp = plan_transit(field, cur, goal, params);
    if (!tp.ok) {
      traj.ok = false;
      traj.warnings.push_back(tp.warning);
      traj.failed_transits.push_back(next_sweep);
    }
    Piece pc;
    pc.t0_s = t;
    pc.t1_s = t + tp.result.spline.duration();
    pc.control_points = std::move(tp.result.spline.control_points);
    pc.knot_s = tp.result.spline.dt;
    traj.pieces.push_back(std::move(pc));
    t = traj.pieces.back().t1_s;
    cur = goal;
  };
  for (std::size_t i = 0; i < task.sweeps.size(); ++i) {
    const Sweep& sw = task.sweeps[i];
    const Vec3d d = sw.exit_m - sw.entry_m;
    const double len = d.norm();
    if (len < 1e-6) {
      traj.warnings.push_back("sweep " + std::to_string(i) + " has zero length; skipped");
      continue;
    }
    double speed = params.v_max_mps;
    if (sw.speed_mps > 0.0)
      speed = std::min(sw.speed_mps, params.v_max_mps);
    else if (sw.standoff_m > 0.0)
      speed = sweep_speed_mps(sw.standoff_m, params.trigger, params.v_max_mps);
    if (speed < params.min_sweep_speed_mps) {
      traj.warnings.push_back("sweep " + std::to_string(i) + ": speed " + std::to_string(speed) +
                              " m/s raised to min_sweep_speed_mps");
      speed = params.min_sweep_speed_mps;
    }
    const Vec3d vel = d / len * speed;
    add_transit({sw.entry_m, vel}, static_cast<int>(i));
    Piece pc;
    pc.sweep = static_cast<int>(i);
    pc.t0_s = t;
    pc.t1_s = t + len / speed;
    pc.start_m = sw.entry_m;
    pc.velocity = vel;
    pc.normal = sw.normal.norm() > 0.0 ? Vec3d(sw.normal.normalized()) : Vec3d::UnitX();
    traj.pieces.push_back(pc);
    t = pc.t1_s;
    cur = {sw.exit_m, vel};
  }
  add_transit({task.end_m.value_or(task.depot_m), Vec3d::Zero()},
              static_cast<int>(task.sweeps.size()));

  traj.duration_s = t;
  const double step = 1.0 / params.sample_hz;
  const int n = static_cast<int>(std::floor(t / step + 1e-9));
  for (int k = 0; k <= n; ++k) traj.samples.push_back(evaluate(traj, k * step));
  if (t - n * step > 1e-9) traj.samples.push_back(evaluate(traj, t));
  for (std::size_t k = 1; k < traj.samples.size(); ++k)
    traj.length_m += (traj.samples[k].p - traj.samples[k - 1].p).norm();
  aim(traj, params);
  return traj;
}

std::vector<DroneTrajectory> plan_drones(const map::DistanceField& field,
                                         const std::vector<DroneTask>& tasks,
                                         const TrajParams& params) {
  std::vector<DroneTrajectory> out(tasks.size());
  tbb::parallel_for(std::size_t{0}, tasks.size(),
                    [&](std::size_t i) { out[i] = plan_drone(field, tasks[i], params); });
  return out;
}

}  // namespace sweepmap::traj
