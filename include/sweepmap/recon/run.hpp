#pragma once
/// \file
/// The whole reconnaissance mission in simulation: plan the grid (from the area alone), fly it,
/// render every photo with the simulated camera, turn it into prior depth (sparse + completed,
/// or the rendering itself for the ablation) and integrate it into the coarse TSDF map M.
/// The `world` ray caster is the simulator's: only the camera reads it.

#include <sweepmap/core/progress.hpp>
#include <sweepmap/map/tsdf.hpp>
#include <sweepmap/recon/grid.hpp>
#include <sweepmap/recon/prior_depth.hpp>

namespace sweepmap::recon {

struct ReconRunParams {
  ReconParams grid;
  PriorDepth depth = PriorDepth::Completed;
  SparseDepthParams sparse;
  map::TsdfParams tsdf;
  double follower_lag_s = 0.0;  ///< first-order position/yaw lag of the follower (0: ideal)
  std::uint64_t seed = 1;
};

struct ReconRun {
  ReconPlan plan;
  map::TsdfMap map;
  std::size_t frames = 0;
  double render_s = 0.0, depth_s = 0.0, integrate_s = 0.0;  ///< wall time per step
};

/// Runs the recon. The TSDF's best-view range defaults to the grid's R; the map is in the
/// world's (mesh-local) frame.
ReconRun run_recon(const sim::RayCaster& world, const Area& area, int drones,
                   const ReconRunParams& params, Progress* progress = nullptr);

}  // namespace sweepmap::recon
