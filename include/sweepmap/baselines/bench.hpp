#pragma once
/// \file
/// The benchmark harness behind `sweepmap bench`: for every scene and drone count, run ours
/// (pipeline Mission) and the baselines (baselines.hpp) on the same recon and prior, fly every
/// plan with the same follower and camera, and score it with the same rules
/// (pipeline/execution.hpp). The ground-truth mesh goes to the simulator and the scorer only.
///
///     baselines::BenchOptions o;                 // methods, drone counts, parameters
///     auto rows = baselines::bench_scene("bunker", mesh, o);
///     baselines::write_bench_outputs(rows, "bench_out/");

#include <sweepmap/baselines/baselines.hpp>
#include <sweepmap/scene/mesh.hpp>

#include <cstdint>
#include <filesystem>
#include <limits>
#include <map>
#include <string>
#include <vector>

namespace sweepmap::baselines {

struct BenchOptions {
  std::vector<std::string> methods{"ours", "recon", "oblique", "orbit", "nbv"};
  std::vector<int> drones{1, 4};
  PipelineParams params;  ///< base parameters (drones set per run; voxel etc. resolved per scene)
  BaselineParams baseline;
  bool quiet = false;
};

/// One scene × method × drone count.
struct BenchRow {
  std::string scene, method;
  int drones = 0;
  std::uint64_t seed = 1;  ///< the run's seed (recon noise, search): `sweepmap bench --seeds`
  double mission_time_s = 0.0, recon_time_s = 0.0, longest_drone_s = 0.0;
  double coverage = 0.0, coverage_recon = 0.0;
  double coverage_box_exit = 0.0;  ///< counting the samples seen from no open sky within R
  bool fine = false;               ///< fine-TSDF scores computed
  double fine_coverage = 0.0, fine_rmse_m = 0.0;
  int collisions = 0, safety_violations = 0, prior_violations = 0;
  double min_clearance_m = 0.0;
  int drones_used = 0;
  double voxel_m = 0.0, safety_radius_m = 0.0;
  std::size_t samples = 0;           ///< observable ground-truth samples
  std::vector<float> covered_times;  ///< mission time each covered sample was first seen, sorted
  std::map<std::string, double> stage_seconds;  ///< compute per stage (Table II)
  std::map<std::string, double> counts;
  std::vector<std::string> warnings;
  double wall_s = 0.0;  ///< planning + execution + scoring of this row (the shared recon apart)

  /// Mission time at which coverage first reaches `fraction`; NaN when it never does.
  double time_to(double fraction) const;
  /// Coverage reached by mission time t.
  double coverage_at(double t_s) const;
};

/// Runs every method and drone count of `options` on one scene (mesh-local frame).
std::vector<BenchRow> bench_scene(const std::string& scene, const scene::TriangleMesh& mesh,
                                  const BenchOptions& options);

/// Writes results.csv, coverage_over_time.csv, results.md, compute.md and one coverage-versus-
/// mission-time PNG per scene and drone count (`coverage_<scene>_k<K>.png`) into `dir`, each
/// atomically. `command` (the command line) is recorded in the Markdown files. Rows of several
/// seeds: the per-run tables and plots name the seed (`coverage_<scene>_s<seed>_k<K>.png`), and
/// results.md adds the mean and range over the seeds of every figure and of ours's ratios to the
/// baselines at equal coverage (each seed's ours against the same seed's baseline).
void write_bench_outputs(const std::vector<BenchRow>& rows, const std::filesystem::path& dir,
                         const std::string& command = "");

/// The machine the figures come from (CPU model, hardware threads), for the reports.
std::string machine_description();

}  // namespace sweepmap::baselines
