#pragma once
/// \file
/// Coverage scoring (DESIGN §4): an observable ground-truth sample is *covered* when at least one
/// captured view sees it unoccluded, inside the image, at an incidence below θ_t and a range of
/// at most R = gsd · f. Also records, per sample, the earliest time it was covered, so coverage
/// can be read as a function of mission time.

#include <sweepmap/eval/surface_samples.hpp>
#include <sweepmap/sim/flight.hpp>

#include <limits>
#include <vector>

namespace sweepmap::eval {

struct CoverageParams {
  double theta_t_deg = 45.0;  ///< incidence must be below this
  double range_m = 22.4;      ///< R = gsd · f: farther views do not count
  sim::CameraIntrinsics camera;
  /// A view is unoccluded when nothing lies on the ray closer than the sample minus this.
  double occlusion_tolerance_m = 0.02;
};

/// A photo taken at `time_offset_s + capture.t_s` in mission time.
struct TimedCaptures {
  const std::vector<sim::Capture>* captures = nullptr;
  double time_offset_s = 0.0;
};

struct CoverageResult {
  std::vector<std::uint8_t> covered;   ///< per sample
  std::vector<float> first_covered_s;  ///< mission time of the first good view; +inf if none
  std::size_t covered_count = 0;
  double fraction() const { return covered.empty() ? 0.0 : double(covered_count) / covered.size(); }
  /// Coverage reached by mission time t.
  double fraction_at(double t_s) const;
};

/// Scores the captures against the samples (mesh-local frame, the world's frame).
CoverageResult score_coverage(const sim::RayCaster& world,
                              const std::vector<SurfaceSample>& samples,
                              const std::vector<TimedCaptures>& captures,
                              const CoverageParams& params, Progress* progress = nullptr);

}  // namespace sweepmap::eval
