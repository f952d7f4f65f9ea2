// Mission exports: QGroundControl plan, CSV and KML from timed samples (see the header).
#include <sweepmap/core/error.hpp>
#include <sweepmap/io/atomic_file.hpp>
#include <sweepmap/io/mission_export.hpp>
#include <sweepmap/version.hpp>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iterator>
#include <limits>
#include <set>
#include <utility>

namespace sweepmap::io {
namespace {

using Json = nlohmann::json;

// WGS-84 ellipsoid.
constexpr double kA = 6378137.0;
constexpr double kF = 1.0 / 298.257223563;
constexpr double kE2 = kF * (2.0 - kF);  // first eccentricity squared

Vec3d ecef_of(double lat_rad, double lon_rad, double h_m) {
  const double s = std::sin(lat_rad), c = std::cos(lat_rad);
  const double n = kA / std::sqrt(1.0 - kE2 * s * s);  // prime vertical radius
  return {(n + h_m) * c * std::cos(lon_rad), (n + h_m) * c * std::sin(lon_rad),
          (n * (1.0 - kE2) + h_m) * s};
}

/// ECEF to geodetic by fixed-point iteration on the latitude; converges to far below a
/// micrometre in a handful of steps for points near the surface (we never go near the poles).
void geodetic_of(const Vec3d& e, double& lat_rad, double& lon_rad, double& h_m) {
  lon_rad = std::atan2(e.y(), e.x());
  const double p = std::hypot(e.x(), e.y());
  lat_rad = std::atan2(e.z(), p * (1.0 - kE2));
  for (int it = 0; it < 10; ++it) {
    const double s = std::sin(lat_rad);
    const double n = kA / std::sqrt(1.0 - kE2 * s * s);
    h_m = p / std::cos(lat_rad) - n;
    const double next = std::atan2(e.z(), p * (1.0 - kE2 * n / (n + h_m)));
    const bool done = std::abs(next - lat_rad) < 1e-15;
    lat_rad = next;
    if (done) break;
  }
  const double s = std::sin(lat_rad);
  h_m = p / std::cos(lat_rad) - kA / std::sqrt(1.0 - kE2 * s * s);
}

double wrap180(double deg) {
  double d = std::fmod(deg, 360.0);
  if (d > 180.0) d -= 360.0;
  if (d <= -180.0) d += 360.0;
  return d;
}

/// Our yaw (from +x = east towards +y = north) as a compass heading (from north, clockwise).
double heading_deg(double yaw_deg) {
  double h = std::fmod(90.0 - yaw_deg, 360.0);
  if (h < 0.0) h += 360.0;
  return h;
}

/// `v` rounded to `decimals` places (dividing, so 1.9 prints as 1.9; never −0).
double round_to(double v, int decimals) {
  const double scale = std::pow(10.0, decimals);
  return std::round(v * scale) / scale + 0.0;
}

/// Whether the gimbal's yaw at sample `s` is commanded locked to the earth (on sweeps, when
/// `lock_on_sweeps`) rather than relative to the body; `commanded_yaw` is that yaw (degrees).
bool yaw_locked(const ExportSample& s, bool lock_on_sweeps) {
  return lock_on_sweeps && s.sweep >= 0;
}
double commanded_yaw(const ExportSample& s, bool lock_on_sweeps) {
  return yaw_locked(s, lock_on_sweeps) ? s.yaw_deg + s.gimbal_yaw_deg : s.gimbal_yaw_deg;
}

/// The largest change of the commanded aim between two samples (degrees); +inf where the yaw
/// switches between earth-locked and body-relative.
double aim_change(const ExportSample& a, const ExportSample& b, bool lock_on_sweeps) {
  if (yaw_locked(a, lock_on_sweeps) != yaw_locked(b, lock_on_sweeps)) {
    return std::numeric_limits<double>::infinity();
  }
  return std::max(
      std::abs(a.gimbal_pitch_deg - b.gimbal_pitch_deg),
      std::abs(wrap180(commanded_yaw(a, lock_on_sweeps) - commanded_yaw(b, lock_on_sweeps))));
}

/// The gimbal commands (see DecimationParams).
std::vector<GimbalStep> gimbal_steps(const std::vector<ExportSample>& s,
                                     const DecimationParams& p) {
  const std::size_t n = s.size();
  const bool lock = p.lock_yaw_on_sweeps;
  std::vector<GimbalStep> g;
  std::size_t held = 0;
  auto command = [&](std::size_t at, std::size_t aim) {
    if (!g.empty() && g.back().at == at) g.pop_back();  // a later aim for the same waypoint
    g.push_back({at, aim});
    held = aim;
  };
  auto turning = [&](std::size_t i) {  // the segment i → i + 1
    const double dt = std::max(s[i + 1].t_s - s[i].t_s, 1e-3);
    return aim_change(s[i], s[i + 1], lock) > p.gimbal_rate_deg_s * dt;
  };
  // The end of the turn that starts at sample `from`, or of its first gimbal_lead_s.
  auto turn_end = [&](std::size_t from) {
    std::size_t j = from + 1;
    while (j + 1 < n && turning(j) && yaw_locked(s[j + 1], lock) == yaw_locked(s[from], lock) &&
           s[j + 1].t_s - s[from].t_s <= p.gimbal_lead_s) {
      ++j;
    }
    return j;
  };
  command(0, 0);
  std::size_t i = 0;
  while (i + 1 < n) {
    const bool locked_now = yaw_locked(s[i], lock), locked_next = yaw_locked(s[i + 1], lock);
    if (!locked_now && locked_next) {  // a sweep begins: lock the aim on its first sample
      command(i + 1, i + 1);
      ++i;
    } else if (locked_now && !locked_next) {  // a sweep ends: turn away from its last sample
      const std::size_t j = i + 2 < n && turning(i + 1) ? turn_end(i + 1) : i + 1;
      command(i, j);
      i = j;
    } else if (turning(i)) {
      const std::size_t j = turn_end(i);
      command(i, j);
      i = j;
    } else {
      if (aim_change(s[i + 1], s[held], lock) > p.gimbal_step_deg) command(i + 1, i + 1);
      ++i;
    }
  }
  return g;
}

Waypoints decimate_detail(const std::vector<ExportSample>& s, const DecimationParams& p) {
  Waypoints d;
  const std::size_t n = s.size();
  if (n == 0) return d;
  std::set<std::size_t> keep{0, n - 1};
  for (std::size_t i = 1; i < n; ++i) {
    if (s[i].sweep == s[i - 1].sweep) continue;
    if (s[i].sweep >= 0) keep.insert(i);          // a sweep starts
    if (s[i - 1].sweep >= 0) keep.insert(i - 1);  // a sweep ends
  }
  // Gimbal commands ride on a waypoint already kept within gimbal_snap_m along the path rather
  // than adding one a few centimetres from it.
  std::vector<double> arc(n, 0.0);
  for (std::size_t i = 1; i < n; ++i) arc[i] = arc[i - 1] + (s[i].p_m - s[i - 1].p_m).norm();
  const std::vector<GimbalStep> steps = gimbal_steps(s, p);  // `at` strictly increasing
  for (std::size_t k = 0; k < steps.size(); ++k) {
    GimbalStep g = steps[k];
    // Forward only as far as the next command (which then supersedes this one), so the commands
    // stay in order.
    const std::size_t limit = k + 1 < steps.size() ? steps[k + 1].at : n;
    const auto after = keep.lower_bound(g.at);  // exists: the last sample is kept
    std::size_t nearest = g.at;
    double gap = std::numeric_limits<double>::infinity();
    if (*after <= limit) nearest = *after, gap = arc[*after] - arc[g.at];
    if (after != keep.begin() && arc[g.at] - arc[*std::prev(after)] < gap) {
      nearest = *std::prev(after), gap = arc[g.at] - arc[nearest];
    }
    if (gap <= p.gimbal_snap_m) {
      g.at = nearest;
      g.aim = std::max(g.aim, g.at);
    } else {
      keep.insert(g.at);
    }
    if (!d.gimbal.empty() && d.gimbal.back().at == g.at) d.gimbal.pop_back();  // superseded
    d.gimbal.push_back(g);
  }
  // Douglas–Peucker between consecutive kept points: every sample ends within the tolerance of
  // the segment between the waypoints that bracket it.
  const std::vector<std::size_t> fixed(keep.begin(), keep.end());
  std::vector<std::pair<std::size_t, std::size_t>> stack;
  for (std::size_t k = 0; k + 1 < fixed.size(); ++k) stack.emplace_back(fixed[k], fixed[k + 1]);
  while (!stack.empty()) {
    const auto [a, b] = stack.back();
    stack.pop_back();
    double worst = -1.0;
    std::size_t at = a;
    for (std::size_t i = a + 1; i < b; ++i) {
      const double dist = point_segment_distance(s[i].p_m, s[a].p_m, s[b].p_m);
      if (dist > worst) worst = dist, at = i;
    }
    if (worst > p.tolerance_m) {
      keep.insert(at);
      stack.emplace_back(a, at);
      stack.emplace_back(at, b);
    }
  }
  d.samples.assign(keep.begin(), keep.end());
  return d;
}

double capture_interval(const ExportDrone& d, double fallback_s) {
  if (d.capture_interval_s > 0.0) return d.capture_interval_s;
  std::vector<double> dt;
  for (std::size_t i = 1; i < d.captures.size(); ++i) {
    const double v = d.captures[i].t_s - d.captures[i - 1].t_s;
    if (v > 0.0) dt.push_back(v);
  }
  if (dt.empty()) return fallback_s;
  std::nth_element(dt.begin(), dt.begin() + dt.size() / 2, dt.end());
  return round_to(dt[dt.size() / 2], 2);
}

/// Builds the items list of a plan; doJumpId is the 1-based sequence number.
class Items {
 public:
  /// A command at a position (MAV_FRAME_GLOBAL_RELATIVE_ALT).
  void nav(int command, double p1, double p2, double p3, double p4, const GeoPoint& g,
           double rel_alt_m) {
    push(command, 3,
         {num(p1), num(p2), num(p3), num(p4), g.lat_deg, g.lon_deg, round_to(rel_alt_m, 3)});
  }
  /// A command without a position (MAV_FRAME_MISSION).
  void cmd(int command, double p1 = 0, double p2 = 0, double p3 = 0, double p4 = 0, double p5 = 0,
           double p6 = 0, double p7 = 0) {
    push(command, 2, {num(p1), num(p2), num(p3), num(p4), num(p5), num(p6), num(p7)});
  }
  Json take() { return std::move(items_); }

