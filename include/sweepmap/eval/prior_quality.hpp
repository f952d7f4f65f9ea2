#pragma once
/// \file
/// How good a prior map is against the ground truth (eval reads the mesh; planning never does):
/// recall = fraction of the observable ground-truth samples within a distance of the prior's
/// surface, and the RMSE of the prior's surface (its marching-cubes vertices) to the mesh.

#include <sweepmap/eval/surface_samples.hpp>
#include <sweepmap/map/tsdf.hpp>

namespace sweepmap::eval {

struct PriorQuality {
  double surface_recall = 0.0;  ///< fraction of samples within `tolerance_m` of the prior
  double rmse_m = 0.0;          ///< prior surface → ground truth
  std::size_t samples = 0, prior_vertices = 0;
};

/// `samples` are observable ground-truth samples (mesh-local frame, the map's frame too).
PriorQuality prior_quality(const map::TsdfMap& prior, const sim::RayCaster& ground_truth,
                           const std::vector<SurfaceSample>& samples, double tolerance_m);

}  // namespace sweepmap::eval
