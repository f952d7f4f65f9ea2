// The .smap file: round trip, truncated / corrupt / wrong-version files, MapStats, info text.
#include "map_fixtures.hpp"

#include <sweepmap/core/error.hpp>
#include <sweepmap/map/map_file.hpp>

#include "test_util.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

namespace sweepmap::map {
namespace {

using sweepmap::test::read_file;
using sweepmap::test::ScratchDir;
using sweepmap::test::write_file;

TsdfMap wall_map() {
  TsdfParams p;
  p.voxel_size_m = 0.2;
  p.max_range_m = 30.0;
  p.weight_model = WeightModel::InverseSquare;
  p.best_view_range_m = 18.5;
  TsdfMap map(p);
  map.origin_m = Vec3d(1000.5, -2000.25, 12.0);
  test::integrate_views(
      map, test::make_wall(10.03, 20.0),
      {test::look_from({0, 0, 0}, {1, 0, 0}), test::look_from({0, 3, 1}, {10, 0, 0})});
  return map;
}

/// The message of the InputError that loading `path` throws ("" when it does not throw).
std::string load_error(const std::filesystem::path& path) {
  try {
    load_map(path);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(MapFile, RoundTripKeepsEverything) {
  ScratchDir dir;
  const TsdfMap map = wall_map();
  save_map(map, dir / "wall.smap");
  const TsdfMap back = load_map(dir / "wall.smap");
  EXPECT_EQ(back.origin_m, map.origin_m);
  EXPECT_EQ(back.params().voxel_size_m, map.params().voxel_size_m);
  EXPECT_EQ(back.params().weight_model, WeightModel::InverseSquare);
  EXPECT_EQ(back.params().best_view_range_m, 18.5);
  EXPECT_EQ(back.params().max_range_m, 30.0);
  ASSERT_EQ(back.layer().num_blocks(), map.layer().num_blocks());
  for (const auto& [b, block] : map.layer().blocks()) {
    const auto* other = back.layer().find_block(b);
    ASSERT_NE(other, nullptr);
    for (int li = 0; li < kBlockVoxels; ++li) {
      const TsdfVoxel &x = block->at(li), &y = other->at(li);
      ASSERT_EQ(x.distance_m, y.distance_m);
      ASSERT_EQ(x.weight, y.weight);
      ASSERT_EQ(x.direction_sum, y.direction_sum);
      ASSERT_EQ(x.best_cos_q, y.best_cos_q);
      ASSERT_EQ(x.best_range_cm, y.best_range_cm);
    }
  }
  // Saving again gives the same bytes (deterministic block order).
  save_map(back, dir / "again.smap");
  EXPECT_EQ(read_file(dir / "wall.smap"), read_file(dir / "again.smap"));
}

TEST(MapFile, TruncatedFilesGiveAClearError) {
  ScratchDir dir;
  save_map(wall_map(), dir / "full.smap");
  const std::string bytes = read_file(dir / "full.smap");
  for (const std::size_t size :
       {std::size_t{9}, std::size_t{40}, std::size_t{100}, bytes.size() / 2, bytes.size() - 1}) {
    write_file(dir / "cut.smap", bytes.substr(0, size));
    const std::string msg = load_error(dir / "cut.smap");
    EXPECT_NE(msg.find("truncated"), std::string::npos) << size << ": " << msg;
    EXPECT_NE(msg.find("cut.smap"), std::string::npos) << msg;
  }
}

TEST(MapFile, CorruptFilesGiveAClearError) {
  ScratchDir dir;
  save_map(wall_map(), dir / "full.smap");
  const std::string bytes = read_file(dir / "full.smap");
  for (const std::size_t at :
       {std::size_t{30}, std::size_t{130}, bytes.size() / 2, bytes.size() - 3}) {
    std::string bad = bytes;
    bad[at] = static_cast<char>(bad[at] ^ 0x5A);
    write_file(dir / "bad.smap", bad);
    const std::string msg = load_error(dir / "bad.smap");
    EXPECT_TRUE(msg.find("corrupt") != std::string::npos ||
                msg.find("truncated") != std::string::npos)
        << at << ": " << msg;
  }
  write_file(dir / "long.smap", bytes + "xx");
  EXPECT_NE(load_error(dir / "long.smap").find("corrupt"), std::string::npos);
  write_file(dir / "text.smap", "solid not a map\n");
  EXPECT_NE(load_error(dir / "text.smap").find("not a sweepmap map"), std::string::npos);
  EXPECT_NE(load_error(dir / "absent.smap").find("cannot open"), std::string::npos);
}

TEST(MapFile, WrongVersionIsNamed) {
  ScratchDir dir;
  save_map(wall_map(), dir / "full.smap");
  std::string bytes = read_file(dir / "full.smap");
  bytes[8] = 7;  // version field (little-endian u32 after the 8-byte signature)
  write_file(dir / "v7.smap", bytes);
  const std::string msg = load_error(dir / "v7.smap");
  EXPECT_NE(msg.find("version 7"), std::string::npos) << msg;
}

TEST(MapFile, StatsAndDescription) {
  ScratchDir dir;
  const TsdfMap map = wall_map();
  const MapStats s = compute_stats(map);
  EXPECT_EQ(s.blocks, map.layer().num_blocks());
  EXPECT_GT(s.surface_voxels, 1000u);
  EXPECT_GT(s.free_voxels, s.surface_voxels);
  EXPECT_GE(s.voxels_observed, s.surface_voxels + s.free_voxels);
  EXPECT_GT(s.best_view_voxels, 100u);
  EXPECT_GT(s.bytes, s.blocks * kBlockVoxels * sizeof(TsdfVoxel));
  save_map(map, dir / "wall.smap");
  const std::string text = describe_map_file(dir / "wall.smap", false);
  EXPECT_NE(text.find("surface"), std::string::npos);
  EXPECT_NE(text.find(std::to_string(s.surface_voxels)), std::string::npos);
  const auto j = nlohmann::json::parse(describe_map_file(dir / "wall.smap", true));
  EXPECT_EQ(j["voxel_size_m"].get<double>(), 0.2);
  EXPECT_EQ(j["surface_voxels"].get<std::size_t>(), s.surface_voxels);
  EXPECT_EQ(j["free_voxels"].get<std::size_t>(), s.free_voxels);
  EXPECT_EQ(j["version"].get<std::uint32_t>(), kMapFileVersion);
  // Bounds are in the scene file's frame.
  EXPECT_GT(j["bounds_min_m"][0].get<double>(), 1000.0);
}

}  // namespace
}  // namespace sweepmap::map
