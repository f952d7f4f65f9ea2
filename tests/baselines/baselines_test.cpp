// The baselines on a small generated scene: every flight keeps the safety radius on the truth,
// the oblique grids see more than the recon alone, nbv hovers at its views, planning is
// reproducible, and `sweepmap bench` writes its files with the required columns.
#include "test_util.hpp"

#include <sweepmap/baselines/bench.hpp>
#include <sweepmap/core/error.hpp>
#include <sweepmap/pipeline/mission.hpp>
#include <sweepmap/scene/procedural.hpp>
#include <sweepmap/scene/stats.hpp>

#include <gtest/gtest.h>

#include <memory>
#include <sstream>

namespace sweepmap {
namespace {

using baselines::BaselineResult;

/// The bunker, its recon and prior (voxel 0.4 m, 2 drones), built once for the suite.
struct World {
  scene::TriangleMesh mesh = scene::make_bunker({});
  sim::RayCaster caster{mesh};
  PipelineParams params;
  recon::Area area;
  recon::ReconRun recon;
  std::unique_ptr<map::Esdf> esdf;
  analysis::Analysis analysis;
  std::vector<eval::TimedCaptures> recon_photos;

  World() {
    PipelineParams p;
    p.drones = 2;
    p.voxel_m = 0.4;
    p.fine_tsdf = false;
    p.vrp_iterations = 300;
    params = resolve_params(p, scene::compute_stats(mesh).bounds_local.size().head<2>().maxCoeff());
    area = mission_area(mesh);
    recon = recon::run_recon(caster, area, params.drones, recon_run_params(params, mesh));
    esdf = std::make_unique<map::Esdf>(recon.map);
    analysis = analysis::analyse(recon.map, *esdf, analysis_params_for(params, area));
    for (const auto& d : recon.plan.drones) recon_photos.push_back({&d.captures, 0.0});
  }
  baselines::PlanningInput input() const {
    baselines::PlanningInput in;
    in.params = params;
    in.area = area;
    in.recon = &recon;
    in.esdf = esdf.get();
    in.analysis = &analysis;
    return in;
  }
  /// Flies and scores a baseline as the bench does.
  MissionScores fly(BaselineResult& b) const {
    for (auto& d : b.drones) execute(d, caster, b.flown_params);
    std::vector<eval::TimedCaptures> all = recon_photos;
    for (const auto& d : b.drones) all.push_back({&d.captures, b.recon_time_s});
    MissionScores s = score_photos(mesh, caster, params, recon_photos, all, b.mission_time_s);
    add_audits(s, b.drones);
    return s;
  }
};

const World& world() {
  static const World w;
  return w;
}

void expect_safe(const BaselineResult& b, const MissionScores& s, const World& w) {
  EXPECT_EQ(s.collisions, 0) << b.method;
  EXPECT_EQ(s.safety_violations, 0) << b.method;
  EXPECT_EQ(b.prior_violations, 0) << b.method;
  int flying = 0;
  for (const auto& d : b.drones) {
    if (d.trajectory.samples.empty()) continue;
    ++flying;
    EXPECT_GE(d.audit.min_clearance_m, w.params.safety_radius_m - 1e-6) << b.method;
    EXPECT_EQ(d.audit.speed_violations, 0) << b.method;
    EXPECT_EQ(d.audit.accel_violations, 0) << b.method;
    EXPECT_NEAR(d.trajectory.samples.front().p.x(), w.recon.plan.depot.x(), 1e-6);
    EXPECT_NEAR((d.trajectory.samples.back().p - w.recon.plan.depot).norm(), 0.0, 1e-3);
  }
  EXPECT_GT(flying, 0) << b.method;
  EXPECT_NEAR(b.mission_time_s, b.recon_time_s + b.longest_drone_s, 1e-9);
}

TEST(Baselines, ReconAloneIsTheRecon) {
  const World& w = world();
  BaselineResult b = baselines::plan_recon_only(w.input());
  EXPECT_DOUBLE_EQ(b.mission_time_s, w.recon.plan.recon_time_s);
  for (const auto& d : b.drones) EXPECT_TRUE(d.trajectory.samples.empty());
  const MissionScores s = w.fly(b);
  EXPECT_NEAR(s.coverage, s.coverage_recon, 1e-12);
  EXPECT_GT(s.coverage, 0.3);
}

TEST(Baselines, ObliqueIsSafeAndSeesMoreThanTheRecon) {
  const World& w = world();
  BaselineResult b = baselines::plan_oblique(w.input());
  EXPECT_GT(b.counts.at("oblique_lanes"), 4.0);
  // Grids fly above the highest point plus the margin.
  for (const auto& d : b.drones) {
    for (const auto& smp : d.trajectory.samples) {
      ASSERT_GE(smp.p.z(), w.area.top_z_m + 5.0 - 1e-6);
    }
  }
  const MissionScores s = w.fly(b);
  expect_safe(b, s, w);
  EXPECT_GT(s.coverage, s.coverage_recon + 0.02) << s.coverage << " vs " << s.coverage_recon;
  // The camera looks 45° down at every photo after the recon.
  for (const auto& d : b.drones) {
    for (const auto& c : d.captures) EXPECT_NEAR(c.pose.gimbal_pitch_deg, -45.0, 1e-6);
  }
}

TEST(Baselines, OrbitCirclesTheStructuresSafely) {
  const World& w = world();
  BaselineResult b = baselines::plan_orbit(w.input());
  EXPECT_GE(b.counts.at("structures"), 1.0);
  EXPECT_GE(b.counts.at("orbits"), 2.0);
  const MissionScores s = w.fly(b);
  expect_safe(b, s, w);
  EXPECT_GT(s.coverage, s.coverage_recon);
}

TEST(Baselines, NbvHoversAtEveryViewAndIsSafe) {
  const World& w = world();
  BaselineResult b = baselines::plan_nbv(w.input());
  const int views = static_cast<int>(b.counts.at("views"));
  EXPECT_GT(views, 3);
  // Stops of at least 1 s: runs of samples at rest in one place.
  int stops = 0;
  for (const auto& d : b.drones) {
    const auto& smp = d.trajectory.samples;
    std::size_t i = 0;
    while (i < smp.size()) {
      std::size_t j = i;
      while (j + 1 < smp.size() && smp[j + 1].v.norm() < 1e-9 &&
             (smp[j + 1].p - smp[i].p).norm() < 1e-9)
        ++j;
      if (smp[j].t_s - smp[i].t_s >= 1.0 - 1e-9) ++stops;
      i = j + 1;
    }
  }
  EXPECT_GE(stops, views);
  const MissionScores s = w.fly(b);
  expect_safe(b, s, w);
  EXPECT_GT(s.coverage, s.coverage_recon);
}

TEST(Baselines, PlanningIsReproducibleAndRejectsUnknownMethods) {
  const World& w = world();
  const BaselineResult a = baselines::plan_baseline("nbv", w.input());
  const BaselineResult b = baselines::plan_baseline("nbv", w.input());
  ASSERT_EQ(a.drones.size(), b.drones.size());
  for (std::size_t d = 0; d < a.drones.size(); ++d) {
    ASSERT_EQ(a.drones[d].trajectory.samples.size(), b.drones[d].trajectory.samples.size());
    for (std::size_t i = 0; i < a.drones[d].trajectory.samples.size(); ++i) {
      ASSERT_EQ(a.drones[d].trajectory.samples[i].p, b.drones[d].trajectory.samples[i].p);
    }
  }
  EXPECT_THROW(baselines::plan_baseline("spiral", w.input()), InputError);
  EXPECT_THROW(baselines::plan_oblique({}), InputError);  // no recon, no prior
}

TEST(BenchCli, WritesTheTablesWithTheRequiredColumns) {
  test::ScratchDir dir;
  const auto scene = test::data_dir() / "scenes" / "bunker.obj";
  const auto r = test::run_cli("bench \"" + scene.string() +
                               "\" --methods recon,oblique --drones 1 --voxel 0.4 --no-fine "
                               "--quiet --out \"" +
                               dir.path().string() + "\"");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const std::string csv = test::read_file(dir / "results.csv");
  std::istringstream lines(csv);
  std::string header;
  std::getline(lines, header);
  for (const char* col : {"scene", "method", "drones", "mission_time_s", "recon_time_s", "coverage",
                          "fine_coverage_0p1", "rmse_m", "collisions"}) {
    EXPECT_NE(("," + header + ",").find(std::string(",") + col + ","), std::string::npos) << col;
  }
  int rows = 0;
  for (std::string line; std::getline(lines, line);) {
    if (line.empty()) continue;
    ++rows;
    EXPECT_EQ(line.rfind("bunker,", 0), 0u) << line;
  }
  EXPECT_EQ(rows, 2);
  const std::string curve = test::read_file(dir / "coverage_over_time.csv");
  EXPECT_EQ(curve.rfind("scene,method,drones,t_s,coverage,seed\n", 0), 0u);
  EXPECT_NE(test::read_file(dir / "results.md").find("Table I"), std::string::npos);
  EXPECT_NE(test::read_file(dir / "results.md").find("Table III"), std::string::npos);
  EXPECT_NE(test::read_file(dir / "compute.md").find("Table II"), std::string::npos);
  EXPECT_TRUE(std::filesystem::exists(dir / "coverage_bunker_k1.png"));

  // Bad input: an unknown method is an input error naming the flag, and nothing is written.
  test::ScratchDir bad;
  const auto e =
      test::run_cli("bench \"" + scene.string() + "\" --methods ours,spiral --quiet --out \"" +
                    bad.path().string() + "\"");
  EXPECT_EQ(e.exit_code, 2) << e.output;
  EXPECT_NE(e.output.find("--methods"), std::string::npos) << e.output;
  EXPECT_FALSE(std::filesystem::exists(bad / "results.csv"));
}

/// A row whose samples are first covered at the given mission times (the others never).
baselines::BenchRow row_of(const std::string& method, std::uint64_t seed, double mission_s,
                           std::vector<float> times, std::size_t samples) {
  baselines::BenchRow r;
  r.scene = "yard";
  r.method = method;
  r.drones = 4;
  r.seed = seed;
  r.mission_time_s = mission_s;
  r.samples = samples;
  r.covered_times = std::move(times);
  r.coverage = static_cast<double>(r.covered_times.size()) / samples;
  return r;
}

TEST(BenchReport, SeveralSeedsAreRunsOfTheirOwnWithMeanAndRange) {
  // Ours covers one sample a second (10 in 10 s) in both seeds. nbv: seed 1 covers 5 of 10 in
  // 8 s (ours gets there at 5 s: 0.625), seed 2 covers 8 in 4 s (ours at 8 s: 2.0).
  const std::vector<float> ours_t{1, 2, 3, 4, 5, 6, 7, 8, 9, 10};
  std::vector<baselines::BenchRow> rows{
      row_of("ours", 1, 10.0, ours_t, 10), row_of("nbv", 1, 8.0, {1, 2, 3, 4, 8}, 10),
      row_of("ours", 2, 10.0, ours_t, 10), row_of("nbv", 2, 4.0, {1, 1, 1, 2, 2, 3, 3, 4}, 10)};
  test::ScratchDir dir;
  baselines::write_bench_outputs(rows, dir.path(), "test");
  const std::string md = test::read_file(dir / "results.md");
  EXPECT_NE(md.find("| yard (seed 1) | nbv |"), std::string::npos) << md;
  EXPECT_NE(md.find("| yard (seed 2) | nbv |"), std::string::npos) << md;
  EXPECT_NE(md.find("Over the seeds (1, 2)"), std::string::npos) << md;
  EXPECT_NE(md.find("| yard | 4 | nbv | 2 | 6.0 s (4.0–8.0 s) | 65.0 % (50.0–80.0 %) | 0 |"),
            std::string::npos)
      << md;
  EXPECT_NE(md.find("| yard | 4 | nbv | 1.31 (0.62–2.00) | 0 of 2 |"), std::string::npos) << md;
  const std::string csv = test::read_file(dir / "results.csv");
  std::istringstream lines(csv);
  std::string header, line;
  std::getline(lines, header);
  EXPECT_NE(header.find(",seed"), std::string::npos) << header;
  std::getline(lines, line);
  EXPECT_EQ(line.substr(line.rfind(',')), ",1") << line;
  EXPECT_TRUE(std::filesystem::exists(dir / "coverage_yard_s1_k4.png"));
  EXPECT_TRUE(std::filesystem::exists(dir / "coverage_yard_s2_k4.png"));

  // One seed: the tables read as before, without the seeds' summary.
  rows.resize(2);
  test::ScratchDir one;
  baselines::write_bench_outputs(rows, one.path(), "test");
  const std::string md1 = test::read_file(one / "results.md");
  EXPECT_EQ(md1.find("Over the seeds"), std::string::npos);
  EXPECT_NE(md1.find("| yard | 4 | nbv |"), std::string::npos);
  EXPECT_TRUE(std::filesystem::exists(one / "coverage_yard_k4.png"));
}

TEST(BenchCli, SeedsRunEverySceneOncePerSeed) {
  test::ScratchDir dir;
  const auto scene = test::data_dir() / "scenes" / "bunker.obj";
  const std::string common = "bench \"" + scene.string() +
                             "\" --methods recon --drones 1 --voxel 0.4 --no-fine --quiet --out \"";
  const auto r = test::run_cli(common + dir.path().string() + "\" --seeds 1,2");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const std::string csv = test::read_file(dir / "results.csv");
  EXPECT_NE(csv.find(",1\n"), std::string::npos) << csv;
  EXPECT_NE(csv.find(",2\n"), std::string::npos) << csv;
  EXPECT_NE(test::read_file(dir / "results.md").find("Over the seeds (1, 2)"), std::string::npos);
  // The plot written after seed 1 alone is replaced by the seeds' own.
  EXPECT_FALSE(std::filesystem::exists(dir / "coverage_bunker_k1.png"));
  EXPECT_TRUE(std::filesystem::exists(dir / "coverage_bunker_s2_k1.png"));

  // --seed and --seeds together, and a seed given twice, are input errors naming the flag.
  for (const std::string flags : {" --seed 3 --seeds 1,2", " --seeds 1,1", " --seeds 1,x"}) {
    test::ScratchDir bad;
    const auto e = test::run_cli(common + bad.path().string() + "\"" + flags);
    EXPECT_EQ(e.exit_code, 2) << flags << ": " << e.output;
    EXPECT_NE(e.output.find("--seeds"), std::string::npos) << flags << ": " << e.output;
    EXPECT_FALSE(std::filesystem::exists(bad / "results.csv")) << flags;
  }
}

}  // namespace
}  // namespace sweepmap
