#include <sweepmap/core/error.hpp>
#include <sweepmap/vrp/tsplib.hpp>

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace sweepmap::vrp {
namespace {

std::string trim(const std::string& s) {
  std::size_t a = 0, b = s.size();
  while (a < b && std::isspace(static_cast<unsigned char>(s[a]))) ++a;
  while (b > a && std::isspace(static_cast<unsigned char>(s[b - 1]))) --b;
  return s.substr(a, b - a);
}

std::string upper(std::string s) {
  for (auto& ch : s) ch = static_cast<char>(std::toupper(static_cast<unsigned char>(ch)));
  return s;
}

bool parse_double(const std::string& tok, double& out) {
  const char* b = tok.data();
  const char* e = b + tok.size();
  auto [p, ec] = std::from_chars(b, e, out);
  return ec == std::errc() && p == e && std::isfinite(out);
}

}  // namespace

TsplibInstance read_tsplib(const std::string& path) {
  std::ifstream f(path);
  if (!f) throw InputError(path + ": cannot open the file");
  TsplibInstance inst;
  inst.name = std::filesystem::path(path).stem().string();
  auto fail = [&](int line, const std::string& what) {
    throw InputError(path + ":" + std::to_string(line) + ": " + what);
  };
  std::string line;
  int lineno = 0, coord_dims = 0;
  bool in_coords = false, saw_eof = false;
  std::vector<char> have;
  int count = 0;
  while (std::getline(f, line)) {
    ++lineno;
    const std::string t = trim(line);
    if (t.empty()) continue;
    if (upper(t) == "EOF") {
      saw_eof = true;
      break;
    }
    if (in_coords &&
        (std::isdigit(static_cast<unsigned char>(t[0])) || t[0] == '-' || t[0] == '+')) {
      std::istringstream ss(t);
      std::vector<std::string> tok;
      for (std::string w; ss >> w;) tok.push_back(w);
      if (static_cast<int>(tok.size()) != coord_dims + 1)
        fail(lineno, "expected a node id and " + std::to_string(coord_dims) +
                         " coordinates, found " + std::to_string(tok.size()) + " fields");
      double idd = 0;
      if (!parse_double(tok[0], idd) || idd != std::floor(idd) || idd < 1 || idd > inst.dimension)
        fail(lineno, "node id '" + tok[0] + "' is not an integer in 1.." +
                         std::to_string(inst.dimension) + " (DIMENSION)");
      const int id = static_cast<int>(idd);
      if (have[id - 1]) fail(lineno, "node " + tok[0] + " is listed twice");
      Vec3d p = Vec3d::Zero();
      for (int k = 0; k < coord_dims; ++k)
        if (!parse_double(tok[k + 1], p[k]))
          fail(lineno, "coordinate '" + tok[k + 1] + "' of node " + tok[0] + " is not a number");
      have[id - 1] = 1;
      inst.coords[id - 1] = p;
      ++count;
      continue;
    }
    in_coords = false;
    const auto colon = t.find(':');
    const std::string key = upper(trim(colon == std::string::npos ? t : t.substr(0, colon)));
    const std::string value = colon == std::string::npos ? "" : trim(t.substr(colon + 1));
    if (key == "NODE_COORD_SECTION") {
      if (inst.dimension <= 0) fail(lineno, "NODE_COORD_SECTION before a valid DIMENSION");
      if (coord_dims == 0) fail(lineno, "NODE_COORD_SECTION before EDGE_WEIGHT_TYPE");
      in_coords = true;
    } else if (key == "NAME") {
      inst.name = value;
    } else if (key == "TYPE") {
      if (upper(value) != "TSP")
        fail(lineno, "TYPE '" + value + "' is not supported (only TSP coordinate instances)");
    } else if (key == "DIMENSION") {
      double d = 0;
      if (!parse_double(value, d) || d != std::floor(d) || d < 1 || d > 1e6)
        fail(lineno, "DIMENSION '" + value + "' is not a positive integer");
      inst.dimension = static_cast<int>(d);
      inst.coords.assign(inst.dimension, Vec3d::Zero());
      have.assign(inst.dimension, 0);
    } else if (key == "EDGE_WEIGHT_TYPE") {
      const std::string v = upper(value);
      if (v == "EUC_2D" || v == "CEIL_2D")
        coord_dims = 2;
      else if (v == "EUC_3D")
        coord_dims = 3;
      else
        fail(lineno, "EDGE_WEIGHT_TYPE '" + value +
                         "' is not supported (use EUC_2D, CEIL_2D or EUC_3D coordinates)");
      inst.edge_weight_type = v;
    } else if (key == "COMMENT" || key == "NODE_COORD_TYPE" || key == "DISPLAY_DATA_TYPE") {
      // informative only
    } else {
      fail(lineno, "unexpected line '" + t.substr(0, 40) + "'" +
                       (inst.dimension > 0 && count > 0 ? " inside the coordinates" : ""));
    }
  }
  if (inst.dimension <= 0) throw InputError(path + ": no DIMENSION field");
  if (count == 0) throw InputError(path + ": no NODE_COORD_SECTION with coordinates");
  for (int i = 0; i < inst.dimension; ++i)
    if (!have[i])
      throw InputError(path + ":" + std::to_string(lineno) + ": node " + std::to_string(i + 1) +
                       " has no coordinates (DIMENSION is " + std::to_string(inst.dimension) +
                       ", " + std::to_string(count) + " nodes listed)" +
                       (saw_eof ? "" : "; the file may be truncated"));
  return inst;
}

Problem tsplib_problem(const TsplibInstance& instance, int vehicles) {
  return euclidean_problem(instance.coords, 0, vehicles);
}

}  // namespace sweepmap::vrp
