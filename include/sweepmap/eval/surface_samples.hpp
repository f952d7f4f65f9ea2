#pragma once
/// \file
/// Ground-truth surface samples for scoring (DESIGN §4): area-weighted uniform points with the
/// face normal, and the *observable* test — a sample counts only if some ray from it, within 80°
/// of either side of its surface, leaves the scene's bounding box through a side or the top
/// without hitting anything. Reads the ground-truth mesh: for `eval` (and `sim`) only.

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
};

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
