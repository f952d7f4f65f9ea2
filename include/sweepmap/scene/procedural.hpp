#pragma once
/// \file
/// Procedural scenes written in code, for tests and demos. Every generator is deterministic
/// from its parameters (including the seed). The ground is a single quad at z = 0.

#include <sweepmap/scene/mesh.hpp>

#include <cstdint>
#include <vector>

namespace sweepmap::scene {

/// Appends an axis-aligned box (12 triangles, normals outward).
void add_box(TriangleMesh& mesh, const Vec3d& min, const Vec3d& max);
/// Appends a horizontal quad at height z (2 triangles, normal +Z).
void add_ground(TriangleMesh& mesh, const Vec3d& min_xy, const Vec3d& max_xy, double z = 0.0);

/// A bunker: a block under an overhanging roof slab, and beside it a raised block on four
/// pillars whose underside is open to the air. ~30 × 20 m footprint on a ground square.
struct BunkerParams {
  double block_x_m = 12.0, block_y_m = 8.0, block_z_m = 4.0;
  double roof_overhang_m = 2.0, roof_thickness_m = 0.5;
  double raised_size_m = 6.0, raised_clearance_m = 2.5, raised_height_m = 3.0;
  double ground_m = 40.0;
};
TriangleMesh make_bunker(const BunkerParams& p);

/// A box city: rows × cols buildings of random heights on a ground plane; some stand on an
/// arcade (a recessed ground floor under pillars), some carry a cantilevered overhang.
struct CityParams {
  int rows = 3, cols = 3;
  double lot_m = 16.0;     ///< building footprint side
  double street_m = 10.0;  ///< gap between buildings
  double min_height_m = 6.0, max_height_m = 24.0;
  double arcade_fraction = 0.3, overhang_fraction = 0.3;
  double margin_m = 15.0;  ///< ground beyond the outer buildings
  std::uint64_t seed = 1;
};
TriangleMesh make_box_city(const CityParams& p);
/// The solid boxes make_box_city builds (without the ground), for analytic distance fields.
std::vector<Aabb> box_city_boxes(const CityParams& p);

/// A bridge: a deck on pillars over a ground strip narrower than the deck's clearance allows
/// to hide, so its underside is visible from the open air at the sides.
struct BridgeParams {
  double length_m = 40.0, width_m = 6.0, clearance_m = 8.0, deck_thickness_m = 1.0;
  int pillars = 3;
  double pillar_m = 1.2;
  double ground_width_m = 30.0;
};
TriangleMesh make_bridge(const BridgeParams& p);

/// A tower: a square shaft with a wider tank on top (an overhang seen from below).
struct TowerParams {
  double shaft_m = 4.0, height_m = 25.0, tank_m = 8.0, tank_height_m = 5.0, ground_m = 30.0;
};
TriangleMesh make_tower(const TowerParams& p);

}  // namespace sweepmap::scene
