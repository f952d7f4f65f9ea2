#pragma once
/// \file
/// Analysis of the coarse prior map M (DESIGN §2 Analysis, thesis §4.2, eqs 4.1–4.5): which
/// voxels are surface, which surfaces were seen well or poorly by the recon, which unobserved
/// voxels are accessible from free space, and the targets M_t = M_s ∪ M_u with their normals.
///
/// Output is plain arrays (one entry per classified voxel) so the next stages and other tools
/// can use them without the map.

#include <sweepmap/core/types.hpp>
#include <sweepmap/map/esdf.hpp>
#include <sweepmap/map/tsdf.hpp>

#include <cstdint>
#include <filesystem>
#include <limits>
#include <optional>
#include <vector>

namespace sweepmap::analysis {

/// How a surface voxel counts as poorly observed.
enum class PoorRule : std::uint8_t {
  /// Default (DESIGN §2): poorly observed unless the best-view layer holds a view within the
  /// resolution range R at incidence below θ_t — the rule the scorer applies.
  BestView = 0,
  /// The thesis's eq 4.2 read as meant: the mean observation direction o_m makes an angle above
  /// θ_t with the normal, −o_m·n_m < cos θ_t.
  MeanDirection = 1,
};

/// How the normal of an accessible unobserved voxel is estimated from the free voxels in the
/// (2r+1)³ window around it (r = AnalysisParams::unobserved_normal_radius).
enum class UnobservedNormal : std::uint8_t {
  /// The first moment of the free space, Σ (q − p) over the free voxels q (use r = 5). Farther
  /// free voxels weigh more, so the ragged carving boundary of a recon prior matters less and
  /// the normals near a building's vertical edge turn to the facade sooner (measured on recon
  /// priors of the block scene, tests/cluster: facade purity 0.929 → 0.965 at r = 5). Not the
  /// default yet: on the bunker its sweeps led to transits that flew 1.31 m from the true scene
  /// with a 1.5 m safety radius (the planner's margin over the prior is the weak part).
  FreeMoment = 0,
  /// Default, the thesis's rule (eq 4.4 text): the mean unit direction towards the free voxels.
  MeanDirection = 1,
};

/// What a classified voxel is.
enum class VoxelKind : std::uint8_t {
  WellObserved = 0,    ///< surface (4.1) seen well enough
  PoorlyObserved = 1,  ///< surface seen too obliquely (M_s, 4.2)
  Unobserved = 2,      ///< accessible unobserved (M_u, 4.4)
};

struct AnalysisParams {
  PoorRule rule = PoorRule::BestView;
  double theta_t_deg = 45.0;  ///< incidence threshold θ_t
  /// Resolution range R = gsd · f (m). BestView: a best view farther than this does not count.
  double range_m = 22.4;
  /// Heuristic of thesis §4.2 (off by default): surface voxels whose TSDF weight is below this
  /// (few or distant observations) count as poorly observed. 0 disables.
  double min_weight = 0.0;
  /// ESDF normals are averaged over the (2r+1)³ neighbourhood with r = this (voxels).
  int esdf_normal_radius = 1;
  /// Normals of accessible unobserved voxels: towards the free voxels in the (2r+1)³ window,
  /// r = this (voxels, 1..8; 1 with MeanDirection is the thesis's 26-neighbourhood).
  int unobserved_normal_radius = 3;
  UnobservedNormal unobserved_normal = UnobservedNormal::MeanDirection;
  /// Normal smoothing passes over the 26-neighbourhood of the targets (only neighbours within
  /// 60° take part, so edges stay sharp).
  int smoothing_passes = 2;
  /// An accessible unobserved voxel counts only when an observed, non-free voxel (surface or
  /// inside) lies within this many voxels: unobserved space far from any surface (the edge of
  /// the carved frustum high in the air) is not a surface to look at.
  int unobserved_surface_gap_voxels = 4;
  /// Optional region of interest (map frame): targets outside it are ignored. Empty: all.
  Aabb region;
  /// Where the scene's ground ends inside the region (a terrain cut off along a coastline or a
  /// survey boundary). The recon's rays that hit nothing carve down to a floor (ReconRunParams::
  /// carve_no_hit_to_ground: the area's ground height) and no further, so along the border of
  /// the open area (columns seen free down to that floor, with no surface) the voxels just under
  /// the floor look accessible and unobserved although no surface explains them. Voxels within
  /// 1.5 voxels of the floor, in columns seen free at the floor and within `open_column_border_m`
  /// of the open area (its morphological opening, so a strip at a facade's foot does not count),
  /// are ignored like those outside the region. Anything higher stays: the underside of a shell
  /// whose rim stands above the floor, a wall facing the open side. −∞ (default) or a border ≤ 0:
  /// off.
  double open_floor_z_m = -std::numeric_limits<double>::infinity();
  double open_column_border_m = 0.0;
  /// Shadows: a nadir recon leaves the air under an overhang, a canopy, a pipe or a rock shelf
  /// unknown while it sees the ground around, and most of that shadow's boundary lies farther
  /// from any surface it saw than `unobserved_surface_gap_voxels`. An accessible unobserved
  /// voxel beyond the gap still counts when its column, up through unobserved voxels only,
  /// reaches an observed surface or inside voxel within this height (m): the hidden surface is
  /// in there, and views of the boundary look into it. Normals as for the others. 0: off.
  double shadow_depth_m = 0.0;
  bool keep_well_observed = true;  ///< also list the well-observed surface voxels in the output
};

/// Per-voxel result arrays (same length, map frame). Sorted by voxel index (z, y, x) so the
/// output is deterministic.
struct Analysis {
  double voxel_size_m = 0.0;
  std::vector<Vec3i> voxels;     ///< voxel indices
  std::vector<Vec3d> positions;  ///< voxel centres p_m, m
  std::vector<Vec3f> normals;    ///< unit normals n_m (smoothed), pointing to free space
  std::vector<VoxelKind> kinds;

