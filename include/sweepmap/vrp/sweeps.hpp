#pragma once
/// \file
/// Sweep-aware routing (thesis 4.14, improved): every sweep is a straight pass between two
/// entrances and may be flown either way; the cost of flying sweep j after sweep i is the
/// transit from i's exit to j's entry plus j's own length. The solver chooses the order, the
/// drone and the direction of every sweep, minimising the longest flight; a drone whose share
/// would not shorten that flight stays home.
///
/// Transit costs come from a callback, so the planner decides how drones move between sweeps
/// (straight line when free, a shortest path in the ESDF otherwise). Costs are in whatever unit
/// the callback and the sweep lengths share (metres or seconds).

#include <sweepmap/core/types.hpp>
#include <sweepmap/vrp/solver.hpp>

#include <functional>
#include <vector>

namespace sweepmap::vrp {

/// A sweep: fly the segment between two entrances, a -> b or b -> a.
struct Sweep {
  Vec3d a = Vec3d::Zero();  ///< one entrance, metres
  Vec3d b = Vec3d::Zero();  ///< the other entrance, metres
  double length = 0.0;      ///< cost of flying the sweep itself (e.g. |b - a| or its time)
  double speed_mps = 0.0;   ///< speed through both entrances, along a -> b (0: at rest there)
};

/// The drones' limits, for costs in seconds: a transit then also pays for changing velocity —
/// from the last sweep's exit velocity to the straight line's direction at cruise speed and on
/// to the next sweep's entry velocity (a U-turn costs more than flying on). Off when zero.
struct TransitDynamics {
  double v_max_mps = 0.0;
  double a_max_mps2 = 0.0;
  bool enabled() const { return v_max_mps > 0.0 && a_max_mps2 > 0.0; }
};

/// Seconds a transit of `delta` (exit → entry, metres) takes beyond |delta| / v_max, leaving at
/// velocity `v_exit` and arriving at `v_entry` (m/s): a bang-coast-bang profile along the line
/// plus the time to cancel the velocities across it. An estimate for routing, ≥ 0.
double transit_overhead_s(const Vec3d& delta, const Vec3d& v_exit, const Vec3d& v_entry,
                          const TransitDynamics& dynamics);

/// Cost of moving from one point to another outside a sweep. Called from one thread.
using TransitCost = std::function<double(const Vec3d& from, const Vec3d& to)>;

/// A sweep in a drone's order, with its direction.
struct DirectedSweep {
  int sweep = 0;          ///< index into the input sweeps
  bool reversed = false;  ///< false: flown a -> b; true: flown b -> a
};

struct SweepRoutingOptions {
  SolverOptions solver;           ///< strategy, time limit, seed, ...
  bool symmetric_transit = true;  ///< transit(p, q) == transit(q, p): half the callback calls
  TransitDynamics dynamics;       ///< adds transit_overhead_s to every move (costs in seconds)
};

struct SweepRouting {
  std::vector<std::vector<DirectedSweep>> drones;  ///< per drone, in flying order (may be empty)
  std::vector<double> drone_costs;                 ///< depot -> sweeps -> depot, per drone
  double makespan = 0.0;                           ///< the longest drone cost
  double lower_bound = 0.0;
  double gap = 0.0;
  int drones_used = 0;  ///< drones with at least one sweep
  Solution solution;    ///< the underlying matrix solution (node 0 = depot, 1 + 2i / 2 + 2i =
                        ///< sweep i forward / reversed)
};

/// The matrix problem behind route_sweeps: node 0 is the depot, node 1 + 2i sweep i flown
/// a -> b and node 2 + 2i the same sweep flown b -> a (twins). An empty `transit` means
/// straight-line distance.
Problem sweep_problem(const std::vector<Sweep>& sweeps, const Vec3d& depot, int drones,
                      const TransitCost& transit, bool symmetric_transit = true,
                      const TransitDynamics& dynamics = {});

/// Shares the sweeps among `drones` drones from `depot`, minimising the longest flight.
SweepRouting route_sweeps(const std::vector<Sweep>& sweeps, const Vec3d& depot, int drones,
                          const TransitCost& transit, const SweepRoutingOptions& options = {});

}  // namespace sweepmap::vrp
