#include "obj_reader.hpp"

#include <sweepmap/core/error.hpp>

#include <charconv>
#include <cmath>
#include <fstream>
#include <string>
#include <string_view>

namespace sweepmap::scene::detail {
namespace {

[[noreturn]] void fail(const std::filesystem::path& path, std::size_t line,
                       const std::string& problem) {
  throw InputError("scene file '" + path.string() + "', line " + std::to_string(line) + ": " +
                   problem);
}

std::string_view next_token(std::string_view& s) {
  std::size_t b = s.find_first_not_of(" \t\r");
  if (b == std::string_view::npos) {
    s = {};
    return {};
  }
  std::size_t e = s.find_first_of(" \t\r", b);
  if (e == std::string_view::npos) e = s.size();
  const std::string_view tok = s.substr(b, e - b);
  s.remove_prefix(e);
  return tok;
}

}  // namespace

RawGeometry read_obj(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError("scene file '" + path.string() + "': cannot be opened for reading");
  RawGeometry g;
  std::string line;
  std::size_t line_no = 0, binary_bytes = 0;
  std::vector<int> poly;
  while (std::getline(in, line)) {
    ++line_no;
    for (unsigned char c : line) {
      if (c == 0 || (c < 32 && c != '\t' && c != '\r')) ++binary_bytes;
    }
    if (binary_bytes > 0) fail(path, line_no, "binary data in a text OBJ file (corrupt file?)");
    std::string_view rest(line);
    const std::string_view key = next_token(rest);
    if (key == "v") {
      Vec3d p;
      for (int k = 0; k < 3; ++k) {
        const std::string_view tok = next_token(rest);
        std::string s(tok);
        char* end = nullptr;
        p[k] = s.empty() ? NAN : std::strtod(s.c_str(), &end);
        if (s.empty() || end != s.c_str() + s.size()) {
          fail(path, line_no, "vertex needs three numbers, got '" + line + "'");
        }
        if (!std::isfinite(p[k])) fail(path, line_no, "vertex coordinate is NaN or infinite");
      }
      g.points.push_back(p);
    } else if (key == "f") {
      poly.clear();
      for (std::string_view tok = next_token(rest); !tok.empty(); tok = next_token(rest)) {
        const std::string_view idx = tok.substr(0, tok.find('/'));
        long value = 0;
        const auto [ptr, ec] = std::from_chars(idx.data(), idx.data() + idx.size(), value);
        if (ec != std::errc() || ptr != idx.data() + idx.size() || value == 0) {
          fail(path, line_no, "bad vertex index '" + std::string(tok) + "'");
        }
        const long n = static_cast<long>(g.points.size());
        const long zero_based = value > 0 ? value - 1 : n + value;
        if (zero_based < 0 || zero_based >= n) {
          fail(path, line_no,
               "face uses vertex " + std::to_string(value) + " but only " + std::to_string(n) +
                   " vertices are defined before it");
        }
        poly.push_back(static_cast<int>(zero_based));
      }
      if (poly.size() < 3) fail(path, line_no, "a face needs at least three vertices");
      for (std::size_t k = 1; k + 1 < poly.size(); ++k) {
        g.triangles.emplace_back(poly[0], poly[k], poly[k + 1]);
      }
    } else if (key == "p" || key == "l") {
      ++g.non_triangles_dropped;
    }
    // vt, vn, vp, o, g, s, usemtl, mtllib, comments: not geometry we need.
  }
  return g;
}

}  // namespace sweepmap::scene::detail
