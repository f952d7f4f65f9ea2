// Mission exports: the geographic conversion, the waypoint decimation, and the files of
// `sweepmap export` (QGroundControl plan, CSV, KML) for a trajectory the real planner made.
#include "test_util.hpp"

#include <sweepmap/core/error.hpp>
#include <sweepmap/io/mission_export.hpp>
#include <sweepmap/traj/analytic_field.hpp>
#include <sweepmap/traj/planner.hpp>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <sstream>

namespace sweepmap::io {
namespace {

using Json = nlohmann::json;
using test::run_cli;
using test::ScratchDir;

constexpr double kA = 6378137.0, kE2 = 6.69437999014e-3;  // WGS-84

double mm(double v) {
  return std::round(v * 1000.0) / 1000.0;
}

/// One drone around a 20 x 15 x 12 m block: two facade sweeps, transits planned by the
/// kinodynamic A* and the B-spline optimiser on an exact distance field, 20 Hz samples,
/// rounded to the millimetre as plan.json stores them. Photos every second.
const ExportDrone& planned_drone() {
  static const ExportDrone drone = [] {
    traj::BoxField field;
    field.boxes.push_back({Vec3d(0, 0, 0), Vec3d(20, 15, 12)});
    field.ground_z_m = 0.0;
    traj::TrajParams p;
    p.safety_radius_m = 1.0;
    traj::DroneTask task;
    task.depot_m = {-8, -14, 3};
    task.sweeps.push_back({{2, -5, 6}, {18, -5, 6}, {0, -1, 0}, 0.0, 3.0});  // south facade
    task.sweeps.push_back({{25, 2, 8}, {25, 13, 8}, {1, 0, 0}, 0.0, 3.0});   // east facade
    const traj::DroneTrajectory t = traj::plan_drone(field, task, p);
    EXPECT_TRUE(t.ok);
    std::vector<sim::Capture> photos;
    double next = 0.0;
    for (const auto& s : t.samples) {
      if (s.t_s + 1e-9 < next) continue;
      sim::Capture c;
      c.t_s = s.t_s;
      c.pose.position_m = s.p;
      c.pose.body_yaw_deg = s.yaw_deg;
      c.pose.gimbal_yaw_deg = s.gimbal_yaw_deg;
      c.pose.gimbal_pitch_deg = s.gimbal_pitch_deg;
      photos.push_back(c);
      next += 1.0;
    }
    ExportDrone d = make_export_drone(3, t.samples, photos, Vec3d::Zero());
    for (auto& s : d.samples) {
      s.t_s = mm(s.t_s);
      s.p_m = s.p_m.unaryExpr(&mm);
      s.v_mps = s.v_mps.unaryExpr(&mm);
      s.yaw_deg = mm(s.yaw_deg);
      s.gimbal_pitch_deg = mm(s.gimbal_pitch_deg);
      s.gimbal_yaw_deg = mm(s.gimbal_yaw_deg);
    }
    return d;
  }();
  return drone;
}

/// plan.json as `sweepmap plan` writes it (README "plan.json"), for the CLI tests.
void write_plan_json(const std::filesystem::path& path, const ExportDrone& d, bool with_sweep) {
  Json samples = Json::array();
  for (const auto& s : d.samples) {
    Json j = {{"t", s.t_s},
              {"p", {s.p_m.x(), s.p_m.y(), s.p_m.z()}},
              {"v", {s.v_mps.x(), s.v_mps.y(), s.v_mps.z()}},
              {"yaw_deg", s.yaw_deg},
              {"gimbal_pitch_deg", s.gimbal_pitch_deg},
              {"gimbal_yaw_deg", s.gimbal_yaw_deg}};
    if (with_sweep) j["sweep"] = s.sweep;
    samples.push_back(std::move(j));
  }
  Json caps = Json::array();
  for (const auto& c : d.captures) {
    caps.push_back({{"t", mm(c.t_s)},
                    {"p", {mm(c.p_m.x()), mm(c.p_m.y()), mm(c.p_m.z())}},
                    {"yaw_deg", mm(c.yaw_deg)},
                    {"pitch_deg", mm(c.pitch_deg)}});
  }
  Json idle = {{"id", 0}, {"samples", Json::array()}, {"captures", Json::array()}};
  Json plan = {
      {"version", "test"},
      {"depot", {-8, -14, 3}},
      {"drones",
       {idle, {{"id", d.id}, {"sweeps", {0, 1}}, {"samples", samples}, {"captures", caps}}}}};
  test::write_file(path, plan.dump(1));
}

double distance_to_polyline(const Vec3d& p, const std::vector<Vec3d>& line) {
  double best = (p - line.front()).norm();
  for (std::size_t k = 0; k + 1 < line.size(); ++k) {
    const Vec3d ab = line[k + 1] - line[k];
    const double len2 = ab.squaredNorm();
    const double t = len2 > 0 ? std::clamp((p - line[k]).dot(ab) / len2, 0.0, 1.0) : 0.0;
    best = std::min(best, (p - (line[k] + t * ab)).norm());
  }
  return best;
}

std::size_t count_lines(const std::string& text) {
  return static_cast<std::size_t>(std::count(text.begin(), text.end(), '\n'));
}

// ---------------------------------------------------------------------------------------------

TEST(GeoConversion, RoundTripsBelowACentimetreAtTwoKilometres) {
  for (const GeoOrigin& o : {GeoOrigin{47.3977, 8.5456, 488.0}, GeoOrigin{-33.87, 151.21, 20.0},
                             GeoOrigin{0.0, -179.99, 0.0}, GeoOrigin{69.65, 18.96, 5.0}}) {
    const LocalTangentPlane ltp(o);
    for (int k = 0; k < 16; ++k) {
      const double a = k * kPi / 8.0;
      const Vec3d p(2000.0 * std::cos(a), 2000.0 * std::sin(a), k % 2 ? 120.0 : -15.0);
      const GeoPoint g = ltp.to_geo(p);
      EXPECT_LT((ltp.to_local(g) - p).norm(), 0.01) << o.lat_deg << " " << k;
      EXPECT_LT((ltp.to_local(g) - p).norm(), 1e-5);  // in fact exact to well below that
    }
    const Vec3d far(-70000.0, 70000.0, 3000.0);  // 100 km away: still exact
    EXPECT_LT((ltp.to_local(ltp.to_geo(far)) - far).norm(), 1e-4);
    const GeoPoint at = ltp.to_geo(Vec3d::Zero());
    EXPECT_NEAR(at.lat_deg, o.lat_deg, 1e-11);
    EXPECT_NEAR(at.lon_deg, o.lon_deg, 1e-11);
    EXPECT_NEAR(at.alt_m, o.alt_m, 1e-6);
  }
}

TEST(GeoConversion, AnAnchorPointMovesTheTangentPlane) {
  // A scene in map coordinates: the known GPS position is that of a point far from (0, 0, 0).
  GeoOrigin o{47.3977, 8.5456, 488.0};
  o.anchor_m = Vec3d(483000.0, 5250000.0, 400.0);
  const LocalTangentPlane ltp(o);
  const GeoPoint at = ltp.to_geo(o.anchor_m);
  EXPECT_NEAR(at.lat_deg, o.lat_deg, 1e-11);
  EXPECT_NEAR(at.lon_deg, o.lon_deg, 1e-11);
  EXPECT_NEAR(at.alt_m, 488.0, 1e-6);
  const Vec3d p = o.anchor_m + Vec3d(120.0, -80.0, 35.0);
  EXPECT_LT((ltp.to_local(ltp.to_geo(p)) - p).norm(), 1e-6);
  const LocalTangentPlane plain({47.3977, 8.5456, 488.0});
  const GeoPoint q = ltp.to_geo(p), r = plain.to_geo({120.0, -80.0, 35.0});
  EXPECT_NEAR(q.lat_deg, r.lat_deg, 1e-12);
  EXPECT_NEAR(q.alt_m, r.alt_m, 1e-6);
}

TEST(GeoConversion, MatchesTheEllipsoidsRadiiOfCurvature) {
  // An independent check: 100 m north is 100 / (M + h) radians of latitude, 100 m east
  // 100 / ((N + h) cos φ) of longitude, 10 m up is 10 m of altitude (second-order terms are ~1e-5
  // relative here).
  const GeoOrigin o{47.3977, 8.5456, 488.0};
  const double phi = deg2rad(o.lat_deg), s2 = std::sin(phi) * std::sin(phi);
  const double m = kA * (1 - kE2) / std::pow(1 - kE2 * s2, 1.5), n = kA / std::sqrt(1 - kE2 * s2);
  const LocalTangentPlane ltp(o);
  const GeoPoint north = ltp.to_geo({0, 100, 0}), east = ltp.to_geo({100, 0, 0});
  const GeoPoint up = ltp.to_geo({0, 0, 10});
  EXPECT_NEAR(deg2rad(north.lat_deg - o.lat_deg) * (m + o.alt_m), 100.0, 1e-3);
  EXPECT_NEAR(north.lon_deg, o.lon_deg, 1e-12);
  EXPECT_NEAR(deg2rad(east.lon_deg - o.lon_deg) * (n + o.alt_m) * std::cos(phi), 100.0, 1e-3);
  EXPECT_NEAR(up.alt_m - o.alt_m, 10.0, 1e-6);
  // The tangent plane leaves the curved Earth: 1 km east sits d²/2R (≈ 8 cm) higher.
  EXPECT_NEAR(ltp.to_geo({1000, 0, 0}).alt_m - o.alt_m, 1e6 / (2 * n), 0.005);
}

TEST(GeoConversion, RejectsPlacesThatAreNot) {
  EXPECT_THROW(LocalTangentPlane(GeoOrigin{91.0, 8.0, 400.0}), InputError);
  EXPECT_THROW(LocalTangentPlane(GeoOrigin{90.0, 8.0, 400.0}), InputError);
  EXPECT_THROW(LocalTangentPlane(GeoOrigin{47.0, 181.0, 400.0}), InputError);
  EXPECT_THROW(LocalTangentPlane(GeoOrigin{47.0, 8.0, NAN}), InputError);
  EXPECT_THROW(LocalTangentPlane(GeoOrigin{47.0, 8.0, 40000.0}), InputError);
}

TEST(Decimation, KeepsEverySampleWithinTheToleranceAndTheSweepEnds) {
  const ExportDrone& d = planned_drone();
  ASSERT_GT(d.samples.size(), 500u);
  for (const double tol : {0.1, 0.5, 2.0}) {
    DecimationParams prm;
    prm.tolerance_m = tol;
    const std::vector<std::size_t> wp = decimate(d.samples, prm).samples;
    ASSERT_GE(wp.size(), 2u);
    EXPECT_EQ(wp.front(), 0u);
    EXPECT_EQ(wp.back(), d.samples.size() - 1);
    EXPECT_TRUE(std::is_sorted(wp.begin(), wp.end()));
    std::vector<Vec3d> line;
    for (std::size_t i : wp) line.push_back(d.samples[i].p_m);
    double worst = 0.0;
    for (const auto& s : d.samples) worst = std::max(worst, distance_to_polyline(s.p_m, line));
    EXPECT_LE(worst, tol + 1e-9) << "tolerance " << tol;
    // Sweep starts and ends are waypoints.
    int ends = 0;
    for (std::size_t i = 1; i < d.samples.size(); ++i) {
      if (d.samples[i].sweep == d.samples[i - 1].sweep) continue;
      if (d.samples[i].sweep >= 0) {
        EXPECT_TRUE(std::binary_search(wp.begin(), wp.end(), i)) << i;
        ++ends;
      }
      if (d.samples[i - 1].sweep >= 0) {
        EXPECT_TRUE(std::binary_search(wp.begin(), wp.end(), i - 1)) << i;
        ++ends;
      }
    }
    EXPECT_EQ(ends, 4);  // two sweeps
    // Far fewer waypoints than samples (a straight sweep needs two).
    EXPECT_LT(wp.size(), d.samples.size() / 8) << "tolerance " << tol;
  }
  DecimationParams coarse_prm, fine_prm;
  coarse_prm.tolerance_m = 2.0;
  fine_prm.tolerance_m = 0.1;
  EXPECT_LT(decimate(d.samples, coarse_prm).samples.size(),
            decimate(d.samples, fine_prm).samples.size());
}

TEST(Decimation, GimbalCommandsAimTheCameraOnEverySweep) {
  const ExportDrone& d = planned_drone();
  const Waypoints w = decimate(d.samples);
  ASSERT_FALSE(w.gimbal.empty());
  // Gimbal commands ride on nearby waypoints instead of adding ones a sample apart.
  double closest = 1e9;
  for (std::size_t k = 0; k + 1 < w.samples.size(); ++k) {
    closest =
        std::min(closest, (d.samples[w.samples[k + 1]].p_m - d.samples[w.samples[k]].p_m).norm());
  }
  EXPECT_GT(closest, 0.5) << "consecutive waypoints this close";
  EXPECT_EQ(w.gimbal.front().at, 0u);
  // A handful per sweep (the blend in, the sweep's start and end, the blend out), not one per
  // sample of the planner's one-second blends.
  EXPECT_LE(w.gimbal.size(), 12u);
  std::size_t k = 0;
  int on_sweeps = 0;
  for (std::size_t i = 0; i < d.samples.size(); ++i) {
    while (k + 1 < w.gimbal.size() && w.gimbal[k + 1].at <= i) ++k;
    const GimbalStep& g = w.gimbal[k];
    EXPECT_TRUE(std::binary_search(w.samples.begin(), w.samples.end(), g.at));
    EXPECT_GE(g.aim, g.at);
    const ExportSample& s = d.samples[i];
    if (s.sweep < 0 || i + 1 == d.samples.size() || d.samples[i + 1].sweep != s.sweep) continue;
    // On a sweep (up to its last sample, where the gimbal starts to turn away) the commanded
    // camera aim (world yaw, pitch) is the planned one.
    ++on_sweeps;
    const ExportSample& a = d.samples[g.aim];
    EXPECT_GE(a.sweep, 0);
    EXPECT_NEAR(a.gimbal_pitch_deg, s.gimbal_pitch_deg, 5.0) << i;
    const double dyaw =
        std::remainder((a.yaw_deg + a.gimbal_yaw_deg) - (s.yaw_deg + s.gimbal_yaw_deg), 360.0);
    EXPECT_LE(std::abs(dyaw), 5.0) << i;
  }
  EXPECT_GT(on_sweeps, 100);
  EXPECT_TRUE(decimate({}).samples.empty());
}

TEST(QgcPlan, HasTheItemsAFlightNeeds) {
  const ExportDrone& d = planned_drone();
  const GeoOrigin geo{47.3977, 8.5456, 488.0};
  QgcParams prm;
  prm.home_z_m = 0.0;
  const Json plan = Json::parse(qgc_plan_json(d, geo, prm));
  const Json& m = plan["mission"];
  EXPECT_EQ(m["firmwareType"], 12);
  std::vector<int> commands;
  for (const auto& it : m["items"]) commands.push_back(it["command"].get<int>());
  ASSERT_GE(commands.size(), 8u);
  EXPECT_EQ(commands.front(), 22);      // take-off
  EXPECT_EQ(commands.back(), 21);       // land
  EXPECT_EQ(commands.end()[-2], 2001);  // camera stop before it
  EXPECT_EQ(std::count(commands.begin(), commands.end(), 2000), 1);
  // Sweeps are flown slower than v_max (their speed comes from the trigger and the stand-off):
  // the speed changes at least twice (up for the transit, down for a sweep, up again).
  std::vector<double> speeds;
  for (const auto& it : m["items"])
    if (it["command"] == 178) speeds.push_back(it["params"][1].get<double>());
  ASSERT_GE(speeds.size(), 3u);
  const double v_sweep = traj::sweep_speed_mps(3.0, traj::TriggerParams{}, 2.0);  // 1.0
  EXPECT_TRUE(std::any_of(speeds.begin(), speeds.end(), [&](double v) {
    return std::abs(v - v_sweep) < 0.15;
  })) << v_sweep;
  EXPECT_TRUE(std::any_of(speeds.begin(), speeds.end(), [](double v) { return v > 1.7; }));
  // On the south sweep the camera looks north (heading 0), locked to the earth; in transit the
  // gimbal follows the body (no yaw lock).
  const auto& items = m["items"];
  bool saw_north = false;
  int locked = 0, following = 0;
  for (const auto& it : items) {
    if (it["command"] != 1000) continue;
    const bool lock = it["params"][4] == 16;  // GIMBAL_MANAGER_FLAGS_YAW_LOCK
    (lock ? locked : following) += 1;
    const double yaw = it["params"][1].get<double>();
    if (lock && std::abs(yaw) < 1.0 && std::abs(it["params"][0].get<double>()) < 30.0) {
      saw_north = true;
    }
  }
  EXPECT_TRUE(saw_north);
  EXPECT_GE(locked, 2);
  EXPECT_GE(following, 2);
  // Photos every second, as listed.
  for (const auto& it : items) {
    if (it["command"] == 2000) {
      EXPECT_NEAR(it["params"][1].get<double>(), 1.0, 1e-9);
    }
  }

  // ArduPilot and the mount-control gimbal command.
  prm.firmware = Firmware::ardupilot;
  prm.gimbal = GimbalCommand::mount_control;
  prm.end = EndAction::rtl;
  const Json ap = Json::parse(qgc_plan_json(d, geo, prm));
  EXPECT_EQ(ap["mission"]["firmwareType"], 3);
  int mounts = 0, managers = 0;
  for (const auto& it : ap["mission"]["items"]) {
    mounts += it["command"] == 205;
    managers += it["command"] == 1000;
  }
  EXPECT_GT(mounts, 0);
  EXPECT_EQ(managers, 0);
  EXPECT_EQ(ap["mission"]["items"].back()["command"], 20);
  EXPECT_THROW(qgc_plan_json(ExportDrone{}, geo), InputError);
}

TEST(MissionFiles, DuplicateIdsWriteNothing) {
  ScratchDir dir;
  ExportOptions opt;
  opt.geo = GeoOrigin{47.3977, 8.5456, 488.0};
  const ExportDrone& d = planned_drone();
  EXPECT_THROW(write_mission_exports({d, d}, dir / "out", opt), InputError);
  EXPECT_FALSE(std::filesystem::exists(dir / "out"));
  opt.geo.reset();
  EXPECT_THROW(write_mission_exports({d}, dir / "out", opt), InputError);  // qgc needs geo
  opt.qgc = opt.kml = false;
  const ExportResult r = write_mission_exports({d}, dir / "out", opt);
  EXPECT_EQ(r.files.size(), 2u);
}

// ---------------------------------------------------------------------------------------------
// The command line.

TEST(CliExport, PlanWaypointsReproduceThePathInGeographicCoordinates) {
  ScratchDir dir;
  const ExportDrone& d = planned_drone();
  write_plan_json(dir / "plan.json", d, true);
  const double tol = 0.5;
  const auto r = run_cli("export " + (dir / "plan.json").string() + " --out " +
                         (dir / "out").string() + " --geo 47.3977,8.5456,488 --home-z 0");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  for (const char* f : {"drone_3.plan", "drone_3_trajectory.csv", "drone_3_captures.csv",
                        "mission.kml", "drone_0_trajectory.csv"}) {
    EXPECT_TRUE(std::filesystem::exists(dir / "out" / f)) << f;
  }
  EXPECT_FALSE(std::filesystem::exists(dir / "out" / "drone_0.plan"));  // it stays home
  EXPECT_NE(r.output.find("stays home"), std::string::npos) << r.output;

  const Json plan = Json::parse(test::read_file(dir / "out" / "drone_3.plan"));
  EXPECT_EQ(plan["fileType"], "Plan");
  EXPECT_EQ(plan["version"], 1);
  EXPECT_TRUE(plan["groundStation"].is_string());
  for (const char* k : {"geoFence", "rallyPoints", "mission"}) EXPECT_TRUE(plan.contains(k)) << k;
  const Json& m = plan["mission"];
  for (const char* k : {"version", "firmwareType", "vehicleType", "cruiseSpeed", "hoverSpeed",
                        "plannedHomePosition", "items"}) {
    EXPECT_TRUE(m.contains(k)) << k;
  }
  EXPECT_EQ(m["version"], 2);
  EXPECT_EQ(m["vehicleType"], 2);
  ASSERT_EQ(m["plannedHomePosition"].size(), 3u);

  // Back to the scene frame: home is below the first sample at z = 0, altitudes relative to it.
  const LocalTangentPlane ltp({47.3977, 8.5456, 488.0});
  const double home_alt = m["plannedHomePosition"][2].get<double>();
  const Vec3d home = ltp.to_local({m["plannedHomePosition"][0].get<double>(),
                                   m["plannedHomePosition"][1].get<double>(), home_alt});
  EXPECT_LT((home - Vec3d(d.samples[0].p_m.x(), d.samples[0].p_m.y(), 0.0)).norm(), 0.01);
  std::vector<Vec3d> route;
  int seq = 0;
  for (const auto& it : m["items"]) {
    EXPECT_EQ(it["type"], "SimpleItem");
    EXPECT_EQ(it["doJumpId"], ++seq);
    ASSERT_EQ(it["params"].size(), 7u);
    const int c = it["command"].get<int>();
    if (c != 16 && c != 22) continue;
    EXPECT_EQ(it["frame"], 3);  // MAV_FRAME_GLOBAL_RELATIVE_ALT
    const auto& p = it["params"];
    if (c == 16) {
      EXPECT_DOUBLE_EQ(p[1].get<double>(), tol);  // acceptance radius
    }
    route.push_back(
        ltp.to_local({p[4].get<double>(), p[5].get<double>(), home_alt + p[6].get<double>()}));
  }
  ASSERT_GT(route.size(), 4u);
  EXPECT_LT(route.size(), d.samples.size() / 8);
  EXPECT_LT((route.front() - d.samples.front().p_m).norm(), 0.01);
  EXPECT_LT((route.back() - d.samples.back().p_m).norm(), 0.01);
  double worst = 0.0;
  for (const auto& s : d.samples) worst = std::max(worst, distance_to_polyline(s.p_m, route));
  EXPECT_LE(worst, tol + 0.01);
  EXPECT_GT(worst, 0.05);  // the tolerance is used, not every sample kept

  // CSV: one row per sample (and per photo) after the header, geographic columns included.
  const std::string csv = test::read_file(dir / "out" / "drone_3_trajectory.csv");
  EXPECT_EQ(count_lines(csv), d.samples.size() + 1);
  EXPECT_EQ(csv.substr(0, csv.find('\n')),
            "t_s,x_m,y_m,z_m,vx_mps,vy_mps,vz_mps,yaw_deg,gimbal_pitch_deg,gimbal_yaw_deg,sweep,"
            "lat_deg,lon_deg,alt_m");
  EXPECT_NE(csv.find(",0,47."), std::string::npos);  // a sample on sweep 0 (read from the file)
  const std::string caps = test::read_file(dir / "out" / "drone_3_captures.csv");
  EXPECT_EQ(count_lines(caps), d.captures.size() + 1);
  EXPECT_EQ(caps.substr(0, caps.find('\n')),
            "t_s,x_m,y_m,z_m,yaw_deg,pitch_deg,lat_deg,lon_deg,alt_m");
  EXPECT_EQ(count_lines(test::read_file(dir / "out" / "drone_0_trajectory.csv")), 1u);
  // KML: one route with every sample.
  const std::string kml = test::read_file(dir / "out" / "mission.kml");
  EXPECT_EQ(kml.find("<LineString>"), kml.rfind("<LineString>"));
  EXPECT_NE(kml.find("<altitudeMode>absolute</altitudeMode>"), std::string::npos);
  const auto a = kml.find("<coordinates>\n"), b = kml.find("</coordinates>", a);
  EXPECT_EQ(count_lines(kml.substr(a, b - a)), d.samples.size() + 1);
}

TEST(CliExport, WithoutGeoWritesMetresOnly) {
  ScratchDir dir;
  write_plan_json(dir / "plan.json", planned_drone(), false);
  const auto r = run_cli("export " + (dir / "plan.json").string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("--geo"), std::string::npos) << r.output;
  EXPECT_TRUE(std::filesystem::exists(dir / "drone_3_trajectory.csv"));  // beside the plan
  EXPECT_FALSE(std::filesystem::exists(dir / "drone_3.plan"));
  EXPECT_FALSE(std::filesystem::exists(dir / "mission.kml"));
  const std::string csv = test::read_file(dir / "drone_3_trajectory.csv");
  EXPECT_EQ(csv.find("lat_deg"), std::string::npos);
  EXPECT_EQ(count_lines(csv), planned_drone().samples.size() + 1);
}

TEST(CliExport, BadInputExitsTwoAndWritesNothing) {
  ScratchDir dir;
  write_plan_json(dir / "plan.json", planned_drone(), true);
  const std::string plan = (dir / "plan.json").string(), out = " --out " + (dir / "o").string();
  struct Case {
    std::string args, says;
  };
  for (const Case& c : std::vector<Case>{
           {plan + " --geo 47.4,8.5", "--geo"},
           {plan + " --geo 47.4,east,400", "--geo"},
           {plan + " --geo 95,8.5,400", "latitude"},
           {plan + " --geo 47.4,200,400", "longitude"},
           {plan + " --geo 47.4,8.5,400 --formats qgc,shp", "shp"},
           {plan + " --formats kml", "--geo"},
           {plan + " --geo 47.4,8.5,400 --tolerance -1", "--tolerance"},
           {plan + " --geo 47.4,8.5,400 --firmware apm", "--firmware"},
           {plan + " --geo 47.4,8.5,400 --geo-at 1,2", "--geo-at"},
           {(dir / "none.json").string() + " --geo 47.4,8.5,400", "none.json"},
       }) {
    const auto r = run_cli("export " + c.args + out);
    EXPECT_EQ(r.exit_code, 2) << c.args << "\n" << r.output;
    EXPECT_NE(r.output.find(c.says), std::string::npos) << c.args << "\n" << r.output;
    EXPECT_FALSE(std::filesystem::exists(dir / "o")) << c.args;
  }
  test::write_file(dir / "broken.json", "{\"drones\": [{\"samples\": [{\"t\": 0}]}]}");
  const auto r = run_cli("export " + (dir / "broken.json").string() + out);
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("drones[0].samples[0].p"), std::string::npos) << r.output;
  EXPECT_FALSE(std::filesystem::exists(dir / "o"));
}

}  // namespace
}  // namespace sweepmap::io
