#pragma once
/// \file
/// Descent layers of the recon: lower nadir grids flown where the first grid saw no ground.
///
/// The first grid flies above the area's stated top, so in a scene much taller than the
/// resolution range (a village in a valley between rocky hills) the cameras' depth range does
/// not reach the low ground: the prior holds the hill tops and free air, nothing else. A real
/// survey team would fly lower there; the drones can, because the recon's own rays carved the air
/// below them free. Each descent layer is a lawn-mower grid at a lower altitude, flown only
/// where the prior map (never the mesh) shows the flight is clear of surfaces *and* unknown
/// space by a margin, and only over columns where no surface has been seen yet. A drone reaches
/// each stretch straight down from the first grid's altitude (which clears the stated top) and
/// climbs back the same way, unless a straight line at the layer's altitude is clear.

#include <sweepmap/map/tsdf.hpp>
#include <sweepmap/recon/grid.hpp>

#include <vector>

namespace sweepmap::recon {

struct DescentParams {
  int max_layers = 4;        ///< layers below the first grid at most; 0: none
  double step_m = 0.0;       ///< altitude drop per layer; 0: 0.6 × the prior's depth range
  double clearance_m = 5.0;  ///< distance every flown point keeps from surfaces and unknown space
  double cell_m = 2.0;       ///< columns of the "ground seen" grid
  double min_stretch_m = 10.0;  ///< shorter photographed stretches are not flown
};

/// One photographed stretch of a descent lane, at the layer's altitude.
struct DescentStretch {
  Vec3d start = Vec3d::Zero(), end = Vec3d::Zero();
};

struct DescentLayer {
  double altitude_m = 0.0;
  double lane_spacing_m = 0.0, trigger_spacing_m = 0.0;
  std::vector<DescentStretch> stretches;  ///< in flying order (boustrophedon)
  /// Per drone: its position → its contiguous share of the stretches → the depot, or above the
  /// share's last stretch (empty: no share).
  std::vector<std::vector<sim::Waypoint>> waypoints;
};

/// Where the drones are when a layer starts.
struct DescentFleet {
  std::vector<double> busy_s;     ///< per drone: time flown before this layer (empty: all 0)
  std::vector<Vec3d> position_m;  ///< per drone: where it is (empty: all at the depot)
  bool return_to_depot = true;    ///< shares end at the depot, else above their last stretch
};

/// Plans the descent layer at `altitude_m` (absolute z) on the prior `map` for `drones` drones.
/// `top` is the first grid (its altitude, depot and lane direction); `depth_range_m` the range
/// of the prior's depth. A layer with no stretch has no waypoints. The stretches are split so
/// that the recon as a whole ends soonest given `fleet`: a share starts where its drone is and
/// after the time it has already flown. A position other than the depot must be at the first
/// grid's altitude (the end of an earlier layer's share).
DescentLayer plan_descent_layer(const map::TsdfMap& map, const Area& area, const ReconPlan& top,
                                double altitude_m, double depth_range_m, int drones,
                                const ReconParams& grid, const DescentParams& params,
                                const DescentFleet& fleet = {});

/// Columns (cell_m × cell_m, over the area) still to be seen: no observed surface voxel in them,
/// and not seen free down to the ground either (the void beside a scene). Row-major over
/// ceil(extent / cell) cells, x fastest.
std::vector<bool> unseen_columns(const map::TsdfMap& map, const Area& area, double cell_m, int& nx,
                                 int& ny);

}  // namespace sweepmap::recon
