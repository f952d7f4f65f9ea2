// The scene loader on every format, axes and units, and every kind of bad input.
#include "test_util.hpp"

#include <sweepmap/core/error.hpp>
#include <sweepmap/scene/load.hpp>
#include <sweepmap/scene/stats.hpp>

#include <assimp/material.h>
#include <assimp/scene.h>
#include <assimp/Exporter.hpp>

#include <gtest/gtest.h>

#include <functional>
#include <memory>

namespace sweepmap::scene {
namespace {

using test::ScratchDir;
using test::write_file;

/// A 2 × 3 × 5 m box with a corner at the origin, in Z-up coordinates.
constexpr double kBx = 2.0, kBy = 3.0, kBz = 5.0;

/// Builds an assimp scene of the box; `to_file` maps a Z-up point to the file's convention.
std::unique_ptr<aiScene> box_scene(const std::function<Vec3d(const Vec3d&)>& to_file) {
  auto scene = std::make_unique<aiScene>();
  scene->mRootNode = new aiNode("root");
  scene->mMaterials = new aiMaterial* [1] { new aiMaterial() };
  scene->mNumMaterials = 1;
  scene->mMeshes = new aiMesh* [1] { new aiMesh() };
  scene->mNumMeshes = 1;
  scene->mRootNode->mMeshes = new unsigned[1]{0};
  scene->mRootNode->mNumMeshes = 1;
  aiMesh* mesh = scene->mMeshes[0];
  mesh->mMaterialIndex = 0;
  mesh->mPrimitiveTypes = aiPrimitiveType_TRIANGLE;
  mesh->mNumVertices = 8;
  mesh->mVertices = new aiVector3D[8];
  for (int i = 0; i < 8; ++i) {
    const Vec3d p = to_file(Vec3d((i & 1) * kBx, ((i >> 1) & 1) * kBy, ((i >> 2) & 1) * kBz));
    mesh->mVertices[i] =
        aiVector3D(static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z()));
  }
  const int faces[12][3] = {{0, 2, 3}, {0, 3, 1}, {4, 5, 7}, {4, 7, 6}, {0, 1, 5}, {0, 5, 4},
                            {2, 6, 7}, {2, 7, 3}, {0, 4, 6}, {0, 6, 2}, {1, 3, 7}, {1, 7, 5}};
  mesh->mNumFaces = 12;
  mesh->mFaces = new aiFace[12];
  for (int f = 0; f < 12; ++f) {
    mesh->mFaces[f].mNumIndices = 3;
    mesh->mFaces[f].mIndices = new unsigned[3];
    for (int k = 0; k < 3; ++k) mesh->mFaces[f].mIndices[k] = static_cast<unsigned>(faces[f][k]);
  }
  return scene;
}

Vec3d identity(const Vec3d& p) {
  return p;
}
Vec3d z_up_to_y_up(const Vec3d& p) {
  return Vec3d(p.x(), p.z(), -p.y());
}

void expect_box(const LoadedScene& s, const std::string& what) {
  SCOPED_TRACE(what);
  const SceneStats st = compute_stats(s.mesh);
  EXPECT_EQ(st.triangles, 12u);
  EXPECT_EQ(st.vertices, 8u);
  const Vec3d e = st.bounds_file_m.size();
  EXPECT_NEAR(e.x(), kBx, 1e-4);
  EXPECT_NEAR(e.y(), kBy, 1e-4);
  EXPECT_NEAR(e.z(), kBz, 1e-4);
  EXPECT_NEAR(st.area_m2, 2 * (kBx * kBy + kBx * kBz + kBy * kBz), 1e-3);
  EXPECT_NEAR(st.ground_height_m, st.bounds_file_m.min.z(), 1e-4);
}

struct FormatCase {
  const char* exporter;
  const char* ext;
  bool y_up;  // the format's convention: the exporter writes Y-up coordinates
};

class LoaderFormats : public ::testing::TestWithParam<FormatCase> {};

TEST_P(LoaderFormats, BoxComesBackZUpInMetres) {
  const FormatCase c = GetParam();
  ScratchDir dir;
  const auto scene = box_scene(c.y_up ? z_up_to_y_up : identity);
  Assimp::Exporter exporter;
  const auto path = dir / (std::string("box.") + c.ext);
  ASSERT_EQ(exporter.Export(scene.get(), c.exporter, path.string()), AI_SUCCESS)
      << exporter.GetErrorString();
  const LoadedScene loaded = load_scene(path);
  expect_box(loaded, c.exporter);
  // The box stands upright: its height is along Z whatever the file's convention.
  EXPECT_GT(loaded.mesh.bounds().size().z(), 4.9);
}

INSTANTIATE_TEST_SUITE_P(
    AllFormats, LoaderFormats,
    ::testing::Values(FormatCase{"obj", "obj", false}, FormatCase{"ply", "ply", false},
                      FormatCase{"plyb", "ply", false}, FormatCase{"stl", "stl", false},
                      FormatCase{"stlb", "stl", false}, FormatCase{"gltf2", "gltf", true},
                      FormatCase{"glb2", "glb", true}, FormatCase{"collada", "dae", true}),
    [](const auto& p) { return std::string(p.param.exporter); });

/// Replaces the value of an ASCII FBX GlobalSettings integer/double property.
std::string set_fbx_property(std::string text, const std::string& name, const std::string& type,
                             const std::string& kind, const std::string& value) {
  const std::string key = "P: \"" + name + "\", \"" + type + "\", \"" + kind + "\", \"\", ";
  const auto at = text.find(key);
  EXPECT_NE(at, std::string::npos) << name;
  if (at == std::string::npos) return text;
  const auto end = text.find('\n', at);
  return text.replace(at + key.size(), end - at - key.size(), value);
}

TEST(Loader, FbxAxisAndUnitMetadata) {
  ScratchDir dir;
  Assimp::Exporter exporter;
  // assimp's exporter declares Y-up and UnitScaleFactor 1, i.e. centimetres.
  const auto y_up = box_scene(z_up_to_y_up);
  ASSERT_EQ(exporter.Export(y_up.get(), "fbxa", (dir / "cm.fbx").string()), AI_SUCCESS);
  const auto cm = load_scene(dir / "cm.fbx");
  EXPECT_NEAR(cm.report.unit_scale_m, 0.01, 1e-12);
  EXPECT_NEAR(cm.mesh.bounds().size().x(), 0.01 * kBx, 1e-6);
  EXPECT_NEAR(cm.mesh.bounds().size().y(), 0.01 * kBy, 1e-6);
  EXPECT_NEAR(cm.mesh.bounds().size().z(), 0.01 * kBz, 1e-6);
  // The same file declaring metres (UnitScaleFactor 100).
  const std::string text = test::read_file(dir / "cm.fbx");
  write_file(dir / "m.fbx", set_fbx_property(text, "UnitScaleFactor", "double", "Number", "100"));
  expect_box(load_scene(dir / "m.fbx"), "fbx in metres");
  // A Z-up file: UpAxis 2, front axis Y.
  const auto z_up = box_scene(identity);
  ASSERT_EQ(exporter.Export(z_up.get(), "fbxa", (dir / "z.fbx").string()), AI_SUCCESS);
  std::string z = test::read_file(dir / "z.fbx");
  z = set_fbx_property(z, "UnitScaleFactor", "double", "Number", "100");
  z = set_fbx_property(z, "UpAxis", "int", "Integer", "2");
  z = set_fbx_property(z, "FrontAxis", "int", "Integer", "1");
  z = set_fbx_property(z, "FrontAxisSign", "int", "Integer", "-1");
  write_file(dir / "z2.fbx", z);
  const auto zs = load_scene(dir / "z2.fbx");
  expect_box(zs, "fbx z-up");
  EXPECT_NE(zs.report.up_rule.find("UpAxis=2"), std::string::npos) << zs.report.up_rule;
}

TEST(Loader, UpAndScaleOptions) {
  ScratchDir dir;
  const auto scene = box_scene(z_up_to_y_up);  // a Y-up OBJ, as many tools write them
  Assimp::Exporter exporter;
  ASSERT_EQ(exporter.Export(scene.get(), "obj", (dir / "y.obj").string()), AI_SUCCESS);
  LoadOptions opt;
  const auto as_z = load_scene(dir / "y.obj", opt);
  EXPECT_NEAR(as_z.mesh.bounds().size().z(), kBy, 1e-4);  // taken as Z-up: lying on its side
  opt.up = UpAxis::Y;
  opt.scale = 0.5;
  const auto as_y = load_scene(dir / "y.obj", opt);
  const Vec3d e = as_y.mesh.bounds().size();
  EXPECT_NEAR(e.x(), 0.5 * kBx, 1e-4);
  EXPECT_NEAR(e.y(), 0.5 * kBy, 1e-4);
  EXPECT_NEAR(e.z(), 0.5 * kBz, 1e-4);
  EXPECT_EQ(parse_up_axis("Y"), UpAxis::Y);
  EXPECT_THROW(parse_up_axis("x"), InputError);
}

// A Collada file in inches, Z-up, with nested node transforms and one geometry instanced twice.
constexpr const char* kNestedCollada = R"(<?xml version="1.0" encoding="utf-8"?>
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
  <asset><unit name="inch" meter="0.0254"/><up_axis>Z_UP</up_axis></asset>
  <library_geometries>
    <geometry id="tri" name="tri"><mesh>
      <source id="tri-pos">
        <float_array id="tri-pos-array" count="9">0 0 0 100 0 0 0 100 0</float_array>
        <technique_common><accessor source="#tri-pos-array" count="3" stride="3">
          <param name="X" type="float"/><param name="Y" type="float"/><param name="Z" type="float"/>
        </accessor></technique_common>
      </source>
      <vertices id="tri-vtx"><input semantic="POSITION" source="#tri-pos"/></vertices>
      <triangles count="1"><input semantic="VERTEX" source="#tri-vtx" offset="0"/><p>0 1 2</p></triangles>
    </mesh></geometry>
  </library_geometries>
  <library_visual_scenes>
    <visual_scene id="scene">
      <node id="outer"><translate>1000 0 0</translate>
        <node id="inner"><scale>2 2 2</scale><translate>0 0 50</translate>
          <instance_geometry url="#tri"/>
        </node>
      </node>
      <node id="turned"><rotate>0 0 1 90</rotate><instance_geometry url="#tri"/></node>
    </visual_scene>
  </library_visual_scenes>
  <scene><instance_visual_scene url="#scene"/></scene>
</COLLADA>
)";

