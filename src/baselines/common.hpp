#pragma once
// Shared by the baseline planners: checks of the input and the assembly of a result.
#include <sweepmap/baselines/baselines.hpp>
#include <sweepmap/pipeline/mission.hpp>

#include "flight_builder.hpp"

#include <chrono>

namespace sweepmap::baselines::detail {

using Clock = std::chrono::steady_clock;
inline double since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

/// Throws InputError when the input lacks the recon or the prior.
void check_input(const PlanningInput& in);

/// The resolution range R = gsd · f.
double range_m(const PipelineParams& p);

/// The altitude transits may climb to: the recon's (above the highest point + margin).
double transit_z_m(const PlanningInput& in);

/// The limits every post-recon flight keeps (v_max, a_max of the parameters).
sim::LegLimits flight_limits(const PipelineParams& p);

/// Fills drones (one per flight), times, prior violations (samples below the stated top + the
/// safety radius that are closer than the safety radius to the prior's surfaces) and
/// plan_seconds.
void finish(BaselineResult& r, const PlanningInput& in, const std::vector<sim::Flight>& flights,
            Clock::time_point t0);

}  // namespace sweepmap::baselines::detail

namespace sweepmap::baselines::detail {

/// The analysis of the input, or a fresh one when the input has none (stored in `storage`).
inline const analysis::Analysis& analysis_of(const PlanningInput& in, analysis::Analysis& storage) {
  if (in.analysis) return *in.analysis;
  storage = analysis::analyse(in.recon->map, *in.esdf, analysis_params_for(in.params, in.area));
  return storage;
}

}  // namespace sweepmap::baselines::detail
