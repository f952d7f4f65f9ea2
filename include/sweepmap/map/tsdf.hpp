#pragma once
/// \file
/// The truncated signed distance field (TSDF) of the prior map M (DESIGN §2 Map): per voxel the
/// distance d_m, the weight w_m (w_0 = 0: unobserved), the weighted sum of the unit observation
/// directions (camera → voxel) of the rays that updated it, and the best-view layer: the best
/// incidence cosine among rays that hit the voxel's surface within the resolution range R,
/// measured against the normal estimated from the depth image, plus the closest such range.
///
/// Integration: projective for depth frames (the blocks, and octants of blocks, whose projection
/// covers pixels that reach them are found by an octree descent over the frustum against
/// per-tile depth intervals; every voxel of those is projected into the image; TBB over blocks,
/// so no two threads touch one voxel), grouped-ray for point clouds with sensor origins. Free space
/// is carved along the rays up to the truncation band, so "free" (d > v_s, w > 0) is known.

#include <sweepmap/map/layer.hpp>
#include <sweepmap/sim/camera.hpp>

#include <algorithm>
#include <cstdint>
#include <limits>
#include <span>
#include <vector>

namespace sweepmap::map {

/// One TSDF voxel (24 bytes).
struct TsdfVoxel {
  float distance_m = 0.f;  ///< signed distance along the rays, truncated; negative inside
  float weight = 0.f;      ///< 0: never observed
  /// Σ w·o over the updates, o = unit direction camera → voxel (rescaled with the weight cap,
  /// so |direction_sum| ≤ weight always).
  Vec3f direction_sum = Vec3f::Zero();
  std::uint16_t best_cos_q = 0;          ///< best incidence cosine × 65535 (0: none within R)
  std::uint16_t best_range_cm = 0xFFFF;  ///< closest range of such a ray, cm (0xFFFF: none)

  bool observed() const { return weight > 0.f; }
  /// Mean observation direction o_m (unit; zero when never observed).
  Vec3f mean_direction() const {
    const float n = direction_sum.norm();
    return n > 0.f ? Vec3f(direction_sum / n) : Vec3f::Zero();
  }
  /// Spread of the observation directions: 1 − |Σ w·o| / Σ w, 0 = all rays parallel, → 1 for
  /// directions that cancel out.
  float direction_spread() const {
    return weight > 0.f ? 1.f - std::min(1.f, direction_sum.norm() / weight) : 1.f;
  }
  bool has_best_view() const { return best_range_cm != 0xFFFF; }
  float best_cos() const { return best_cos_q / 65535.f; }
  /// Closest range of a ray that hit this voxel's surface within R; +inf when none did.
  float best_range_m() const {
    return has_best_view() ? best_range_cm * 0.01f : std::numeric_limits<float>::infinity();
  }
};

using TsdfLayer = Layer<TsdfVoxel>;

/// How much one ray's update counts.
enum class WeightModel : std::uint8_t {
  Constant = 0,       ///< every update weighs 1
  InverseSquare = 1,  ///< 1 / z², z the voxel's depth along the optical axis (clamped ≥ 0.1 m)
};

/// Everything that shapes a TSDF map. Stored in the map file.
struct TsdfParams {
  double voxel_size_m = 0.2;
  double truncation_voxels = 3.0;  ///< truncation distance τ = this × voxel size
  WeightModel weight_model = WeightModel::Constant;
  double max_weight = 1e4;  ///< weight cap: older observations fade beyond it
  /// Behind the surface the weight falls linearly from 1 at −v_s to 0 at −τ (sharper surfaces
  /// when views disagree). Off: full weight down to −τ.
  bool weight_dropoff = true;
  /// Inside the band, weigh each update by the incidence cosine against the normal estimated
  /// from the depth image (at least 0.05): grazing rays stretch projective distances.
  bool incidence_weighting = true;
  double max_range_m = 100.0;    ///< rays (and voxels) farther than this are ignored
  bool carve_free_space = true;  ///< update voxels between camera and truncation band
  /// Pixels with no hit within max_range_m (sky) carve free space up to this range; 0: they
  /// carve nothing. Kept short by default: a long one costs a frustum of voxels per frame.
  double no_hit_range_m = 10.0;
  /// When finite: the height (map frame) of a ground the operator states. Pixels with no hit
  /// then carve free space down to that plane (at most max_range_m) instead of no_hit_range_m:
  /// a camera that saw nothing along a ray knows the ray is empty down to the stated ground.
  /// Rays that never reach the plane (above the horizon) keep no_hit_range_m.
  double no_hit_floor_z_m = -std::numeric_limits<double>::infinity();
  /// Unused since the block selection became projective (every pixel counts); kept so map files
  /// keep their layout.
  int carve_stride_px = 0;
  /// Resolution range R of the best-view layer (gsd · f: 0.05 m/px · 448 px); 0 disables it.
  double best_view_range_m = 22.4;
  /// A ray "hits the voxel's surface" when |sdf| ≤ this × voxel size at the voxel.
  double best_view_band_voxels = 1.0;
  /// TBB threads for integration (0: all available).
  int max_threads = 0;

