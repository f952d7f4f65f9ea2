// sweepmap tasks MAP.smap --out DIR: analysis, perception-aware clustering and sweeps of a prior
// map (DESIGN §2): targets.ply, clusters.ply and sweeps.json.
#include "command.hpp"

#include <sweepmap/analysis/analysis.hpp>
#include <sweepmap/cluster/dbscan.hpp>
#include <sweepmap/core/error.hpp>
#include <sweepmap/io/atomic_file.hpp>
#include <sweepmap/io/ply.hpp>
#include <sweepmap/map/esdf.hpp>
#include <sweepmap/map/map_file.hpp>
#include <sweepmap/sweep/sweep.hpp>

#include <nlohmann/json.hpp>

#include <chrono>
#include <cstdio>
#include <filesystem>

namespace sweepmap::cli {
namespace {

nlohmann::json vec(const Vec3d& v) {
  return nlohmann::json::array({v.x(), v.y(), v.z()});
}

struct TasksArgs {
  std::string map;
  std::string out = ".";
  double gsd_m = 0.05;
  double theta_t_deg = 45.0;
  std::string rule = "best-view";
  double safety_radius_m = 1.0;
  double min_weight = 0.0;
  std::string region;
  double tau = 0.4;
  double radius_voxels = 6.0;
  int min_cluster = 40;
};

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

io::Rgb cluster_colour(int id) {
  if (id < 0) return {128, 128, 128};
  std::uint32_t h = static_cast<std::uint32_t>(id) * 2654435761u;
  h ^= h >> 15;
  return {static_cast<std::uint8_t>(60 + (h & 0xFF) % 196),
          static_cast<std::uint8_t>(60 + ((h >> 8) & 0xFF) % 196),
          static_cast<std::uint8_t>(60 + ((h >> 16) & 0xFF) % 196)};
}

int run_tasks(const TasksArgs& a, const GlobalOptions& global) {
  analysis::AnalysisParams ap;
  if (a.rule == "best-view")
    ap.rule = analysis::PoorRule::BestView;
  else if (a.rule == "mean-direction")
    ap.rule = analysis::PoorRule::MeanDirection;
  else
    throw InputError("--rule: expected best-view or mean-direction, got '" + a.rule + "'");
  const map::TsdfMap tsdf = map::load_map(a.map);
  const Vec3d origin = tsdf.origin_m;
  if (!a.region.empty()) {
    const auto r = parse_numbers(a.region, 4, "--region");
    ap.region.extend(Vec3d(r[0], r[1], -1e9) - origin);
    ap.region.extend(Vec3d(r[2], r[3], 1e9) - origin);
    if (!(r[0] < r[2] && r[1] < r[3]))
      throw InputError("--region: expected xmin,ymin,xmax,ymax with xmin < xmax, ymin < ymax");
  }
  sweep::SweepParams sp;
  sp.gsd_m = a.gsd_m;
  sp.theta_t_deg = a.theta_t_deg;
  sp.safety_radius_m = a.safety_radius_m;
  if (!(a.gsd_m > 0.0)) throw InputError("--gsd: must be positive (m/px)");
  if (!(a.safety_radius_m >= 0.0)) throw InputError("--safety: must be ≥ 0 (m)");
  ap.theta_t_deg = a.theta_t_deg;
  ap.range_m = sp.range_m();
  ap.min_weight = a.min_weight;
  cluster::DbscanParams cp;
  cp.tau = a.tau;
  cp.radius_voxels = a.radius_voxels;
  cp.min_cluster_size = a.min_cluster;
  io::ensure_output_dir(a.out);

  auto t0 = std::chrono::steady_clock::now();
  const map::Esdf esdf(tsdf);
  const double esdf_s = seconds_since(t0);
  const analysis::Analysis an = analysis::analyse(tsdf, esdf, ap);
  const analysis::Targets t = analysis::targets_of(an);
  const cluster::Clustering cl =
      cluster::perception_dbscan(t.positions, t.normals, t.voxel_size_m, cp);
  const sweep::SweepSet sw =
      sweep::make_sweeps(cl, t.positions, t.normals, t.voxel_size_m, esdf, sp);

  const std::filesystem::path dir(a.out);
  analysis::write_analysis_ply(dir / "targets.ply", an, origin);
  io::PointCloud clouds;
  for (std::size_t i = 0; i < t.size(); ++i) {
    clouds.positions.push_back(t.positions[i] + origin);
    clouds.normals.push_back(t.normals[i]);
    clouds.colors.push_back(cluster_colour(cl.labels[i]));
  }
  io::write_ply(dir / "clusters.ply", clouds);

  nlohmann::json j;
  j["map"] = a.map;
  j["counts"] = {{"surface", an.surface},
                 {"well_observed", an.well_observed},
                 {"targets", an.targets()},
                 {"poorly_observed", an.poorly_observed},
                 {"unobserved", an.unobserved},
                 {"clusters", cl.clusters.size()},
                 {"noise", cl.noise},
                 {"merged", cl.merged},
                 {"dropped", cl.dropped},
                 {"sweeps", sw.sweeps.size()},
                 {"unplaced", sw.unplaced.size()}};
  j["params"] = {{"voxel_m", tsdf.voxel_size()},
                 {"gsd_m", sp.gsd_m},
                 {"range_m", sp.range_m()},
                 {"theta_t_deg", ap.theta_t_deg},
                 {"rule", a.rule},
                 {"safety_radius_m", sp.safety_radius_m},
                 {"inflation_m", sp.inflation_voxels * tsdf.voxel_size()},
                 {"dbscan_radius_m", cp.radius_voxels * tsdf.voxel_size()},
                 {"dbscan_min_neighbours", cl.min_neighbours},
                 {"tau", cp.tau},
                 {"min_cluster_size", cp.min_cluster_size}};
  j["stage_seconds"] = {{"esdf", esdf_s},
                        {"analysis", an.seconds},
                        {"clustering", cl.seconds},
                        {"sweeps", sw.seconds}};
  j["targets_in_view"] = sw.targets_in_view;
  nlohmann::json sweeps = nlohmann::json::array();
  for (const auto& s : sw.sweeps) {
    sweeps.push_back({{"id", s.id},
                      {"cluster", s.cluster},
                      {"pass", s.pass},
                      {"passes", s.passes},
                      {"entrances", {vec(s.entry_m + origin), vec(s.exit_m + origin)}},
                      {"normal", vec(s.normal)},
                      {"view_dir", vec(s.view_dir)},
                      {"standoff_m", s.standoff_m},
                      {"length_m", s.length_m()},
                      {"half_height_m", s.half_height_m},
                      {"rotation_deg", s.rotation_deg},
                      {"gimbal_pitch_deg", s.gimbal_pitch_deg},
                      {"gimbal_yaw_deg", s.gimbal_yaw_deg},
                      {"camera_yaw_deg", s.camera_yaw_deg},
                      {"min_clearance_m", s.min_clearance_m},
                      {"targets", s.targets},
                      {"targets_in_view", s.targets_in_view}});
  }
  j["sweeps"] = sweeps;
  nlohmann::json unplaced = nlohmann::json::array();
  for (const auto& u : sw.unplaced)
    unplaced.push_back({{"cluster", u.cluster}, {"pass", u.pass}, {"reason", u.reason}});
  j["unplaced"] = unplaced;
  io::write_text_file(dir / "sweeps.json", j.dump(2) + "\n");
  if (!global.quiet)
    std::printf(
        "%zu targets (%zu poorly observed, %zu unobserved) -> %zu clusters (%zu merged, "
        "%zu dropped) -> %zu sweeps (%zu unplaced); analysis %.3f s, clustering %.3f s, "
        "sweeps %.3f s; wrote %s\n",
        an.targets(), an.poorly_observed, an.unobserved, cl.clusters.size(), cl.merged, cl.dropped,
        sw.sweeps.size(), sw.unplaced.size(), an.seconds, cl.seconds, sw.seconds, a.out.c_str());
  return 0;
}

const Registrar reg{
    {"tasks", [](CLI::App& app, const GlobalOptions& global) {
       auto args = std::make_shared<TasksArgs>();
       auto* cmd =
           app.add_subcommand("tasks", "analyse a prior map, cluster its targets, place sweeps");
       cmd->add_option("map", args->map, "prior map (.smap)")->required();
       cmd->add_option("--out", args->out, "output directory");
       cmd->add_option("--gsd", args->gsd_m, "ground-sample distance, m/px");
       cmd->add_option("--theta", args->theta_t_deg, "incidence threshold, deg");
       cmd->add_option("--rule", args->rule, "poorly observed rule: best-view or mean-direction");
       cmd->add_option("--safety", args->safety_radius_m, "safety radius, m");
       cmd->add_option("--min-weight", args->min_weight,
                       "low-weight voxels count as poorly observed (0: off)");
       cmd->add_option("--region", args->region, "xmin,ymin,xmax,ymax of the area of interest, m");
       cmd->add_option("--tau", args->tau, "DBSCAN absolute normal tolerance");
       cmd->add_option("--radius-voxels", args->radius_voxels,
                       "DBSCAN neighbourhood radius, voxels");
       cmd->add_option("--min-cluster", args->min_cluster,
                       "clusters below this many voxels merge or drop");
       const GlobalOptions* g = &global;
       return std::function<int()>([args, g] { return run_tasks(*args, *g); });
     }}};

}  // namespace
}  // namespace sweepmap::cli
