#pragma once
/// \file
/// Ray casting against a triangle mesh with Embree 3, behind a small interface so that Embree's
/// headers stay inside src/. One Embree device and scene per RayCaster, released with it.
/// All queries are thread-safe (const) once the RayCaster is built.

#include <sweepmap/scene/mesh.hpp>

#include <cstdint>
#include <limits>
#include <memory>
#include <span>

namespace sweepmap::sim {

inline constexpr std::uint32_t kNoHit = std::numeric_limits<std::uint32_t>::max();

/// A ray in the caster's (local) frame. `direction` need not be unit length; distances are then
/// in units of |direction|.
struct Ray {
  Vec3f origin = Vec3f::Zero();
  Vec3f direction = Vec3f::UnitZ();
  float tmin = 0.f;
  float tmax = std::numeric_limits<float>::infinity();
};

struct Hit {
  float distance_m = std::numeric_limits<float>::infinity();  ///< t along the ray
  std::uint32_t triangle = kNoHit;
  bool hit() const { return triangle != kNoHit; }
};

/// Closest point on the mesh to a query point.
struct ClosestPoint {
  Vec3f point = Vec3f::Zero();
  float distance_m = std::numeric_limits<float>::infinity();
  std::uint32_t triangle = kNoHit;
};

class RayCaster {
 public:
  /// Builds the BVH. The mesh must outlive nothing: its geometry is copied into Embree buffers.
  explicit RayCaster(const scene::TriangleMesh& mesh);
  ~RayCaster();
  RayCaster(RayCaster&&) noexcept;
  RayCaster& operator=(RayCaster&&) noexcept;
  RayCaster(const RayCaster&) = delete;
  RayCaster& operator=(const RayCaster&) = delete;

  /// Closest hit along `direction` from `origin` within [tmin, tmax].
  Hit intersect(const Vec3f& origin, const Vec3f& direction, float tmin = 0.f,
                float tmax = std::numeric_limits<float>::infinity()) const;
  /// True when anything lies on the ray within [tmin, tmax].
  bool occluded(const Vec3f& origin, const Vec3f& direction, float tmin = 0.f,
                float tmax = std::numeric_limits<float>::infinity()) const;

  /// Batched closest hits: packets of 16 rays, parallel over chunks. `coherent` tells Embree the
  /// rays are neighbours (camera pixels), which speeds packet traversal.
  void intersect(std::span<const Ray> rays, std::span<Hit> hits, bool coherent = false) const;
  /// Batched occlusion tests; `blocked[i]` is set to 1 when ray i is occluded, else 0.
  void occluded(std::span<const Ray> rays, std::span<std::uint8_t> blocked) const;

  /// Closest point of the mesh to `p` within `max_distance_m` (distance +inf when none).
  ClosestPoint closest_point(const Vec3f& p,
                             float max_distance_m = std::numeric_limits<float>::infinity()) const;

  /// Closest hits of a 4×4 packet (Embree rtcIntersect16). Lanes with `valid[i] == false` are
  /// skipped. Exposed for the camera, which fills packets straight from pixel tiles.
  void intersect16(const bool valid[16], const float ox[16], const float oy[16], const float oz[16],
                   const float dx[16], const float dy[16], const float dz[16], float tmax,
                   float out_t[16], std::uint32_t out_tri[16], bool coherent) const;

  const scene::TriangleMesh& mesh() const;
  /// The plain, single-ray path (rtcIntersect1), for benchmarks that compare against it.
  Hit intersect1_plain(const Ray& ray) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace sweepmap::sim
