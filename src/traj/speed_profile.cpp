// Forward-backward time-optimal speed profile along a polyline.
#include <sweepmap/traj/speed_profile.hpp>

#include <algorithm>
#include <cmath>

namespace sweepmap::traj {

Vec3d SpeedProfile::position_at(double t) const {
  if (points.empty()) return Vec3d::Zero();
  if (t <= 0.0) return points.front();
  if (t >= duration_s()) return points.back();
  const auto it = std::upper_bound(t_s.begin(), t_s.end(), t);
  const std::size_t i = static_cast<std::size_t>(it - t_s.begin()) - 1;
  const double dt = t_s[i + 1] - t_s[i];
  if (dt <= 0.0) return points[i];
  // Constant acceleration on the piece: s(τ) = v_i τ + ½ a τ².
  const double tau = t - t_s[i];
  const double a = (v_mps[i + 1] - v_mps[i]) / dt;
  const double ds = s_m[i + 1] - s_m[i];
  const double frac =
      ds > 0.0 ? std::clamp((v_mps[i] * tau + 0.5 * a * tau * tau) / ds, 0.0, 1.0) : 0.0;
  return points[i] + frac * (points[i + 1] - points[i]);
}

SpeedProfile time_optimal_profile(const std::vector<Vec3d>& points,
                                  const std::vector<double>& v_cap, double a_max, double v_start,
                                  double v_end) {
  SpeedProfile p;
  std::vector<double> cap;
  for (std::size_t i = 0; i < points.size(); ++i) {
    const bool last = i + 1 == points.size();
    if (!p.points.empty() && (points[i] - p.points.back()).norm() < 1e-4) {
      if (last) p.points.back() = points[i];  // keep the true end point
      cap.back() = std::min(cap.back(), v_cap[i]);
      continue;
    }
    p.points.push_back(points[i]);
    cap.push_back(v_cap[i]);
  }
  const std::size_t n = p.points.size();
  p.s_m.assign(n, 0.0);
  p.v_mps.assign(n, 0.0);
  p.t_s.assign(n, 0.0);
  if (n < 2) return p;
  for (std::size_t i = 1; i < n; ++i)
    p.s_m[i] = p.s_m[i - 1] + (p.points[i] - p.points[i - 1]).norm();
  // Curvature of the circle through each interior point and its neighbours.
  std::vector<double> kappa(n, 0.0);
  for (std::size_t i = 1; i + 1 < n; ++i) {
    const Vec3d a = p.points[i] - p.points[i - 1], b = p.points[i + 1] - p.points[i];
    const double den = a.norm() * b.norm() * (a + b).norm();
    kappa[i] = den > 0.0 ? 2.0 * a.cross(b).norm() / den : 0.0;
  }
  std::vector<double> v(n);
  for (std::size_t i = 0; i < n; ++i) {
    v[i] = cap[i];
    if (kappa[i] > 1e-9) v[i] = std::min(v[i], std::sqrt(a_max / kappa[i]));
  }
  v.front() = std::min(v.front(), std::max(0.0, v_start));
  v.back() = std::min(v.back(), std::max(0.0, v_end));
  auto tangential = [&](std::size_t i, double speed) {
    const double lat = speed * speed * kappa[i];
    return std::sqrt(std::max(0.0, a_max * a_max - lat * lat));
  };
  for (std::size_t i = 0; i + 1 < n; ++i) {
    const double ds = p.s_m[i + 1] - p.s_m[i];
    v[i + 1] = std::min(v[i + 1], std::sqrt(v[i] * v[i] + 2.0 * tangential(i, v[i]) * ds));
  }
  for (std::size_t i = n - 1; i > 0; --i) {
    const double ds = p.s_m[i] - p.s_m[i - 1];
    v[i - 1] = std::min(v[i - 1], std::sqrt(v[i] * v[i] + 2.0 * tangential(i, v[i]) * ds));
  }
  p.v_mps = v;
  for (std::size_t i = 1; i < n; ++i) {
    const double ds = p.s_m[i] - p.s_m[i - 1], vs = v[i] + v[i - 1];
    p.t_s[i] = p.t_s[i - 1] + (vs > 1e-9 ? 2.0 * ds / vs : std::sqrt(4.0 * ds / a_max));
  }
  return p;
}

}  // namespace sweepmap::traj
