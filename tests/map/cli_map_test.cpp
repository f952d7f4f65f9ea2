// The map and mesh commands end to end on a small OBJ scene.
#include "test_util.hpp"

#include <sweepmap/map/map_file.hpp>

#include <gtest/gtest.h>

namespace sweepmap::map {
namespace {

using sweepmap::test::run_cli;
using sweepmap::test::ScratchDir;
using sweepmap::test::write_file;

/// A 40 m ground square with a 6 × 4 × 5 m block on it, as OBJ text.
std::string scene_obj() {
  std::string s = "v -20 -20 0\nv 20 -20 0\nv 20 20 0\nv -20 20 0\nf 1 2 3\nf 1 3 4\n";
  const double x0 = -3, x1 = 3, y0 = -2, y1 = 2, z1 = 5;
  for (int i = 0; i < 8; ++i) {
    s += "v " + std::to_string(i & 1 ? x1 : x0) + " " + std::to_string(i & 2 ? y1 : y0) + " " +
         std::to_string(i & 4 ? z1 : 0.0) + "\n";
  }
  // Corners 5..12 (1-based): bottom 5-8, top 9-12.
  s += "f 9 10 12\nf 9 12 11\nf 5 6 10\nf 5 10 9\nf 7 11 12\nf 7 12 8\n"
       "f 5 9 11\nf 5 11 7\nf 6 8 12\nf 6 12 10\n";
  return s;
}

TEST(MapCli, MapThenMeshThenDescribe) {
  ScratchDir dir;
  write_file(dir / "scene.obj", scene_obj());
  write_file(dir / "poses.csv",
             "x,y,z,yaw_deg,pitch_deg\n0,0,20,0,-90\n-12,0,8,0,-30\n12,0,8,180,-30\n"
             "# a comment\n0,-12,8,90,-30\n");
  const auto map_path = dir / "out.smap";
  const auto r =
      run_cli("map " + (dir / "scene.obj").string() + " --poses " + (dir / "poses.csv").string() +
              " --voxel 0.25 --max-range 40 --out " + map_path.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const TsdfMap map = load_map(map_path);
  EXPECT_EQ(map.voxel_size(), 0.25);
  EXPECT_NEAR(map.params().best_view_range_m, 0.05 * 448.1, 0.1);
  const MapStats s = compute_stats(map);
  EXPECT_GT(s.surface_voxels, 5000u);
  // The roof (z = 5 in the file frame) is a zero crossing of the map.
  const TsdfVoxel* above = map.observed_voxel_at(Vec3d(0.1, 0.1, 5.1) - map.origin_m);
  const TsdfVoxel* below = map.observed_voxel_at(Vec3d(0.1, 0.1, 4.9) - map.origin_m);
  ASSERT_NE(above, nullptr);
  ASSERT_NE(below, nullptr);
  EXPECT_GT(above->distance_m, 0.f);
  EXPECT_LT(below->distance_m, 0.f);

  const auto mesh_path = dir / "out.ply";
  const auto m = run_cli("mesh " + map_path.string() + " --out " + mesh_path.string());
  ASSERT_EQ(m.exit_code, 0) << m.output;
  EXPECT_EQ(sweepmap::test::read_file(mesh_path).rfind("ply\n", 0), 0u);
  EXPECT_NE(describe_map_file(map_path, false).find("surface"), std::string::npos);
}

TEST(MapCli, BadInputsExitTwoWithTheReason) {
  ScratchDir dir;
  write_file(dir / "scene.obj", scene_obj());
  write_file(dir / "bad.csv", "0,0,20,0,-90\n1,2,three,0,-90\n");
  auto r = run_cli("map " + (dir / "scene.obj").string() + " --poses " +
                   (dir / "bad.csv").string() + " --out " + (dir / "x.smap").string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("line 2"), std::string::npos) << r.output;
  EXPECT_FALSE(std::filesystem::exists(dir / "x.smap"));
  write_file(dir / "pitch.csv", "0,0,20,0,-120\n");
  r = run_cli("map " + (dir / "scene.obj").string() + " --poses " + (dir / "pitch.csv").string() +
              " --out " + (dir / "x.smap").string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("pitch"), std::string::npos) << r.output;
  write_file(dir / "broken.smap", "SWEEPMAP\x01");
  r = run_cli("mesh " + (dir / "broken.smap").string() + " --out " + (dir / "m.ply").string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("truncated"), std::string::npos) << r.output;
  EXPECT_FALSE(std::filesystem::exists(dir / "m.ply"));
}

}  // namespace
}  // namespace sweepmap::map
