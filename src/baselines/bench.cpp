// The benchmark harness: ours and the baselines on the same recon and prior, flown and scored
// identically.
#include <sweepmap/baselines/bench.hpp>
#include <sweepmap/core/error.hpp>
#include <sweepmap/pipeline/mission.hpp>
#include <sweepmap/scene/stats.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <optional>

namespace sweepmap::baselines {
namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

std::vector<float> sorted_times(const eval::CoverageResult& c) {
  std::vector<float> t;
  for (float f : c.first_covered_s) {
    if (std::isfinite(f)) t.push_back(f);
  }
  std::sort(t.begin(), t.end());
  return t;
}

void fill_scores(BenchRow& row, const MissionScores& s, const PipelineParams& p) {
  row.coverage = s.coverage;
  row.coverage_recon = s.coverage_recon;
  row.coverage_box_exit = s.coverage_box_exit;
  row.fine = p.fine_tsdf;
  row.fine_coverage = s.fine_coverage;
  row.fine_rmse_m = s.fine_rmse_m;
  row.collisions = s.collisions;
  row.safety_violations = s.safety_violations;
  row.min_clearance_m = s.min_clearance_m;
  row.samples = s.samples;
  row.covered_times = sorted_times(s.detail);
  row.voxel_m = p.voxel_m;
  row.safety_radius_m = p.safety_radius_m;
}

}  // namespace

double BenchRow::time_to(double fraction) const {
  if (samples == 0) return std::numeric_limits<double>::quiet_NaN();
  const auto need = static_cast<std::size_t>(std::ceil(fraction * samples - 1e-9));
  if (need == 0) return 0.0;
  if (need > covered_times.size()) return std::numeric_limits<double>::quiet_NaN();
  return covered_times[need - 1];
}

double BenchRow::coverage_at(double t_s) const {
  if (samples == 0) return 0.0;
  const auto n =
      std::upper_bound(covered_times.begin(), covered_times.end(), static_cast<float>(t_s)) -
      covered_times.begin();
  return static_cast<double>(n) / samples;
}

