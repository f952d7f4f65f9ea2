// Marching cubes with a case table generated from face rules, and a binary PLY writer.
#include <sweepmap/core/error.hpp>
#include <sweepmap/map/mesh.hpp>

#include "binary.hpp"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <unordered_map>
#include <utility>

namespace sweepmap::map {
namespace {

using Table = std::array<std::array<std::int8_t, 16>, 256>;
using Edges = std::array<std::array<int, 2>, 12>;

Vec3i corner_offset(int c) {
  return Vec3i(c & 1, (c >> 1) & 1, (c >> 2) & 1);
}

/// Edges 0–3 run along x, 4–7 along y, 8–11 along z; each from the corner with the axis bit 0.
Edges make_edges() {
  Edges edges{};
  int e = 0;
  for (int axis = 0; axis < 3; ++axis) {
    for (int c = 0; c < 8; ++c) {
      if (c & (1 << axis)) continue;
      edges[e++] = {c, c | (1 << axis)};
    }
  }
  return edges;
}

int edge_between(const Edges& edges, int a, int b) {
  for (int e = 0; e < 12; ++e) {
    if ((edges[e][0] == a && edges[e][1] == b) || (edges[e][0] == b && edges[e][1] == a)) return e;
  }
  return -1;
}

/// The four corners of each cube face, counter-clockwise seen from outside the cube.
std::array<std::array<int, 4>, 6> make_faces() {
  std::array<std::array<int, 4>, 6> faces{};
  int f = 0;
  for (int axis = 0; axis < 3; ++axis) {
    for (int side = 0; side < 2; ++side) {
      Vec3d n = Vec3d::Zero();
      n[axis] = side ? 1.0 : -1.0;
      // Right-handed (u, w, n) basis of the face plane.
      const Vec3d u = Vec3d::Unit((axis + 1) % 3) * (side ? 1.0 : -1.0);
      const Vec3d w = n.cross(u);
      std::vector<std::pair<double, int>> around;
      for (int c = 0; c < 8; ++c) {
        if (((c >> axis) & 1) != side) continue;
        const Vec3d p = corner_offset(c).cast<double>() - Vec3d::Constant(0.5);
        around.emplace_back(std::atan2(p.dot(w), p.dot(u)), c);
      }
      std::sort(around.begin(), around.end());
      for (int k = 0; k < 4; ++k) faces[f][k] = around[k].second;
      ++f;
    }
  }
  return faces;
}

/// Builds the 256 cases: on every face, join each crossing where the counter-clockwise walk
/// enters the negative region to the next crossing where it leaves it; chain the segments into
/// loops and fan each loop.
Table make_table() {
  const Edges edges = make_edges();
  const auto faces = make_faces();
  Table table{};
  for (int mask = 0; mask < 256; ++mask) {
    auto neg = [&](int c) { return (mask >> c) & 1; };
    std::array<int, 12> next;
    next.fill(-1);
    for (const auto& face : faces) {
      int enters[2], exits[2], ne = 0, nx = 0;
      int order[4];  // crossing kind by face edge: +1 enter, -1 exit, 0 none
      for (int k = 0; k < 4; ++k) {
        const int a = face[k], b = face[(k + 1) % 4];
        order[k] = neg(a) == neg(b) ? 0 : (neg(b) ? 1 : -1);
      }
      for (int k = 0; k < 4; ++k) {
        if (order[k] != 1) continue;
        // The next exit in counter-clockwise order after this enter.
        for (int s = 1; s < 4; ++s) {
          const int j = (k + s) % 4;
          if (order[j] == -1) {
            const int ea = edge_between(edges, face[k], face[(k + 1) % 4]);
            const int eb = edge_between(edges, face[j], face[(j + 1) % 4]);
            enters[ne++] = ea;
            exits[nx++] = eb;
            break;
          }
        }
      }
      for (int i = 0; i < ne; ++i) next[enters[i]] = exits[i];
    }
    std::array<bool, 12> done{};
    int out = 0;
    for (int start = 0; start < 12; ++start) {
      if (next[start] < 0 || done[start]) continue;
      std::vector<int> loop;
      for (int e = start; e >= 0 && !done[e]; e = next[e]) {
        done[e] = true;
        loop.push_back(e);
      }
      for (std::size_t i = 1; i + 1 < loop.size(); ++i) {
        if (out + 3 >= 16) throw InternalError("marching cubes: case table overflow");
        table[mask][out++] = static_cast<std::int8_t>(loop[0]);
        table[mask][out++] = static_cast<std::int8_t>(loop[i]);
        table[mask][out++] = static_cast<std::int8_t>(loop[i + 1]);
      }
    }
    for (int i = out; i < 16; ++i) table[mask][i] = -1;
  }
  return table;
}

/// Key of a cube edge in the whole grid: its lower corner voxel and its axis.
std::uint64_t edge_key(const Vec3i& g, int axis) {
  constexpr std::int64_t kBias = 1 << 20;
  auto part = [](int x) { return static_cast<std::uint64_t>(x + kBias) & 0xFFFFFull; };
  return (part(g.x()) << 42) | (part(g.y()) << 22) | (part(g.z()) << 2) |
         static_cast<std::uint64_t>(axis);
}

struct BlockOutput {
  std::vector<std::pair<std::uint64_t, Vec3f>> vertices;
  std::vector<std::array<std::uint64_t, 3>> triangles;
};

}  // namespace

const std::array<std::array<std::int8_t, 16>, 256>& marching_cubes_table() {
  static const Table table = make_table();
  return table;
}

const std::array<std::array<int, 2>, 12>& marching_cubes_edges() {
  static const Edges edges = make_edges();
  return edges;
}

double SurfaceMesh::area_m2() const {
  double a = 0.0;
  for (const auto& t : triangles) {
    const Vec3d p0 = vertices[t[0]].cast<double>();
    a +=
        0.5 * (vertices[t[1]].cast<double>() - p0).cross(vertices[t[2]].cast<double>() - p0).norm();
  }
  return a;
}

bool SurfaceMesh::closed() const {
  std::unordered_map<std::uint64_t, int> directed;
  auto key = [](int a, int b) {
    return (static_cast<std::uint64_t>(static_cast<std::uint32_t>(a)) << 32) |
           static_cast<std::uint32_t>(b);
  };
  for (const auto& t : triangles) {
    for (int k = 0; k < 3; ++k) {
      if (++directed[key(t[k], t[(k + 1) % 3])] > 1) return false;
    }
  }
  for (const auto& [k, count] : directed) {
    const int a = static_cast<int>(k >> 32), b = static_cast<int>(k & 0xFFFFFFFFu);
    if (directed.find(key(b, a)) == directed.end()) return false;
  }
  return !triangles.empty();
}

SurfaceMesh extract_mesh(const TsdfMap& tsdf, const MeshParams& params) {
  const TsdfLayer& layer = tsdf.layer();
  const auto& table = marching_cubes_table();
  const auto& edges = marching_cubes_edges();
  const std::vector<Vec3i> blocks = layer.sorted_block_indices();
  std::vector<BlockOutput> outputs(blocks.size());
  const float min_w = std::max(params.min_weight, 0.f);

  tbb::parallel_for(std::size_t{0}, blocks.size(), [&](std::size_t bi) {
    const Vec3i bidx = blocks[bi];
    // This block and its +x/+y/+z neighbours (the cubes reach one voxel into them).
    const TsdfLayer::BlockT* near[8];
    for (int c = 0; c < 8; ++c) near[c] = layer.find_block(bidx + corner_offset(c));
    auto voxel = [&](int x, int y, int z) -> const TsdfVoxel* {
      const int bx = x >= kBlockSide, by = y >= kBlockSide, bz = z >= kBlockSide;
      const TsdfLayer::BlockT* b = near[bx | (by << 1) | (bz << 2)];
      if (!b) return nullptr;
      return &b->at(local_linear(x - bx * kBlockSide, y - by * kBlockSide, z - bz * kBlockSide));
    };
    BlockOutput& out = outputs[bi];
    const float v = static_cast<float>(layer.voxel_size());
    for (int z = 0; z < kBlockSide; ++z) {
      for (int y = 0; y < kBlockSide; ++y) {
        for (int x = 0; x < kBlockSide; ++x) {
          float d[8];
          int mask = 0;
          bool ok = true;
          for (int c = 0; c < 8 && ok; ++c) {
            const Vec3i o = corner_offset(c);
            const TsdfVoxel* vox = voxel(x + o.x(), y + o.y(), z + o.z());
            if (!vox || !vox->observed() || vox->weight < min_w) {
              ok = false;
              break;
            }
            d[c] = vox->distance_m;
            if (d[c] < 0.f) mask |= 1 << c;
          }
          if (!ok || mask == 0 || mask == 255) continue;
          const Vec3i g = bidx * kBlockSide + Vec3i(x, y, z);
          std::uint64_t keys[12];
          for (int e = 0; e < 12; ++e) {
            const int a = edges[e][0], b = edges[e][1];
            if (((mask >> a) & 1) == ((mask >> b) & 1)) continue;
            const int axis = e / 4;
            keys[e] = edge_key(g + corner_offset(a), axis);
            const float t = d[a] / (d[a] - d[b]);
            const Vec3f pa = ((g + corner_offset(a)).cast<float>() + Vec3f::Constant(0.5f)) * v;
            Vec3f p = pa;
            p[axis] += t * v;
            out.vertices.emplace_back(keys[e], p);
          }
          const auto& row = table[mask];
          for (int i = 0; i < 16 && row[i] >= 0; i += 3) {
            out.triangles.push_back({keys[row[i]], keys[row[i + 1]], keys[row[i + 2]]});
          }
        }
      }
    }
  });

  SurfaceMesh mesh;
  std::unordered_map<std::uint64_t, int> index;
  for (const BlockOutput& out : outputs) {
    for (const auto& [key, p] : out.vertices) {
      if (index.emplace(key, static_cast<int>(mesh.vertices.size())).second) {
        mesh.vertices.push_back(p);
      }
    }
  }
  mesh.normals.assign(mesh.vertices.size(), Vec3f::Zero());
  for (const BlockOutput& out : outputs) {
    for (const auto& t : out.triangles) {
      const Vec3i tri(index.at(t[0]), index.at(t[1]), index.at(t[2]));
      if (tri[0] == tri[1] || tri[1] == tri[2] || tri[0] == tri[2]) continue;
      mesh.triangles.push_back(tri);
      const Vec3f n = (mesh.vertices[tri[1]] - mesh.vertices[tri[0]])
                          .cross(mesh.vertices[tri[2]] - mesh.vertices[tri[0]]);
      for (int k = 0; k < 3; ++k) mesh.normals[tri[k]] += n;  // area-weighted
    }
  }
  for (auto& n : mesh.normals) {
    const float len = n.norm();
    n = len > 0.f ? Vec3f(n / len) : Vec3f::UnitZ();
  }
  return mesh;
}

void write_ply(const SurfaceMesh& mesh, const std::filesystem::path& path, const Vec3d& offset_m) {
  std::string bytes =
      "ply\nformat binary_little_endian 1.0\ncomment sweepmap TSDF mesh (metres)\n"
      "element vertex " +
      std::to_string(mesh.vertices.size()) +
      "\nproperty float x\nproperty float y\nproperty float z\n"
      "property float nx\nproperty float ny\nproperty float nz\n"
      "element face " +
      std::to_string(mesh.triangles.size()) +
      "\nproperty list uchar int vertex_indices\nend_header\n";
  bytes.reserve(bytes.size() + mesh.vertices.size() * 24 + mesh.triangles.size() * 13);
  for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
    const Vec3d p = mesh.vertices[i].cast<double>() + offset_m;
    for (int k = 0; k < 3; ++k) detail::put(bytes, static_cast<float>(p[k]));
    const Vec3f n = i < mesh.normals.size() ? mesh.normals[i] : Vec3f::UnitZ();
    for (int k = 0; k < 3; ++k) detail::put(bytes, n[k]);
  }
  for (const auto& t : mesh.triangles) {
    detail::put(bytes, static_cast<std::uint8_t>(3));
    for (int k = 0; k < 3; ++k) detail::put(bytes, static_cast<std::int32_t>(t[k]));
  }
  detail::write_file_atomic(path, bytes);
}

}  // namespace sweepmap::map
