// sweepmap export DIR/plan.json [--out DIR] [--geo LAT,LON,ALT] [--formats qgc,csv,kml] ...:
// mission files for real drones and viewers (QGroundControl .plan, CSV, KML) from a plan.json.
#include "command.hpp"
#include "geo_args.hpp"

#include <sweepmap/core/error.hpp>
#include <sweepmap/io/mission_export.hpp>
#include <sweepmap/pipeline/plan_file.hpp>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>

namespace sweepmap::cli {
namespace {

namespace fs = std::filesystem;

struct ExportArgs {
  std::string plan, out, geo, geo_at = "0,0,0", formats = "qgc,csv,kml", firmware = "px4",
                              gimbal = "manager", end = "land";
  double tolerance_m = 0.5;
  double home_z_m = 0.0;
};

struct Formats {
  bool qgc = false, csv = false, kml = false;
};

Formats parse_formats(const std::string& text) {
  Formats f;
  std::stringstream ss(text);
  std::string item;
  int count = 0;
  while (std::getline(ss, item, ',')) {
    if (item == "qgc") {
      f.qgc = true;
    } else if (item == "csv") {
      f.csv = true;
    } else if (item == "kml") {
      f.kml = true;
    } else {
      throw InputError("--formats '" + text + "': unknown format '" + item +
                       "'; choose from qgc, csv, kml (comma-separated)");
    }
    ++count;
  }
  if (count == 0) throw InputError("--formats is empty; choose from qgc, csv, kml");
  return f;
}

std::string choice(const std::string& flag, const std::string& value,
                   std::initializer_list<const char*> allowed) {
  std::string list;
  for (const char* a : allowed) {
    if (value == a) return value;
    list += list.empty() ? a : std::string(", ") + a;
  }
  throw InputError(flag + " '" + value + "': choose one of " + list);
}

int run_export(const ExportArgs& a, bool formats_given, const GlobalOptions& global) {
  // Check every argument before reading or writing anything.
  Formats f = parse_formats(a.formats);
  const std::optional<io::GeoOrigin> geo = parse_geo_flags(a.geo, a.geo_at);
  if (!std::isfinite(a.tolerance_m) || a.tolerance_m <= 0.0 || a.tolerance_m > 100.0) {
    char given[32];
    std::snprintf(given, sizeof given, "%g", a.tolerance_m);
    throw InputError(std::string("--tolerance ") + given +
                     ": the waypoint tolerance must be a distance in metres, > 0 and <= 100");
  }
  if (!std::isfinite(a.home_z_m)) throw InputError("--home-z: must be a height in metres");
  io::QgcParams qgc;
  qgc.firmware = choice("--firmware", a.firmware, {"px4", "ardupilot"}) == "px4"
                     ? io::Firmware::px4
                     : io::Firmware::ardupilot;
  qgc.gimbal = choice("--gimbal", a.gimbal, {"manager", "mount"}) == "manager"
                   ? io::GimbalCommand::manager_pitchyaw
                   : io::GimbalCommand::mount_control;
  qgc.end =
      choice("--end", a.end, {"land", "rtl"}) == "land" ? io::EndAction::land : io::EndAction::rtl;
  qgc.decimation.tolerance_m = a.tolerance_m;
  qgc.home_z_m = a.home_z_m;
  if (!fs::exists(a.plan)) {
    throw InputError("plan file '" + a.plan +
                     "' does not exist; give the plan.json that sweepmap plan wrote");
  }
  if (!geo && (f.qgc || f.kml)) {
    if (formats_given) {
      throw InputError("--formats " + a.formats +
                       ": the QGroundControl plan and the KML need --geo LAT,LON,ALT (latitude "
                       "and longitude in degrees, altitude above sea level in metres of the "
                       "scene's origin); without it use --formats csv");
    }
    f.qgc = f.kml = false;
    if (!global.quiet) {
      std::fprintf(stderr,
                   "sweepmap export: no --geo LAT,LON,ALT: writing CSV in metres only (the "
                   "QGroundControl plan and the KML need the scene origin's position)\n");
    }
  }

  // Positions stay in the plan file's frame (the scene file's).
  const PlanFile plan = read_plan_file(a.plan, Vec3d::Zero());
  std::vector<io::ExportDrone> drones;
  for (std::size_t d = 0; d < plan.drones.size(); ++d) {
    const DronePlan& dp = plan.drones[d];
    drones.push_back(
        io::make_export_drone(dp.id, dp.trajectory.samples, dp.captures, Vec3d::Zero()));
  }
  if (plan.params.trigger_hz > 0.0) qgc.default_capture_interval_s = 1.0 / plan.params.trigger_hz;

  io::ExportOptions opt;
  opt.qgc = f.qgc;
  opt.csv = f.csv;
  opt.kml = f.kml;
  opt.geo = geo;
  opt.qgc_params = qgc;
  fs::path out = a.out;
  if (out.empty()) out = fs::path(a.plan).parent_path();
  if (out.empty()) out = ".";
  const io::ExportResult r = io::write_mission_exports(drones, out, opt);
  if (!global.quiet) {
    for (const auto& d : drones) {
      if (d.samples.empty()) continue;
      io::DecimationParams dp = qgc.decimation;
      dp.lock_yaw_on_sweeps = qgc.gimbal == io::GimbalCommand::manager_pitchyaw;
      std::printf("drone %d: %zu samples, %zu photos -> %zu waypoints (tolerance %.2f m)\n", d.id,
                  d.samples.size(), d.captures.size(), io::decimate(d.samples, dp).samples.size(),
                  a.tolerance_m);
    }
    for (const auto& note : r.notes) std::printf("note: %s\n", note.c_str());
    std::printf("wrote %zu files to %s\n", r.files.size(), out.string().c_str());
  }
  return 0;
}

const Registrar reg{
    {"export", [](CLI::App& app, const GlobalOptions& global) {
       auto a = std::make_shared<ExportArgs>();
       auto* cmd = app.add_subcommand(
           "export", "mission files for real drones and viewers (QGroundControl .plan, CSV, KML)");
       cmd->add_option("plan", a->plan, "plan.json written by sweepmap plan (schema in the README)")
           ->required();
       cmd->add_option("--out", a->out, "output directory (default: the plan's directory)");
       cmd->add_option("--geo", a->geo,
                       "LAT,LON,ALT of the scene frame's origin (or of --geo-at): WGS-84 degrees "
                       "and metres above sea level (needed for qgc and kml)");
       cmd->add_option("--geo-at", a->geo_at,
                       "X,Y,Z: the scene-frame point (metres) that --geo gives, e.g. the take-off "
                       "point whose GPS position you know")
           ->capture_default_str();
       auto* formats =
           cmd->add_option("--formats", a->formats, "any of qgc,csv,kml")->capture_default_str();
       cmd->add_option("--tolerance", a->tolerance_m,
                       "waypoints keep every sample within this distance of the route, metres")
           ->capture_default_str();
       cmd->add_option("--firmware", a->firmware, "px4 or ardupilot")->capture_default_str();
       cmd->add_option("--gimbal", a->gimbal,
                       "manager (MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW: yaw locked to the earth on "
                       "sweeps, following the body in transit) or mount (MAV_CMD_DO_MOUNT_CONTROL: "
                       "yaw relative to the body)")
           ->capture_default_str();
       cmd->add_option("--end", a->end, "land (at the last point) or rtl")->capture_default_str();
       cmd->add_option("--home-z", a->home_z_m,
                       "height of the launch point in the scene frame, metres; altitudes in the "
                       ".plan are relative to it")
           ->capture_default_str();
       return std::function<int()>(
           [a, formats, &global] { return run_export(*a, formats->count() > 0, global); });
     }}};

}  // namespace
}  // namespace sweepmap::cli
