#include <sweepmap/recon/run.hpp>

#include <chrono>
#include <cmath>
#include <limits>

namespace sweepmap::recon {
namespace {
double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}
}  // namespace

void mark_flown_free(map::TsdfMap& map, const sim::Flight& flight, double radius_m) {
  if (radius_m <= 0.0 || flight.samples.empty()) return;
  auto& layer = map.layer();
  const double v = map.voxel_size();
  const float trunc = static_cast<float>(map.params().truncation_m());
  const int r = static_cast<int>(std::ceil(radius_m / v));
  // Points along the path at most a voxel apart.
  std::vector<Vec3d> path;
  for (std::size_t i = 0; i < flight.samples.size(); ++i) {
    const Vec3d p = flight.samples[i].p;
    if (!path.empty()) {
      const Vec3d a = path.back();
      const int n = static_cast<int>(std::floor((p - a).norm() / v));
      for (int k = 1; k < n; ++k) path.push_back(a + (p - a) * (static_cast<double>(k) / n));
    }
    path.push_back(p);
  }
  for (const Vec3d& p : path) {
    const Vec3i c = layer.voxel_index(p);
    for (int dz = -r; dz <= r; ++dz) {
      for (int dy = -r; dy <= r; ++dy) {
        for (int dx = -r; dx <= r; ++dx) {
          const Vec3i g = c + Vec3i(dx, dy, dz);
          if ((layer.voxel_center(g) - p).norm() > radius_m) continue;
          auto& block = layer.allocate_block(map::block_of_voxel(g));
          auto& voxel = block.at(map::local_linear(g));
          if (voxel.observed()) continue;
          voxel.distance_m = trunc;
          voxel.weight = 1.f;
        }
      }
    }
  }
}

void mark_box_free(map::TsdfMap& map, const Vec3d& min, const Vec3d& max) {
  auto& layer = map.layer();
  const float trunc = static_cast<float>(map.params().truncation_m());
  const Vec3i lo = layer.voxel_index(min), hi = layer.voxel_index(max);
  for (int z = lo.z(); z <= hi.z(); ++z) {
    for (int y = lo.y(); y <= hi.y(); ++y) {
      for (int x = lo.x(); x <= hi.x(); ++x) {
        const Vec3i g(x, y, z);
        auto& voxel = layer.allocate_block(map::block_of_voxel(g)).at(map::local_linear(g));
        if (voxel.observed()) continue;
        voxel.distance_m = trunc;
        voxel.weight = 1.f;
      }
    }
  }
}

std::size_t mark_free_above_surfaces(map::TsdfMap& map, const Vec2d& min_xy, const Vec2d& max_xy,
                                     double floor_z_m, double ceiling_z_m, bool rays_from_above) {
  const bool lowest_free_rule = rays_from_above;
  if (!(ceiling_z_m > floor_z_m)) return 0;
  auto& layer = map.layer();
  const double v = map.voxel_size();
  const float trunc = static_cast<float>(map.params().truncation_m());
  const Vec3i lo = layer.voxel_index(Vec3d(min_xy.x(), min_xy.y(), floor_z_m));
  const Vec3i hi = layer.voxel_index(Vec3d(max_xy.x(), max_xy.y(), ceiling_z_m));
  std::size_t marked = 0;
  for (int y = lo.y(); y <= hi.y(); ++y) {
    for (int x = lo.x(); x <= hi.x(); ++x) {
      // The highest surface voxel of the column: observed, on or just behind the surface.
      int top = std::numeric_limits<int>::min();
      for (int z = hi.z(); z >= lo.z(); --z) {
        const map::TsdfVoxel* voxel = layer.find_voxel(Vec3i(x, y, z));
        if (voxel && voxel->observed() && voxel->distance_m < static_cast<float>(v)) {
          top = z;
          break;
        }
      }
      int from = top + 2;
      if (top == std::numeric_limits<int>::min()) {
        // No surface seen in the column (beyond the scene's edge, or where the photos saw only
        // air): above the lowest free voxel seen in it, nothing stands either — when every ray
        // came from above the scene's top. Rays of a lower grid may have seen free air from the
        // side, under a surface no camera saw (past a cliff's edge): then only the air above the
        // highest voxel seen, between the cameras, is free.
        from = std::numeric_limits<int>::min();
        for (int k = 0; k <= hi.z() - lo.z(); ++k) {
          const int z = lowest_free_rule ? lo.z() + k : hi.z() - k;
          const map::TsdfVoxel* voxel = layer.find_voxel(Vec3i(x, y, z));
          if (voxel && voxel->observed()) {
            from = z + 1;
            break;
          }
        }
        if (from == std::numeric_limits<int>::min()) continue;
      }
      for (int z = from; z <= hi.z(); ++z) {
        const Vec3i g(x, y, z);
        auto& voxel = layer.allocate_block(map::block_of_voxel(g)).at(map::local_linear(g));
        if (voxel.observed()) continue;
        voxel.distance_m = trunc;
        voxel.weight = 1.f;
        ++marked;
      }
    }
  }
  return marked;
}

