// Uniform cubic B-spline optimisation of a transit with Ceres, and time re-allocation.
#include <sweepmap/traj/optimizer.hpp>
#include <sweepmap/traj/speed_profile.hpp>

#include <ceres/ceres.h>

#include <algorithm>
#include <cmath>
#include <limits>

namespace sweepmap::traj {
namespace {

struct FidelityCost {
  Vec3d x;
  double w;
  template <typename T>
  bool operator()(const T* q0, const T* q1, const T* q2, T* r) const {
    for (int k = 0; k < 3; ++k) r[k] = w * ((q0[k] + 4.0 * q1[k] + q2[k]) / 6.0 - x[k]);
    return true;
  }
};

struct JerkCost {
  double w;  // includes 1/dt³ and the √dt of the integral
  template <typename T>
  bool operator()(const T* q0, const T* q1, const T* q2, const T* q3, T* r) const {
    for (int k = 0; k < 3; ++k) r[k] = w * (q3[k] - 3.0 * q2[k] + 3.0 * q1[k] - q0[k]);
    return true;
  }
};

/// w·(|V| − lim)₊ for a velocity control point V = (q1 − q0)/dt.
struct VelocityCost {
  double w, lim, inv_dt;
  template <typename T>
  bool operator()(const T* q0, const T* q1, T* r) const {
    T n2 = T(0.0);
    for (int k = 0; k < 3; ++k) {
      const T d = (q1[k] - q0[k]) * inv_dt;
      n2 += d * d;
    }
    r[0] = n2 > T(lim * lim) ? T(w) * (sqrt(n2) - T(lim)) : T(0.0);
    return true;
  }
};

/// w·(|A| − lim)₊ for an acceleration control point A = (q0 − 2q1 + q2)/dt².
struct AccelerationCost {
  double w, lim, inv_dt2;
  template <typename T>
  bool operator()(const T* q0, const T* q1, const T* q2, T* r) const {
    T n2 = T(0.0);
    for (int k = 0; k < 3; ++k) {
      const T d = (q0[k] - 2.0 * q1[k] + q2[k]) * inv_dt2;
      n2 += d * d;
    }
    r[0] = n2 > T(lim * lim) ? T(w) * (sqrt(n2) - T(lim)) : T(0.0);
    return true;
  }
};

/// w·(clearance − distance)₊ at the curve point of local parameter u of one span.
class CollisionCost : public ceres::SizedCostFunction<1, 3, 3, 3, 3> {
 public:
  CollisionCost(const map::DistanceField& field, double u, double w, const KinoState& start,
                const KinoState& goal, double safety, double margin)
      : field_(field),
        b_(bspline_basis(u)),
        w_(w),
        start_(start.p),
        goal_(goal.p),
        safety_(safety),
        margin_(margin) {}

  bool Evaluate(double const* const* q, double* r, double** jac) const override {
    Vec3d p = Vec3d::Zero();
    for (int m = 0; m < 4; ++m) p += b_[m] * Vec3d(q[m][0], q[m][1], q[m][2]);
    const double thr = required_clearance(p, start_, goal_, safety_, margin_);
    const auto s = field_.query(p);
    Vec3d g = Vec3d::Zero();
    if (!s) {
      r[0] = w_ * (thr + 1.0);  // unknown space: occupied, no direction to leave it
    } else if (s->distance_m >= thr) {
      r[0] = 0.0;
    } else {
      r[0] = w_ * (thr - s->distance_m);
      g = s->gradient;
    }
    if (jac) {
      for (int m = 0; m < 4; ++m)
        if (jac[m])
          for (int k = 0; k < 3; ++k) jac[m][k] = -w_ * b_[m] * g[k];
    }
    return true;
  }