 private:
  static Json num(double v) { return std::isfinite(v) ? Json(v) : Json(nullptr); }  // NaN: null
  void push(int command, int frame, Json params) {
    items_.push_back({{"type", "SimpleItem"},
                      {"autoContinue", true},
                      {"command", command},
                      {"doJumpId", static_cast<int>(items_.size()) + 1},
                      {"frame", frame},
                      {"params", std::move(params)}});
  }
  Json items_ = Json::array();
};

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
// MAVLink command and enum values used below.
constexpr int kNavWaypoint = 16, kNavRtl = 20, kNavLand = 21, kNavTakeoff = 22;
constexpr int kDoChangeSpeed = 178, kDoMountControl = 205, kDoGimbalPitchYaw = 1000;
constexpr int kImageStart = 2000, kImageStop = 2001;
constexpr int kMountModeMavlinkTargeting = 2, kGimbalFlagYawLock = 16, kSpeedTypeGround = 1;

void gimbal_item(Items& items, const ExportSample& s, GimbalCommand mode) {
  const double pitch = round_to(s.gimbal_pitch_deg, 1);
  // Relative to the body, positive to the right (clockwise): our yaw is counter-clockwise.
  const double relative_yaw = round_to(wrap180(-s.gimbal_yaw_deg), 1);
  if (mode == GimbalCommand::mount_control) {
    items.cmd(kDoMountControl, pitch, 0, relative_yaw, 0, 0, 0, kMountModeMavlinkTargeting);
  } else if (yaw_locked(s, true)) {
    // Locked to the earth frame: degrees from north, clockwise, within (-180, 180].
    const double yaw = round_to(wrap180(heading_deg(s.yaw_deg + s.gimbal_yaw_deg)), 1);
    items.cmd(kDoGimbalPitchYaw, pitch, yaw, kNaN, kNaN, kGimbalFlagYawLock, 0, 0);
  } else {
    items.cmd(kDoGimbalPitchYaw, pitch, relative_yaw, kNaN, kNaN, 0, 0, 0);
  }
}

void check_not_empty(const ExportDrone& d) {
  if (d.samples.empty()) {
    throw InputError("drone " + std::to_string(d.id) +
                     ": no trajectory samples, nothing to export as a mission");
  }
}

std::string fmt(const char* f, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, f, v);
  return buf;
}

std::string geo_columns(const LocalTangentPlane& ltp, const Vec3d& p) {
  const GeoPoint g = ltp.to_geo(p);
  return "," + fmt("%.9f", g.lat_deg) + "," + fmt("%.9f", g.lon_deg) + "," + fmt("%.3f", g.alt_m);
}

std::string xml_escape(const std::string& s) {
  std::string out;
  for (char c : s) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

}  // namespace

// ---------------------------------------------------------------------------------------------

void validate_geo_origin(const GeoOrigin& o, const std::string& what) {
  const std::string given =
      fmt("%.9g", o.lat_deg) + "," + fmt("%.9g", o.lon_deg) + "," + fmt("%.9g", o.alt_m);
  if (!std::isfinite(o.lat_deg) || !std::isfinite(o.lon_deg) || !std::isfinite(o.alt_m) ||
      !o.anchor_m.allFinite()) {
    throw InputError(what + " '" + given + "': latitude, longitude and altitude must be numbers");
  }
  if (std::abs(o.lat_deg) >= 90.0) {
    throw InputError(what + " '" + given +
                     "': latitude must be within -90..90 degrees (and not a pole); give "
                     "LAT,LON,ALT with the latitude first");
  }
  if (std::abs(o.lon_deg) > 180.0) {
    throw InputError(what + " '" + given + "': longitude must be within -180..180 degrees");
  }
  if (o.alt_m < -1000.0 || o.alt_m > 10000.0) {
    throw InputError(what + " '" + given +
                     "': altitude must be metres above sea level, within -1000..10000");
  }
}

LocalTangentPlane::LocalTangentPlane(const GeoOrigin& origin) : origin_(origin) {
  validate_geo_origin(origin, "geo origin");
  const double lat = deg2rad(origin.lat_deg), lon = deg2rad(origin.lon_deg);
  origin_ecef_m_ = ecef_of(lat, lon, origin.alt_m);
  const double sl = std::sin(lat), cl = std::cos(lat), so = std::sin(lon), co = std::cos(lon);
  enu_from_ecef_ << -so, co, 0.0,  //
      -sl * co, -sl * so, cl,      //
      cl * co, cl * so, sl;
}

GeoPoint LocalTangentPlane::to_geo(const Vec3d& scene_m) const {
  const Vec3d e = origin_ecef_m_ + enu_from_ecef_.transpose() * (scene_m - origin_.anchor_m);
  double lat, lon, h;
  geodetic_of(e, lat, lon, h);
  return {rad2deg(lat), rad2deg(lon), h};
}

Vec3d LocalTangentPlane::to_local(const GeoPoint& g) const {
  const Vec3d e = ecef_of(deg2rad(g.lat_deg), deg2rad(g.lon_deg), g.alt_m);
  return enu_from_ecef_ * (e - origin_ecef_m_) + origin_.anchor_m;
}

ExportDrone make_export_drone(int id, const std::vector<traj::TrajSample>& samples,
                              const std::vector<sim::Capture>& captures, const Vec3d& origin_m) {
  ExportDrone d;
  d.id = id;
  d.samples.reserve(samples.size());
  for (const auto& s : samples) {
    d.samples.push_back(
        {s.t_s, s.p + origin_m, s.v, s.yaw_deg, s.gimbal_pitch_deg, s.gimbal_yaw_deg, s.sweep});
  }
  d.captures.reserve(captures.size());
  for (const auto& c : captures) {
    d.captures.push_back(
        {c.t_s, c.pose.position_m + origin_m, c.pose.world_yaw_deg(), c.pose.gimbal_pitch_deg});
  }
  return d;
}

Waypoints decimate(const std::vector<ExportSample>& samples, const DecimationParams& params) {
  return decimate_detail(samples, params);
}

std::string qgc_plan_json(const ExportDrone& drone, const GeoOrigin& geo, const QgcParams& prm) {
  check_not_empty(drone);
  const LocalTangentPlane ltp(geo);
  const auto& s = drone.samples;
  DecimationParams dprm = prm.decimation;
  dprm.lock_yaw_on_sweeps = prm.gimbal == GimbalCommand::manager_pitchyaw;
  const Waypoints dec = decimate_detail(s, dprm);
  const std::vector<std::size_t>& wp = dec.samples;

  const Vec3d home_m(s.front().p_m.x(), s.front().p_m.y(), prm.home_z_m);
  const GeoPoint home = ltp.to_geo(home_m);
  auto rel_alt = [&](const GeoPoint& g) { return g.alt_m - home.alt_m; };

  // Mean speed of every leg between waypoints.
  std::vector<double> leg_speed(wp.size(), 0.0);
  double max_speed = 0.0;
  for (std::size_t k = 0; k + 1 < wp.size(); ++k) {
    const double len = (s[wp[k + 1]].p_m - s[wp[k]].p_m).norm();
    const double dt = s[wp[k + 1]].t_s - s[wp[k]].t_s;
    leg_speed[k] = dt > 0.0 && len > 0.05 ? round_to(len / dt, 1) : 0.0;
    max_speed = std::max(max_speed, leg_speed[k]);
  }
  if (max_speed <= 0.0) max_speed = 1.0;

  Items items;
  double speed_now = kNaN;
  auto speed_for_leg = [&](std::size_t k) {
    if (k + 1 >= wp.size() || leg_speed[k] < 0.1) return;
    if (std::isfinite(speed_now) && std::abs(leg_speed[k] - speed_now) <= prm.speed_step_mps) {
      return;
    }
    speed_now = leg_speed[k];
    items.cmd(kDoChangeSpeed, kSpeedTypeGround, speed_now, -1, 0);
  };
  std::size_t next_gimbal = 0;  // every gimbal command sits at a waypoint, in order
  auto gimbal_at = [&](std::size_t sample) {
    while (next_gimbal < dec.gimbal.size() && dec.gimbal[next_gimbal].at == sample) {
      gimbal_item(items, s[dec.gimbal[next_gimbal].aim], prm.gimbal);
      ++next_gimbal;
    }
  };

  // Take off to the first sample, aim the gimbal, start the camera.
  const GeoPoint start = ltp.to_geo(s.front().p_m);
  items.nav(kNavTakeoff, 0, 0, 0, kNaN, start, rel_alt(start));
  gimbal_at(0);
  items.cmd(kImageStart, 0, capture_interval(drone, prm.default_capture_interval_s), 0, 0);
  speed_for_leg(0);
  for (std::size_t k = 1; k < wp.size(); ++k) {
    const ExportSample& w = s[wp[k]];
    const GeoPoint g = ltp.to_geo(w.p_m);
    // Acceptance radius = the tolerance, so the autopilot does not cut the corners it keeps.
    items.nav(kNavWaypoint, 0, prm.decimation.tolerance_m, 0, round_to(heading_deg(w.yaw_deg), 1),
              g, rel_alt(g));
    gimbal_at(wp[k]);
    speed_for_leg(k);
  }
  items.cmd(kImageStop, 0);
  if (prm.end == EndAction::land) {
    const GeoPoint end = ltp.to_geo(s.back().p_m);
    items.nav(kNavLand, 0, 0, 0, kNaN, end, 0.0);
  } else {
    items.cmd(kNavRtl);
  }

  Json mission;
  mission["version"] = 2;
  mission["firmwareType"] = prm.firmware == Firmware::px4 ? 12 : 3;
  mission["vehicleType"] = 2;  // MAV_TYPE_QUADROTOR
  mission["cruiseSpeed"] = max_speed;
  mission["hoverSpeed"] = max_speed;
  mission["globalPlanAltitudeMode"] = 1;  // relative to home, as every item's frame says
  mission["plannedHomePosition"] = {home.lat_deg, home.lon_deg, round_to(home.alt_m, 3)};
  mission["items"] = items.take();
  Json plan;
  plan["fileType"] = "Plan";
  plan["version"] = 1;
  plan["groundStation"] = std::string("sweepmap ") + kVersion;
  plan["mission"] = std::move(mission);
  plan["geoFence"] = {{"circles", Json::array()}, {"polygons", Json::array()}, {"version", 2}};
  plan["rallyPoints"] = {{"points", Json::array()}, {"version", 2}};
  return plan.dump(2) + "\n";
}

std::string trajectory_csv(const ExportDrone& d, const std::optional<GeoOrigin>& geo) {
  std::optional<LocalTangentPlane> ltp;
  if (geo) ltp.emplace(*geo);
  std::string out =
      "t_s,x_m,y_m,z_m,vx_mps,vy_mps,vz_mps,yaw_deg,gimbal_pitch_deg,gimbal_yaw_deg,sweep";
  out += ltp ? ",lat_deg,lon_deg,alt_m\n" : "\n";
  char buf[256];
  for (const auto& s : d.samples) {
    std::snprintf(buf, sizeof buf, "%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%d", s.t_s,
                  s.p_m.x(), s.p_m.y(), s.p_m.z(), s.v_mps.x(), s.v_mps.y(), s.v_mps.z(), s.yaw_deg,
                  s.gimbal_pitch_deg, s.gimbal_yaw_deg, s.sweep);
    out += buf;
    if (ltp) out += geo_columns(*ltp, s.p_m);
    out += '\n';
  }
  return out;
}

std::string captures_csv(const ExportDrone& d, const std::optional<GeoOrigin>& geo) {
  std::optional<LocalTangentPlane> ltp;
  if (geo) ltp.emplace(*geo);
  std::string out = "t_s,x_m,y_m,z_m,yaw_deg,pitch_deg";
  out += ltp ? ",lat_deg,lon_deg,alt_m\n" : "\n";
  char buf[160];
  for (const auto& c : d.captures) {
    std::snprintf(buf, sizeof buf, "%.3f,%.3f,%.3f,%.3f,%.3f,%.3f", c.t_s, c.p_m.x(), c.p_m.y(),
                  c.p_m.z(), c.yaw_deg, c.pitch_deg);
    out += buf;
    if (ltp) out += geo_columns(*ltp, c.p_m);
    out += '\n';
  }
  return out;
}

std::string mission_kml(const std::vector<ExportDrone>& drones, const GeoOrigin& geo) {
  const LocalTangentPlane ltp(geo);
  // KML colours are aabbggrr.
  static const char* kColors[] = {"ff0000e6", "ffe67300", "ff00b400", "ff00a5ff",
                                  "ffb400b4", "ffb4b400", "ff0000b4", "ff646464"};
  std::string out =
      "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
      "<kml xmlns=\"http://www.opengis.net/kml/2.2\">\n<Document>\n"
      "<name>" +
      xml_escape(std::string("sweepmap ") + kVersion + " mission") + "</name>\n";
  char buf[128];
  for (std::size_t k = 0; k < drones.size(); ++k) {
    const ExportDrone& d = drones[k];
    const std::string id = std::to_string(d.id);
    out += "<Style id=\"drone" + id + "\"><LineStyle><color>" + kColors[k % 8] +
           "</color><width>3</width></LineStyle></Style>\n";
    if (d.samples.empty()) continue;
    out += "<Placemark><name>drone " + id + "</name><styleUrl>#drone" + id +
           "</styleUrl>\n<LineString><altitudeMode>absolute</altitudeMode><coordinates>\n";
    for (const auto& s : d.samples) {
      const GeoPoint g = ltp.to_geo(s.p_m);
      std::snprintf(buf, sizeof buf, "%.9f,%.9f,%.3f\n", g.lon_deg, g.lat_deg, g.alt_m);
      out += buf;
    }
    out += "</coordinates></LineString></Placemark>\n";
    const GeoPoint g = ltp.to_geo(d.samples.front().p_m);
    std::snprintf(buf, sizeof buf, "%.9f,%.9f,%.3f", g.lon_deg, g.lat_deg, g.alt_m);
    out += "<Placemark><name>drone " + id +
           " start</name><Point><altitudeMode>absolute</altitudeMode><coordinates>" + buf +
           "</coordinates></Point></Placemark>\n";
  }
  out += "</Document>\n</kml>\n";
  return out;
}

ExportResult write_mission_exports(const std::vector<ExportDrone>& drones,
                                   const std::filesystem::path& dir, const ExportOptions& opt) {
  if ((opt.qgc || opt.kml) && !opt.geo) {
    throw InputError(
        "mission export: the QGroundControl plan and the KML need the geographic position of "
        "the scene's origin: give it (--geo LAT,LON,ALT) or export CSV only");
  }
  if (opt.geo) validate_geo_origin(*opt.geo, "geo origin");
  std::set<int> ids;
  for (const auto& d : drones) {
    if (!ids.insert(d.id).second) {
      throw InputError("mission export: two drones have id " + std::to_string(d.id) +
                       "; every drone needs its own id (its files are named after it)");
    }
  }
  // Everything in memory first: an error leaves no file behind.
  ExportResult result;
  std::vector<std::pair<std::string, std::string>> files;  // name, content
  for (const auto& d : drones) {
    const std::string stem = "drone_" + std::to_string(d.id);
    if (opt.qgc) {
      if (d.samples.empty()) {
        result.notes.push_back(stem + ": no trajectory (the drone stays home), no .plan written");
      } else {
        files.emplace_back(stem + ".plan", qgc_plan_json(d, *opt.geo, opt.qgc_params));
      }
    }
    if (opt.csv) {
      files.emplace_back(stem + "_trajectory.csv", trajectory_csv(d, opt.geo));
      files.emplace_back(stem + "_captures.csv", captures_csv(d, opt.geo));
    }
  }
  if (opt.kml) files.emplace_back("mission.kml", mission_kml(drones, *opt.geo));
  ensure_output_dir(dir);
  for (const auto& [name, content] : files) {
    write_text_file(dir / name, content);
    result.files.push_back(dir / name);
  }
  return result;
}

}  // namespace sweepmap::io
