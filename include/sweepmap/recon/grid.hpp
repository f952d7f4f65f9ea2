#pragma once
/// \file
/// The reconnaissance grid of DESIGN §2: a nadir lawn-mower pattern at a fixed altitude over the
/// area of interest, split among K drones so that every drone's flight takes about the same
/// time. Planned from what an operator knows — the area and a flight altitude — never from the
/// mesh.

#include <sweepmap/sim/camera_model.hpp>
#include <sweepmap/sim/flight.hpp>

#include <vector>

namespace sweepmap::recon {

struct ReconParams {
  double gsd_m = 0.05;           ///< wanted ground-sample distance, m/px (sets R = gsd · f)
  double altitude_m = 0.0;       ///< flight altitude (absolute z); ≤ 0: the DESIGN default
  double safety_margin_m = 5.0;  ///< the default altitude clears the highest point by this
  double side_overlap = 0.6;     ///< between neighbouring lanes
  /// Lanes are spaced on the part of the footprint where the ground is seen at resolution
  /// (range ≤ R, incidence below theta_t_deg) rather than on the whole image: the ground at the
  /// image's edges is farther than R when the altitude is close to R.
  bool lanes_for_resolution = true;
  double theta_t_deg = 45.0;
  double front_overlap = 0.7;  ///< between consecutive photos on a lane
  double speed_mps = 5.0;      ///< recon flies faster than the sweeps
  double accel_mps2 = 2.0;
  double yaw_rate_dps = 90.0;
  double sample_hz = 20.0;
  /// Rounded corners flown without stopping: radius half the lane spacing (a U-turn from lane to
  /// lane), at most this and at most `area_margin_m`; 0: stop-and-go, turning in place at every
  /// corner. On an arc the speed is at most sqrt(a·r) (4.5 m/s at 10 m and 2 m/s²).
  double max_turn_radius_m = 10.0;
  /// How far outside the area, horizontally, the operator lets the drones fly. Every lane runs on
  /// past the area's edge by the turn radius, so it is flown straight (and photographed) over the
  /// whole area and the turns lie outside it; the radius is therefore never above this margin
  /// (0: turns in place at the area's edge). The turns are flown at the recon altitude, so the
  /// area's stated highest point (Area::top_z_m) must hold over the area grown by this margin.
  double area_margin_m = 10.0;
  sim::CameraIntrinsics camera;
};

/// The area of interest as an operator gives it: a rectangle in x/y, the ground height and the
/// highest point (both absolute z, metres), and where the drones take off.
struct Area {
  Vec2d min_xy = Vec2d::Zero(), max_xy = Vec2d::Zero();
  double ground_z_m = 0.0;
  double top_z_m = 0.0;
  /// Take-off point (x, y); the depot is there at the recon altitude. Default (NaN): the middle
  /// of the area's south edge.
  Vec2d depot_xy = Vec2d::Constant(std::numeric_limits<double>::quiet_NaN());
};

/// The operator's default area: the x/y box of `bounds` (the scene's bounding box, map frame),
/// its ground height and its top.
inline Area area_from_bounds(const Aabb& bounds, double ground_z_m) {
  Area a;
  a.min_xy = bounds.min.head<2>();
  a.max_xy = bounds.max.head<2>();
  a.ground_z_m = ground_z_m;
  a.top_z_m = bounds.max.z();
  return a;
}

/// One lane of the grid: a straight nadir pass from `start` to `end` (the area's edges) at the
/// recon altitude. With rounded turns the flight runs on by ReconPlan::turn_radius_m past both
/// ends, without photos.
struct Lane {
  Vec3d start = Vec3d::Zero(), end = Vec3d::Zero();
};

struct DroneRecon {
  int id = 0;
  /// Depot → its share of the lanes → depot. Per lane (or part of one): a run-in of the turn
  /// radius on the lane's line, the captured stretch, a run-out.
  std::vector<sim::Waypoint> waypoints;
  int lanes = 0;  ///< lanes (or parts of lanes) flown
  double length_m = 0.0;
  double time_s = 0.0;
  sim::Flight flight;
  std::vector<sim::Capture> captures;
};

struct ReconPlan {
  double altitude_m = 0.0;
  double range_m = 0.0;                                      ///< R = gsd · f, the resolution range
  double footprint_across_m = 0.0, footprint_along_m = 0.0;  ///< on the ground
  /// Across-track width of the ground seen within R and θ_t (the whole footprint when the
  /// altitude is above R: then nothing is at resolution and the image width spaces the lanes).
  double resolved_across_m = 0.0;
  double lane_spacing_m = 0.0, trigger_spacing_m = 0.0;
  /// Radius of the rounded turns (0: stop-and-go). Every flight sample lies within this of the
  /// area (or on the way to the depot).
  double turn_radius_m = 0.0;
  bool lanes_along_x = true;
  Vec3d depot = Vec3d::Zero();
  std::vector<Lane> lanes;         ///< in boustrophedon order
  std::vector<DroneRecon> drones;  ///< K entries; a drone may get nothing when K is large
  double recon_time_s = 0.0;       ///< the longest drone's time
};

/// Voxel size chosen from the scene's size as the thesis did: 0.2 m for scenes up to ~100 m,
/// 0.5 m up to ~300 m (Loarre, ~200 m), 0.7 m beyond (Zurich, ~500 m).
inline double default_voxel_m(double max_extent_m) {
  return max_extent_m <= 100.0 ? 0.2 : (max_extent_m <= 300.0 ? 0.5 : 0.7);
}

/// Closed-form time of a stop-and-go flight through the waypoints, as sim::fly_straight_legs
/// flies it (rest-to-rest legs, turns in place at the yaw rate).
double stop_and_go_time_s(const std::vector<sim::Waypoint>& waypoints, const ReconParams& params);

/// Default altitude (DESIGN §2 Resolution): the higher of ground + 0.8·R and top + margin.
double default_altitude_m(const Area& area, const ReconParams& params);

/// Plans the grid and its split among `drones` drones (≥ 1): contiguous shares of the lanes, cut
/// so that the longest drone's time (estimated with the same flight model it then flies:
/// rounded turns or stop-and-go) is as short as possible. Throws InputError on a degenerate
/// area, an altitude not above the top of the area, or parameters out of range.
ReconPlan plan_recon(const Area& area, int drones, const ReconParams& params = {});

}  // namespace sweepmap::recon
