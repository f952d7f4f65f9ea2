#pragma once
/// \file
/// Ground-truth surface samples for scoring (DESIGN §4): area-weighted uniform points with the
/// face normal, and the *observable* test — a sample counts only if some ray from it, within 80°
/// of either side of its surface, leaves the scene's bounding box through a side or the top
/// without hitting anything. Reads the ground-truth mesh: for `eval` (and `sim`) only.
///
/// Optionally (ObservabilityParams::open_sky_range_m) the open air the sample is seen from must
/// also be near: some such ray must reach, unobstructed and within that range, a point of open
/// sky — nothing above it, or beyond the scene's footprint. Scenes built of overlapping one-sided
/// pieces (hills modelled as open shells standing on a base terrain that runs on beneath them)
/// leave buried faces whose rays find their way out through the gaps under the shells' rims,
/// tens of metres away: the box-exit test counts them, though no camera in the open air within
/// the resolution range sees them.

#include <sweepmap/core/progress.hpp>
#include <sweepmap/scene/mesh.hpp>
#include <sweepmap/sim/raycaster.hpp>

#include <cstdint>
#include <vector>

namespace sweepmap::eval {

struct SurfaceSample {
  Vec3f position = Vec3f::Zero();  ///< mesh-local frame
  Vec3f normal = Vec3f::UnitZ();   ///< the face normal (orientation not meaningful)
  std::uint32_t triangle = 0;
};

struct SamplingParams {
  double density_per_m2 = 25.0;  ///< samples per square metre
  std::uint64_t seed = 1;
};

/// Area-weighted samples: systematic sampling along the cumulative area (count = round(area ×
/// density), low variance), uniform barycentric position inside each chosen triangle.
std::vector<SurfaceSample> sample_surface(const scene::TriangleMesh& mesh,
                                          const SamplingParams& params);

struct ObservabilityParams {
  double cone_half_angle_deg = 80.0;  ///< rays within this angle of the normal, either side
  int rays_per_side = 64;             ///< candidate directions per side of the surface
  float offset_m = 1e-3f;             ///< ray origin lifted off the surface by this much
  std::uint64_t seed = 7;
  /// > 0: also require a point of open sky within this distance along an unobstructed ray of
  /// the cone (see the file's header); 0: the box-exit test alone.
  double open_sky_range_m = 0.0;
  /// Resolution of the open-sky height map (the highest surface per cell): 0 picks it from the
  /// scene's footprint (at least 0.1 m, at most about 4 M cells).
  double open_sky_cell_m = 0.0;
};

/// Per sample: 1 observable; 0 not (no ray of the cone leaves the box); 2 when a ray leaves the
/// box but none reaches open sky within ObservabilityParams::open_sky_range_m (only when that
/// range is set).
std::vector<std::uint8_t> observability(const sim::RayCaster& caster,
                                        const std::vector<SurfaceSample>& samples,
                                        const ObservabilityParams& params = {},
                                        Progress* progress = nullptr);

/// Marks each sample observable (1) or not (0). `caster` must hold the same mesh. `progress`,
/// when given, is advanced by one per sample.
std::vector<std::uint8_t> observable(const sim::RayCaster& caster,
                                     const std::vector<SurfaceSample>& samples,
                                     const ObservabilityParams& params = {},
                                     Progress* progress = nullptr);

/// Convenience: the observable samples only.
std::vector<SurfaceSample> observable_samples(const sim::RayCaster& caster,
                                              const std::vector<SurfaceSample>& samples,
                                              const ObservabilityParams& params = {});

}  // namespace sweepmap::eval
