#pragma once
/// \file
/// Kinodynamic A* (after Zhou et al., Fast-Planner; thesis §4.5). The state is position and
/// velocity; a node is expanded by constant-acceleration motion primitives with |a| ≤ a_max and
/// |v| ≤ v_max, cost = Σ(|a|² + ρ)·τ (control effort + time), heuristic = ρ × the minimum time
/// |Δp| / v_max. Every primitive is checked against the distance field with the safety radius
/// plus a margin (unknown space counts as occupied). From every expanded node an analytic shot —
/// the cubic that meets the goal's position *and velocity*, with the duration minimising
/// ρT + ∫|a|² among feasible ones — is tried; the first collision-free shot ends the search.
/// The goal velocity is how the search continues through waypoints: a sweep is entered and
/// left at its speed, never from a standstill.

#include <sweepmap/map/distance_field.hpp>
#include <sweepmap/traj/types.hpp>

#include <vector>

namespace sweepmap::traj {

struct KinoState {
  Vec3d p = Vec3d::Zero();
  Vec3d v = Vec3d::Zero();
};

/// A polynomial piece p(t) = p0 + v0·t + c2·t² + c3·t³ for t ∈ [0, duration].
struct KinoSegment {
  Vec3d p0 = Vec3d::Zero(), v0 = Vec3d::Zero(), c2 = Vec3d::Zero(), c3 = Vec3d::Zero();
  double duration = 0.0;
  Vec3d position(double t) const { return p0 + t * (v0 + t * (c2 + t * c3)); }
  Vec3d velocity(double t) const { return v0 + t * (2.0 * c2 + 3.0 * t * c3); }
  Vec3d acceleration(double t) const { return 2.0 * c2 + 6.0 * t * c3; }
};

struct KinoPath {
  bool found = false;
  int expansions = 0;
  std::vector<KinoSegment> segments;  ///< primitives, then the analytic shot

  double duration() const {
    double d = 0.0;
    for (const auto& s : segments) d += s.duration;
    return d;
  }
  /// Position at time t from the path's start (clamped to its ends).
  Vec3d position(double t) const;
  /// Positions every `step_s` seconds, first and last point included.
  std::vector<Vec3d> sample(double step_s) const;
};

/// Clearance threshold the planners apply at `p`: the safety radius plus `margin_m`, the margin
/// fading to zero within 2 m of the path's ends (which may sit exactly at the safety radius).
double required_clearance(const Vec3d& p, const Vec3d& start, const Vec3d& goal, double safety_m,
                          double margin_m);

/// Searches from `start` to `goal` (both position and velocity).
KinoPath kinodynamic_search(const map::DistanceField& field, const KinoState& start,
                            const KinoState& goal, const TrajParams& params);

}  // namespace sweepmap::traj
