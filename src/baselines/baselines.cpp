// The grid baselines (recon alone, nadir + four oblique grids), the dispatch and the shared
// assembly of a baseline's result.
#include <sweepmap/baselines/baselines.hpp>
#include <sweepmap/core/error.hpp>

#include "common.hpp"

#include <algorithm>
#include <cmath>

namespace sweepmap::baselines {
namespace detail {

void check_input(const PlanningInput& in) {
  if (!in.recon || !in.esdf) {
    throw InputError("baseline planning needs the recon and its prior map (PlanningInput)");
  }
  if (in.params.voxel_m <= 0.0 || in.params.safety_radius_m <= 0.0) {
    throw InputError("baseline planning needs resolved parameters (resolve_params)");
  }
}

double range_m(const PipelineParams& p) {
  return p.gsd_m * camera_of(p).fx();
}

double transit_z_m(const PlanningInput& in) {
  return in.recon->plan.altitude_m;
}

sim::LegLimits flight_limits(const PipelineParams& p) {
  sim::LegLimits l;
  l.v_max_mps = p.v_max_mps;
  l.a_max_mps2 = p.a_max_mps2;
  return l;
}

void finish(BaselineResult& r, const PlanningInput& in, const std::vector<sim::Flight>& flights,
            Clock::time_point t0) {
  r.recon_time_s = in.recon->plan.recon_time_s;
  r.drones.clear();
  r.longest_drone_s = 0.0;
  r.prior_violations = 0;
  const double safe_z = in.area.top_z_m + in.params.safety_radius_m;
  for (std::size_t d = 0; d < flights.size(); ++d) {
    DronePlan dp;
    dp.id = static_cast<int>(d);
    if (!flights[d].samples.empty()) dp.trajectory = trajectory_of(flights[d]);
    r.longest_drone_s = std::max(r.longest_drone_s, dp.trajectory.duration_s);
    for (const auto& s : flights[d].samples) {
      if (s.p.z() >= safe_z) continue;  // above the stated highest point: nothing to hit
      const auto q = in.esdf->query(s.p);
      if (!q || q->distance_m < in.params.safety_radius_m - 1e-3) ++r.prior_violations;
    }
    r.drones.push_back(std::move(dp));
  }
  r.mission_time_s = r.recon_time_s + r.longest_drone_s;
  if (r.prior_violations > 0) {
    r.warnings.push_back(std::to_string(r.prior_violations) +
                         " flight samples closer than the safety radius to the prior");
  }
  r.plan_seconds = since(t0);
}

}  // namespace detail

using namespace detail;

const std::vector<std::string>& method_names() {
  static const std::vector<std::string> names{"recon", "oblique", "orbit", "nbv"};
  return names;
}

BaselineResult plan_recon_only(const PlanningInput& in) {
  const auto t0 = Clock::now();
  check_input(in);
  BaselineResult r;
  r.method = "recon";
  r.flown_params = in.params;
  r.counts["lanes"] = static_cast<double>(in.recon->plan.lanes.size());
  finish(r, in, std::vector<sim::Flight>(in.params.drones), t0);
  return r;
}

BaselineResult plan_oblique(const PlanningInput& in, const BaselineParams& bp) {
  const auto t0 = Clock::now();
  check_input(in);
  const PipelineParams& p = in.params;
  BaselineResult r;
  r.method = "oblique";
  const double speed = bp.grid_speed_mps > 0.0 ? bp.grid_speed_mps : p.recon_speed_mps;
  const double accel = bp.grid_accel_mps2 > 0.0 ? bp.grid_accel_mps2 : p.recon_accel_mps2;
  r.flown_params = p;
  r.flown_params.v_max_mps = std::max(p.v_max_mps, speed);
  r.flown_params.a_max_mps2 = std::max(p.a_max_mps2, accel);
  const double pitch = std::clamp(bp.oblique_pitch_deg, -89.0, -5.0);
  const double range = range_m(p);
  const double margin = std::max(5.0, p.safety_radius_m);
  const recon::Area& area = in.area;

  // Altitude from the GSD (slant range along the optical axis), above the top + the margin.
  const double z = std::max(
      area.ground_z_m + bp.oblique_range_fraction * range * std::sin(deg2rad(std::abs(pitch))),
      area.top_z_m + margin);
  const double h = z - area.ground_z_m;
  const double offset = h / std::tan(deg2rad(std::abs(pitch)));  // to the axis's ground point
  const double overlap = bp.side_overlap > 0.0 ? bp.side_overlap : p.recon_side_overlap;
  const Vec3d depot = in.recon->plan.depot;

  struct Direction {
    const char* name;
    double yaw_deg;
  };
  const Direction dirs[4] = {{"N", 90.0}, {"E", 0.0}, {"S", -90.0}, {"W", 180.0}};
  std::vector<std::vector<Vec3d>> shares(p.drones);  // per drone, per grid: waypoints
  std::vector<std::vector<std::pair<int, std::size_t>>> grid_of(p.drones);  // (grid, first pt)
  int lanes = 0;
  for (int g = 0; g < 4; ++g) {
    const double yaw = deg2rad(dirs[g].yaw_deg);
    const Vec2d d(std::round(std::cos(yaw)), std::round(std::sin(yaw)));
    // The grid planner at the oblique altitude, as survey apps fly their oblique passes: the
    // nadir route's lanes (spacing from the camera's footprint and the side overlap) and its
    // min-max split, shifted so the optical axis sweeps the area.
    recon::ReconParams rp;
    rp.gsd_m = p.gsd_m;
    rp.camera = camera_of(p);
    rp.altitude_m = z;
    rp.safety_margin_m = margin;
    rp.side_overlap = overlap;
    rp.front_overlap = bp.front_overlap;
    rp.speed_mps = speed;
    rp.accel_mps2 = accel;
    recon::Area shifted = area;
    shifted.min_xy -= d * offset;
    shifted.max_xy -= d * offset;
    shifted.depot_xy = depot.head<2>();
    const recon::ReconPlan grid = recon::plan_recon(shifted, p.drones, rp);
    lanes += static_cast<int>(grid.lanes.size());
    for (int k = 0; k < p.drones; ++k) {
      const auto& w = grid.drones[k].waypoints;
      if (w.size() < 3) continue;
      grid_of[k].push_back({g, shares[k].size()});
      for (std::size_t i = 1; i + 1 < w.size(); ++i) shares[k].push_back(w[i].p_m);
    }
  }

  sim::LegLimits lim;
  lim.v_max_mps = speed;
  lim.a_max_mps2 = accel;
  std::vector<sim::Flight> flights(p.drones);
  for (int k = 0; k < p.drones; ++k) {
    if (grid_of[k].empty()) continue;
    FlightBuilder fb(depot, lim);
    Aim aim;
    for (std::size_t j = 0; j < grid_of[k].size(); ++j) {
      const std::size_t b = grid_of[k][j].second;
      const std::size_t e = j + 1 < grid_of[k].size() ? grid_of[k][j + 1].second : shares[k].size();
      aim = Aim::fixed(dirs[grid_of[k][j].first].yaw_deg, pitch);
      fb.legs(std::vector<Vec3d>(shares[k].begin() + b, shares[k].begin() + e), aim);
    }
    fb.legs({depot}, aim);
    flights[k] = fb.flight();
  }
  r.counts["oblique_altitude_m"] = z;
  r.counts["oblique_lanes"] = lanes;
  r.counts["nadir_lanes"] = static_cast<double>(in.recon->plan.lanes.size());
  finish(r, in, flights, t0);
  return r;
}

BaselineResult plan_baseline(const std::string& method, const PlanningInput& in,
                             const BaselineParams& bp) {
  if (method == "recon") return plan_recon_only(in);
  if (method == "oblique") return plan_oblique(in, bp);
  if (method == "orbit") return plan_orbit(in, bp);
  if (method == "nbv") return plan_nbv(in, bp);
  throw InputError("--methods: unknown method '" + method +
                   "' (use ours, recon, oblique, orbit or nbv)");
}

}  // namespace sweepmap::baselines
