// The command line as a user meets it: outputs, JSON keys, exit codes and error messages.
#include "test_util.hpp"

#include <sweepmap/io/image.hpp>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

namespace sweepmap {
namespace {

using test::run_cli;
using test::ScratchDir;

std::string bunker() {
  return (test::data_dir() / "scenes" / "bunker.obj").string();
}
std::string city() {
  return (test::data_dir() / "scenes" / "city.obj").string();
}

TEST(Cli, Version) {
  const auto r = run_cli("--version");
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_NE(r.output.find("sweepmap 0."), std::string::npos) << r.output;
}

TEST(Cli, InfoJsonHasTheDocumentedKeys) {
  const auto r = run_cli("info " + city() + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto j = nlohmann::json::parse(r.output);
  for (const char* key :
       {"triangles", "vertices", "degenerate_dropped", "bounds_min_m", "bounds_max_m", "area_m2"}) {
    EXPECT_TRUE(j.contains(key)) << key;
  }
  EXPECT_GT(j["triangles"].get<int>(), 100);
  EXPECT_NEAR(j["bounds_min_m"][2].get<double>(), 0.0, 1e-6);
}

TEST(Cli, BadInputExitsTwoWithOneLine) {
  ScratchDir dir;
  const auto missing = run_cli("info " + (dir / "none.obj").string());
  EXPECT_EQ(missing.exit_code, 2);
  EXPECT_NE(missing.output.find("none.obj"), std::string::npos) << missing.output;
  EXPECT_NE(missing.output.find("does not exist"), std::string::npos) << missing.output;
  test::write_file(dir / "junk.stl", std::string(300, '\x7f'));
  const auto junk = run_cli("info " + (dir / "junk.stl").string());
  EXPECT_EQ(junk.exit_code, 2) << junk.output;
  EXPECT_NE(junk.output.find("junk.stl"), std::string::npos) << junk.output;
  EXPECT_EQ(run_cli("info " + bunker() + " --up w").exit_code, 2);
  EXPECT_EQ(run_cli("render " + bunker() + " --at 1,2").exit_code, 2);
  EXPECT_EQ(run_cli("render " + bunker() + " --at 1,2,x").exit_code, 2);
  EXPECT_EQ(run_cli("sample " + bunker() + " --density -1").exit_code, 2);
  const auto margin =
      run_cli("recon " + bunker() + " --survey-margin -3 --out " + (dir / "recon").string());
  EXPECT_EQ(margin.exit_code, 2);
  EXPECT_NE(margin.output.find("--survey-margin"), std::string::npos) << margin.output;
  EXPECT_NE(margin.output.find("[0, 100]"), std::string::npos) << margin.output;
  const auto gsd = run_cli("recon " + bunker() + " --gsd 0 --out " + (dir / "recon").string());
  EXPECT_EQ(gsd.exit_code, 2);
  EXPECT_NE(gsd.output.find("--gsd"), std::string::npos) << gsd.output;
  const auto drones =
      run_cli("recon " + bunker() + " --drones 65 --out " + (dir / "recon").string());
  EXPECT_EQ(drones.exit_code, 2);
  EXPECT_NE(drones.output.find("[1, 64]"), std::string::npos) << drones.output;
  const auto fill =
      run_cli("recon " + bunker() + " --edge-fill back --out " + (dir / "recon").string());
  EXPECT_EQ(fill.exit_code, 2);
  EXPECT_NE(fill.output.find("--edge-fill"), std::string::npos) << fill.output;
  EXPECT_FALSE(std::filesystem::exists(dir / "recon"));  // nothing written
  EXPECT_EQ(run_cli("frobnicate").exit_code, 2);
  EXPECT_EQ(run_cli("").exit_code, 2);
}

TEST(Cli, RenderWritesDepthShadedAndNormals) {
  ScratchDir dir;
  const auto r = run_cli("render " + bunker() + " --at 0,0,30 --look 0,-90 --out " +
                         (dir / "r").string() + " -q");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  for (const char* f : {"depth.tiff", "shaded.png", "normals.png"}) {
    EXPECT_TRUE(std::filesystem::exists(dir / "r" / f)) << f;
  }
  int w = 0, h = 0;
  const auto depth = io::read_depth_tiff(dir / "r" / "depth.tiff", w, h);
  ASSERT_EQ(w, 752);
  ASSERT_EQ(h, 480);
  // Straight down from 30 m: the ground at 30 m, the bunker's roof (4.5 m) at 25.5 m.
  float lo = 1e9f, hi = 0.f;
  for (float d : depth) {
    if (!std::isfinite(d)) continue;
    lo = std::min(lo, d);
    hi = std::max(hi, d);
  }
  EXPECT_NEAR(hi, 30.f, 1e-3f);
  EXPECT_NEAR(lo, 24.5f, 1e-3f);  // the raised block's top: 2.5 + 3 = 5.5 m
}

TEST(Cli, SampleWritesObservablePoints) {
  ScratchDir dir;
  const auto out = (dir / "s.ply").string();
  const auto r = run_cli("sample " + bunker() + " --density 2 --out " + out);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("observable"), std::string::npos);
  const std::string ply = test::read_file(out);
  EXPECT_EQ(ply.rfind("ply\n", 0), 0u);
  EXPECT_NE(ply.find("property float nx"), std::string::npos);
}

TEST(Cli, GenerateIsDeterministic) {
  ScratchDir dir;
  ASSERT_EQ(run_cli("generate city --seed 5 --out " + (dir / "a.obj").string()).exit_code, 0);
  ASSERT_EQ(run_cli("generate city --seed 5 --out " + (dir / "b.obj").string()).exit_code, 0);
  ASSERT_EQ(run_cli("generate city --seed 6 --out " + (dir / "c.obj").string()).exit_code, 0);
  EXPECT_EQ(test::read_file(dir / "a.obj"), test::read_file(dir / "b.obj"));
  EXPECT_NE(test::read_file(dir / "a.obj"), test::read_file(dir / "c.obj"));
  EXPECT_EQ(run_cli("generate castle --out " + (dir / "x.obj").string()).exit_code, 2);
}

}  // namespace
}  // namespace sweepmap
