#pragma once
/// \file
/// The Euclidean signed distance field (ESDF) built from a TSDF: for every observed voxel the
/// distance to the nearest observed surface, up to a horizon (default 20·v_s), negative inside,
/// across block borders; voxels the TSDF never observed stay unknown. Queries interpolate
/// trilinearly (distance + gradient) and implement map::DistanceField for the planners.
///
/// Method: surface sites are the observed voxels within one voxel of a zero crossing, each
/// placed on the surface by a Newton step on the TSDF (x − d·∇d/|∇d|²). A bucketed wavefront
/// carries the nearest site from voxel to voxel over the 6-neighbourhood (26 optionally):
/// quasi-Euclidean, the distance is the true Euclidean distance to the propagated site, within a
/// small fraction of a voxel of the exact transform in practice.

#include <sweepmap/map/distance_field.hpp>
#include <sweepmap/map/tsdf.hpp>

#include <array>
#include <cmath>
#include <limits>
#include <optional>

namespace sweepmap::map {

/// One ESDF voxel: signed distance in metres, NaN where unknown.
struct EsdfVoxel {
  float distance_m = std::numeric_limits<float>::quiet_NaN();
  bool known() const { return !std::isnan(distance_m); }
};

using EsdfLayer = Layer<EsdfVoxel>;

struct EsdfParams {
  /// Horizon: distances beyond this many voxels are reported as the horizon (default 20·v_s).
  double max_distance_voxels = 20.0;
  /// An observed voxel is a surface site when |d| is below this × v_s and a 6-neighbour has the
  /// other sign.
  double surface_band_voxels = 1.0;
  /// Hand sites to all 26 neighbours (slower, a little more exact) instead of the 6 faces.
  bool full_neighbourhood = false;
  /// Let the front cross unobserved voxels of allocated blocks (bridges small gaps; slower).
  bool through_unknown = false;
  /// Also count the boundary of unobserved space as a surface: an observed free voxel next to an
  /// unobserved one (or a never-allocated block) is a site at their shared face. Distances then
  /// say how far the nearest surface *or unknown space* is — what a planner that must not fly
  /// into the unknown needs (a facade the prior never resolved still stops it).
  bool unknown_is_surface = false;
};

/// What building the ESDF did.
struct EsdfStats {
  std::size_t voxels_known = 0;
  std::size_t sites = 0;
  std::size_t voxels_propagated = 0;  ///< voxels that received a site within the horizon
};

/// The blocks an ESDF lookup read last, so that samples close together (along a line) need few
/// hash look-ups: direct-mapped, 2³ slots chosen by the parity of the block index. One per
/// thread; valid for one Esdf.
class EsdfBlockCache {
 public:
  const EsdfLayer::BlockT* find(const EsdfLayer& layer, const Vec3i& b) {
    Slot& s = slots_[(b.x() & 1) | (b.y() & 1) << 1 | (b.z() & 1) << 2];
    if (!s.valid || s.key != b) {
      s.key = b;
      s.block = layer.find_block(b);
      s.valid = true;
    }
    return s.block;
  }

 private:
  struct Slot {
    Vec3i key = Vec3i::Zero();
    const EsdfLayer::BlockT* block = nullptr;
    bool valid = false;
  };
  std::array<Slot, 8> slots_{};
};

/// Built once from a TSDF; all queries are const and thread-safe.
class Esdf : public DistanceField {
 public:
  /// Builds the ESDF of the whole TSDF map.
  explicit Esdf(const TsdfMap& tsdf, const EsdfParams& params = {});

  std::optional<DistanceSample> query(const Vec3d& p) const override;
  /// query()'s distance alone (the same value, bit for bit), reading blocks through `cache`.
  std::optional<double> distance(const Vec3d& p, EsdfBlockCache& cache) const;
  double max_distance_m() const override { return max_distance_m_; }

  /// Distance at voxel g (nullopt when unknown).
  std::optional<double> voxel_distance(const Vec3i& g) const {
    const EsdfVoxel* e = layer_.find_voxel(g);
    if (!e || !e->known()) return std::nullopt;
    return e->distance_m;
  }
  /// Unit surface normal at voxel g from the ESDF gradient (central differences, one-sided
  /// next to unknown voxels), averaged over the (2r+1)³ neighbourhood when `smooth_radius` r > 0.
  /// Points away from the surface (out of obstacles); nullopt when it cannot be estimated.
  std::optional<Vec3d> normal(const Vec3i& g, int smooth_radius = 0) const;

  const EsdfLayer& layer() const { return layer_; }
  const EsdfStats& stats() const { return stats_; }
  double voxel_size() const { return layer_.voxel_size(); }

 private:
  std::optional<Vec3d> gradient_at(const Vec3i& g) const;

  EsdfLayer layer_;
  double max_distance_m_;
  EsdfStats stats_;
};

}  // namespace sweepmap::map
