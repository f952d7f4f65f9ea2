// Scene loading through assimp into one Z-up, metric, recentred triangle soup.
#include <sweepmap/core/error.hpp>
#include <sweepmap/scene/clean.hpp>
#include <sweepmap/scene/load.hpp>

#include "obj_reader.hpp"

#include <assimp/config.h>
#include <assimp/postprocess.h>
#include <assimp/scene.h>
#include <assimp/Importer.hpp>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <fstream>
#include <system_error>

namespace sweepmap::scene {
namespace fs = std::filesystem;

namespace {

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

[[noreturn]] void fail(const fs::path& path, const std::string& problem) {
  throw InputError("scene file '" + path.string() + "': " + problem);
}

Eigen::Matrix4d to_eigen(const aiMatrix4x4& m) {
  Eigen::Matrix4d e;
  e << m.a1, m.a2, m.a3, m.a4, m.b1, m.b2, m.b3, m.b4, m.c1, m.c2, m.c3, m.c4, m.d1, m.d2, m.d3,
      m.d4;
  return e;
}

/// Rotation taking a Y-up frame (x right, y up, z towards the viewer) to Z-up: (x, y, z) →
/// (x, −z, y).
Eigen::Matrix3d y_up_to_z_up() {
  Eigen::Matrix3d r;
  r << 1, 0, 0, 0, 0, -1, 0, 1, 0;
  return r;
}

template <typename T>
bool meta(const aiScene* scene, const char* key, T& out) {
  return scene->mMetaData && scene->mMetaData->Get(key, out);
}

/// The rotation and unit that make the raw assimp output Z-up metres, and how it was decided.
struct Frame {
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  double unit_m = 1.0;           // applied by us
  double declared_unit_m = 1.0;  // what the file declares (Collada's is applied by assimp)
  std::string rule;
};

Frame fbx_frame(const aiScene* scene) {
  Frame f;
  int up = -1, up_sign = 1, coord = -1, coord_sign = 1;
  const bool has_up = meta(scene, "UpAxis", up) && up >= 0 && up <= 2;
  meta(scene, "UpAxisSign", up_sign);
  const bool has_coord = meta(scene, "CoordAxis", coord) && coord >= 0 && coord <= 2;
  meta(scene, "CoordAxisSign", coord_sign);
  double unit_cm = 0.0;
  float unit_cm_f = 0.f;
  if (meta(scene, "UnitScaleFactor", unit_cm) || meta(scene, "UnitScaleFactor", unit_cm_f)) {
    if (unit_cm == 0.0) unit_cm = unit_cm_f;
  }
  if (unit_cm > 0.0) f.unit_m = unit_cm / 100.0;  // FBX units are centimetres × factor
  f.declared_unit_m = f.unit_m;
  if (has_up && has_coord && up != coord) {
    const Vec3d up_v = Vec3d::Unit(up) * (up_sign < 0 ? -1.0 : 1.0);
    const Vec3d right_v = Vec3d::Unit(coord) * (coord_sign < 0 ? -1.0 : 1.0);
    // Rows: world X = file's right axis, world Z = file's up axis, world Y completes the frame.
    f.rotation.row(0) = right_v.transpose();
    f.rotation.row(2) = up_v.transpose();
    f.rotation.row(1) = up_v.cross(right_v).transpose();
    f.rule = "fbx metadata UpAxis=" + std::to_string(up) + " CoordAxis=" + std::to_string(coord);
  } else {
    f.rule = "fbx without axis metadata: Z-up assumed";
  }
  return f;
}

/// What a Collada file declares in its <asset>: assimp applies both, we only report them.
struct ColladaAsset {
  std::string up_axis = "Y_UP";  // the Collada default
  std::string unit_m = "1";
};

ColladaAsset read_collada_asset(const fs::path& path) {
  ColladaAsset asset;
  std::ifstream in(path, std::ios::binary);
  std::string head(64 * 1024, '\0');
  in.read(head.data(), static_cast<std::streamsize>(head.size()));
  head.resize(static_cast<std::size_t>(in.gcount()));
  const auto tag = head.find("<up_axis>");
  if (tag != std::string::npos) {
    const auto end = head.find("</up_axis>", tag);
    if (end != std::string::npos) asset.up_axis = head.substr(tag + 9, end - tag - 9);
  }
  const auto unit = head.find("<unit");
  if (unit != std::string::npos) {
    const auto meter = head.find("meter=\"", unit);
    if (meter != std::string::npos && meter < head.find('>', unit)) {
      const auto close = head.find('"', meter + 7);
      if (close != std::string::npos) asset.unit_m = head.substr(meter + 7, close - meter - 7);
    }
  }
  return asset;
}

Frame decide_frame(const aiScene* scene, const fs::path& path, const std::string& format,
                   UpAxis up) {
  Frame f;
  if (up == UpAxis::Z) {
    f.rule = "--up z";
  } else if (up == UpAxis::Y) {
    f.rotation = y_up_to_z_up();
    f.rule = "--up y";
  } else if (format == "gltf" || format == "glb") {
    f.rotation = y_up_to_z_up();
    f.rule = "glTF: Y-up by specification";
  } else if (format == "dae") {
    // assimp applies Collada's <unit> and rotates its declared up_axis to Y-up.
    f.rotation = y_up_to_z_up();
    const ColladaAsset asset = read_collada_asset(path);
    f.rule = "collada up_axis " + asset.up_axis + ", unit " + asset.unit_m + " m";
    try {
      f.declared_unit_m = std::stod(asset.unit_m);
    } catch (const std::exception&) {
      f.declared_unit_m = 1.0;
    }
  } else if (format == "fbx") {
    f = fbx_frame(scene);
  } else {
    f.rule = format + " has no axis convention: Z-up assumed (use --up y for Y-up files)";
  }
  // Collada unit: assimp scales the root node itself, so nothing to add here.
  return f;
}

void collect(const aiScene* scene, const aiNode* node, const Eigen::Matrix4d& parent,
             std::vector<Eigen::Matrix4d>& transforms, std::vector<unsigned>& meshes) {
  const Eigen::Matrix4d m = parent * to_eigen(node->mTransformation);
  for (unsigned i = 0; i < node->mNumMeshes; ++i) {
    transforms.push_back(m);
    meshes.push_back(node->mMeshes[i]);
  }
  for (unsigned c = 0; c < node->mNumChildren; ++c) {
    collect(scene, node->mChildren[c], m, transforms, meshes);
  }
}

/// Every format but OBJ: assimp, node transforms applied, converted to Z-up metres.
detail::RawGeometry read_with_assimp(const fs::path& path, const LoadOptions& options,
                                     LoadReport& report) {
  Assimp::Importer importer;
  // Keep Collada's own transforms unless the user overrides the up axis, in which case the raw
  // coordinates are what --up describes.
  importer.SetPropertyBool(AI_CONFIG_IMPORT_COLLADA_IGNORE_UP_DIRECTION,
                           options.up != UpAxis::Auto);
  importer.SetPropertyInteger(AI_CONFIG_PP_SBP_REMOVE, 0);
  const unsigned flags = aiProcess_Triangulate | aiProcess_ValidateDataStructure;
  const aiScene* scene = importer.ReadFile(path.string(), flags);
  if (!scene) {
    std::string msg = importer.GetErrorString();
    if (msg.empty()) msg = "unknown reason";
    fail(path, "not a readable mesh (" + msg + ")");
  }
  if (!scene->mRootNode || scene->mNumMeshes == 0) fail(path, "contains no meshes");

  const Frame frame = decide_frame(scene, path, report.format, options.up);
  report.up_rule = frame.rule;
  report.unit_scale_m = frame.declared_unit_m;
  Eigen::Matrix4d to_world = Eigen::Matrix4d::Identity();
  to_world.topLeftCorner<3, 3>() = frame.rotation * (frame.unit_m * options.scale);

  std::vector<Eigen::Matrix4d> transforms;
  std::vector<unsigned> mesh_ids;
  collect(scene, scene->mRootNode, to_world, transforms, mesh_ids);

  // Gather in double, in the file frame (after axis and unit conversion).
  detail::RawGeometry raw;
  std::vector<Vec3d>& points = raw.points;
  std::vector<Vec3i>& tris = raw.triangles;
  for (std::size_t k = 0; k < mesh_ids.size(); ++k) {
    if (mesh_ids[k] >= scene->mNumMeshes) fail(path, "a node references a missing mesh");
    const aiMesh* am = scene->mMeshes[mesh_ids[k]];
    const Eigen::Matrix4d& m = transforms[k];
    const int base = static_cast<int>(points.size());
    for (unsigned v = 0; v < am->mNumVertices; ++v) {
      const aiVector3D& p = am->mVertices[v];
      const Eigen::Vector4d w = m * Eigen::Vector4d(p.x, p.y, p.z, 1.0);
      const Vec3d q = w.head<3>() / w.w();
      if (!q.allFinite()) {
        fail(path, "vertex " + std::to_string(v) + " of mesh '" + am->mName.C_Str() +
                       "' has a NaN or infinite coordinate");
      }
      points.push_back(q);
    }
    for (unsigned f = 0; f < am->mNumFaces; ++f) {
      const aiFace& face = am->mFaces[f];
      if (face.mNumIndices != 3) {
        ++raw.non_triangles_dropped;
        continue;
      }
      Vec3i t;
      for (int c = 0; c < 3; ++c) {
        if (face.mIndices[c] >= am->mNumVertices) {
          fail(path, "face " + std::to_string(f) + " of mesh '" + am->mName.C_Str() +
                         "' uses vertex index " + std::to_string(face.mIndices[c]) +
                         " but the mesh has only " + std::to_string(am->mNumVertices) +
                         " vertices");
        }
        t[c] = base + static_cast<int>(face.mIndices[c]);
      }
      tris.push_back(t);
    }
    ++report.meshes;
  }

  report.non_triangles_dropped = raw.non_triangles_dropped;
  return raw;
}

/// OBJ: our own double-precision reader; Z-up unless --up y.
detail::RawGeometry read_obj_file(const fs::path& path, const LoadOptions& options,
                                  LoadReport& report) {
  detail::RawGeometry raw = detail::read_obj(path);
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  if (options.up == UpAxis::Y) {
    rotation = y_up_to_z_up();
    report.up_rule = "--up y";
  } else if (options.up == UpAxis::Z) {
    report.up_rule = "--up z";
  } else {
    report.up_rule = "obj has no axis convention: Z-up assumed (use --up y for Y-up files)";
  }
  const Eigen::Matrix3d m = rotation * options.scale;
  for (Vec3d& p : raw.points) p = m * p;
  report.meshes = 1;
  report.non_triangles_dropped = raw.non_triangles_dropped;
  return raw;
}

}  // namespace

UpAxis parse_up_axis(const std::string& text) {
  const std::string t = lower(text);
  if (t == "auto" || t.empty()) return UpAxis::Auto;
  if (t == "z") return UpAxis::Z;
  if (t == "y") return UpAxis::Y;
  throw InputError("--up '" + text + "': expected one of auto, z, y");
}

LoadedScene load_scene(const fs::path& path, const LoadOptions& options) {
  std::error_code ec;
  if (!fs::exists(path, ec)) fail(path, "does not exist");
  if (fs::is_directory(path, ec)) fail(path, "is a directory, not a mesh file");
  {
    std::ifstream probe(path, std::ios::binary);
    if (!probe) fail(path, "cannot be opened for reading (check its permissions)");
    if (fs::file_size(path, ec) == 0) fail(path, "is empty (0 bytes)");
  }
  if (!(options.scale > 0.0) || !std::isfinite(options.scale)) {
    throw InputError("--scale " + std::to_string(options.scale) + ": must be a positive number");
  }

  LoadedScene out;
  out.path = path;
  out.report.format = lower(path.extension().string());
  if (!out.report.format.empty() && out.report.format[0] == '.') {
    out.report.format.erase(0, 1);
  }

  detail::RawGeometry raw = out.report.format == "obj"
                                ? read_obj_file(path, options, out.report)
                                : read_with_assimp(path, options, out.report);
  if (raw.triangles.empty()) fail(path, "contains no triangles");
  std::vector<Vec3d>& points = raw.points;
  std::vector<Vec3i>& tris = raw.triangles;

  Aabb box;
  for (const auto& t : tris) {
    for (int c = 0; c < 3; ++c) box.extend(points[t[c]]);
  }
  const Vec3d extent = box.size();
  if (extent.maxCoeff() > options.max_extent_m) {
    fail(path, "extent " + std::to_string(extent.maxCoeff()) + " m exceeds " +
                   std::to_string(options.max_extent_m) +
                   " m: wrong units? (try --scale 0.01 for centimetres, 0.001 for millimetres)");
  }

  TriangleMesh& mesh = out.mesh;
  if (options.recenter) {
    mesh.origin_m = Vec3d(box.center().x(), box.center().y(), box.min.z());
  }
  mesh.vertices.reserve(points.size());
  for (const auto& p : points) mesh.vertices.push_back((p - mesh.origin_m).cast<float>());
  mesh.triangles = std::move(tris);
  const CleanStats stats = clean_mesh(mesh);
  out.report.vertices_merged = stats.vertices_merged;
  out.report.degenerate_dropped = stats.degenerate_dropped;
  if (mesh.triangles.empty()) fail(path, "every triangle is degenerate (zero area)");
  return out;
}

}  // namespace sweepmap::scene
