#pragma once
/// \file
/// Time-optimal speed along a fixed geometric path (a polyline), used both to re-time the
/// optimised splines and as the lower bound of the efficiency figure. Limits: a speed cap per
/// point, and a total acceleration |a| ≤ a_max split between the tangential part dv/dt and the
/// normal part v²·κ (friction circle; κ from the circle through neighbouring points). Forward
/// and backward passes give the fastest admissible profile; on a straight piece it is the
/// classic trapezoidal (bang-bang) profile.

#include <sweepmap/core/types.hpp>

#include <vector>

namespace sweepmap::traj {

struct SpeedProfile {
  std::vector<Vec3d> points;  ///< the path, near-duplicate points removed
  std::vector<double> s_m;    ///< arc length at each point
  std::vector<double> v_mps;  ///< speed at each point
  std::vector<double> t_s;    ///< time at each point
  double duration_s() const { return t_s.empty() ? 0.0 : t_s.back(); }
  /// Position at time t by arc-length interpolation under constant acceleration per piece.
  Vec3d position_at(double t) const;
};

/// Fastest profile along `points` with speed ≤ v_cap[i] at point i, |a| ≤ a_max, starting at
/// speed v_start and ending at v_end (both clamped to their caps).
SpeedProfile time_optimal_profile(const std::vector<Vec3d>& points,
                                  const std::vector<double>& v_cap, double a_max, double v_start,
                                  double v_end);

}  // namespace sweepmap::traj