TEST(Loader, ColladaNestedTransformsAndUnits) {
  ScratchDir dir;
  write_file(dir / "nested.dae", kNestedCollada);
  const LoadedScene s = load_scene(dir / "nested.dae");
  const SceneStats st = compute_stats(s.mesh);
  ASSERT_EQ(st.triangles, 2u);
  // inner: 2 × (p + (0,0,50)) + (1000,0,0) inches; turned: p rotated 90° about Z.
  const double in = 0.0254;
  EXPECT_NEAR(st.bounds_file_m.min.x(), -100 * in, 1e-4);
  EXPECT_NEAR(st.bounds_file_m.min.y(), 0.0, 1e-4);
  EXPECT_NEAR(st.bounds_file_m.min.z(), 0.0, 1e-4);
  EXPECT_NEAR(st.bounds_file_m.max.x(), 1200 * in, 1e-4);
  EXPECT_NEAR(st.bounds_file_m.max.y(), 200 * in, 1e-4);
  EXPECT_NEAR(st.bounds_file_m.max.z(), 100 * in, 1e-4);
  EXPECT_NEAR(st.area_m2, 0.5 * std::pow(200 * in, 2) + 0.5 * std::pow(100 * in, 2), 1e-4);
  EXPECT_NE(s.report.up_rule.find("Z_UP"), std::string::npos) << s.report.up_rule;
  EXPECT_NEAR(s.report.unit_scale_m, in, 1e-12);
}

