#include <sweepmap/core/error.hpp>
#include <sweepmap/io/atomic_file.hpp>
#include <sweepmap/io/ply.hpp>

#include <cstdio>
#include <fstream>
#include <sstream>

namespace sweepmap::io {
namespace fs = std::filesystem;
namespace {

template <typename T>
void put(std::ofstream& out, T value) {
  out.write(reinterpret_cast<const char*>(&value), sizeof(T));  // little-endian hosts only
}

void finish(std::ofstream& out, const fs::path& path) {
  out.close();
  if (!out) throw InputError("output '" + path.string() + "': write failed (disk full?)");
}

}  // namespace

void write_ply(const fs::path& path, const PointCloud& cloud) {
  const std::size_t n = cloud.positions.size();
  const bool normals = !cloud.normals.empty(), colors = !cloud.colors.empty();
  if ((normals && cloud.normals.size() != n) || (colors && cloud.colors.size() != n)) {
    throw InternalError("write_ply: normals/colours do not match the number of points");
  }
  write_atomically(path, [&](const fs::path& tmp) {
    std::ofstream out(tmp, std::ios::binary);
    out << "ply\nformat binary_little_endian 1.0\ncomment sweepmap\nelement vertex " << n
        << "\nproperty float x\nproperty float y\nproperty float z\n";
    if (normals) out << "property float nx\nproperty float ny\nproperty float nz\n";
    if (colors) out << "property uchar red\nproperty uchar green\nproperty uchar blue\n";
    out << "end_header\n";
    for (std::size_t i = 0; i < n; ++i) {
      for (int k = 0; k < 3; ++k) put(out, static_cast<float>(cloud.positions[i][k]));
      if (normals) {
        for (int k = 0; k < 3; ++k) put(out, cloud.normals[i][k]);
      }
      if (colors) {
        for (int k = 0; k < 3; ++k) put(out, cloud.colors[i][k]);
      }
    }
    finish(out, path);
  });
}

void write_ply(const fs::path& path, const scene::TriangleMesh& mesh,
               const std::vector<Vec3f>& vertex_normals) {
  const bool normals = !vertex_normals.empty();
  if (normals && vertex_normals.size() != mesh.num_vertices()) {
    throw InternalError("write_ply: vertex normals do not match the number of vertices");
  }
  write_atomically(path, [&](const fs::path& tmp) {
    std::ofstream out(tmp, std::ios::binary);
    out << "ply\nformat binary_little_endian 1.0\ncomment sweepmap\nelement vertex "
        << mesh.num_vertices() << "\nproperty float x\nproperty float y\nproperty float z\n";
    if (normals) out << "property float nx\nproperty float ny\nproperty float nz\n";
    out << "element face " << mesh.num_triangles()
        << "\nproperty list uchar int vertex_indices\nend_header\n";
    for (std::size_t i = 0; i < mesh.num_vertices(); ++i) {
      const Vec3d p = mesh.to_file_frame(mesh.vertices[i]);
      for (int k = 0; k < 3; ++k) put(out, static_cast<float>(p[k]));
      if (normals) {
        for (int k = 0; k < 3; ++k) put(out, vertex_normals[i][k]);
      }
    }
    for (const auto& t : mesh.triangles) {
      put(out, static_cast<std::uint8_t>(3));
      for (int k = 0; k < 3; ++k) put(out, static_cast<std::int32_t>(t[k]));
    }
    finish(out, path);
  });
}

void write_obj(const fs::path& path, const scene::TriangleMesh& mesh, const std::string& comment) {
  write_atomically(path, [&](const fs::path& tmp) {
    std::ofstream out(tmp);
    if (!comment.empty()) {
      std::istringstream lines(comment);
      std::string line;
      while (std::getline(lines, line)) out << "# " << line << "\n";
    }
    char buf[96];
    for (const auto& v : mesh.vertices) {
      const Vec3d p = mesh.to_file_frame(v);
      std::snprintf(buf, sizeof buf, "v %.4f %.4f %.4f\n", p.x(), p.y(), p.z());
      out << buf;
    }
    for (const auto& t : mesh.triangles) {
      out << "f " << t[0] + 1 << ' ' << t[1] + 1 << ' ' << t[2] + 1 << '\n';
    }
    finish(out, path);
  });
}

}  // namespace sweepmap::io
