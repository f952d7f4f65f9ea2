// sweepmap tasks on a saved recon prior: the three files, the counts, sweeps with units; bad
// input exits 2 with a message and leaves no output.
#include "analysis/recon_fixture.hpp"
#include "test_util.hpp"

#include <sweepmap/map/map_file.hpp>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cstdlib>
#include <fstream>

namespace sweepmap {
namespace {

int run_cli(const std::string& args) {
  const std::string cmd = std::string(SWEEPMAP_CLI_PATH) + " -q " + args + " > /dev/null 2>&1";
  const int rc = std::system(cmd.c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

TEST(CliTasks, WritesTargetsClustersAndSweeps) {
  test::ScratchDir dir;
  {
    const test::Prior prior = test::recon_prior(test::block_scene(), 0.3, 1);
    map::save_map(*prior.tsdf, dir.path() / "map.smap");
  }
  const auto out = dir.path() / "tasks";
  ASSERT_EQ(run_cli("tasks " + (dir.path() / "map.smap").string() + " --out " + out.string() +
                    " --region -25,-25,25,25"),
            0);
  ASSERT_TRUE(std::filesystem::exists(out / "targets.ply"));
  ASSERT_TRUE(std::filesystem::exists(out / "clusters.ply"));
  std::ifstream in(out / "sweeps.json");
  const nlohmann::json j = nlohmann::json::parse(in);
  const auto& c = j["counts"];
  for (const char* k :
       {"targets", "poorly_observed", "unobserved", "clusters", "merged", "dropped", "sweeps"})
    EXPECT_TRUE(c.contains(k)) << k;
  EXPECT_EQ(c["targets"].get<int>(), c["poorly_observed"].get<int>() + c["unobserved"].get<int>());
  ASSERT_GE(c["sweeps"].get<int>(), 4);
  ASSERT_EQ(j["sweeps"].size(), c["sweeps"].get<std::size_t>());
  for (const auto& s : j["sweeps"]) {
    ASSERT_EQ(s["entrances"].size(), 2u);
    EXPECT_EQ(s["entrances"][0].size(), 3u);
    EXPECT_GT(s["standoff_m"].get<double>(), 0.0);
    EXPECT_GT(s["length_m"].get<double>(), 0.0);
    EXPECT_GE(s["passes"].get<int>(), 1);
    for (const char* k :
         {"id", "cluster", "normal", "gimbal_pitch_deg", "gimbal_yaw_deg", "targets_in_view"})
      EXPECT_TRUE(s.contains(k)) << k;
  }
  // Same input, same output.
  const auto out2 = dir.path() / "tasks2";
  ASSERT_EQ(run_cli("tasks " + (dir.path() / "map.smap").string() + " --out " + out2.string() +
                    " --region -25,-25,25,25"),
            0);
  std::ifstream in2(out2 / "sweeps.json");
  nlohmann::json j2 = nlohmann::json::parse(in2), j1 = j;
  j1.erase("stage_seconds");
  j2.erase("stage_seconds");
  j1.erase("map");
  j2.erase("map");
  EXPECT_EQ(j1, j2);
}

TEST(CliTasks, BadInputExitsTwo) {
  test::ScratchDir dir;
  const auto out = dir.path() / "tasks";
  EXPECT_EQ(run_cli("tasks " + (dir.path() / "missing.smap").string() + " --out " + out.string()),
            2);
  EXPECT_FALSE(std::filesystem::exists(out / "sweeps.json"));
  std::ofstream(dir.path() / "junk.smap") << "not a map";
  EXPECT_EQ(run_cli("tasks " + (dir.path() / "junk.smap").string() + " --out " + out.string()), 2);
  EXPECT_EQ(run_cli("tasks " + (dir.path() / "junk.smap").string() + " --rule sideways"), 2);
}

}  // namespace
}  // namespace sweepmap
