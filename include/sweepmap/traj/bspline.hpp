#pragma once
/// \file
/// Uniform cubic B-spline in 3-D: control points Q_0..Q_{N−1} (N ≥ 4), knot span `dt`, defined on
/// t ∈ [0, (N−3)·dt]. Its derivatives are B-splines too: velocity control points
/// V_i = (Q_{i+1} − Q_i)/dt, acceleration control points A_i = (V_{i+1} − V_i)/dt. By the
/// convex-hull property |v(t)| ≤ max|V_i| and |a(t)| ≤ max|A_i| over the span, which is how limits
/// are checked.

#include <sweepmap/core/types.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

namespace sweepmap::traj {

/// Basis weights of the four control points of a span at local parameter u ∈ [0, 1].
inline std::array<double, 4> bspline_basis(double u) {
  const double u2 = u * u, u3 = u2 * u, w = 1.0 - u;
  return {w * w * w / 6.0, (3.0 * u3 - 6.0 * u2 + 4.0) / 6.0,
          (-3.0 * u3 + 3.0 * u2 + 3.0 * u + 1.0) / 6.0, u3 / 6.0};
}
/// d/du of the basis weights.
inline std::array<double, 4> bspline_basis_d1(double u) {
  const double w = 1.0 - u;
  return {-0.5 * w * w, 1.5 * u * u - 2.0 * u, -1.5 * u * u + u + 0.5, 0.5 * u * u};
}
/// d²/du² of the basis weights.
inline std::array<double, 4> bspline_basis_d2(double u) {
  return {1.0 - u, 3.0 * u - 2.0, -3.0 * u + 1.0, u};
}

/// The three control points that give a cubic uniform B-spline position p, velocity v and
/// acceleration a at the start of its first span (or, in the same order, at the end of its last).
inline std::array<Vec3d, 3> bspline_boundary_points(const Vec3d& p, const Vec3d& v, const Vec3d& a,
                                                    double dt) {
  const Vec3d q1 = p - a * (dt * dt / 6.0);
  return {q1 - (v * dt - a * (0.5 * dt * dt)), q1, q1 + (v * dt + a * (0.5 * dt * dt))};
}

/// Value (deriv 0), velocity (1) or acceleration (2) at time t of the uniform cubic B-spline
/// with control points q and knot span dt, t clamped to its domain. Needs q.size() ≥ 4.
inline Vec3d bspline_eval(const std::vector<Vec3d>& q, double dt, double t, int deriv = 0) {
  const int spans = static_cast<int>(q.size()) - 3;
  const double s = std::clamp(t / dt, 0.0, static_cast<double>(spans));
  const int j = std::min(static_cast<int>(s), spans - 1);
  const double u = s - j;
  const auto b = deriv == 0   ? bspline_basis(u)
                 : deriv == 1 ? bspline_basis_d1(u)
                              : bspline_basis_d2(u);
  Vec3d r = Vec3d::Zero();
  for (int m = 0; m < 4; ++m) r += b[m] * q[j + m];
  return deriv == 0 ? r : deriv == 1 ? Vec3d(r / dt) : Vec3d(r / (dt * dt));
}

struct UniformBspline {
  std::vector<Vec3d> control_points;
  double dt = 0.1;  ///< knot span, seconds

  int num_spans() const { return std::max(0, static_cast<int>(control_points.size()) - 3); }
  double duration() const { return num_spans() * dt; }

  Vec3d position(double t) const { return bspline_eval(control_points, dt, t, 0); }
  Vec3d velocity(double t) const { return bspline_eval(control_points, dt, t, 1); }
  Vec3d acceleration(double t) const { return bspline_eval(control_points, dt, t, 2); }
  /// Largest |V_i|: bounds the speed everywhere on the spline.
  double max_velocity_bound() const {
    double m = 0.0;
    for (std::size_t i = 0; i + 1 < control_points.size(); ++i)
      m = std::max(m, (control_points[i + 1] - control_points[i]).norm() / dt);
    return m;
  }
  /// Largest |A_i|: bounds the acceleration everywhere on the spline.
  double max_acceleration_bound() const {
    double m = 0.0;
    for (std::size_t i = 0; i + 2 < control_points.size(); ++i) {
      const Vec3d d2 = control_points[i + 2] - 2.0 * control_points[i + 1] + control_points[i];
      m = std::max(m, d2.norm() / (dt * dt));
    }
    return m;
  }
};

}  // namespace sweepmap::traj