TEST(Loader, RecentresInDoubleAndKeepsTheOffset) {
  ScratchDir dir;
  // A 1 cm triangle in national-grid coordinates: float alone would smear it.
  write_file(dir / "grid.obj",
             "v 85000.00 446000.00 2.0\nv 85000.01 446000.00 2.0\nv 85000.00 446000.01 2.0\n"
             "f 1 2 3\n");
  const LoadedScene s = load_scene(dir / "grid.obj");
  ASSERT_EQ(s.mesh.num_triangles(), 1u);
  EXPECT_NEAR(s.mesh.area(0), 0.5e-4, 1e-7);
  EXPECT_NEAR(s.mesh.origin_m.x(), 85000.005, 1e-6);
  EXPECT_NEAR(s.mesh.origin_m.y(), 446000.005, 1e-6);
  EXPECT_NEAR(s.mesh.to_file_frame(s.mesh.vertices[0]).x(), 85000.0, 1e-5);
  EXPECT_LT(s.mesh.bounds().max.cwiseAbs().maxCoeff(), 0.01);
}

TEST(Loader, JoinsVerticesAndDropsDegenerateTriangles) {
  ScratchDir dir;
  write_file(dir / "d.obj",
             "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 0 0\nv 2 0 0\n"
             "f 1 2 3\nf 3 4 1\nf 1 2 5\nf 2 4 3\n");  // f3: collinear; f4: repeated corner
  const LoadedScene s = load_scene(dir / "d.obj");
  EXPECT_EQ(s.mesh.num_triangles(), 2u);
  EXPECT_EQ(s.report.degenerate_dropped, 2u);
  EXPECT_EQ(s.mesh.num_vertices(), 3u);
  EXPECT_GE(s.report.vertices_merged, 1u);
  for (const auto& n : s.mesh.face_normals) EXPECT_NEAR(n.norm(), 1.0, 1e-6);
}

