#pragma once
/// \file
/// Mission exports for real drones and viewers: a QGroundControl `.plan` per drone, CSV files of
/// the trajectory and the photos, and a KML overview (DESIGN §3, "mission exports").
///
///     std::vector<io::ExportDrone> drones = ...;       // e.g. io::make_export_drone(...)
///     io::ExportOptions opt;
///     opt.geo = io::GeoOrigin{47.3977, 8.5456, 488.0};  // where the scene frame's origin is
///     io::write_mission_exports(drones, "out/mission", opt);
///
/// Positions come in the scene file's frame: ENU metres (x east, y north, z up). The geographic
/// conversion treats that frame as the local tangent plane (East-North-Up) of the WGS-84
/// ellipsoid at the geo origin, converted exactly through Earth-centred coordinates (ECEF): no
/// flat-earth approximation in the horizontal. A mesh made in a map projection (heights along
/// the plumb line) differs from the tangent plane by the Earth's curvature, d²/2R: 7 mm at
/// 300 m from the origin, 0.3 m at 2 km, 7.8 m at 10 km; keep scenes under a few km or give an
/// origin near their centre.

#include <sweepmap/core/types.hpp>
#include <sweepmap/sim/flight.hpp>
#include <sweepmap/traj/types.hpp>

#include <cstddef>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace sweepmap::io {

// ---------------------------------------------------------------------------------------------
// Geography

/// Where a point of the scene frame — `anchor_m`, by default the origin (0, 0, 0) — lies on the
/// Earth. `alt_m` is its altitude above mean sea level; the geometry treats it as an ellipsoidal
/// height (over a mission area the geoid–ellipsoid separation is a constant offset, so relative
/// altitudes are unaffected). The tangent plane touches the Earth at the anchor: choose it near
/// the scene (e.g. the take-off point whose GPS position you know), not a far-away map origin.
struct GeoOrigin {
  double lat_deg = 0.0;            ///< WGS-84 latitude, degrees north, |lat| < 90
  double lon_deg = 0.0;            ///< WGS-84 longitude, degrees east, within [-180, 180]
  double alt_m = 0.0;              ///< altitude of the anchor, metres above mean sea level
  Vec3d anchor_m = Vec3d::Zero();  ///< the scene-frame point at lat/lon/alt, metres
};

/// A geographic position: WGS-84 latitude and longitude in degrees, altitude in metres (AMSL, on
/// the same datum as GeoOrigin::alt_m).
struct GeoPoint {
  double lat_deg = 0.0;
  double lon_deg = 0.0;
  double alt_m = 0.0;
};

/// Exact conversion between the scene frame (East-North-Up at the GeoOrigin's anchor) and
/// geodetic coordinates on the WGS-84 ellipsoid (via ECEF). The round trip is exact to well under a
/// millimetre within 100 km. Throws InputError from the constructor when the origin is not a
/// place (latitude outside (-90, 90), longitude outside [-180, 180], non-finite values).
class LocalTangentPlane {
 public:
  explicit LocalTangentPlane(const GeoOrigin& origin);
  GeoPoint to_geo(const Vec3d& scene_m) const;  ///< a scene-frame point (metres) on the Earth
  Vec3d to_local(const GeoPoint& geo) const;    ///< back to the scene frame
  const GeoOrigin& origin() const { return origin_; }

 private:
  GeoOrigin origin_;
  Vec3d origin_ecef_m_;
  Eigen::Matrix3d enu_from_ecef_;  ///< rows: east, north, up unit vectors in ECEF
};

/// Checks a geo origin; throws InputError naming `what` (e.g. "--geo") and the fix.
void validate_geo_origin(const GeoOrigin& origin, const std::string& what);

// ---------------------------------------------------------------------------------------------
// What is exported (neutral of the planner's types)

/// One timed sample of a drone's flight. Angles in degrees (DESIGN §1): yaw from +x towards +y,
/// pitch positive up (−90 looks straight down); the camera's world yaw is yaw + gimbal yaw.
struct ExportSample {
  double t_s = 0.0;
  Vec3d p_m = Vec3d::Zero();    ///< scene frame, metres
  Vec3d v_mps = Vec3d::Zero();  ///< velocity, m/s
  double yaw_deg = 0.0;         ///< body heading
  double gimbal_pitch_deg = -90.0;
  double gimbal_yaw_deg = 0.0;  ///< relative to the body
  int sweep = -1;               ///< the sweep being flown, −1 in transit (or when unknown)
};