 private:
  const map::DistanceField& field_;
  std::array<double, 4> b_;
  double w_;
  Vec3d start_, goal_;
  double safety_, margin_;
};

struct SolveSetup {
  double dt = 0.25;
  std::vector<Vec3d> refs;  // reference at t = k·dt, k = 0..K (empty: no fidelity term)
  double smooth_w = 1.0, collision_w = 20.0, feas_w = 20.0, fidelity_w = 0.0;
  double v_lim = 2.0, a_lim = 0.9;
};

void set_boundary(std::vector<Vec3d>& q, const KinoState& start, const KinoState& goal, double dt) {
  const auto s = bspline_boundary_points(start.p, start.v, Vec3d::Zero(), dt);
  const auto e = bspline_boundary_points(goal.p, goal.v, Vec3d::Zero(), dt);
  const std::size_t n = q.size();
  for (int i = 0; i < 3; ++i) {
    q[i] = s[i];
    q[n - 3 + i] = e[i];
  }
}

/// Control points for references x_0..x_K: Q_{k+1} ≈ x_k inside, boundary from the states.
std::vector<Vec3d> initial_points(const std::vector<Vec3d>& refs, const KinoState& start,
                                  const KinoState& goal, double dt) {
  const std::size_t K = refs.size() - 1;
  std::vector<Vec3d> q(K + 3);
  for (std::size_t k = 0; k <= K; ++k) q[k + 1] = refs[k];
  q[0] = refs[0];
  q[K + 2] = refs[K];
  set_boundary(q, start, goal, dt);
  return q;
}

void solve(const map::DistanceField& field, std::vector<Vec3d>& q, const KinoState& start,
           const KinoState& goal, const SolveSetup& su, const TrajParams& params) {
  const int n = static_cast<int>(q.size());
  const int first_free = 3, last_free = n - 4;
  if (last_free < first_free) return;
  std::vector<double> x(3 * n);
  for (int i = 0; i < n; ++i)
    for (int k = 0; k < 3; ++k) x[3 * i + k] = q[i][k];
  auto blk = [&](int i) { return x.data() + 3 * i; };
  auto touches_free = [&](int i0, int i1) { return i1 >= first_free && i0 <= last_free; };

  ceres::Problem problem;
  const double dt = su.dt;
  const double jerk_w = su.smooth_w * std::sqrt(dt) / (dt * dt * dt);
  for (int i = 0; i + 3 < n; ++i) {
    if (!touches_free(i, i + 3)) continue;
    problem.AddResidualBlock(
        new ceres::AutoDiffCostFunction<JerkCost, 3, 3, 3, 3, 3>(new JerkCost{jerk_w}), nullptr,
        blk(i), blk(i + 1), blk(i + 2), blk(i + 3));
    for (double u : {0.0, 0.5}) {
      problem.AddResidualBlock(
          new CollisionCost(field, u, su.collision_w, start, goal, params.safety_radius_m,
                            params.optimizer.clearance_margin_m),
          nullptr, blk(i), blk(i + 1), blk(i + 2), blk(i + 3));
    }
  }
  for (int i = 0; i + 1 < n; ++i) {
    if (!touches_free(i, i + 1)) continue;
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<VelocityCost, 1, 3, 3>(
                                 new VelocityCost{su.feas_w, su.v_lim, 1.0 / dt}),
                             nullptr, blk(i), blk(i + 1));
  }
  for (int i = 0; i + 2 < n; ++i) {
    if (!touches_free(i, i + 2)) continue;
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<AccelerationCost, 1, 3, 3, 3>(
                                 new AccelerationCost{su.feas_w, su.a_lim, 1.0 / (dt * dt)}),
                             nullptr, blk(i), blk(i + 1), blk(i + 2));
  }
  if (su.fidelity_w > 0.0) {
    for (std::size_t k = 0; k < su.refs.size(); ++k) {
      const int i = static_cast<int>(k);
      if (!touches_free(i, i + 2)) continue;
      problem.AddResidualBlock(new ceres::AutoDiffCostFunction<FidelityCost, 3, 3, 3, 3>(
                                   new FidelityCost{su.refs[k], su.fidelity_w}),
                               nullptr, blk(i), blk(i + 1), blk(i + 2));
    }
  }
  for (int i = 0; i < n; ++i)
    if ((i < first_free || i > last_free) && problem.HasParameterBlock(blk(i)))
      problem.SetParameterBlockConstant(blk(i));

  ceres::Solver::Options opt;
  opt.max_num_iterations = params.optimizer.max_iterations;
  opt.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
  if (ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::SUITE_SPARSE))
    opt.sparse_linear_algebra_library_type = ceres::SUITE_SPARSE;
  else if (ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::EIGEN_SPARSE))
    opt.sparse_linear_algebra_library_type = ceres::EIGEN_SPARSE;
  else
    opt.linear_solver_type = ceres::CGNR;
  opt.num_threads = 1;
  opt.logging_type = ceres::SILENT;
  opt.minimizer_progress_to_stdout = false;
  opt.function_tolerance = 1e-7;
  ceres::Solver::Summary summary;
  ceres::Solve(opt, &problem, &summary);
  for (int i = 0; i < n; ++i) q[i] = Vec3d(x[3 * i], x[3 * i + 1], x[3 * i + 2]);
}

/// Positions of `path` (step `step` s) at K+1 evenly spaced times over its duration.
std::vector<Vec3d> resample(const std::vector<Vec3d>& path, double step, int K) {
  const double total = step * (path.size() - 1);
  std::vector<Vec3d> out(K + 1);
  for (int k = 0; k <= K; ++k) {
    const double f = std::clamp(total * k / K / step, 0.0, double(path.size() - 1));
    const std::size_t i = std::min(static_cast<std::size_t>(f), path.size() - 2);
    out[k] = path[i] + (f - i) * (path[i + 1] - path[i]);
  }
  return out;
}

}  // namespace

