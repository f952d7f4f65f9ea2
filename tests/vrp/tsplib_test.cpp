#include <sweepmap/core/error.hpp>
#include <sweepmap/vrp/solver.hpp>
#include <sweepmap/vrp/tsplib.hpp>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <set>
#include <string>

namespace sweepmap::vrp {
namespace {

const std::string kMtsp = std::string(SWEEPMAP_SHARED_DIR) + "/data/mtsp";

std::string write_temp(const std::string& name, const std::string& text) {
  const auto dir = std::filesystem::temp_directory_path() / "sweepmap_vrp_test";
  std::filesystem::create_directories(dir);
  const auto path = (dir / name).string();
  std::ofstream(path) << text;
  return path;
}

std::string error_of(const std::string& path) {
  try {
    read_tsplib(path);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(VrpTsplib, ReadsShippedFiles) {
  if (!std::filesystem::exists(kMtsp + "/eil51.tsp")) GTEST_SKIP() << kMtsp << " absent";
  const struct {
    const char* name;
    int dim;
  } files[] = {{"eil51", 51},    {"berlin52", 52}, {"eil76", 76},  {"rat99", 99},
               {"kroA100", 100}, {"kroA200", 200}, {"lin318", 318}};
  for (const auto& f : files) {
    const auto inst = read_tsplib(kMtsp + "/" + f.name + ".tsp");
    EXPECT_EQ(inst.name, f.name);
    EXPECT_EQ(inst.dimension, f.dim);
    EXPECT_EQ(static_cast<int>(inst.coords.size()), f.dim);
  }
  const auto eil51 = read_tsplib(kMtsp + "/eil51.tsp");
  EXPECT_EQ(eil51.coords[0], Vec3d(37, 52, 0));
  EXPECT_EQ(eil51.coords[50], Vec3d(30, 40, 0));
  const Problem p = tsplib_problem(eil51, 3);
  EXPECT_EQ(p.depot, 0);
  EXPECT_NEAR(p.cost(0, 1), std::hypot(49 - 37, 49 - 52), 1e-12);  // real-valued, not rounded
  // The trivial bound of mTSPLib (2 x farthest node) for eil51 is 112.07.
  EXPECT_NEAR(makespan_lower_bound(tsplib_problem(eil51, 7)), 112.07, 0.01);
}

TEST(VrpTsplib, ErrorsNameTheLine) {
  const std::string head =
      "NAME : t\nTYPE : TSP\nDIMENSION : 3\nEDGE_WEIGHT_TYPE : EUC_2D\nNODE_COORD_SECTION\n";
  auto err = error_of(write_temp("bad_number.tsp", head + "1 0 0\n2 1 x\n3 2 2\nEOF\n"));
  EXPECT_NE(err.find("bad_number.tsp:7:"), std::string::npos) << err;
  EXPECT_NE(err.find("'x'"), std::string::npos) << err;

  err = error_of(write_temp("missing.tsp", head + "1 0 0\n3 2 2\nEOF\n"));
  EXPECT_NE(err.find("node 2 has no coordinates"), std::string::npos) << err;

  err = error_of(write_temp("dup.tsp", head + "1 0 0\n1 1 1\n3 2 2\nEOF\n"));
  EXPECT_NE(err.find("dup.tsp:7:"), std::string::npos) << err;
  EXPECT_NE(err.find("twice"), std::string::npos) << err;

  err = error_of(write_temp("range.tsp", head + "1 0 0\n9 1 1\n3 2 2\nEOF\n"));
  EXPECT_NE(err.find("range.tsp:7:"), std::string::npos) << err;

  err = error_of(write_temp("fields.tsp", head + "1 0 0\n2 1\n3 2 2\nEOF\n"));
  EXPECT_NE(err.find("fields.tsp:7:"), std::string::npos) << err;

  err = error_of(
      write_temp("type.tsp", "NAME : t\nTYPE : TSP\nDIMENSION : 3\nEDGE_WEIGHT_TYPE : EXPLICIT\n"));
  EXPECT_NE(err.find("type.tsp:4:"), std::string::npos) << err;
  EXPECT_NE(err.find("EXPLICIT"), std::string::npos) << err;

  err = error_of(write_temp("dim.tsp", "NAME : t\nDIMENSION : three\n"));
  EXPECT_NE(err.find("dim.tsp:2:"), std::string::npos) << err;

  err = error_of(write_temp("atsp.tsp", "NAME : t\nTYPE : ATSP\n"));
  EXPECT_NE(err.find("atsp.tsp:2:"), std::string::npos) << err;

  err = error_of(write_temp("junk.tsp", head + "1 0 0\nhello world\n"));
  EXPECT_NE(err.find("junk.tsp:7:"), std::string::npos) << err;

  err = error_of("/nonexistent/file.tsp");
  EXPECT_NE(err.find("cannot open"), std::string::npos) << err;
}

std::string run(const std::string& args, int& rc) {
  const std::string cmd = std::string(SWEEPMAP_CLI_PATH) + " " + args + " 2>&1";
  FILE* pipe = popen(cmd.c_str(), "r");
  std::string out;
  char buf[4096];
  while (std::fgets(buf, sizeof buf, pipe)) out += buf;
  const int status = pclose(pipe);
  rc = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return out;
}

TEST(VrpCli, JsonRoutesUseTsplibIds) {
  if (!std::filesystem::exists(kMtsp + "/eil51.tsp")) GTEST_SKIP() << kMtsp << " absent";
  int rc = 0;
  const auto out =
      run("vrp " + kMtsp + "/eil51.tsp --m 3 --time-limit 0 --iterations 30 --json", rc);
  ASSERT_EQ(rc, 0) << out;
  const auto j = nlohmann::json::parse(out);
  ASSERT_EQ(j["routes"].size(), 3u);
  std::set<int> seen;
  double makespan = 0;
  const auto inst = read_tsplib(kMtsp + "/eil51.tsp");
  for (const auto& r : j["routes"]) {
    ASSERT_GE(r.size(), 2u);
    EXPECT_EQ(r.front().get<int>(), 1);
    EXPECT_EQ(r.back().get<int>(), 1);
    double len = 0;
    for (std::size_t k = 0; k + 1 < r.size(); ++k) {
      const int a = r[k].get<int>(), b = r[k + 1].get<int>();
      len += (inst.coords[a - 1] - inst.coords[b - 1]).norm();
      if (k > 0) {
        EXPECT_TRUE(seen.insert(a).second) << a;
      }
    }
    makespan = std::max(makespan, len);
  }
  EXPECT_EQ(seen.size(), 50u);
  EXPECT_NEAR(makespan, j["makespan"].get<double>(), 1e-6);
  EXPECT_GE(j["makespan"].get<double>(), j["lower_bound"].get<double>());
}

TEST(VrpCli, BadFileExitsTwo) {
  int rc = 0;
  const auto path = write_temp("cli_bad.tsp", "NAME : t\nDIMENSION : -4\n");
  const auto out = run("vrp " + path + " --m 2", rc);
  EXPECT_EQ(rc, 2) << out;
  EXPECT_NE(out.find("cli_bad.tsp:2:"), std::string::npos) << out;
}

}  // namespace
}  // namespace sweepmap::vrp