/// One photo: when, from where, and the camera's world yaw and pitch.
struct ExportCapture {
  double t_s = 0.0;
  Vec3d p_m = Vec3d::Zero();
  double yaw_deg = 0.0;
  double pitch_deg = -90.0;
};

/// One drone's flight and photos.
struct ExportDrone {
  int id = 0;
  std::vector<ExportSample> samples;  ///< times increasing
  std::vector<ExportCapture> captures;
  /// Camera trigger period for the mission file. ≤ 0: the median spacing of `captures`, or
  /// QgcParams::default_capture_interval_s when there are fewer than two.
  double capture_interval_s = 0.0;
};

/// A planner trajectory (mesh-local frame) and its photos as an ExportDrone in the scene file's
/// frame (local + `origin_m`).
ExportDrone make_export_drone(int id, const std::vector<traj::TrajSample>& samples,
                              const std::vector<sim::Capture>& captures, const Vec3d& origin_m);

// ---------------------------------------------------------------------------------------------
// Waypoints

/// How the 10–20 Hz samples become waypoints and gimbal commands. A mission can only set the
/// gimbal when a waypoint is reached, and the gimbal then slews on its own: so a turn of the
/// planned aim (e.g. the planner's blend towards a facade before a sweep) is commanded once, at
/// the waypoint where it begins, with the aim where it ends; long turns in steps of
/// `gimbal_lead_s`. Where the aim holds, a slow drift is re-commanded every `gimbal_step_deg`.
struct DecimationParams {
  /// Douglas–Peucker tolerance: every sample lies within this distance (metres, 3-D) of the
  /// waypoint polyline.
  double tolerance_m = 0.5;
  double gimbal_step_deg = 5.0;    ///< re-command a holding aim that drifted by more (degrees)
  double gimbal_rate_deg_s = 2.0;  ///< the aim counts as turning above this rate (deg/s)
  double gimbal_lead_s = 1.0;      ///< a turn is commanded in steps of at most this (seconds)
  /// A gimbal command moves to a waypoint kept anyway (a sweep's start or end, another command)
  /// when one lies within this path distance (metres), instead of adding a waypoint.
  double gimbal_snap_m = 1.0;
  /// How the yaw is commanded, hence compared: true (with GimbalCommand::manager_pitchyaw) —
  /// locked to the earth frame on sweeps (the camera's world yaw), relative to the body in
  /// transit; false — always relative to the body (GimbalCommand::mount_control).
  bool lock_yaw_on_sweeps = true;
};

/// A gimbal command: issued when waypoint sample `at` is reached, aiming as sample `aim` (≥ at).
struct GimbalStep {
  std::size_t at = 0;
  std::size_t aim = 0;
};

struct Waypoints {
  /// Sample indices, increasing: the first and last sample, the first and last sample of every
  /// sweep (ExportSample::sweep ≥ 0), every gimbal command's sample, and the points
  /// Douglas–Peucker needs between them.
  std::vector<std::size_t> samples;
  std::vector<GimbalStep> gimbal;  ///< in order; the first at sample 0
};

/// Waypoints and gimbal commands for `samples` (empty for no samples).
Waypoints decimate(const std::vector<ExportSample>& samples, const DecimationParams& params = {});

// ---------------------------------------------------------------------------------------------
// QGroundControl plan

enum class Firmware { px4, ardupilot };  ///< mission.firmwareType 12 (PX4) or 3 (ArduPilot)
/// The gimbal command. `manager_pitchyaw` (default): MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW (1000,
/// gimbal protocol v2). On a sweep its yaw is locked to the earth frame, so the camera stays on
/// the facade whatever the autopilot does with the body; in transit the gimbal follows the body
/// (yaw relative to it), which needs no command per turn. `mount_control`:
/// MAV_CMD_DO_MOUNT_CONTROL (205, deprecated in MAVLink but what older firmware runs), yaw always
/// relative to the body. Either way the waypoints carry the planned body heading (param 4, used by
/// PX4; ArduCopter yaws by its WP_YAW_BEHAVIOR, by default towards the next waypoint, which is
/// about the same along our paths since the planned body faces along the velocity).
enum class GimbalCommand { manager_pitchyaw, mount_control };
enum class EndAction { land, rtl };  ///< MAV_CMD_NAV_LAND at the last sample, or RETURN_TO_LAUNCH

