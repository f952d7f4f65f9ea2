#pragma once
/// \file
/// TSPLIB95 reader for coordinate instances, with the mTSPLib convention (node 1 is the
/// depot, costs are real-valued Euclidean distances, never TSPLIB's rounded integers).

#include <sweepmap/core/types.hpp>
#include <sweepmap/vrp/solver.hpp>

#include <string>
#include <vector>

namespace sweepmap::vrp {

struct TsplibInstance {
  std::string name;              ///< NAME field (the file stem when absent)
  std::string edge_weight_type;  ///< EUC_2D, CEIL_2D or EUC_3D
  int dimension = 0;             ///< number of nodes
  /// Coordinates of nodes 1..dimension (index 0 = TSPLIB node 1); z = 0 for 2D files.
  std::vector<Vec3d> coords;
};

/// Reads a TSPLIB file with a NODE_COORD_SECTION. Throws InputError naming the file, the line
/// and the problem (unknown type, bad number, missing or duplicate node, ...).
TsplibInstance read_tsplib(const std::string& path);

/// Min-max problem under the mTSPLib convention: depot = TSPLIB node 1 (index 0), real-valued
/// Euclidean costs, `vehicles` salesmen. Matrix index i is TSPLIB node i + 1.
Problem tsplib_problem(const TsplibInstance& instance, int vehicles);

}  // namespace sweepmap::vrp
