#pragma once
/// \file
/// Depth for the prior map that is *not* the ground truth (DESIGN §2 Recon flight): sparse
/// points like a SLAM front end (Shi–Tomasi corners of the camera image), with range-dependent
/// noise, completed densely by a classical method (Delaunay interpolation of inverse depth in the
/// image; across depth discontinuities the foreground's depth, or the nearest point's, as
/// SparseDepthParams::edge_fill says; nearest fill outside the points' hull). Pixels the
/// image shows as sky (nothing hit) stay empty. The result carries depth only: normals and
/// triangle ids of the rendering are not passed on.

#include <sweepmap/sim/camera.hpp>

#include <cstdint>
#include <string>

namespace sweepmap::recon {

enum class PriorDepth { GroundTruth, Completed };
/// "gt" or "completed"; throws InputError otherwise.
PriorDepth parse_prior_depth(const std::string& text);

/// What the completion puts inside a Delaunay triangle whose corners lie at very different depths
/// (a roof's corner and the ground's beyond its edge).
enum class EdgeFill {
  /// The nearest corner's depth (nearest fill): pixels of a facade seen at a grazing angle can take
  /// the ground's depth, so their rays carve free space through the facade into the building. On
  /// the bundled city, with the recon grown by 6 m, that moved a facade 3 m inwards in the prior
  /// and a transit flew 1.26 m from it (radius 2 m).
  Nearest,
  /// The corner nearest the camera (a foreground fill): no pixel of such a triangle is completed
  /// deeper than its nearest corner, so those rays do not carve through a facade (on one photo of a
  /// 16 m block, 1 351 pixels more than 2 m too deep instead of 4 716); the cost is a skirt at the
  /// roof's height past its edge, which other frames' rays to the ground carve again.
  Foreground,
  /// Free space to the foreground corner's depth and no surface: the pixel's depth is stored
  /// negative (−d), which map::TsdfMap::integrate carves to d without a surface band. As safe as
  /// the foreground fill, without its skirt.
  Free,
};
/// "foreground", "free" or "nearest"; throws InputError otherwise.
EdgeFill parse_edge_fill(const std::string& text);

struct SparseDepthParams {
  int max_points = 480;           ///< corners per frame (at most; 10 per grid cell)
  double quality = 0.01;          ///< Shi–Tomasi quality level (fraction of the best corner)
  double min_distance_px = 12.0;  ///< between corners
  double noise_per_m2 = 2e-4;     ///< σ = noise_per_m2 · range² (metres)
  double discontinuity = 0.15;    ///< relative inverse-depth spread that marks an edge
  EdgeFill edge_fill = EdgeFill::Foreground;  ///< inside triangles across an edge
  std::uint64_t seed = 1;
};

/// One sparse depth point: pixel centre and noisy depth along the optical axis.
struct SparsePoint {
  float u = 0.f, v = 0.f;
  float depth_m = 0.f;
};

/// Texture-mapped shading (Lambert × a 2 m checker albedo in world coordinates) so that a
/// feature detector finds corners on flat surfaces too, as on real facades and roads.
std::vector<std::uint8_t> textured_image(const sim::DepthFrame& frame);

/// Corners of the image with their (noisy) depth.
std::vector<SparsePoint> sparse_depth(const sim::DepthFrame& frame,
                                      const std::vector<std::uint8_t>& image,
                                      const SparseDepthParams& params, std::uint64_t frame_seed);

/// Dense depth from the sparse points; `image` marks the sky (0 = nothing seen).
sim::DepthFrame complete_depth(const sim::DepthFrame& frame, const std::vector<std::uint8_t>& image,
                               const std::vector<SparsePoint>& points,
                               const SparseDepthParams& params);

/// The depth the prior integrates: the rendering itself (gt), or sparse + completed.
sim::DepthFrame prior_depth(const sim::DepthFrame& rendered, PriorDepth mode,
                            const SparseDepthParams& params, std::uint64_t frame_seed);

}  // namespace sweepmap::recon