std::vector<BenchRow> bench_scene(const std::string& scene_name, const scene::TriangleMesh& mesh,
                                  const BenchOptions& o) {
  for (const auto& m : o.methods) {
    const auto& names = method_names();
    if (m != "ours" && std::find(names.begin(), names.end(), m) == names.end()) {
      throw InputError("--methods: unknown method '" + m +
                       "' (use ours, recon, oblique, orbit or nbv)");
    }
  }
  const scene::SceneStats stats = scene::compute_stats(mesh);
  if (stats.triangles == 0) throw InputError(scene_name + ": the scene has no triangles");
  const double extent = stats.bounds_local.size().head<2>().maxCoeff();
  const sim::RayCaster world(mesh);  // the simulator's and the scorer's
  const recon::Area area = mission_area(mesh, o.params.recon_survey_margin_m);
  auto say = [&](const std::string& s) {
    if (!o.quiet) std::fprintf(stderr, "[bench] %s\n", s.c_str());
  };
  std::vector<BenchRow> rows;
  for (const int k : o.drones) {
    PipelineParams base = o.params;
    base.drones = k;
    const PipelineParams p = resolve_params(base, extent);
    const bool want_ours = std::find(o.methods.begin(), o.methods.end(), "ours") != o.methods.end();

    // The recon and its prior, shared by every baseline (ours makes the identical one itself).
    recon::ReconRun recon_storage;
    std::shared_ptr<map::Esdf> esdf, plan_esdf;
    const recon::ReconRun* recon = nullptr;
    const analysis::Analysis* shared_analysis = nullptr;
    analysis::Analysis analysis_storage;
    double map_s = 0.0, analysis_s = 0.0;
    if (want_ours) {
      say(scene_name + ", " + std::to_string(k) + " drone(s): ours");
      const auto t0 = Clock::now();
      const MissionResult ours = Mission(p, o.quiet).run(mesh);
      BenchRow row;
      row.scene = scene_name;
      row.method = "ours";
      row.drones = k;
      row.seed = p.seed;
      row.mission_time_s = ours.mission_time_s;
      row.recon_time_s = ours.recon.plan.recon_time_s;
      row.longest_drone_s = ours.longest_drone_s;
      fill_scores(row, ours.scores, ours.params);
      row.drones_used = ours.routing.drones_used;
      row.stage_seconds = ours.stage_seconds;
      row.counts["targets"] = static_cast<double>(ours.targets.size());
      row.counts["clusters"] = static_cast<double>(ours.clustering.clusters.size());
      row.counts["sweeps"] = static_cast<double>(ours.sweeps.sweeps.size());
      row.warnings = ours.warnings;
      row.wall_s = since(t0);
      rows.push_back(std::move(row));
      // Ours may update its map with its own photos between rounds, so the baselines never
      // reuse its map: they get the recon's prior, flown again below (identical for the seed).
    }
    bool any_baseline = false;
    for (const auto& m : o.methods) any_baseline = any_baseline || m != "ours";
    if (!any_baseline) continue;
    {
      say(scene_name + ", " + std::to_string(k) + " drone(s): recon flight + prior map");
      const auto t0 = Clock::now();
      const recon::ReconRunParams rp = recon_run_params(p, mesh);
      const recon::ReconPlan preview = recon::plan_recon(area, k, rp.grid);
      std::size_t frames = 0;
      for (const auto& d : preview.drones) frames += d.captures.size();
      Progress progress("recon flight + prior map", frames, o.quiet);
      recon_storage = recon::run_recon(world, area, k, rp, &progress);
      progress.finish();
      recon = &recon_storage;
      esdf = std::make_shared<map::Esdf>(recon_storage.map);
      // Planning keeps away from unknown space too, as ours does.
      map::EsdfParams ep;
      ep.unknown_is_surface = true;
      plan_esdf = std::make_shared<map::Esdf>(recon_storage.map, ep);
      map_s = since(t0);
    }
    const bool need_analysis =
        std::find(o.methods.begin(), o.methods.end(), "orbit") != o.methods.end() ||
        std::find(o.methods.begin(), o.methods.end(), "nbv") != o.methods.end();
    if (need_analysis && !shared_analysis) {
      const auto t0 = Clock::now();
      analysis_storage = analysis::analyse(recon->map, *esdf, analysis_params_for(p, area));
      shared_analysis = &analysis_storage;
      analysis_s = since(t0);
    }
    PlanningInput in;
    in.params = params_for_prior(p, *recon);
    in.area = area;
    in.recon = recon;
    in.esdf = plan_esdf.get();
    in.analysis = shared_analysis;
    std::vector<eval::TimedCaptures> recon_photos;
    for (const auto& d : recon->plan.drones) recon_photos.push_back({&d.captures, 0.0});
    const std::vector<DronePlan> recon_audit = audit_recon(recon->plan, world, p);

    for (const auto& m : o.methods) {
      if (m == "ours") continue;
      say(scene_name + ", " + std::to_string(k) + " drone(s): " + m);
      const auto t0 = Clock::now();
      BaselineResult b = plan_baseline(m, in, o.baseline);
      const auto t1 = Clock::now();
      for (auto& d : b.drones) execute(d, world, b.flown_params);
      std::vector<eval::TimedCaptures> all = recon_photos;
      for (const auto& d : b.drones) all.push_back({&d.captures, b.recon_time_s});
      MissionScores s = score_photos(mesh, world, p, recon_photos, all, b.mission_time_s, o.quiet);
      add_audits(s, b.drones, recon_audit);
      BenchRow row;
      row.scene = scene_name;
      row.method = m;
      row.drones = k;
      row.seed = p.seed;
      row.mission_time_s = b.mission_time_s;
      row.recon_time_s = b.recon_time_s;
      row.longest_drone_s = b.longest_drone_s;
      fill_scores(row, s, p);
      for (const auto& d : b.drones) row.drones_used += d.trajectory.samples.empty() ? 0 : 1;
      if (row.drones_used == 0) row.min_clearance_m = std::numeric_limits<double>::quiet_NaN();
      row.prior_violations = b.prior_violations;
      row.counts = b.counts;
      row.warnings = b.warnings;
      row.stage_seconds["map"] = map_s;
      if (m == "orbit" || m == "nbv") row.stage_seconds["analysis"] = analysis_s;
      row.stage_seconds["plan"] = b.plan_seconds;
      row.stage_seconds["evaluate"] = since(t1);
      row.wall_s = since(t0);
      if (!o.quiet) {
        std::fprintf(stderr,
                     "[bench]   coverage %.1f %%, mission %.1f s (recon %.1f s), %d collisions, "
                     "%.1f s wall\n",
                     100.0 * row.coverage, row.mission_time_s, row.recon_time_s, row.collisions,
                     row.wall_s);
      }
      rows.push_back(std::move(row));
    }
  }
  return rows;
}

}  // namespace sweepmap::baselines
