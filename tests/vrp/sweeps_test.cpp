#include <sweepmap/core/error.hpp>
#include <sweepmap/vrp/sweeps.hpp>

#include <gtest/gtest.h>

#include <random>

namespace sweepmap::vrp {
namespace {

double straight(const Vec3d& p, const Vec3d& q) {
  return (q - p).norm();
}

// Recomputes a drone's cost from the directed sweeps and the callback.
double drone_cost(const std::vector<Sweep>& sweeps, const Vec3d& depot,
                  const std::vector<DirectedSweep>& order, const TransitCost& transit) {
  if (order.empty()) return 0.0;
  double c = 0.0;
  Vec3d at = depot;
  for (const auto& d : order) {
    const Sweep& s = sweeps[d.sweep];
    const Vec3d in = d.reversed ? s.b : s.a, out = d.reversed ? s.a : s.b;
    c += transit(at, in) + s.length;
    at = out;
  }
  return c + transit(at, depot);
}

TEST(VrpSweeps, ChoosesDirections) {
  // Two sweeps on the x axis; the second is defined "backwards" and must be flown reversed.
  const std::vector<Sweep> sweeps{{Vec3d(10, 0, 0), Vec3d(20, 0, 0), 10.0},
                                  {Vec3d(40, 0, 0), Vec3d(30, 0, 0), 10.0}};
  SweepRoutingOptions o;
  o.solver.time_limit_s = 0;
  o.solver.max_iterations = 20;
  const auto r = route_sweeps(sweeps, Vec3d::Zero(), 1, straight, o);
  ASSERT_EQ(r.drones.size(), 1u);
  ASSERT_EQ(r.drones[0].size(), 2u);
  EXPECT_NEAR(r.makespan, 80.0, 1e-9);
  // Either way round the loop is optimal; the sweeps must be flown consistently with it.
  EXPECT_NEAR(drone_cost(sweeps, Vec3d::Zero(), r.drones[0], straight), 80.0, 1e-9);
  if (r.drones[0][0].sweep == 0) {
    EXPECT_FALSE(r.drones[0][0].reversed);
    EXPECT_TRUE(r.drones[0][1].reversed);
  }
}

TEST(VrpSweeps, HeuristicMatchesExactAndCostsAreConsistent) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> U(-50.0, 50.0);
  int calls = 0;
  // An asymmetric transit (climbing costs more than descending) exercises the general case.
  const TransitCost transit = [&calls](const Vec3d& p, const Vec3d& q) {
    ++calls;
    return (q - p).norm() + 0.5 * std::max(0.0, q.z() - p.z());
  };
  for (int trial = 0; trial < 10; ++trial) {
    std::vector<Sweep> sweeps(4 + trial % 6);
    for (auto& s : sweeps) {
      s.a = Vec3d(U(rng), U(rng), 10 + 0.2 * U(rng));
      s.b = s.a + Vec3d(0.3 * U(rng), 0.3 * U(rng), 0.1 * U(rng));
      s.length = (s.b - s.a).norm();
    }
    const int drones = 1 + trial % 3;
    SweepRoutingOptions o;
    o.symmetric_transit = false;
    o.solver.time_limit_s = 0;
    o.solver.max_iterations = 300;
    o.solver.seed = trial;
    calls = 0;
    const auto h = route_sweeps(sweeps, Vec3d::Zero(), drones, transit, o);
    const int P = 1 + 2 * static_cast<int>(sweeps.size());
    EXPECT_EQ(calls, P * (P - 1));
    o.solver.strategy = Strategy::Exact;
    const auto e = route_sweeps(sweeps, Vec3d::Zero(), drones, transit, o);
    EXPECT_NEAR(h.makespan, e.makespan, 1e-7) << "trial " << trial;
    EXPECT_GE(e.makespan, h.lower_bound - 1e-9) << "trial " << trial;  // the bound is valid
    int seen = 0;
    for (std::size_t k = 0; k < h.drones.size(); ++k) {
      EXPECT_NEAR(drone_cost(sweeps, Vec3d::Zero(), h.drones[k], transit), h.drone_costs[k], 1e-7);
      seen += static_cast<int>(h.drones[k].size());
    }
    EXPECT_EQ(seen, static_cast<int>(sweeps.size()));
  }
}

TEST(VrpSweeps, DroneThatDoesNotHelpStaysHome) {
  // All sweeps lie beyond one another on a ray from the depot: a single drone flying out and
  // back is as fast as any split, so only one drone flies.
  std::vector<Sweep> sweeps;
  for (int i = 0; i < 4; ++i)
    sweeps.push_back({Vec3d(100 + 10 * i, 0, 5), Vec3d(105 + 10 * i, 0, 5), 5.0});
  SweepRoutingOptions o;
  o.solver.time_limit_s = 0;
  o.solver.max_iterations = 50;
  const auto r = route_sweeps(sweeps, Vec3d(0, 0, 5), 4, straight, o);
  EXPECT_EQ(r.drones_used, 1);
  EXPECT_EQ(r.drones.size(), 4u);
  EXPECT_NEAR(r.makespan, 2 * 135.0, 1e-9);
}

TEST(VrpSweeps, RejectsBadTransit) {
  const std::vector<Sweep> sweeps{{Vec3d(1, 0, 0), Vec3d(2, 0, 0), 1.0}};
  EXPECT_THROW(
      sweep_problem(sweeps, Vec3d::Zero(), 1, [](const Vec3d&, const Vec3d&) { return -1.0; }),
      InputError);
  EXPECT_THROW(route_sweeps(sweeps, Vec3d::Zero(), 0, straight), InputError);
}

TEST(VrpSweeps, TransitOverheadFollowsTheDynamics) {
  const TransitDynamics dyn{2.0, 1.0};
  // Rest to rest over a long line: one ramp up and one down, v / a beyond d / v.
  EXPECT_NEAR(transit_overhead_s({50, 0, 0}, Vec3d::Zero(), Vec3d::Zero(), dyn), 2.0, 1e-9);
  // Flying on at cruise speed costs nothing extra.
  EXPECT_NEAR(transit_overhead_s({10, 0, 0}, {2, 0, 0}, {2, 0, 0}, dyn), 0.0, 1e-9);
  // Short rest-to-rest hop: a triangle profile, 2·sqrt(d / a) in all.
  EXPECT_NEAR(transit_overhead_s({1, 0, 0}, Vec3d::Zero(), Vec3d::Zero(), dyn), 2.0 - 0.5, 1e-9);
  // Leaving at 1 m/s the wrong way: brake (1 s), cover the 0.5 m lost, then as from rest.
  const double back = transit_overhead_s({50, 0, 0}, {-1, 0, 0}, Vec3d::Zero(), dyn);
  EXPECT_NEAR(back, 1.0 + 0.5 / 2.0 + 2.0, 1e-9);
  // A sideways exit velocity costs half its cancelling time.
  EXPECT_NEAR(transit_overhead_s({50, 0, 0}, {0, 1, 0}, Vec3d::Zero(), dyn), 2.0 + 0.5, 1e-9);
  // Off without limits.
  EXPECT_EQ(transit_overhead_s({50, 0, 0}, Vec3d::Zero(), Vec3d::Zero(), {}), 0.0);
}

TEST(VrpSweeps, DynamicsCostsAreWhatTheSolverMinimises) {
  // A lawn-mower of short passes at 1.5 m/s plus scattered ones: every route's cost is its
  // transits, the sweeps and the velocity changes between them (transit_overhead_s), so turning
  // back costs more than flying on and the depot legs start and end at rest.
  std::vector<Sweep> sweeps;
  for (int i = 0; i < 6; ++i)
    sweeps.push_back({Vec3d(0, 3.0 * i, 5), Vec3d(12, 3.0 * i, 5), 8.0, 1.5});
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-30, 30);
  for (int i = 0; i < 6; ++i) {
    const Vec3d a(u(rng), u(rng), 5), b = a + Vec3d(4, 2, 0);
    sweeps.push_back({a, b, std::sqrt(20.0) / 1.5, 1.5});
  }
  const TransitDynamics dyn{2.0, 0.9};
  auto time = [](const Vec3d& p, const Vec3d& q) { return (q - p).norm() / 2.0; };
  SweepRoutingOptions o;
  o.solver.time_limit_s = 0;
  o.solver.max_iterations = 300;
  o.dynamics = dyn;
  const auto r = route_sweeps(sweeps, Vec3d(0, -10, 0), 2, time, o);
  double longest = 0.0;
  for (const auto& order : r.drones) {
    if (order.empty()) continue;
    double c = 0.0;
    Vec3d at(0, -10, 0), v = Vec3d::Zero();
    for (const auto& d : order) {
      const Sweep& s = sweeps[d.sweep];
      const Vec3d in = d.reversed ? s.b : s.a, out = d.reversed ? s.a : s.b;
      const Vec3d vel = (out - in).normalized() * s.speed_mps;
      c += time(at, in) + transit_overhead_s(in - at, v, vel, dyn) + s.length;
      at = out;
      v = vel;
    }
    c += time(at, Vec3d(0, -10, 0)) +
         transit_overhead_s(Vec3d(0, -10, 0) - at, v, Vec3d::Zero(), dyn);
    longest = std::max(longest, c);
  }
  EXPECT_NEAR(r.makespan, longest, 1e-6);
  o.dynamics = {};
  const auto flat = route_sweeps(sweeps, Vec3d(0, -10, 0), 2, time, o);
  EXPECT_GT(r.makespan, flat.makespan + 12 * 0.5);  // a turn or a ramp at every sweep at least
}

}  // namespace
}  // namespace sweepmap::vrp
