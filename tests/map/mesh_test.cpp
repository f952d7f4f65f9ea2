// Marching cubes: the generated case table, a closed sphere with the right area, PLY output.
#include "map_fixtures.hpp"

#include <sweepmap/core/error.hpp>
#include <sweepmap/map/mesh.hpp>

#include "test_util.hpp"

#include <gtest/gtest.h>

#include <cstring>
#include <set>

namespace sweepmap::map {
namespace {

/// A TSDF filled with the exact signed distance of a sphere within ±3 voxels of its surface.
TsdfMap analytic_sphere(const Vec3d& c, double r, double v) {
  TsdfParams p;
  p.voxel_size_m = v;
  TsdfMap map(p);
  auto& layer = map.layer();
  const double band = 3 * v;
  const Vec3i lo = layer.voxel_index(c - Vec3d::Constant(r + band));
  const Vec3i hi = layer.voxel_index(c + Vec3d::Constant(r + band));
  for (int z = lo.z(); z <= hi.z(); ++z) {
    for (int y = lo.y(); y <= hi.y(); ++y) {
      for (int x = lo.x(); x <= hi.x(); ++x) {
        const Vec3i g(x, y, z);
        const double d = (layer.voxel_center(g) - c).norm() - r;
        if (std::abs(d) > band) continue;
        TsdfVoxel& vox = layer.allocate_block(block_of_voxel(g)).at(local_linear(g));
        vox.distance_m = static_cast<float>(d);
        vox.weight = 1.f;
      }
    }
  }
  return map;
}

TEST(MarchingCubes, GeneratedTableIsConsistent) {
  const auto& table = marching_cubes_table();
  EXPECT_EQ(table[0][0], -1);
  EXPECT_EQ(table[255][0], -1);
  for (int mask = 1; mask < 255; ++mask) {
    int n = 0;
    std::set<int> used;
    while (n < 16 && table[mask][n] >= 0) used.insert(table[mask][n++]);
    EXPECT_EQ(n % 3, 0);
    EXPECT_GE(n, 3) << mask;
    EXPECT_LE(n, 15) << mask;
    // The triangles use exactly the edges whose corners differ in sign.
    std::set<int> crossing;
    for (int e = 0; e < 12; ++e) {
      const auto [a, b] = marching_cubes_edges()[e];
      if (((mask >> a) & 1) != ((mask >> b) & 1)) crossing.insert(e);
    }
    EXPECT_EQ(used, crossing) << mask;
  }
  // One negative corner: one triangle.
  EXPECT_EQ(table[1][3], -1);
}

TEST(MarchingCubes, SphereIsClosedWithTheRightArea) {
  const Vec3d c(0.31, -0.17, 1.05);
  const double r = 2.0, v = 0.1;
  const SurfaceMesh mesh = extract_mesh(analytic_sphere(c, r, v));
  ASSERT_GT(mesh.triangles.size(), 10000u);
  EXPECT_TRUE(mesh.closed());
  const double area = 4.0 * kPi * r * r;
  EXPECT_NEAR(mesh.area_m2(), area, 0.03 * area);
  ASSERT_EQ(mesh.normals.size(), mesh.vertices.size());
  for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
    const Vec3d p = mesh.vertices[i].cast<double>();
    EXPECT_NEAR((p - c).norm(), r, 0.1 * v);
    EXPECT_GT(mesh.normals[i].cast<double>().dot((p - c).normalized()), std::cos(deg2rad(10)));
  }
  // Triangles face outwards (counter-clockwise seen from the free side).
  for (const auto& t : mesh.triangles) {
    const Vec3f n = (mesh.vertices[t[1]] - mesh.vertices[t[0]])
                        .cross(mesh.vertices[t[2]] - mesh.vertices[t[0]]);
    EXPECT_GE(n.cast<double>().dot(mesh.vertices[t[0]].cast<double>() - c),
              -1e-9);  // some have no area
  }
}

TEST(MarchingCubes, IntegratedSphereLiesOnTheSurface) {
  const Vec3d c(3.0, -1.0, 4.0);
  const double r = 2.0, v = 0.1;
  TsdfParams p;
  p.voxel_size_m = v;
  p.max_range_m = 40.0;
  p.no_hit_range_m = 2.0;
  TsdfMap map(p);
  test::integrate_views(map, test::make_sphere(c, r), test::six_views(c, 6.0));
  const SurfaceMesh mesh = extract_mesh(map);
  ASSERT_GT(mesh.triangles.size(), 5000u);
  for (const auto& x : mesh.vertices) EXPECT_NEAR((x.cast<double>() - c).norm(), r, 0.5 * v);
  const double area = 4.0 * kPi * r * r;
  EXPECT_NEAR(mesh.area_m2(), area, 0.03 * area);
}

TEST(MarchingCubes, WritesBinaryPly) {
  sweepmap::test::ScratchDir dir;
  const SurfaceMesh mesh = extract_mesh(analytic_sphere(Vec3d::Zero(), 1.0, 0.2));
  const auto path = dir / "sphere.ply";
  write_ply(mesh, path, Vec3d(100, 200, 0));
  const std::string bytes = sweepmap::test::read_file(path);
  const std::string header_end = "end_header\n";
  const auto pos = bytes.find(header_end);
  ASSERT_NE(pos, std::string::npos);
  const std::string header = bytes.substr(0, pos);
  EXPECT_NE(header.find("format binary_little_endian 1.0"), std::string::npos);
  EXPECT_NE(header.find("element vertex " + std::to_string(mesh.vertices.size())),
            std::string::npos);
  EXPECT_NE(header.find("property float nx"), std::string::npos);
  EXPECT_NE(header.find("element face " + std::to_string(mesh.triangles.size())),
            std::string::npos);
  EXPECT_EQ(bytes.size(),
            pos + header_end.size() + mesh.vertices.size() * 24 + mesh.triangles.size() * 13);
  float x0;
  std::memcpy(&x0, bytes.data() + pos + header_end.size(), 4);
  EXPECT_NEAR(x0, mesh.vertices[0].x() + 100.0, 1e-3);
  EXPECT_THROW(write_ply(mesh, dir / "missing" / "x.ply"), InputError);
}

}  // namespace
}  // namespace sweepmap::map