/// Loading must fail with an InputError whose message names the file and the problem.
void expect_input_error(const std::filesystem::path& path, const std::string& needle,
                        const LoadOptions& opt = {}) {
  try {
    load_scene(path, opt);
    ADD_FAILURE() << "no error for " << path;
  } catch (const InputError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find(path.string()), std::string::npos) << msg;
    EXPECT_NE(msg.find(needle), std::string::npos) << "wanted '" << needle << "' in: " << msg;
  } catch (const std::exception& e) {
    ADD_FAILURE() << "wrong exception type for " << path << ": " << e.what();
  }
}

TEST(LoaderErrors, MissingEmptyAndDirectory) {
  ScratchDir dir;
  expect_input_error(dir / "nope.obj", "does not exist");
  write_file(dir / "empty.obj", "");
  expect_input_error(dir / "empty.obj", "empty");
  std::filesystem::create_directory(dir / "folder.obj");
  expect_input_error(dir / "folder.obj", "directory");
}

TEST(LoaderErrors, GarbageBytes) {
  ScratchDir dir;
  std::string garbage;
  std::mt19937 rng(3);
  for (int i = 0; i < 4096; ++i) garbage.push_back(static_cast<char>(rng() & 0xFF));
  for (const char* ext : {"obj", "ply", "stl", "dae", "glb", "fbx", "bin"}) {
    const auto path = dir / (std::string("garbage.") + ext);
    write_file(path, garbage);
    try {
      load_scene(path);
      ADD_FAILURE() << "garbage ." << ext << " loaded";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(path.string()), std::string::npos) << e.what();
    }
  }
}

TEST(LoaderErrors, IndexOutOfRangeNanAndHugeExtent) {
  ScratchDir dir;
  write_file(dir / "index.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n");
  try {
    load_scene(dir / "index.obj");
    ADD_FAILURE() << "out-of-range face index accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("index.obj"), std::string::npos) << e.what();
  }
  write_file(dir / "nan.obj", "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n");
  try {
    load_scene(dir / "nan.obj");
    ADD_FAILURE() << "NaN coordinate accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("nan.obj"), std::string::npos) << e.what();
  }
  write_file(dir / "huge.obj", "v 0 0 0\nv 200000 0 0\nv 0 1 0\nf 1 2 3\n");
  expect_input_error(dir / "huge.obj", "exceeds");
  write_file(dir / "points.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n");
  try {
    load_scene(dir / "points.obj");
    ADD_FAILURE() << "a file without faces loaded";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("points.obj"), std::string::npos) << e.what();
  }
  LoadOptions bad_scale;
  bad_scale.scale = -1.0;
  write_file(dir / "ok.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  EXPECT_THROW(load_scene(dir / "ok.obj", bad_scale), InputError);
}

TEST(LoaderErrors, TruncatedBinaryFiles) {
  ScratchDir dir;
  const auto scene = box_scene(identity);
  Assimp::Exporter exporter;
  for (const auto& [id, ext] :
       {std::pair{"stlb", "stl"}, std::pair{"plyb", "ply"}, std::pair{"glb2", "glb"}}) {
    const auto full = dir / (std::string("full.") + ext);
    ASSERT_EQ(exporter.Export(scene.get(), id, full.string()), AI_SUCCESS);
    const std::string bytes = test::read_file(full);
    const auto cut = dir / (std::string("cut.") + ext);
    write_file(cut, bytes.substr(0, bytes.size() * 2 / 3));
    try {
      const auto s = load_scene(cut);
      // A truncated file must never come back as a silently smaller box.
      ADD_FAILURE() << "truncated " << ext << " loaded with " << s.mesh.num_triangles()
                    << " triangles";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(cut.string()), std::string::npos) << e.what();
    }
  }
}

}  // namespace
}  // namespace sweepmap::scene
