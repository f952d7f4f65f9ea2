// plan.json reading and re-scoring.
#include <sweepmap/core/error.hpp>
#include <sweepmap/pipeline/mission.hpp>
#include <sweepmap/pipeline/plan_file.hpp>

#include <nlohmann/json.hpp>

#include "audit_json.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

namespace sweepmap {
namespace {

using Json = nlohmann::json;

struct Reader {
  std::string file;
  [[noreturn]] void fail(const std::string& field, const std::string& what) const {
    throw InputError("plan file '" + file + "': " + field + ": " + what);
  }
  double number(const Json& j, const std::string& field) const {
    if (!j.is_number()) fail(field, "expected a number");
    const double v = j.get<double>();
    if (!std::isfinite(v)) fail(field, "not a finite number");
    return v;
  }
  double number_or(const Json& obj, const char* key, double fallback,
                   const std::string& field) const {
    return obj.contains(key) ? number(obj[key], field + "." + key) : fallback;
  }
  Vec3d vec3(const Json& j, const std::string& field) const {
    if (!j.is_array() || j.size() != 3) fail(field, "expected [x, y, z]");
    return {number(j[0], field + "[0]"), number(j[1], field + "[1]"), number(j[2], field + "[2]")};
  }
  const Json& array(const Json& obj, const char* key, const std::string& field) const {
    if (!obj.contains(key) || !obj[key].is_array()) fail(field + key, "expected an array");
    return obj[key];
  }
};

sim::Capture read_capture(const Reader& rd, const Json& c, const std::string& f,
                          const Vec3d& origin) {
  if (!c.is_object()) rd.fail(f, "expected an object {\"t\", \"p\", \"yaw_deg\", \"pitch_deg\"}");
  sim::Capture cap;
  cap.t_s = rd.number_or(c, "t", 0.0, f);
  if (!c.contains("p")) rd.fail(f + ".p", "missing: the camera position [x, y, z]");
  cap.pose.position_m = rd.vec3(c["p"], f + ".p") - origin;
  cap.pose.body_yaw_deg = rd.number_or(c, "yaw_deg", 0.0, f);
  cap.pose.gimbal_yaw_deg = 0.0;
  cap.pose.gimbal_pitch_deg = rd.number_or(c, "pitch_deg", -90.0, f);
  if (cap.pose.gimbal_pitch_deg < -90.0 - 1e-9 || cap.pose.gimbal_pitch_deg > 90.0 + 1e-9)
    rd.fail(f + ".pitch_deg", "must be within [-90, 90] degrees");
  return cap;
}

}  // namespace

namespace {

/// Trajectory samples (`drones[].samples`, `recon_flights[].samples`): mesh-local positions,
/// velocities differenced where missing, accelerations always.
traj::DroneTrajectory read_samples(const Reader& rd, const Json& samples, const std::string& field,
                                   const Vec3d& origin) {
  traj::DroneTrajectory t;
  for (std::size_t i = 0; i < samples.size(); ++i) {
    const std::string fs = field + "[" + std::to_string(i) + "]";
    const Json& sj = samples[i];
    if (!sj.is_object()) rd.fail(fs, "expected an object {\"t\", \"p\", ...}");
    traj::TrajSample s;
    if (!sj.contains("t")) rd.fail(fs + ".t", "missing: the time in seconds");
    s.t_s = rd.number(sj["t"], fs + ".t");
    if (!sj.contains("p")) rd.fail(fs + ".p", "missing: the position [x, y, z]");
    s.p = rd.vec3(sj["p"], fs + ".p") - origin;
    if (sj.contains("v")) s.v = rd.vec3(sj["v"], fs + ".v");
    s.yaw_deg = rd.number_or(sj, "yaw_deg", 0.0, fs);
    s.gimbal_pitch_deg = rd.number_or(sj, "gimbal_pitch_deg", -90.0, fs);  // nadir
    s.gimbal_yaw_deg = rd.number_or(sj, "gimbal_yaw_deg", 0.0, fs);
    s.sweep = static_cast<int>(rd.number_or(sj, "sweep", -1.0, fs));  // −1: transit / unknown
    if (!t.samples.empty() && s.t_s <= t.samples.back().t_s) {
      rd.fail(fs + ".t", "times must increase from sample to sample");
    }
    t.samples.push_back(s);
  }
  auto& smp = t.samples;
  // Velocity where the file gave none, acceleration always: finite differences.
  for (std::size_t i = 0; i < smp.size(); ++i) {
    const std::size_t a = i == 0 ? 0 : i - 1, b = std::min(i + 1, smp.size() - 1);
    if (a == b) continue;
    const double dt = smp[b].t_s - smp[a].t_s;
    if (!samples[i].contains("v")) smp[i].v = (smp[b].p - smp[a].p) / dt;
  }
  for (std::size_t i = 0; i < smp.size(); ++i) {
    const std::size_t a = i == 0 ? 0 : i - 1, b = std::min(i + 1, smp.size() - 1);
    if (a == b) continue;
    smp[i].a = (smp[b].v - smp[a].v) / (smp[b].t_s - smp[a].t_s);
  }
  for (std::size_t i = 1; i < smp.size(); ++i) t.length_m += (smp[i].p - smp[i - 1].p).norm();
  t.duration_s = smp.empty() ? 0.0 : smp.back().t_s - smp.front().t_s;
  return t;
}

}  // namespace

PlanFile read_plan_file(const std::filesystem::path& path, const Vec3d& origin) {
  const Reader rd{path.string()};
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError("cannot open plan file '" + path.string() + "'");
  std::stringstream ss;
  ss << in.rdbuf();
  Json j;
  try {
    j = Json::parse(ss.str());
  } catch (const Json::parse_error& e) {
    throw InputError("plan file '" + path.string() + "' is not valid JSON (" + e.what() + ")");
  }
  if (!j.is_object()) rd.fail("(top level)", "expected an object with \"drones\"");
  PlanFile plan;
  if (j.contains("params")) {
    if (!j["params"].is_object()) rd.fail("params", "expected an object");
    plan.params = parse_params_json(j["params"].dump(), path.string() + " (params)");
  }
  plan.recon_time_s = rd.number_or(j, "recon_time_s", 0.0, "");
  if (plan.recon_time_s < 0.0) rd.fail("recon_time_s", "must be 0 or more");
  if (j.contains("recon_captures")) {
    const Json& rc = rd.array(j, "recon_captures", "");
    for (std::size_t i = 0; i < rc.size(); ++i) {
      plan.recon_captures.push_back(
          read_capture(rd, rc[i], "recon_captures[" + std::to_string(i) + "]", origin));
    }
  }
  const Json& drones = rd.array(j, "drones", "");
  for (std::size_t d = 0; d < drones.size(); ++d) {
    const std::string f = "drones[" + std::to_string(d) + "]";
    const Json& dj = drones[d];
    if (!dj.is_object()) rd.fail(f, "expected an object with \"samples\"");
    DronePlan dp;
    dp.id =
        dj.contains("id") ? static_cast<int>(rd.number(dj["id"], f + ".id")) : static_cast<int>(d);
    dp.trajectory = read_samples(rd, rd.array(dj, "samples", f + "."), f + ".samples", origin);
    const bool listed = dj.contains("captures");
    if (listed) {
      const Json& cj = rd.array(dj, "captures", f + ".");
      for (std::size_t i = 0; i < cj.size(); ++i) {
        dp.captures.push_back(
            read_capture(rd, cj[i], f + ".captures[" + std::to_string(i) + "]", origin));
      }
    }
    plan.has_captures.push_back(listed);
    plan.drones.push_back(std::move(dp));
  }
  if (j.contains("recon_flights")) {
    const Json& rf = rd.array(j, "recon_flights", "");
    for (std::size_t d = 0; d < rf.size(); ++d) {
      const std::string f = "recon_flights[" + std::to_string(d) + "]";
      if (!rf[d].is_object()) rd.fail(f, "expected an object with \"samples\"");
      DronePlan dp;
      dp.id = rf[d].contains("drone") ? static_cast<int>(rd.number(rf[d]["drone"], f + ".drone"))
                                      : static_cast<int>(d);
      dp.trajectory = read_samples(rd, rd.array(rf[d], "samples", f + "."), f + ".samples", origin);
      plan.recon_flights.push_back(std::move(dp));
    }
  }
  return plan;
}

Evaluation evaluate_plan(const scene::TriangleMesh& mesh, PlanFile plan, bool quiet) {
  Evaluation ev;
  const sim::RayCaster world(mesh);
  PipelineParams& p = plan.params;
  if (p.voxel_m <= 0.0) {
    const Vec3d size = mesh.bounds().size();
    p = resolve_params(p, std::max(size.x(), size.y()));
  } else if (p.safety_radius_m <= 0.0) {
    p.safety_radius_m = std::max(1.5, 4.0 * p.voxel_m);
  }
  for (std::size_t d = 0; d < plan.drones.size(); ++d) {
    DronePlan dp = std::move(plan.drones[d]);
    std::vector<sim::Capture> listed = std::move(dp.captures);
    execute(dp, world, p);
    if (plan.has_captures[d]) dp.captures = std::move(listed);
    ev.longest_drone_s = std::max(ev.longest_drone_s, dp.trajectory.duration_s);
    ev.drones.push_back(std::move(dp));
  }
  ev.mission_time_s = plan.recon_time_s + ev.longest_drone_s;
  std::vector<eval::TimedCaptures> recon_photos, all_photos;
  if (!plan.recon_captures.empty()) {
    recon_photos.push_back({&plan.recon_captures, 0.0});
    all_photos.push_back({&plan.recon_captures, 0.0});
  }
  for (const auto& d : ev.drones) all_photos.push_back({&d.captures, plan.recon_time_s});
  ev.scores = score_photos(mesh, world, p, recon_photos, all_photos, ev.mission_time_s, quiet);
  ev.recon = audit_recon(std::move(plan.recon_flights), world, p);
  add_audits(ev.scores, ev.drones, ev.recon);
  return ev;
}

std::string evaluation_json(const Evaluation& ev, const std::string& scene,
                            const std::string& plan) {
  const auto& s = ev.scores;
  nlohmann::json j;
  j["scene"] = scene;
  j["plan"] = plan;
  j["coverage"] = s.coverage;
  j["coverage_recon"] = s.coverage_recon;
  j["fine_coverage_0p1"] = s.fine_coverage;
  j["rmse_m"] = s.fine_rmse_m;
  j["mission_time_s"] = ev.mission_time_s;
  j["longest_drone_s"] = ev.longest_drone_s;
  j["min_clearance_m"] = s.min_clearance_m;
  j["safety_violations"] = s.safety_violations;
  j["collisions"] = s.collisions;
  j["samples"] = s.samples;
  j["samples_no_open_sky"] = s.samples_no_open_sky;
  j["coverage_box_exit"] = s.coverage_box_exit;
  j["per_drone"] = nlohmann::json::array();
  for (const auto& d : ev.drones) {
    j["per_drone"].push_back({{"id", d.id},
                              {"length_m", d.trajectory.length_m},
                              {"time_s", d.trajectory.duration_s},
                              {"photos", d.captures.size()},
                              {"min_clearance_m", d.audit.min_clearance_m},
                              {"nav_pushes", d.nav.pushes},
                              {"nav_max_shift_m", d.nav.max_shift_m},
                              {"nav_unresolved_scans", d.nav.unresolved},
                              {"collisions", d.collisions}});
  }
  j["recon_per_drone"] = detail::recon_audit_json(ev.recon);
  j["coverage_over_time"] = nlohmann::json::array();
  for (const auto& [t, c] : s.coverage_over_time)
    j["coverage_over_time"].push_back({{"t_s", t}, {"coverage", c}});
  return j.dump(1) + "\n";
}

}  // namespace sweepmap