  std::size_t surface = 0, well_observed = 0, poorly_observed = 0, unobserved = 0;
  std::size_t free = 0;       ///< free voxels (4.3)
  std::size_t no_normal = 0;  ///< surface voxels dropped: no ESDF normal
  std::size_t shadowed = 0;   ///< unobserved voxels beyond the gap kept as shadow (shadow_depth_m)
  std::size_t beyond_edge = 0;  ///< floor voxels ignored along the open area (open_floor_z_m)
  double seconds = 0.0;         ///< wall time of analyse()

  std::size_t size() const { return positions.size(); }
  std::size_t targets() const { return poorly_observed + unobserved; }
  bool is_target(std::size_t i) const { return kinds[i] != VoxelKind::WellObserved; }
};

/// The targets M_t of an analysis as their own arrays (indices into the analysis kept).
struct Targets {
  double voxel_size_m = 0.0;
  std::vector<Vec3i> voxels;
  std::vector<Vec3d> positions;
  std::vector<Vec3f> normals;
  std::vector<VoxelKind> kinds;
  std::vector<std::uint32_t> source;  ///< index into Analysis arrays
  std::size_t size() const { return positions.size(); }
};

/// Classifies the map. `esdf` must be built from `tsdf`. TBB over blocks.
Analysis analyse(const map::TsdfMap& tsdf, const map::Esdf& esdf,
                 const AnalysisParams& params = {});

/// The targets M_t = M_s ∪ M_u of an analysis.
Targets targets_of(const Analysis& a);

/// Writes the analysis as a coloured PLY point cloud (green well, red poor, blue unobserved),
/// positions shifted by `origin_m` into the scene file's frame, with normals.
void write_analysis_ply(const std::filesystem::path& path, const Analysis& a,
                        const Vec3d& origin_m = Vec3d::Zero());

}  // namespace sweepmap::analysis
