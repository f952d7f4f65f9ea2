#include <sweepmap/scene/clean.hpp>

#include <cstring>
#include <unordered_map>

namespace sweepmap::scene {
namespace {

struct Key {
  float x, y, z;
  bool operator==(const Key& o) const { return x == o.x && y == o.y && z == o.z; }
};
struct KeyHash {
  std::size_t operator()(const Key& k) const {
    std::uint32_t b[3];
    std::memcpy(b, &k, sizeof b);
    std::uint64_t h = 1469598103934665603ull;
    for (std::uint32_t v : b) h = (h ^ v) * 1099511628211ull;
    return static_cast<std::size_t>(h ^ (h >> 29));
  }
};

}  // namespace

CleanStats clean_mesh(TriangleMesh& mesh, double min_area_m2) {
  CleanStats stats;
  std::unordered_map<Key, int, KeyHash> index;
  index.reserve(mesh.vertices.size());
  std::vector<int> remap(mesh.vertices.size());
  std::vector<Vec3f> unique;
  unique.reserve(mesh.vertices.size());
  for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
    const Vec3f& v = mesh.vertices[i];
    // +0.0 and -0.0 compare equal but hash apart: normalise them first.
    const Key key{v.x() == 0.f ? 0.f : v.x(), v.y() == 0.f ? 0.f : v.y(),
                  v.z() == 0.f ? 0.f : v.z()};
    auto [it, inserted] = index.try_emplace(key, static_cast<int>(unique.size()));
    if (inserted) unique.push_back(v);
    remap[i] = it->second;
  }
  stats.vertices_merged = mesh.vertices.size() - unique.size();
  mesh.vertices = std::move(unique);

  std::vector<Vec3i> kept;
  kept.reserve(mesh.triangles.size());
  for (const Vec3i& t : mesh.triangles) {
    const Vec3i r(remap[t[0]], remap[t[1]], remap[t[2]]);
    if (r[0] == r[1] || r[1] == r[2] || r[0] == r[2]) {
      ++stats.degenerate_dropped;
      continue;
    }
    const Vec3d a = mesh.vertices[r[0]].cast<double>();
    const double area = 0.5 * (mesh.vertices[r[1]].cast<double>() - a)
                                  .cross(mesh.vertices[r[2]].cast<double>() - a)
                                  .norm();
    if (!(area >= min_area_m2)) {
      ++stats.degenerate_dropped;
      continue;
    }
    kept.push_back(r);
  }
  // Drop vertices no kept triangle uses.
  std::vector<int> compact(mesh.vertices.size(), -1);
  std::vector<Vec3f> used;
  used.reserve(mesh.vertices.size());
  for (Vec3i& t : kept) {
    for (int c = 0; c < 3; ++c) {
      int& slot = compact[t[c]];
      if (slot < 0) {
        slot = static_cast<int>(used.size());
        used.push_back(mesh.vertices[t[c]]);
      }
      t[c] = slot;
    }
  }
  mesh.vertices = std::move(used);
  mesh.triangles = std::move(kept);
  mesh.compute_face_normals();
  return stats;
}

}  // namespace sweepmap::scene