ReconRun run_recon(const sim::RayCaster& world, const Area& area, int drones,
                   const ReconRunParams& params, Progress* progress) {
  ReconRun run{plan_recon(area, drones, params.grid), map::TsdfMap(params.tsdf), {}, 0, 0, 0, 0};
  run.map.params().best_view_range_m = run.plan.range_m;
  if (params.carve_no_hit_to_ground) run.map.params().no_hit_floor_z_m = area.ground_z_m;
  if (params.follower_lag_s > 0.0) {
    // A lagging controller: photos are taken where the drone really is.
    const double spacing = run.plan.trigger_spacing_m;
    for (auto& d : run.plan.drones) {
      d.flight = sim::follow(d.flight, params.follower_lag_s);
      d.captures = sim::trigger_by_distance(d.flight, spacing);
    }
  }
  sim::RenderOptions render_options;
  render_options.max_range_m = static_cast<float>(params.tsdf.max_range_m);
  sim::DepthFrame frame;
  std::uint64_t frame_id = 0;
  // Held surfaces (ReconRunParams::hold_every_frames): what the map holds as surface or inside
  // before a batch of frames is put back after it.
  map::SurfaceHold hold(run.map, params.hold_every_frames);
  auto integrate = [&](const std::vector<sim::Capture>& captures, Progress* prog) {
    for (const auto& capture : captures) {
      auto t0 = std::chrono::steady_clock::now();
      sim::render(world, params.grid.camera, capture.pose, frame, render_options);
      run.render_s += seconds_since(t0);
      t0 = std::chrono::steady_clock::now();
      const sim::DepthFrame depth =
          prior_depth(frame, params.depth, params.sparse, params.seed * 1000003ull + frame_id++);
      run.depth_s += seconds_since(t0);
      t0 = std::chrono::steady_clock::now();
      hold.integrate(depth);
      run.integrate_s += seconds_since(t0);
      ++run.frames;
      if (prog) prog->advance();
    }
  };
  // What the flights themselves tell: the air they flew through, and above the seen tops.
  auto mark_known_free = [&](const std::vector<const sim::Flight*>& flights, bool from_above) {
    for (const sim::Flight* f : flights) mark_flown_free(run.map, *f, params.flown_free_radius_m);
    if (params.free_above_surfaces) {
      const Vec2d margin(10.0, 10.0);
      mark_free_above_surfaces(run.map, area.min_xy - margin, area.max_xy + margin,
                               area.ground_z_m - 1.0, run.plan.altitude_m, from_above);
    }
  };
  std::vector<const sim::Flight*> flights;
  for (const auto& drone : run.plan.drones) {
    integrate(drone.captures, progress);
    flights.push_back(&drone.flight);
  }
  hold.finish();
  mark_known_free(flights, true);
  if (params.free_above_top && run.plan.altitude_m > area.top_z_m + 1.0) {
    const Vec3d margin(10.0, 10.0, 0.0);
    mark_box_free(run.map, Vec3d(area.min_xy.x(), area.min_xy.y(), area.top_z_m + 1.0) - margin,
                  Vec3d(area.max_xy.x(), area.max_xy.y(), run.plan.altitude_m + 10.0) + margin);
  }

  // Descent layers, each planned on the map as the layers above left it.
  const DescentParams& dp = params.descent;
  const double lowest = area.ground_z_m + 0.8 * run.plan.range_m;
  const double step = dp.step_m > 0.0 ? dp.step_m : 0.6 * params.tsdf.max_range_m;
  const sim::LegLimits lim{params.grid.speed_mps, params.grid.accel_mps2, params.grid.yaw_rate_dps,
                           params.grid.sample_hz};
  // A leg list flown (with the follower's lag), and a flight appended to a drone's recon after
  // its earlier flights (times shifted; the joint sample is not repeated).
  const auto fly = [&](const std::vector<sim::Waypoint>& wps) {
    sim::Flight f = sim::fly_straight_legs(wps, lim);
    return params.follower_lag_s > 0.0 ? sim::follow(f, params.follower_lag_s) : f;
  };
  const auto append = [&](DroneRecon& dr, const sim::Flight& f,
                          const std::vector<sim::Capture>& captures,
                          const std::vector<sim::Waypoint>& waypoints) {
    const double t0 = dr.flight.duration_s();
    for (auto c : captures) {
      c.t_s += t0;
      dr.captures.push_back(c);
    }
    const bool skip_first = !dr.flight.samples.empty();
    for (std::size_t i = skip_first ? 1 : 0; i < f.samples.size(); ++i) {
      sim::FlightSample smp = f.samples[i];
      smp.t_s += t0;
      dr.flight.samples.push_back(smp);
    }
    dr.waypoints.insert(dr.waypoints.end(), waypoints.begin(), waypoints.end());
    dr.length_m = dr.flight.length_m();
    dr.time_s = dr.flight.duration_s();
    run.plan.recon_time_s = std::max(run.plan.recon_time_s, dr.time_s);
  };
  double altitude = run.plan.altitude_m;
  for (int k = 0; k < dp.max_layers; ++k) {
    const double next = std::max(altitude - step, lowest);
    if (next > altitude - 1.0) break;
    altitude = next;
    // Each drone goes on from where its last share ended (above it, at the first grid's
    // altitude) and after the time it has flown; all return to the depot after the last layer.
    DescentFleet fleet;
    fleet.return_to_depot = false;
    fleet.busy_s.assign(drones, 0.0);
    fleet.position_m.assign(drones, run.plan.depot);
    for (int d = 0; d < drones && d < static_cast<int>(run.plan.drones.size()); ++d) {
      const sim::Flight& f = run.plan.drones[d].flight;
      fleet.busy_s[d] = f.duration_s();
      if (!f.samples.empty()) fleet.position_m[d] = f.samples.back().p;
    }
    DescentLayer layer = plan_descent_layer(run.map, area, run.plan, next, params.tsdf.max_range_m,
                                            drones, params.grid, dp, fleet);
    if (layer.stretches.empty()) break;  // nothing clear here: nothing lower is reachable
    std::vector<sim::Flight> layer_flights(drones);
    std::vector<std::vector<sim::Capture>> layer_captures(drones);
    std::size_t count = 0;
    for (int d = 0; d < drones; ++d) {
      if (layer.waypoints[d].empty()) continue;
      layer_flights[d] = fly(layer.waypoints[d]);
      layer_captures[d] = sim::trigger_by_distance(layer_flights[d], layer.trigger_spacing_m);
      count += layer_captures[d].size();
    }
    {
      Progress layer_progress("recon descent to " + std::to_string(static_cast<int>(next)) + " m",
                              count, !progress || progress->quiet());
      for (int d = 0; d < drones; ++d) integrate(layer_captures[d], &layer_progress);
      hold.finish();
    }
    flights.clear();
    for (int d = 0; d < drones; ++d) {
      if (layer_flights[d].samples.empty()) continue;
      append(run.plan.drones[d], layer_flights[d], layer_captures[d], layer.waypoints[d]);
      flights.push_back(&layer_flights[d]);
    }
    mark_known_free(flights, false);
    run.descent.push_back(std::move(layer));
  }
  // Home: from above the last stretch straight to the depot (the way every share used to end).
  for (auto& dr : run.plan.drones) {
    if (dr.flight.samples.empty()) continue;
    const Vec3d last = dr.flight.samples.back().p;
    if ((last - run.plan.depot).norm() < 1e-6) continue;
    const std::vector<sim::Waypoint> home{{last, false}, {run.plan.depot, false}};
    append(dr, fly(home), {}, {home.back()});
  }
  return run;
}

}  // namespace sweepmap::recon
