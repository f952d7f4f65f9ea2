// Atomic outputs, PLY/OBJ writers and the depth TIFF round trip.
#include "test_util.hpp"

#include <sweepmap/core/error.hpp>
#include <sweepmap/io/atomic_file.hpp>
#include <sweepmap/io/image.hpp>
#include <sweepmap/io/ply.hpp>
#include <sweepmap/scene/load.hpp>
#include <sweepmap/scene/procedural.hpp>

#include <gtest/gtest.h>

namespace sweepmap::io {
namespace {

using test::ScratchDir;

TEST(AtomicFile, FailedWriterLeavesNothingBehind) {
  ScratchDir dir;
  const auto target = dir / "out.txt";
  EXPECT_THROW(write_atomically(target,
                                [](const std::filesystem::path& tmp) {
                                  test::write_file(tmp, "half");
                                  throw InputError("boom");
                                }),
               InputError);
  EXPECT_FALSE(std::filesystem::exists(target));
  EXPECT_TRUE(std::filesystem::is_empty(dir.path()));  // no temp file left either
  write_text_file(target, "whole");
  EXPECT_EQ(test::read_file(target), "whole");
  EXPECT_THROW(write_text_file(dir / "missing" / "x.txt", "x"), InputError);
}

TEST(Writers, ObjRoundTripKeepsTheFileFrame) {
  ScratchDir dir;
  auto mesh = scene::make_tower({});
  mesh.origin_m = Vec3d(1000.0, -2000.0, 5.0);
  write_obj(dir / "t.obj", mesh, "test");
  const auto back = scene::load_scene(dir / "t.obj");
  EXPECT_EQ(back.mesh.num_triangles(), mesh.num_triangles());
  const Aabb a = mesh.bounds(), b = back.mesh.bounds();
  EXPECT_NEAR((a.min + mesh.origin_m - b.min - back.mesh.origin_m).norm(), 0.0, 1e-3);
  EXPECT_NEAR((a.max + mesh.origin_m - b.max - back.mesh.origin_m).norm(), 0.0, 1e-3);
}

TEST(Writers, PlyPointCloudAndMeshLoadBack) {
  ScratchDir dir;
  PointCloud cloud;
  cloud.positions = {{0, 0, 0}, {1, 2, 3}};
  cloud.normals = {{0, 0, 1}, {1, 0, 0}};
  cloud.colors = {{255, 0, 0}, {0, 255, 0}};
  write_ply(dir / "c.ply", cloud);
  const std::string text = test::read_file(dir / "c.ply");
  EXPECT_NE(text.find("element vertex 2"), std::string::npos);
  EXPECT_NE(text.find("property uchar red"), std::string::npos);
  // header + 2 × (6 floats + 3 bytes)
  EXPECT_EQ(text.size() - text.find("end_header\n") - 11, 2u * (6 * 4 + 3));
  cloud.normals.pop_back();
  EXPECT_THROW(write_ply(dir / "bad.ply", cloud), std::exception);

  const auto bunker = scene::make_bunker({});
  write_ply(dir / "b.ply", bunker);
  const auto back = scene::load_scene(dir / "b.ply");
  EXPECT_EQ(back.mesh.num_triangles(), bunker.num_triangles());
}

TEST(Writers, DepthTiffRoundTrip) {
  ScratchDir dir;
  sim::DepthFrame f;
  f.intrinsics.width_px = 8;
  f.intrinsics.height_px = 4;
  f.depth_m.resize(32);
  f.triangle.assign(32, 0);
  for (int i = 0; i < 32; ++i) f.depth_m[i] = 0.25f * i;
  f.depth_m[5] = std::numeric_limits<float>::infinity();
  write_depth_tiff(dir / "d.tiff", f);
  int w = 0, h = 0;
  const auto back = read_depth_tiff(dir / "d.tiff", w, h);
  ASSERT_EQ(w, 8);
  ASSERT_EQ(h, 4);
  for (int i = 0; i < 32; ++i) {
    if (i == 5) {
      EXPECT_TRUE(std::isinf(back[i]));
    } else {
      EXPECT_FLOAT_EQ(back[i], 0.25f * i);
    }
  }
}

}  // namespace
}  // namespace sweepmap::io
