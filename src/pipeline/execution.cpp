// Execution in the simulator and scoring, shared by every planner.
#include <sweepmap/core/progress.hpp>
#include <sweepmap/eval/prior_quality.hpp>
#include <sweepmap/map/tsdf.hpp>
#include <sweepmap/pipeline/execution.hpp>
#include <sweepmap/sim/camera.hpp>

#include <algorithm>
#include <cmath>
#include <limits>

namespace sweepmap {

sim::CameraIntrinsics camera_of(const PipelineParams& p) {
  sim::CameraIntrinsics k;
  k.width_px = p.width_px;
  k.height_px = p.height_px;
  k.hfov_deg = p.hfov_deg;
  k.vfov_deg = p.vfov_deg;
  return k;
}

traj::DroneTrajectory trajectory_of(const sim::Flight& flight) {
  traj::DroneTrajectory t;
  for (const auto& f : flight.samples) {
    traj::TrajSample s;
    s.t_s = f.t_s;
    s.p = f.p;
    s.v = f.v;
    s.a = f.a;
    s.yaw_deg = f.yaw_deg;
    s.gimbal_pitch_deg = f.gimbal_pitch_deg;
    s.gimbal_yaw_deg = f.gimbal_yaw_deg;
    t.samples.push_back(s);
  }
  for (std::size_t k = 1; k < t.samples.size(); ++k)
    t.length_m += (t.samples[k].p - t.samples[k - 1].p).norm();
  t.duration_s = t.samples.empty() ? 0.0 : t.samples.back().t_s - t.samples.front().t_s;
  return t;
}

namespace {
/// Audits dp.trajectory against the ground truth: clearance and limits, and collisions (steps
/// through the mesh, or samples within 5 cm of it).
void audit(DronePlan& dp, const sim::RayCaster& world, double safety_radius_m, double v_max_mps,
           double a_max_mps2) {
  eval::ValidationParams vp;
  vp.safety_radius_m = safety_radius_m;
  vp.v_max_mps = v_max_mps;
  vp.a_max_mps2 = a_max_mps2;
  dp.audit = eval::validate(dp.trajectory, world, vp);
  dp.collisions = dp.audit.crossings;
  for (const auto& s : dp.trajectory.samples) {
    if (world.closest_point(s.p.cast<float>(), 0.05f).distance_m <= 0.05f) ++dp.collisions;
  }
}
}  // namespace

void execute(DronePlan& dp, const sim::RayCaster& world, const PipelineParams& p) {
  dp.flight = {};
  dp.captures.clear();
  dp.audit = {};
  dp.collisions = 0;
  dp.nav = {};
  if (dp.trajectory.samples.empty()) return;
  if (p.nav_guard) {
    sim::NavGuardParams gp;
    gp.safety_radius_m = p.safety_radius_m;
    gp.margin_m = p.nav_margin_m;
    gp.range_m = p.nav_range_m;
    gp.a_max_mps2 = p.a_max_mps2;
    dp.nav = sim::guard_trajectory(dp.trajectory, world, gp);
  }
  sim::Flight reference;
  for (const auto& s : dp.trajectory.samples) {
    sim::FlightSample f;
    f.t_s = s.t_s;
    f.p = s.p;
    f.v = s.v;
    f.a = s.a;
    f.yaw_deg = s.yaw_deg;
    f.gimbal_pitch_deg = s.gimbal_pitch_deg;
    f.gimbal_yaw_deg = s.gimbal_yaw_deg;
    f.capture = true;  // the camera shoots at its fixed rate the whole flight
    reference.samples.push_back(f);
  }
  dp.flight = sim::follow(reference, p.follower_lag_s);
  dp.captures = sim::trigger_by_time(dp.flight, 1.0 / p.trigger_hz);
  audit(dp, world, p.safety_radius_m, p.v_max_mps, p.a_max_mps2);
}

std::vector<DronePlan> audit_recon(const recon::ReconPlan& recon, const sim::RayCaster& world,
                                   const PipelineParams& p) {
  std::vector<DronePlan> flights;
  for (const auto& d : recon.drones) {
    DronePlan dp;
    dp.id = d.id;
    dp.trajectory = trajectory_of(d.flight);
    flights.push_back(std::move(dp));
  }
  return audit_recon(std::move(flights), world, p);
}

std::vector<DronePlan> audit_recon(std::vector<DronePlan> flights, const sim::RayCaster& world,
                                   const PipelineParams& p) {
  std::vector<DronePlan> out;
  for (auto& dp : flights) {
    if (dp.trajectory.samples.empty()) continue;
    audit(dp, world, p.safety_radius_m, p.recon_speed_mps, p.recon_accel_mps2);
    out.push_back(std::move(dp));
  }
  return out;
}

void add_audits(MissionScores& scores, const std::vector<DronePlan>& drones,
                const std::vector<DronePlan>& recon) {
  double min_clearance = std::numeric_limits<double>::infinity();
  for (const auto* list : {&drones, &recon}) {
    for (const auto& dp : *list) {
      if (dp.trajectory.samples.empty()) continue;
      min_clearance = std::min(min_clearance, dp.audit.min_clearance_m);
      scores.safety_violations += dp.audit.clearance_violations;
      scores.collisions += dp.collisions;
    }
  }
  scores.min_clearance_m = std::isfinite(min_clearance) ? min_clearance : 0.0;
}

MissionScores score_photos(const scene::TriangleMesh& mesh, const sim::RayCaster& world,
                           const PipelineParams& p,
                           const std::vector<eval::TimedCaptures>& recon_photos,
                           const std::vector<eval::TimedCaptures>& all_photos, double end_s,
                           bool quiet) {
  MissionScores s;
  const sim::CameraIntrinsics camera = camera_of(p);
  const double range_m = p.gsd_m * camera.fx();
  const double density =
      p.sample_density_per_m2 > 0.0 ? p.sample_density_per_m2 : 4.0 / (p.voxel_m * p.voxel_m);
  const auto drawn = eval::sample_surface(mesh, {density, p.seed});
  eval::ObservabilityParams op;
  if (p.observable_open_sky) op.open_sky_range_m = range_m;
  const auto flags = eval::observability(world, drawn, op);
  // Scored together: the observable samples first, then those only the box-exit test counts.
  std::vector<eval::SurfaceSample> scored;
  for (const int want : {1, 2}) {
    for (std::size_t i = 0; i < drawn.size(); ++i)
      if (flags[i] == want) scored.push_back(drawn[i]);
  }
  s.samples = static_cast<std::size_t>(std::count(flags.begin(), flags.end(), std::uint8_t{1}));
  s.samples_no_open_sky = scored.size() - s.samples;
  eval::CoverageParams cp;
  cp.theta_t_deg = p.theta_t_deg;
  cp.range_m = range_m;
  cp.camera = camera;
  s.detail = eval::score_coverage(world, scored, all_photos, cp);
  s.coverage_box_exit = s.detail.fraction();
  s.detail.covered.resize(s.samples);
  s.detail.first_covered_s.resize(s.samples);
  s.detail.covered_count = static_cast<std::size_t>(
      std::count(s.detail.covered.begin(), s.detail.covered.end(), std::uint8_t{1}));
  scored.resize(s.samples);
  s.sample_points = std::move(scored);
  s.coverage = s.detail.fraction();
  s.coverage_recon =
      recon_photos.empty()
          ? 0.0
          : eval::score_coverage(world, s.sample_points, recon_photos, cp).fraction();
  for (int i = 0; i <= 40; ++i) {
    const double t = end_s * i / 40.0;
    s.coverage_over_time.emplace_back(t, s.detail.fraction_at(t));
  }

  // The thesis's Table III: a fine TSDF of the captured views, scored against the truth.
  if (p.fine_tsdf) {
    map::TsdfParams fp;
    fp.voxel_size_m = p.fine_voxel_m;
    fp.max_range_m = range_m;
    fp.best_view_range_m = 0.0;
    fp.no_hit_range_m = 0.0;
    map::TsdfMap fine(fp);
    std::size_t frames = 0;
    for (const auto& tc : all_photos) frames += tc.captures->size();
    Progress progress("fine reconstruction", frames, quiet);
    sim::RenderOptions ro;
    ro.max_range_m = static_cast<float>(range_m);
    sim::DepthFrame frame;
    for (const auto& tc : all_photos) {
      for (const auto& c : *tc.captures) {
        sim::render(world, camera, c.pose, frame, ro);
        fine.integrate(frame);
        progress.advance();
      }
    }
    progress.finish();
    const auto q = eval::prior_quality(fine, world, s.sample_points, p.fine_voxel_m);
    s.fine_coverage = q.surface_recall;
    s.fine_rmse_m = q.rmse_m;
  }
  return s;
}

}  // namespace sweepmap