double spline_min_clearance(const map::DistanceField& field, const UniformBspline& spline) {
  double m = std::numeric_limits<double>::infinity();
  const int n = std::max(1, 4 * spline.num_spans());
  for (int k = 0; k <= n; ++k) {
    const auto s = field.query(spline.position(spline.duration() * k / n));
    if (!s) return -std::numeric_limits<double>::infinity();
    m = std::min(m, s->distance_m);
  }
  return m;
}

TransitResult optimize_transit(const map::DistanceField& field, const std::vector<Vec3d>& path,
                               double path_step_s, const KinoState& start, const KinoState& goal,
                               const TrajParams& params) {
  const OptimizerParams& op = params.optimizer;
  const double vmax = params.v_max_mps, amax = params.a_max_mps2;

  // Pass 1: shape, on the A* timing.
  const double t0 = std::max(path_step_s * (path.size() - 1), 1e-3);
  int K = std::max(4, static_cast<int>(std::ceil(t0 / op.knot_s)));
  SolveSetup su;
  su.dt = t0 / K;
  su.smooth_w = op.smoothness_weight;
  su.collision_w = op.collision_weight;
  su.feas_w = op.feasibility_weight;
  su.v_lim = 0.98 * vmax;
  su.a_lim = 0.95 * amax;
  std::vector<Vec3d> q = initial_points(resample(path, path_step_s, K), start, goal, su.dt);
  solve(field, q, start, goal, su, params);
  UniformBspline shape{q, su.dt};

  // Re-time along the optimised shape with the time-optimal profile, then refit.
  std::vector<Vec3d> dense;
  const int nd = std::max(8, 8 * shape.num_spans());
  for (int k = 0; k <= nd; ++k) dense.push_back(shape.position(shape.duration() * k / nd));
  std::vector<double> cap(dense.size(), op.speed_fraction * vmax);
  cap.front() = std::max(cap.front(), start.v.norm());
  cap.back() = std::max(cap.back(), goal.v.norm());
  const SpeedProfile prof =
      time_optimal_profile(dense, cap, op.accel_fraction * amax, start.v.norm(), goal.v.norm());
  const double T = std::max(prof.duration_s(), 1e-3);
  K = std::max(4, static_cast<int>(std::ceil(T / op.knot_s)));
  su.dt = T / K;
  su.refs.resize(K + 1);
  for (int k = 0; k <= K; ++k) su.refs[k] = prof.position_at(T * k / K);
  su.fidelity_w = op.fidelity_weight;
  su.smooth_w = 0.1 * op.smoothness_weight;
  su.v_lim = 0.99 * vmax;
  su.a_lim = 0.97 * amax;
  q = initial_points(su.refs, start, goal, su.dt);

  TransitResult res;
  for (int round = 0;; ++round) {
    set_boundary(q, start, goal, su.dt);
    solve(field, q, start, goal, su, params);
    res.spline = UniformBspline{q, su.dt};
    res.max_speed_bound_mps = res.spline.max_velocity_bound();
    res.max_accel_bound_mps2 = res.spline.max_acceleration_bound();
    res.min_clearance_m = spline_min_clearance(field, res.spline);
    res.feasible =
        res.max_speed_bound_mps <= vmax * 1.0005 && res.max_accel_bound_mps2 <= amax * 1.0005;
    res.collision_free = res.min_clearance_m >= params.safety_radius_m;
    res.reallocations = round;
    if ((res.feasible && res.collision_free) || round >= op.max_reallocations) break;
    if (!res.collision_free) su.collision_w *= 4.0;
    if (!res.feasible) {
      // Stretch time by the worst ratio (speed scales with 1/T, acceleration with 1/T²) and
      // re-knot at the target span, keeping the geometry as reference.
      const double r =
          std::max(res.max_speed_bound_mps / vmax, std::sqrt(res.max_accel_bound_mps2 / amax));
      if (!std::isfinite(r)) break;
      // At most doubling per round, and never beyond 4× the longer of the re-timed and the A*
      // durations: a transit that still breaks the limits then is reported, not stretched
      // without end.
      const double old_T = res.spline.duration();
      const double new_T = std::min(old_T * std::clamp(r * 1.02, 1.0, 2.0), 4.0 * std::max(T, t0));
      if (new_T <= old_T * 1.0001) break;
      K = std::max(4, static_cast<int>(std::ceil(new_T / op.knot_s)));
      su.dt = new_T / K;
      su.refs.resize(K + 1);
      for (int k = 0; k <= K; ++k) su.refs[k] = res.spline.position(old_T * k / K);
      q = initial_points(su.refs, start, goal, su.dt);
    }
  }
  return res;
}

}  // namespace sweepmap::traj