struct QgcParams {
  Firmware firmware = Firmware::px4;
  GimbalCommand gimbal = GimbalCommand::manager_pitchyaw;
  EndAction end = EndAction::land;
  DecimationParams decimation;
  /// Height of the launch point in the scene frame (metres): home sits below the first sample
  /// at this z, and waypoint altitudes are relative to it (MAV_FRAME_GLOBAL_RELATIVE_ALT).
  double home_z_m = 0.0;
  /// A MAV_CMD_DO_CHANGE_SPEED is written when a leg's mean speed differs from the commanded
  /// one by more than this (m/s); speeds are rounded to 0.1 m/s.
  double speed_step_mps = 0.2;
  double default_capture_interval_s = 1.0;  ///< when the drone's photos do not give one
};

/// The QGroundControl plan file (JSON text) of one drone: take-off to the first sample, gimbal
/// aim, camera start (MAV_CMD_IMAGE_START_CAPTURE at the photos' interval), waypoints
/// (MAV_CMD_NAV_WAYPOINT: acceptance radius = the decimation tolerance, the planned body heading)
/// each followed by its gimbal and speed commands (MAV_CMD_DO_CHANGE_SPEED, ground speed, the
/// mean speed of the next leg), camera stop, then land at the last sample or return to launch.
/// Waypoint altitudes are relative to home (frame 3, MAV_FRAME_GLOBAL_RELATIVE_ALT). Throws
/// InputError when the drone has no samples or the origin is invalid.
std::string qgc_plan_json(const ExportDrone& drone, const GeoOrigin& geo,
                          const QgcParams& params = {});

// ---------------------------------------------------------------------------------------------
// CSV and KML

/// `t_s,x_m,y_m,z_m,vx_mps,vy_mps,vz_mps,yaw_deg,gimbal_pitch_deg,gimbal_yaw_deg,sweep`, one row
/// per sample, plus `lat_deg,lon_deg,alt_m` when `geo` is given.
std::string trajectory_csv(const ExportDrone& drone, const std::optional<GeoOrigin>& geo = {});
/// `t_s,x_m,y_m,z_m,yaw_deg,pitch_deg` (world yaw and pitch of the camera), one row per photo,
/// plus `lat_deg,lon_deg,alt_m` when `geo` is given.
std::string captures_csv(const ExportDrone& drone, const std::optional<GeoOrigin>& geo = {});
/// A KML document: one LineString per drone (absolute altitude, every sample) and its start.
std::string mission_kml(const std::vector<ExportDrone>& drones, const GeoOrigin& geo);

// ---------------------------------------------------------------------------------------------
// Files

struct ExportOptions {
  bool qgc = true;  ///< drone_<id>.plan (needs `geo`)
  bool csv = true;  ///< drone_<id>_trajectory.csv, drone_<id>_captures.csv
  bool kml = true;  ///< mission.kml (needs `geo`)
  std::optional<GeoOrigin> geo;
  QgcParams qgc_params;
};

struct ExportResult {
  std::vector<std::filesystem::path> files;  ///< written, in order
  std::vector<std::string> notes;            ///< what was left out and why, one line each
};

/// Writes the chosen files into `dir` (created if needed), each atomically. Everything is
/// generated before the first file is written, so bad input leaves no file. A drone without
/// samples (it stays home) gets CSV headers but no `.plan` (a note says so). Throws InputError
/// when qgc or kml is asked for without a geo origin, on an invalid origin, or when two drones
/// share an id.
ExportResult write_mission_exports(const std::vector<ExportDrone>& drones,
                                   const std::filesystem::path& dir, const ExportOptions& options);

}  // namespace sweepmap::io
