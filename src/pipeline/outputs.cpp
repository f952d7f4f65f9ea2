// The mission's files: plan.json and report.json (DESIGN §3), report.md, plots and PLY files.
#include <sweepmap/core/error.hpp>
#include <sweepmap/eval/line_plot.hpp>
#include <sweepmap/eval/top_view.hpp>
#include <sweepmap/io/atomic_file.hpp>
#include <sweepmap/io/ply.hpp>
#include <sweepmap/map/map_file.hpp>
#include <sweepmap/pipeline/mission.hpp>
#include <sweepmap/version.hpp>

#include "audit_json.hpp"

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <sstream>

namespace sweepmap {
namespace {

using Json = nlohmann::json;
namespace fs = std::filesystem;

double r3(double v) {
  return std::round(v * 1000.0) / 1000.0;
}
Json vec(const Vec3d& v) {
  return Json::array({r3(v.x()), r3(v.y()), r3(v.z())});
}

Json capture_json(const sim::Capture& c, const Vec3d& origin) {
  return {{"t", r3(c.t_s)},
          {"p", vec(c.pose.position_m + origin)},
          {"yaw_deg", r3(c.pose.world_yaw_deg())},
          {"pitch_deg", r3(c.pose.gimbal_pitch_deg)}};
}

/// Trajectory samples as plan.json lists them. Times are written to the millisecond: a sample
/// less than that after the previous one (a piece boundary) would repeat its time, which readers
/// reject.
Json samples_json(const traj::DroneTrajectory& t, const Vec3d& origin, bool with_sweep) {
  Json samples = Json::array();
  double last_t = -std::numeric_limits<double>::infinity();
  for (const auto& s : t.samples) {
    if (r3(s.t_s) <= last_t) continue;
    last_t = r3(s.t_s);
    Json sj = {{"t", r3(s.t_s)},
               {"p", vec(s.p + origin)},
               {"v", vec(s.v)},
               {"yaw_deg", r3(s.yaw_deg)},
               {"gimbal_pitch_deg", r3(s.gimbal_pitch_deg)},
               {"gimbal_yaw_deg", r3(s.gimbal_yaw_deg)}};
    if (with_sweep) sj["sweep"] = s.sweep;
    samples.push_back(std::move(sj));
  }
  return samples;
}

Json plan_json(const MissionResult& r, const Vec3d& origin) {
  Json j;
  j["version"] = kVersion;
  j["seed"] = r.params.seed;
  j["frame"] = "scene file (after --up and --scale), metres";
  j["depot"] = vec(r.recon.plan.depot + origin);
  j["recon_time_s"] = r.recon.plan.recon_time_s;
  j["params"] = Json::parse(dump_params_json(r.params));
  j["drones"] = Json::array();
  for (const auto& d : r.drones) {
    Json dj;
    dj["id"] = d.id;
    dj["length_m"] = r3(d.trajectory.length_m);
    dj["time_s"] = r3(d.trajectory.duration_s);
    dj["sweeps"] = d.sweeps;
    dj["ok"] = d.trajectory.ok;
    dj["samples"] = samples_json(d.trajectory, origin, true);
    Json caps = Json::array();
    for (const auto& c : d.captures) caps.push_back(capture_json(c, origin));
    dj["captures"] = std::move(caps);
    j["drones"].push_back(std::move(dj));
  }
  Json recon = Json::array();
  for (const auto& d : r.recon.plan.drones) {
    for (const auto& c : d.captures) {
      Json cj = capture_json(c, origin);
      cj["drone"] = d.id;
      recon.push_back(std::move(cj));
    }
  }
  j["recon_captures"] = std::move(recon);
  // The recon flights themselves (every layer), for `evaluate`'s safety audit.
  Json flights = Json::array();
  for (const auto& d : r.recon.plan.drones) {
    const traj::DroneTrajectory t = trajectory_of(d.flight);
    if (t.samples.empty()) continue;
    flights.push_back({{"drone", d.id}, {"samples", samples_json(t, origin, false)}});
  }
  j["recon_flights"] = std::move(flights);
  return j;
}

Json report_json(const MissionResult& r) {
  const auto& s = r.scores;
  Json j;
  j["version"] = kVersion;
  j["seed"] = r.params.seed;
  j["coverage"] = s.coverage;
  j["coverage_recon"] = s.coverage_recon;
  j["fine_coverage_0p1"] = s.fine_coverage;
  j["rmse_m"] = s.fine_rmse_m;
  j["mission_time_s"] = r.mission_time_s;
  j["recon_time_s"] = r.recon.plan.recon_time_s;
  j["longest_drone_s"] = r.longest_drone_s;
  j["min_clearance_m"] = s.min_clearance_m;
  j["safety_radius_m"] = r.params.safety_radius_m;
  j["safety_violations"] = s.safety_violations;
  j["collisions"] = s.collisions;
  j["samples"] = s.samples;
  j["samples_no_open_sky"] = s.samples_no_open_sky;
  j["coverage_box_exit"] = s.coverage_box_exit;
  j["drones_used"] = r.routing.drones_used;
  j["vrp_lower_bound_s"] = r.routing.lower_bound;
  j["vrp_makespan_s"] = r.routing.makespan;
  j["per_drone"] = Json::array();
  for (const auto& d : r.drones) {
    j["per_drone"].push_back({{"id", d.id},
                              {"length_m", d.trajectory.length_m},
                              {"time_s", d.trajectory.duration_s},
                              {"sweeps", d.sweeps.size()},
                              {"photos", d.captures.size()},
                              {"min_clearance_m", d.audit.min_clearance_m},
                              {"efficiency", d.audit.efficiency},
                              {"nav_pushes", d.nav.pushes},
                              {"nav_max_shift_m", d.nav.max_shift_m},
                              {"nav_unresolved_scans", d.nav.unresolved},
                              {"ok", d.trajectory.ok}});
  }
  j["recon_per_drone"] = detail::recon_audit_json(r.recon_audit);
  j["recon_descent_layers_m"] = Json::array();
  for (const auto& l : r.recon.descent) j["recon_descent_layers_m"].push_back(l.altitude_m);
  j["stage_seconds"] = r.stage_seconds;
  j["rounds"] = Json::array();
  for (const auto& rs : r.rounds)
    j["rounds"].push_back({{"start_s", rs.start_s},
                           {"longest_drone_s", rs.longest_s},
                           {"sweeps", rs.sweeps},
                           {"sweeps_unplaced", rs.unplaced},
                           {"voxels_put_back", rs.voxels_put_back}});
  const map::MapStats ms = map::compute_stats(r.recon.map);
  j["counts"] = {{"voxels", ms.voxels_observed},
                 {"surface_voxels", ms.surface_voxels},
                 {"targets", r.targets.size()},
                 {"voxels_beyond_edge", r.analysis.beyond_edge},
                 {"clusters", r.clustering.clusters.size()},
                 {"clusters_dropped", r.clustering.dropped},
                 {"sweeps", r.sweeps.sweeps.size()},
                 {"sweeps_unplaced", r.sweeps.unplaced.size()},
                 {"recon_photos", r.recon.frames}};
  Json reasons = Json::object();
  for (const auto& u : r.sweeps.unplaced) {
    reasons[u.reason] = reasons.value(u.reason, 0) + 1;
  }
  j["sweeps_unplaced_by_reason"] = std::move(reasons);
  Json curve = Json::array();
  for (const auto& [t, c] : s.coverage_over_time) curve.push_back({{"t_s", t}, {"coverage", c}});
  j["coverage_over_time"] = std::move(curve);
  j["warnings"] = r.warnings;
  return j;
}

std::string report_md(const MissionResult& r, const std::string& scene_name) {
  std::ostringstream md;
  char buf[256];
  const auto& s = r.scores;
  md << "# sweepmap mission report: " << scene_name << "\n\n";
  md << "sweepmap " << kVersion << ", seed " << r.params.seed << ", " << r.params.drones
     << " drones, voxel " << r.params.voxel_m << " m, GSD " << r.params.gsd_m << " m/px\n\n";
  md << "| measure | value |\n|---|---|\n";
  std::snprintf(buf, sizeof buf, "| coverage (recon + plan) | %.2f %% |\n", 100 * s.coverage);
  md << buf;
  std::snprintf(buf, sizeof buf, "| coverage (recon alone) | %.2f %% |\n", 100 * s.coverage_recon);
  md << buf;
  if (r.params.fine_tsdf) {
    std::snprintf(buf, sizeof buf, "| fine reconstruction coverage at %.2f m | %.2f %% |\n",
                  r.params.fine_voxel_m, 100 * s.fine_coverage);
    md << buf;
    std::snprintf(buf, sizeof buf, "| fine reconstruction RMSE | %.3f m |\n", s.fine_rmse_m);
    md << buf;
  }
  std::snprintf(buf, sizeof buf, "| mission time (recon + longest drone) | %.1f s |\n",
                r.mission_time_s);
  md << buf;
  std::snprintf(buf, sizeof buf, "| recon time | %.1f s |\n", r.recon.plan.recon_time_s);
  md << buf;
  std::snprintf(buf, sizeof buf,
                "| minimum clearance to the scene | %.2f m (safety radius %.2f m) |\n",
                s.min_clearance_m, r.params.safety_radius_m);
  md << buf;
  md << "| samples closer than the safety radius | " << s.safety_violations << " |\n";
  md << "| collisions | " << s.collisions << " |\n";
  md << "| observable ground-truth samples | " << s.samples << " |\n";
  if (s.samples_no_open_sky > 0) {
    std::snprintf(buf, sizeof buf,
                  "| samples leaving the box but seen from no open sky within R (not counted) | "
                  "%zu (coverage with them: %.2f %%) |\n",
                  s.samples_no_open_sky, 100 * s.coverage_box_exit);
    md << buf;
  }
  md << "\n";

  md << "## Drones\n\n| drone | sweeps | length m | time s | photos | min clearance m | efficiency "
        "|\n"
        "|---|---|---|---|---|---|---|\n";
  for (const auto& d : r.drones) {
    std::snprintf(buf, sizeof buf, "| %d | %zu | %.1f | %.1f | %zu | %.2f | %.3f |\n", d.id,
                  d.sweeps.size(), d.trajectory.length_m, d.trajectory.duration_s,
                  d.captures.size(), d.audit.min_clearance_m, d.audit.efficiency);
    md << buf;
  }
  if (r.rounds.size() > 1) {
    md << "\n## Rounds\n\n| round | starts s | longest drone s | sweeps | unplaced | voxels put "
          "back |\n|---|---|---|---|---|---|\n";
    for (std::size_t i = 0; i < r.rounds.size(); ++i) {
      const auto& rs = r.rounds[i];
      std::snprintf(buf, sizeof buf, "| %zu | %.1f | %.1f | %d | %d | %zu |\n", i + 1, rs.start_s,
                    rs.longest_s, rs.sweeps, rs.unplaced, rs.voxels_put_back);
      md << buf;
    }
  }
  md << "\n## Stages\n\n| stage | seconds |\n|---|---|\n";
  for (const auto& [name, sec] : r.stage_seconds) {
    std::snprintf(buf, sizeof buf, "| %s | %.2f |\n", name.c_str(), sec);
    md << buf;
  }
  md << "\n## Counts\n\n";
  md << "- targets " << r.targets.size() << " (surface voxels " << r.analysis.surface
     << ", poorly observed " << r.analysis.poorly_observed << ", unobserved "
     << r.analysis.unobserved << "; " << r.analysis.beyond_edge
     << " voxels at the carving's floor along the open area ignored)\n";
  md << "- clusters " << r.clustering.clusters.size() << " (merged " << r.clustering.merged
     << ", dropped " << r.clustering.dropped << ")\n";
  md << "- sweeps " << r.sweeps.sweeps.size() << " (unplaced " << r.sweeps.unplaced.size() << ")\n";
  if (!r.warnings.empty()) {
    md << "\n## Warnings\n\n";
    for (const auto& w : r.warnings) md << "- " << w << "\n";
  }
  md << "\nFiles: plan.json, report.json, top_view.png, coverage_map.png, speed.png, "
        "coverage_over_time.png, clusters.ply, sweeps.ply, coverage.ply, analysis.ply\n";
  return md.str();
}

/// Sweeps as line segments: a PLY with vertex and edge elements (file frame).
void write_sweeps_ply(const fs::path& path, const MissionResult& r, const Vec3d& origin) {
  io::write_atomically(path, [&](const fs::path& tmp) {
    std::ofstream out(tmp, std::ios::binary);
    const auto& sw = r.sweeps.sweeps;
    out << "ply\nformat ascii 1.0\ncomment sweepmap sweeps (entry -> exit)\nelement vertex "
        << 2 * sw.size()
        << "\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\n"
           "property uchar green\nproperty uchar blue\nelement edge "
        << sw.size() << "\nproperty int vertex1\nproperty int vertex2\nend_header\n";
    char buf[128];
    for (const auto& s : sw) {
      const io::Rgb c = eval::palette(static_cast<std::size_t>(s.cluster));
      for (const Vec3d& p : {Vec3d(s.entry_m + origin), Vec3d(s.exit_m + origin)}) {
        std::snprintf(buf, sizeof buf, "%.3f %.3f %.3f %d %d %d\n", p.x(), p.y(), p.z(), c[0], c[1],
                      c[2]);
        out << buf;
      }
    }
    for (std::size_t i = 0; i < sw.size(); ++i) out << 2 * i << ' ' << 2 * i + 1 << '\n';
    out.close();
    if (!out) throw InputError("output '" + path.string() + "': write failed");
  });
}

}  // namespace

void write_outputs(const MissionResult& r, const scene::TriangleMesh& world,
                   const sim::RayCaster& world_caster, const fs::path& dir,
                   const std::string& scene_name, const std::optional<io::GeoOrigin>& geo) {
  io::ensure_output_dir(dir);
  const Vec3d origin = world.origin_m;
  io::write_text_file(dir / "plan.json", plan_json(r, origin).dump(1) + "\n");
  io::write_text_file(dir / "report.json", report_json(r).dump(2) + "\n");
  io::write_text_file(dir / "report.md", report_md(r, scene_name));

  // Top view: clusters (their targets), sweeps and each drone's route in its own colour.
  const Aabb box = world.bounds();
  const Vec2d lo = box.min.head<2>() - Vec2d(10, 10), hi = box.max.head<2>() + Vec2d(10, 10);
  {
    eval::TopView view(world_caster, lo, hi);
    for (std::size_t i = 0; i < r.targets.size(); ++i) {
      const int label = i < r.clustering.labels.size() ? r.clustering.labels[i] : -1;
      if (label >= 0) view.point(r.targets.positions[i], eval::palette(label + 3), 1);
    }
    for (const auto& s : r.sweeps.sweeps) view.polyline({s.entry_m, s.exit_m}, {0, 0, 0}, 3);
    for (const auto& d : r.drones) {
      std::vector<Vec3d> path;
      for (const auto& s : d.trajectory.samples) path.push_back(s.p);
      view.polyline(path, eval::palette(d.id), 2);
    }
    view.marker(r.recon.plan.depot, {0, 0, 0}, 14);
    view.save(dir / "top_view.png");
  }
  // Coverage map of the ground-truth samples: green covered, red not.
  {
    eval::TopView view(world_caster, lo, hi);
    const auto& pts = r.scores.sample_points;
    const std::size_t step = std::max<std::size_t>(1, pts.size() / 200000);
    for (std::size_t i = 0; i < pts.size(); i += step) {
      const bool c = r.scores.detail.covered[i];
      view.point(pts[i].position.cast<double>(), c ? io::Rgb{40, 170, 60} : io::Rgb{215, 40, 40},
                 1);
    }
    view.save(dir / "coverage_map.png");
  }
  // Speed over time per drone, and coverage over mission time.
  {
    eval::LinePlot plot;
    plot.title = "speed over time";
    plot.x_label = "time after recon, s";
    plot.y_label = "speed m/s";
    for (const auto& d : r.drones) {
      eval::Series s;
      s.name = "drone " + std::to_string(d.id);
      s.color = eval::palette(d.id);
      for (const auto& smp : d.trajectory.samples) {
        s.x.push_back(smp.t_s);
        s.y.push_back(smp.v.norm());
      }
      plot.series.push_back(std::move(s));
    }
    plot.save(dir / "speed.png");
    eval::LinePlot cov;
    cov.title = "coverage over mission time";
    cov.x_label = "mission time, s";
    cov.y_label = "coverage";
    eval::Series s;
    s.name = "sweepmap";
    s.color = {0, 90, 200};
    for (const auto& [t, c] : r.scores.coverage_over_time) {
      s.x.push_back(t);
      s.y.push_back(c);
    }
    cov.series.push_back(std::move(s));
    cov.save(dir / "coverage_over_time.png");
  }
  // PLY files: clusters, sweeps, coverage, analysis.
  {
    io::PointCloud clusters;
    for (std::size_t i = 0; i < r.targets.size(); ++i) {
      const int label = i < r.clustering.labels.size() ? r.clustering.labels[i] : -1;
      if (label < 0) continue;
      clusters.positions.push_back(r.targets.positions[i] + origin);
      clusters.normals.push_back(r.targets.normals[i]);
      clusters.colors.push_back(eval::palette(static_cast<std::size_t>(label)));
    }
    io::write_ply(dir / "clusters.ply", clusters);
    write_sweeps_ply(dir / "sweeps.ply", r, origin);
    io::PointCloud cov;
    for (std::size_t i = 0; i < r.scores.sample_points.size(); ++i) {
      cov.positions.push_back(r.scores.sample_points[i].position.cast<double>() + origin);
      cov.normals.push_back(r.scores.sample_points[i].normal);
      cov.colors.push_back(r.scores.detail.covered[i] ? io::Rgb{40, 170, 60}
                                                      : io::Rgb{215, 40, 40});
    }
    io::write_ply(dir / "coverage.ply", cov);
    analysis::write_analysis_ply(dir / "analysis.ply", r.analysis, origin);
  }
  // Mission exports: what a real drone or a viewer reads (sweepmap export makes them again from
  // plan.json, with other options).
  {
    std::vector<io::ExportDrone> exports;
    for (const auto& d : r.drones)
      exports.push_back(io::make_export_drone(d.id, d.trajectory.samples, d.captures, origin));
    io::ExportOptions eo;
    eo.geo = geo;
    eo.qgc = eo.kml = geo.has_value();
    eo.qgc_params.default_capture_interval_s = 1.0 / r.params.trigger_hz;
    io::write_mission_exports(exports, dir / "mission", eo);
  }
}

}  // namespace sweepmap
