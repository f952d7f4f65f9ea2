#pragma once
/// \file
/// The whole reconnaissance mission in simulation: plan the grid (from the area alone), fly it,
/// render every photo with the simulated camera, turn it into prior depth (sparse + completed,
/// or the rendering itself for the ablation) and integrate it into the coarse TSDF map M.
/// The `world` ray caster is the simulator's: only the camera reads it.

#include <sweepmap/core/progress.hpp>
#include <sweepmap/map/tsdf.hpp>
#include <sweepmap/recon/descent.hpp>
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
  /// The nadir cameras see the top of everything under them, but their frustums do not overlap
  /// near the recon altitude: the air between frames stays unobserved. When set, the unobserved
  /// voxels of each map column above the highest surface the recon saw in it (from 2 voxels
  /// above that surface up to the recon altitude) are free: nothing floats above what a camera
  /// looking down saw as the top (the 2.5-D assumption of elevation maps). A column where no
  /// surface was seen is free above the lowest free voxel seen in it (above the highest voxel
  /// seen, after descent layers); a column where nothing was seen, and the space under
  /// overhangs, stay unknown.
  bool free_above_surfaces = true;
  /// Photo pixels that saw nothing carve free space down to the stated ground (Area::ground_z_m)
  /// instead of only the TSDF's short no-hit range.
  bool carve_no_hit_to_ground = true;
  /// Lower grids flown after the first where it saw no ground (see descent.hpp); their flights
  /// and photos are appended to each drone's recon.
  DescentParams descent;
  /// Every this many frames, the surface and inside voxels the map held before them are put back
  /// after them (map::restore_obstacles), so later frames add surfaces and free space but do not
  /// carve what earlier frames saw: a completed depth that overshoots an edge does, and a denser
  /// recon (more frames per surface) carves more. 0: off (plain TSDF fusion).
  int hold_every_frames = 0;
  std::uint64_t seed = 1;
};

struct ReconRun {
  ReconPlan plan;
  map::TsdfMap map;
  std::vector<DescentLayer> descent;  ///< the descent layers flown, top down
  std::size_t frames = 0;
  double render_s = 0.0, depth_s = 0.0, integrate_s = 0.0;  ///< wall time per step
};

/// Marks the unobserved voxels within `radius_m` of the flown path as free (weight 1, distance
/// at the truncation), as a drone that flew there knows. Observed voxels are left as they are.
void mark_flown_free(map::TsdfMap& map, const sim::Flight& flight, double radius_m);

/// Marks the unobserved voxels of the box [min, max] free (the operator's knowledge that nothing
/// stands there).
void mark_box_free(map::TsdfMap& map, const Vec3d& min, const Vec3d& max);

/// Marks free the unobserved voxels of every column of [min_xy, max_xy] from 2 voxels above the
/// highest surface voxel the map observed in it (|distance| or behind within a voxel) up to
/// `ceiling_z_m`; in a column with no observed surface between `floor_z_m` and the ceiling, from
/// above the lowest voxel observed (free) in it when `rays_from_above` (every photo was taken
/// above the scene's top), else from above the highest; a column with nothing observed is left
/// as it is. Returns the number of voxels marked.
std::size_t mark_free_above_surfaces(map::TsdfMap& map, const Vec2d& min_xy, const Vec2d& max_xy,
                                     double floor_z_m, double ceiling_z_m,
                                     bool rays_from_above = true);

/// Runs the recon. The TSDF's best-view range defaults to the grid's R; the map is in the
/// world's (mesh-local) frame.
ReconRun run_recon(const sim::RayCaster& world, const Area& area, int drones,
                   const ReconRunParams& params, Progress* progress = nullptr);

}  // namespace sweepmap::recon
