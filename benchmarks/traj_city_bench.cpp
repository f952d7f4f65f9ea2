// Trajectory stage on the bundled box city: hand-made facade sweeps (two passes per facade at
// a 5 m stand-off), split between two drones, planned on the exact box distance field and
// audited against the city's triangle mesh. Counters: planning seconds per km of trajectory,
// efficiency (duration ÷ time-optimal bound; target ≤ 1.15), clearance and limit violations
// (target 0).
//
//   build-traj/bin/traj_city_bench
#include <sweepmap/eval/trajectory_audit.hpp>
#include <sweepmap/scene/procedural.hpp>
#include <sweepmap/sim/raycaster.hpp>
#include <sweepmap/traj/analytic_field.hpp>
#include <sweepmap/traj/planner.hpp>

#include <benchmark/benchmark.h>

#include <chrono>
#include <cstdio>
#include <ctime>
#include <random>
#include <stdexcept>

namespace {

using namespace sweepmap;

struct Building {
  Vec3d lo, hi;
};

/// The boxes of scene::make_box_city, and each lot's building (footprint × its highest box).
std::vector<Aabb> city_boxes(const scene::CityParams& p, std::vector<Building>& buildings) {
  std::vector<Aabb> boxes = scene::box_city_boxes(p);
  const double pitch = p.lot_m + p.street_m;
  const double w = p.cols * pitch - p.street_m, h = p.rows * pitch - p.street_m;
  const Vec3d origin(-0.5 * w, -0.5 * h, 0.0);
  for (int r = 0; r < p.rows; ++r) {
    for (int c = 0; c < p.cols; ++c) {
      const Vec3d lo = origin + Vec3d(c * pitch, r * pitch, 0.0);
      double top = 0.0;
      for (const Aabb& b : boxes) {
        if (b.min.x() >= lo.x() - 1e-9 && b.max.x() <= lo.x() + p.lot_m + 1e-9 &&
            b.min.y() >= lo.y() - 1e-9 && b.max.y() <= lo.y() + p.lot_m + 1e-9) {
          top = std::max(top, b.max.z());
        }
      }
      buildings.push_back({lo, lo + Vec3d(p.lot_m, p.lot_m, top)});
    }
  }
  return boxes;
}

struct City {
  scene::TriangleMesh mesh;
  traj::BoxField field;
  std::vector<traj::DroneTask> tasks;
  std::unique_ptr<sim::RayCaster> caster;
  traj::TrajParams params;
  int dropped_sweeps = 0;
};

/// `passes` passes per facade (evenly over the height), counter-clockwise round each building,
/// buildings in serpentine order, split into `drones` consecutive runs.
City make_city(int size, int passes, int drones) {
  City city;
  scene::CityParams cp;
  cp.rows = cp.cols = size;
  city.mesh = scene::make_box_city(cp);
  std::vector<Building> buildings;
  city.field.boxes = city_boxes(cp, buildings);
  city.field.ground_z_m = 0.0;
  city.caster = std::make_unique<sim::RayCaster>(city.mesh);
  for (const Vec3f& v : city.mesh.vertices) {
    const double d = city.field.query(v.cast<double>())->distance_m;
    if (std::abs(d) > 1e-3) throw std::runtime_error("box field does not match make_box_city");
  }
  city.params.safety_radius_m = 1.5;
  const double standoff = 5.0, inset = 1.0;
  const double v_s = traj::sweep_speed_mps(standoff, traj::TriggerParams{}, city.params.v_max_mps);
  std::vector<int> order;
  for (int r = 0; r < cp.rows; ++r)
    for (int c = 0; c < cp.cols; ++c) order.push_back(r * cp.cols + (r % 2 ? cp.cols - 1 - c : c));
  const Vec3d depot = buildings.front().lo + Vec3d(-8.0, -8.0, 3.0 - buildings.front().lo.z());
  city.tasks.resize(drones);
  for (auto& t : city.tasks) t.depot_m = depot;
  for (std::size_t k = 0; k < order.size(); ++k) {
    const Building& b = buildings[order[k]];
    auto& task = city.tasks[k * drones / order.size()];
    for (int pass = 1; pass <= passes; ++pass) {
      const double z = pass * b.hi.z() / (passes + 1);
      const double x0 = b.lo.x() + inset, x1 = b.hi.x() - inset;
      const double y0 = b.lo.y() + inset, y1 = b.hi.y() - inset;
      const std::vector<traj::Sweep> round = {
          {{x0, b.lo.y() - standoff, z}, {x1, b.lo.y() - standoff, z}, -Vec3d::UnitY(), v_s},
          {{b.hi.x() + standoff, y0, z}, {b.hi.x() + standoff, y1, z}, Vec3d::UnitX(), v_s},
          {{x1, b.hi.y() + standoff, z}, {x0, b.hi.y() + standoff, z}, Vec3d::UnitY(), v_s},
          {{b.lo.x() - standoff, y1, z}, {b.lo.x() - standoff, y0, z}, -Vec3d::UnitX(), v_s}};
      for (const traj::Sweep& s : round) {
        // Keep a sweep only where its line is free, as the sweep stage would.
        bool free = true;
        for (int i = 0; i <= 20 && free; ++i) {
          const Vec3d p = s.entry_m + (s.exit_m - s.entry_m) * (i / 20.0);
          free = city.field.query(p)->distance_m >= city.params.safety_radius_m + 0.5;
        }
        if (free)
          task.sweeps.push_back(s);
        else
          ++city.dropped_sweeps;
      }
    }
  }
  return city;
}

void BM_TrajCity(benchmark::State& state) {
  const City city = make_city(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)),
                              static_cast<int>(state.range(2)));
  std::vector<traj::DroneTrajectory> trajs;
  double seconds = 0.0, cpu_seconds = 0.0;
  for (auto _ : state) {
    trajs.clear();
    const auto t0 = std::chrono::steady_clock::now();
    const std::clock_t c0 = std::clock();
    for (const auto& task : city.tasks)
      trajs.push_back(traj::plan_drone(city.field, task, city.params));
    cpu_seconds = double(std::clock() - c0) / CLOCKS_PER_SEC;
    seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    benchmark::DoNotOptimize(trajs.data());
  }
  double km = 0.0, worst_eff = 0.0, eff_sum = 0.0, worst_transit_eff = 0.0, min_clear = 1e9,
         mission_s = 0.0;
  int clearance = 0, crossings = 0, limits = 0, failed = 0, sweeps = 0;
  for (std::size_t i = 0; i < trajs.size(); ++i) {
    const eval::Validation v =
        eval::validate(trajs[i], *city.caster, eval::validation_params(city.params));
    km += trajs[i].length_m / 1000.0;
    worst_eff = std::max(worst_eff, v.efficiency);
    eff_sum += v.efficiency;
    worst_transit_eff = std::max(worst_transit_eff, v.transit_efficiency);
    min_clear = std::min(min_clear, v.min_clearance_m);
    mission_s = std::max(mission_s, trajs[i].duration_s);
    clearance += v.clearance_violations;
    crossings += v.crossings;
    limits += v.speed_violations + v.accel_violations;
    failed += trajs[i].ok ? 0 : 1;
    sweeps += static_cast<int>(city.tasks[i].sweeps.size());
    for (const auto& w : trajs[i].warnings) std::fprintf(stderr, "drone %zu: %s\n", i, w.c_str());
    std::fprintf(stderr,
                 "drone %zu: %zu sweeps, %.0f m, %.1f s, bound %.1f s, efficiency %.3f "
                 "(transits %.3f), min clearance %.2f m, max |v| %.3f, max |a| %.3f\n",
                 i, city.tasks[i].sweeps.size(), trajs[i].length_m, trajs[i].duration_s,
                 v.time_bound_s, v.efficiency, v.transit_efficiency, v.min_clearance_m,
                 v.max_speed_mps, v.max_accel_mps2);
  }
  state.counters["km"] = km;
  state.counters["plan_s_per_km"] = seconds / std::max(km, 1e-9);
  state.counters["plan_cpu_s_per_km"] = cpu_seconds / std::max(km, 1e-9);
  state.counters["efficiency_max"] = worst_eff;
  state.counters["transit_efficiency_max"] = worst_transit_eff;
  state.counters["efficiency_mean"] = eff_sum / std::max<std::size_t>(1, trajs.size());
  state.counters["min_clearance_m"] = min_clear;
  state.counters["clearance_violations"] = clearance + crossings;
  state.counters["limit_violations"] = limits;
  state.counters["failed_drones"] = failed;
  state.counters["sweeps"] = sweeps;
  state.counters["dropped_sweeps"] = city.dropped_sweeps;
  state.counters["mission_s"] = mission_s;
}
// Args: city rows = cols, passes per facade, drones. The first is the bundled default city.
BENCHMARK(BM_TrajCity)->Args({3, 2, 2})->Args({4, 4, 3})->Unit(benchmark::kSecond)->Iterations(1);

}  // namespace

BENCHMARK_MAIN();
