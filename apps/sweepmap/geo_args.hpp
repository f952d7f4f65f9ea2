#pragma once
// --geo LAT,LON,ALT and --geo-at X,Y,Z, shared by `sweepmap plan` and `sweepmap export`.
#include "command.hpp"

#include <sweepmap/core/error.hpp>
#include <sweepmap/io/mission_export.hpp>

#include <optional>
#include <string>

namespace sweepmap::cli {

/// The geo origin the flags give (nullopt when --geo is empty). Throws InputError naming the
/// flag on a malformed or out-of-range value.
inline std::optional<io::GeoOrigin> parse_geo_flags(const std::string& geo,
                                                    const std::string& geo_at) {
  if (geo.empty()) return std::nullopt;
  std::vector<double> v;
  try {
    v = parse_numbers(geo, 3, "--geo");
  } catch (const InputError& e) {
    throw InputError(std::string(e.what()) +
                     ": give LAT,LON,ALT in degrees and metres, e.g. --geo 47.3977,8.5456,488");
  }
  const auto at = parse_numbers(geo_at, 3, "--geo-at");
  io::GeoOrigin origin{v[0], v[1], v[2], Vec3d(at[0], at[1], at[2])};
  io::validate_geo_origin(origin, "--geo");
  return origin;
}

}  // namespace sweepmap::cli
