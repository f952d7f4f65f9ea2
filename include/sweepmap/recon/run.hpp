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
  /// The drones flew through their own path, so space within this radius of it is known to be
  /// free: unobserved voxels there are marked free (0 disables).
  double flown_free_radius_m = 3.0;
  /// The operator states the area's highest point (Area::top_z_m): the unobserved space of the
  /// area (plus 10 m around it) between 1 m above it and 10 m above the recon altitude is free
  /// by that statement, so the drones have room to cross over the top at the recon altitude.
  bool free_above_top = true;
  /// Photo pixels that saw nothing carve free space down to the stated ground (Area::ground_z_m)
  /// instead of only the TSDF's short no-hit range.
  bool carve_no_hit_to_ground = true;
  std::uint64_t seed = 1;
};

struct ReconRun {
  ReconPlan plan;
  map::TsdfMap map;
  std::size_t frames = 0;
  double render_s = 0.0, depth_s = 0.0, integrate_s = 0.0;  ///< wall time per step
};

/// Marks the unobserved voxels within `radius_m` of the flown path as free (weight 1, distance
/// at the truncation), as a drone that flew there knows. Observed voxels are left as they are.
void mark_flown_free(map::TsdfMap& map, const sim::Flight& flight, double radius_m);

/// Marks the unobserved voxels of the box [min, max] free (the operator's knowledge that nothing
/// stands there).
void mark_box_free(map::TsdfMap& map, const Vec3d& min, const Vec3d& max);

/// Runs the recon. The TSDF's best-view range defaults to the grid's R; the map is in the
/// world's (mesh-local) frame.
ReconRun run_recon(const sim::RayCaster& world, const Area& area, int drones,
                   const ReconRunParams& params, Progress* progress = nullptr);

}  // namespace sweepmap::recon
