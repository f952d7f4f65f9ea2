#pragma once
/// \file
/// Reading a plan.json back (ours, edited, or written by another tool) and re-scoring it
/// against a scene: `sweepmap evaluate`. The schema is the one write_outputs writes (README,
/// "plan.json"): what is read is
///
///     {"params": {...},                                  optional: defaults, then these keys
///      "recon_time_s": 19.0,                             optional (0)
///      "recon_captures": [{"t", "p": [x,y,z], "yaw_deg", "pitch_deg"}, ...],   optional
///      "drones": [{"id", "samples": [{"t", "p", "v"?, "yaw_deg"?, "gimbal_pitch_deg"?,
///                                     "gimbal_yaw_deg"?, "sweep"?}, ...],
///                  "captures": [...]?}, ...]}
///
/// Positions are in the scene file's frame. A drone without "captures" photographs at the
/// params' trigger rate along its samples; with them, exactly those photos count.

#include <sweepmap/pipeline/execution.hpp>

#include <filesystem>
#include <string>
#include <vector>

namespace sweepmap {

struct PlanFile {
  PipelineParams params;
  double recon_time_s = 0.0;
  std::vector<sim::Capture> recon_captures;  ///< mesh-local frame
  std::vector<DronePlan> drones;             ///< trajectory samples (mesh-local); captures if given
  std::vector<bool> has_captures;            ///< per drone: the file listed its photos
  std::vector<DronePlan> recon_flights;      ///< the recon flights if given (trajectory only)
};

/// Reads `path`; positions are moved into the mesh-local frame (minus `origin_m`). Throws
/// InputError naming the file and the field (e.g. "drones[1].samples[4].p") on bad input.
PlanFile read_plan_file(const std::filesystem::path& path, const Vec3d& origin_m);

struct Evaluation {
  MissionScores scores;
  double mission_time_s = 0.0;  ///< recon + the longest drone
  double longest_drone_s = 0.0;
  std::vector<DronePlan> drones;  ///< as flown
  std::vector<DronePlan> recon;   ///< the file's recon flights, audited (none if not given)
};

/// Flies every drone of `plan` in the simulator and scores it (DESIGN §4).
Evaluation evaluate_plan(const scene::TriangleMesh& mesh, PlanFile plan, bool quiet = true);

/// `evaluation.json` (what `sweepmap evaluate` writes) for an evaluation of `plan` on `scene`.
std::string evaluation_json(const Evaluation& ev, const std::string& scene,
                            const std::string& plan);

}  // namespace sweepmap