  double truncation_m() const { return truncation_voxels * voxel_size_m; }
};

/// What one integration call did.
struct IntegrationStats {
  std::size_t voxels_updated = 0;    ///< voxel updates (per frame: each voxel at most once)
  std::size_t blocks_touched = 0;    ///< blocks with at least one updated voxel
  std::size_t blocks_allocated = 0;  ///< of those, blocks new to the map (none is kept empty)
};

/// A TSDF layer with its parameters and the offset of its frame (map = mesh-local frame).
class TsdfMap {
 public:
  explicit TsdfMap(const TsdfParams& params = {});

  const TsdfParams& params() const { return params_; }
  TsdfParams& params() { return params_; }
  TsdfLayer& layer() { return layer_; }
  const TsdfLayer& layer() const { return layer_; }
  double voxel_size() const { return params_.voxel_size_m; }

  /// Offset from the map's frame to the scene file's frame (add it), as scene::TriangleMesh.
  Vec3d origin_m = Vec3d::Zero();

  /// Projective integration of a depth frame with its pose (map frame). A pixel's depth d > 0 is
  /// a hit (free space before it, the truncation band around it); +inf or NaN is no hit (free
  /// space to the no-hit range or the floor); −d is free space to d and no surface
  /// (recon::EdgeFill::Free).
  IntegrationStats integrate(const sim::DepthFrame& frame);
  /// Grouped-ray integration of points seen from sensor origins: `origins` has one entry per
  /// point or a single entry for all. `normals` (optional, one per point) feed the best-view
  /// layer; without them it is left untouched.
  IntegrationStats integrate_points(std::span<const Vec3d> points, std::span<const Vec3d> origins,
                                    std::span<const Vec3f> normals = {});

  /// The voxel at g, or nullptr when its block was never allocated.
  const TsdfVoxel* voxel(const Vec3i& g) const { return layer_.find_voxel(g); }
  /// The voxel containing p, when observed.
  const TsdfVoxel* observed_voxel_at(const Vec3d& p) const {
    const TsdfVoxel* v = layer_.find_voxel(layer_.voxel_index(p));
    return v && v->observed() ? v : nullptr;
  }

 private:
  TsdfParams params_;
  TsdfLayer layer_;
};

/// A voxel the map holds as surface or inside, and its signed distance then.
struct HeldVoxel {
  Vec3i voxel = Vec3i::Zero();
  float distance_m = 0.f;
};

/// Every observed voxel of `map` whose signed distance is below `max_distance_m`: the surface
/// band and what lies behind it, in block order (deterministic).
std::vector<HeldVoxel> held_obstacles(const TsdfMap& map, float max_distance_m);

/// What restore_obstacles did.
struct RestoreStats {
  std::size_t lowered = 0;  ///< held voxels whose distance had grown
  std::size_t flipped = 0;  ///< ... of which held inside (≤ 0) and since carved to free (> 0)
};

/// Lowers the distance of every held voxel that later integrations raised back to what it was
/// held at (the minimum of the two), so that newer frames add surfaces and free space but never
/// carve away a surface the map held. Frames whose depth overshoots a surface (a completion's
/// error at edges, a ray grazing the ground) push its voxels towards free, and it erodes.
/// Weights, directions and the best-view layer keep the newer values.
RestoreStats restore_obstacles(TsdfMap& map, std::span<const HeldVoxel> held);

/// Integrates frames in batches while holding the map's surfaces: before each batch of `every`
/// frames what the map holds as surface or inside is taken (held_obstacles), and after it put
/// back (restore_obstacles). Later frames add surfaces and free space but do not carve away one
/// the map held, including one its own earlier batches added. `every` 0: plain integration.
class SurfaceHold {
 public:
  SurfaceHold(TsdfMap& map, int every) : map_(map), every_(every) {}
  IntegrationStats integrate(const sim::DepthFrame& frame);
  /// Puts back the open batch's surfaces (call after the last frame).
  void finish();
  /// Held inside voxels found carved to free and put back, summed over the batches so far.
  std::size_t flipped() const { return flipped_; }

 private:
  TsdfMap& map_;
  int every_ = 0;
  int in_batch_ = 0;
  std::size_t flipped_ = 0;
  std::vector<HeldVoxel> held_;
};

/// After an update held by `held` (held_obstacles before it): every observed free voxel that
/// lies beneath a held surface in its column (same x, y) and has no observed surface below it
/// reached through observed voxels only is made unobserved again, so planning treats it as
/// unknown. Free space under a canopy or an overhang rests on a floor the photos saw; space the
/// photos saw beneath a terrain's surface, through its edge or a gap in it, does not (on cpr a
/// second round flew there, inside the hill's open shell). Returns how many voxels it reset.
std::size_t unobserve_floorless_free(TsdfMap& map, std::span<const HeldVoxel> held);

/// Per-pixel normals estimated from the depth image alone (unit, facing the camera; zero where
/// they cannot be estimated: no hit, or no continuous neighbour in x or y). World frame.
std::vector<Vec3f> estimate_depth_normals(const sim::DepthFrame& frame);

}  // namespace sweepmap::map
