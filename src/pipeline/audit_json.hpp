#pragma once
// Private to the pipeline's sources: JSON pieces that report.json and evaluation.json share.
#include <sweepmap/pipeline/execution.hpp>

#include <nlohmann/json.hpp>

#include <vector>

namespace sweepmap::detail {

/// `recon_per_drone`: each recon flight's length, time and audit.
inline nlohmann::json recon_audit_json(const std::vector<DronePlan>& recon) {
  nlohmann::json out = nlohmann::json::array();
  for (const auto& d : recon) {
    out.push_back({{"id", d.id},
                   {"length_m", d.trajectory.length_m},
                   {"time_s", d.trajectory.duration_s},
                   {"min_clearance_m", d.audit.min_clearance_m},
                   {"safety_violations", d.audit.clearance_violations},
                   {"collisions", d.collisions}});
  }
  return out;
}

}  // namespace sweepmap::detail
