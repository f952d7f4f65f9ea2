// TSDF integration: projective for depth frames, grouped rays for point clouds.
#include <sweepmap/core/error.hpp>
#include <sweepmap/map/tsdf.hpp>

#include "grid_walk.hpp"

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/info.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#if defined(__SSE2__) && !defined(SWEEPMAP_NO_SIMD)
#define SWEEPMAP_SSE2 1
#include <emmintrin.h>  // SSE2: the x86-64 baseline
#endif

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <unordered_set>

namespace sweepmap::map {
namespace {

/// Positions beyond this (m) would overflow voxel indices at fine voxel sizes.
constexpr double kMaxCoordinate = 1e6;

/// Four float lanes (F4) and lane masks (M4): SSE2 intrinsics where available, GCC/Clang vector
/// extensions otherwise (SWEEPMAP_NO_SIMD forces them). Both give the same bits: min/max are
/// SSE's a < b ? a : b and a > b ? a : b (the second operand when either is NaN).
namespace simd {

#ifdef SWEEPMAP_SSE2
struct F4 {
  __m128 x;
};
struct M4 {
  __m128 x;
};
inline F4 splat(float a) {
  return {_mm_set1_ps(a)};
}
inline F4 set4(float a, float b, float c, float d) {
  return {_mm_setr_ps(a, b, c, d)};
}
inline F4 load(const float* p) {
  return {_mm_loadu_ps(p)};
}
inline F4 load_aligned(const float* p) {
  return {_mm_load_ps(p)};
}
inline void store(float* p, F4 a) {
  _mm_storeu_ps(p, a.x);
}
inline F4 operator+(F4 a, F4 b) {
  return {_mm_add_ps(a.x, b.x)};
}
inline F4 operator-(F4 a, F4 b) {
  return {_mm_sub_ps(a.x, b.x)};
}
inline F4 operator*(F4 a, F4 b) {
  return {_mm_mul_ps(a.x, b.x)};
}
inline F4 operator/(F4 a, F4 b) {
  return {_mm_div_ps(a.x, b.x)};
}
inline F4 sqrt(F4 a) {
  return {_mm_sqrt_ps(a.x)};
}
inline F4 abs(F4 a) {
  return {_mm_andnot_ps(_mm_set1_ps(-0.f), a.x)};
}
/// The lanes truncated towards zero, as floats (lanes within the int32 range).
inline F4 trunc_float(F4 a) {
  return {_mm_cvtepi32_ps(_mm_cvttps_epi32(a.x))};
}
inline F4 min(F4 a, F4 b) {
  return {_mm_min_ps(a.x, b.x)};
}
inline F4 max(F4 a, F4 b) {
  return {_mm_max_ps(a.x, b.x)};
}
inline M4 operator<(F4 a, F4 b) {
  return {_mm_cmplt_ps(a.x, b.x)};
}
inline M4 operator<=(F4 a, F4 b) {
  return {_mm_cmple_ps(a.x, b.x)};
}
inline M4 operator>(F4 a, F4 b) {
  return {_mm_cmpgt_ps(a.x, b.x)};
}
inline M4 operator>=(F4 a, F4 b) {
  return {_mm_cmpge_ps(a.x, b.x)};
}
inline M4 mask(bool b) {
  return {_mm_castsi128_ps(_mm_set1_epi32(b ? -1 : 0))};
}
inline M4 operator&(M4 a, M4 b) {
  return {_mm_and_ps(a.x, b.x)};
}
inline M4 operator|(M4 a, M4 b) {
  return {_mm_or_ps(a.x, b.x)};
}
/// a and not b.
inline M4 and_not(M4 a, M4 b) {
  return {_mm_andnot_ps(b.x, a.x)};
}
inline F4 select(M4 m, F4 a, F4 b) {
  return {_mm_or_ps(_mm_and_ps(m.x, a.x), _mm_andnot_ps(m.x, b.x))};
}
inline unsigned bits(M4 m) {
  return static_cast<unsigned>(_mm_movemask_ps(m.x));
}
/// Truncation towards zero of lanes within the int32 range.
inline void truncate(std::int32_t* out, F4 a) {
  _mm_storeu_si128(reinterpret_cast<__m128i*>(out), _mm_cvttps_epi32(a.x));
}
#else
// GCC/Clang vector extensions: NEON on ARM, plain code where the target has no SIMD.
using V4f = float __attribute__((vector_size(16)));
using V4i = std::int32_t __attribute__((vector_size(16)));
struct F4 {
  V4f x;
};
struct M4 {
  V4i x;
};
inline F4 splat(float a) {
  return {V4f{a, a, a, a}};
}
inline F4 set4(float a, float b, float c, float d) {
  return {V4f{a, b, c, d}};
}
inline F4 load(const float* p) {
  F4 r;
  std::memcpy(&r.x, p, sizeof r.x);
  return r;
}
inline F4 load_aligned(const float* p) {
  return load(p);
}
inline void store(float* p, F4 a) {
  std::memcpy(p, &a.x, sizeof a.x);
}
inline F4 operator+(F4 a, F4 b) {
  return {a.x + b.x};
}
inline F4 operator-(F4 a, F4 b) {
  return {a.x - b.x};
}
inline F4 operator*(F4 a, F4 b) {
  return {a.x * b.x};
}
inline F4 operator/(F4 a, F4 b) {
  return {a.x / b.x};
}
inline F4 sqrt(F4 a) {
  return {V4f{std::sqrt(a.x[0]), std::sqrt(a.x[1]), std::sqrt(a.x[2]), std::sqrt(a.x[3])}};
}
inline F4 abs(F4 a) {
  return {std::bit_cast<V4f>(std::bit_cast<V4i>(a.x) &
                             V4i{0x7FFFFFFF, 0x7FFFFFFF, 0x7FFFFFFF, 0x7FFFFFFF})};
}
/// The lanes truncated towards zero, as floats (lanes within the int32 range).
inline F4 trunc_float(F4 a) {
  return {__builtin_convertvector(__builtin_convertvector(a.x, V4i), V4f)};
}
inline M4 operator<(F4 a, F4 b) {
  return {a.x < b.x};
}
inline M4 operator<=(F4 a, F4 b) {
  return {a.x <= b.x};
}
inline M4 operator>(F4 a, F4 b) {
  return {a.x > b.x};
}
inline M4 operator>=(F4 a, F4 b) {
  return {a.x >= b.x};
}
inline M4 mask(bool b) {
  const std::int32_t m = b ? -1 : 0;
  return {V4i{m, m, m, m}};
}
inline M4 operator&(M4 a, M4 b) {
  return {a.x & b.x};
}
inline M4 operator|(M4 a, M4 b) {
  return {a.x | b.x};
}
/// a and not b.
inline M4 and_not(M4 a, M4 b) {
  return {a.x & ~b.x};
}
inline F4 select(M4 m, F4 a, F4 b) {
  return {std::bit_cast<V4f>((m.x & std::bit_cast<V4i>(a.x)) | (~m.x & std::bit_cast<V4i>(b.x)))};
}
inline F4 min(F4 a, F4 b) {
  return select(a < b, a, b);
}
inline F4 max(F4 a, F4 b) {
  return select(a > b, a, b);
}
inline unsigned bits(M4 m) {
  unsigned r = 0;
  for (int k = 0; k < 4; ++k) r |= (m.x[k] != 0 ? 1u : 0u) << k;
  return r;
}
inline void truncate(std::int32_t* out, F4 a) {
  const V4i t = __builtin_convertvector(a.x, V4i);
  std::memcpy(out, &t, sizeof t);
}
#endif

/// Set lanes of a 4-lane mask (std::popcount is a library call on the x86-64 baseline).
inline int count(unsigned m4) {
  constexpr std::uint8_t kCount[16] = {0, 1, 1, 2, 1, 2, 2, 3, 1, 2, 2, 3, 2, 3, 3, 4};
  return kCount[m4 & 0xFu];
}

}  // namespace simd

/// Folds one observation into a voxel: weighted running mean of the distance, weighted sum of
/// directions, weight capped at max_weight (the direction sum scaled with it).
inline void update_voxel(TsdfVoxel& vox, float sdf, float w, const Vec3f& dir, float max_weight) {
  const float total = vox.weight + w;
  vox.distance_m = (vox.distance_m * vox.weight + sdf * w) / total;
  vox.direction_sum += w * dir;
  if (total > max_weight) {
    vox.direction_sum *= max_weight / total;
    vox.weight = max_weight;
  } else {
    vox.weight = total;
  }
}

/// Keeps the better cosine and the closer range (both rounded to nearest: +0.5 and truncation, as
/// they are never negative; no libm calls on the band's hot path).
inline void update_best_view(TsdfVoxel& vox, float cosine, float range_m) {
  const auto q = static_cast<std::uint16_t>(std::clamp(cosine, 0.f, 1.f) * 65535.f + 0.5f);
  vox.best_cos_q = std::max(vox.best_cos_q, q);
  const auto cm =
      static_cast<std::uint16_t>(std::min(65534.f, std::max(0.f, range_m) * 100.f + 0.5f));
  vox.best_range_cm = std::min(vox.best_range_cm, cm);
}

/// Weight of an update at depth z (optical axis or range) and signed distance sdf.
inline float update_weight(const TsdfParams& p, double z, double sdf, double v, double tau) {
  float w = 1.f;
  if (p.weight_model == WeightModel::InverseSquare) {
    const double zc = std::max(z, 0.1);
    w = static_cast<float>(1.0 / (zc * zc));
  }
  if (p.weight_dropoff && sdf < -v && tau > v) w *= static_cast<float>((tau + sdf) / (tau - v));
  return w;
}

/// Runs f with at most `max_threads` TBB threads. Arenas are kept (one per thread count): a
/// fresh arena per frame leaves its workers no time to join the short parallel phases.
template <typename F>
void run_in_arena(int max_threads, F&& f) {
  if (max_threads <= 0 || max_threads >= tbb::info::default_concurrency()) {
    f();
    return;
  }
  static std::mutex mutex;
  static std::map<int, std::unique_ptr<tbb::task_arena>> arenas;
  tbb::task_arena* arena;
  {
    const std::lock_guard<std::mutex> lock(mutex);
    auto& slot = arenas[max_threads];
    if (!slot) slot = std::make_unique<tbb::task_arena>(max_threads);
    arena = slot.get();
  }
  arena->execute(f);
}

/// tbb::parallel_for over a blocked range, or the body over the whole range when the arena has a
/// single thread (no tasks to split and schedule: the frame's phases are short).
template <typename Range, typename Body>
void parallel_for_range(const Range& range, const Body& body) {
  if (tbb::this_task_arena::max_concurrency() == 1) {
    body(range);
  } else {
    tbb::parallel_for(range, body);
  }
}

void check_params(const TsdfParams& p) {
  if (!(p.voxel_size_m > 0.0) || !std::isfinite(p.voxel_size_m)) {
    throw InputError("map: voxel size " + std::to_string(p.voxel_size_m) +
                     " m is not a positive number");
  }
  if (!(p.truncation_voxels >= 1.0)) {
    throw InputError("map: truncation of " + std::to_string(p.truncation_voxels) +
                     " voxels is below 1 voxel; use at least 1 (default 3)");
  }
  if (!(p.max_range_m > 0.0)) throw InputError("map: max range must be positive");
  if (!(p.max_weight > 0.0)) throw InputError("map: max weight must be positive");
  if (!(p.no_hit_range_m >= 0.0)) throw InputError("map: no-hit range must be 0 or more");
  if (std::isnan(p.no_hit_floor_z_m)) {
    throw InputError("map: the no-hit floor height is not a number (use -inf to disable it)");
  }
  if (p.best_view_range_m < 0.0 || p.best_view_range_m > 655.0) {
    throw InputError("map: best-view range R must be within [0, 655] m");
  }
}

}  // namespace

TsdfMap::TsdfMap(const TsdfParams& params) : params_(params), layer_(params.voxel_size_m) {
  check_params(params_);
}

namespace {

/// Normals from the depth image alone, per pixel on demand: tangents from the neighbours in x
/// and y (central differences, one-sided next to a depth step), camera frame, facing the camera.
class DepthNormals {
 public:
  explicit DepthNormals(const sim::DepthFrame& frame)
      : frame_(frame),
        w_(frame.width()),
        h_(frame.height()),
        inv_fx_(static_cast<float>(1.0 / frame.intrinsics.fx())),
        inv_fy_(static_cast<float>(1.0 / frame.intrinsics.fy())),
        cx_(static_cast<float>(frame.intrinsics.cx())),
        cy_(static_cast<float>(frame.intrinsics.cy())) {}

  /// Unit normal at pixel (u, v) in the camera frame; zero when it cannot be estimated.
  Vec3f camera_normal(int u, int v) const {
    if (!usable(u, v)) return Vec3f::Zero();
    Vec3f tx, ty;
    if (!tangent(u, v, 1, 0, tx) || !tangent(u, v, 0, 1, ty)) return Vec3f::Zero();
    Vec3f n = tx.cross(ty);
    const float len = n.norm();
    if (!(len > 0.f)) return Vec3f::Zero();
    n /= len;
    return n.dot(point(u, v)) > 0.f ? Vec3f(-n) : n;
  }

 private:
  float depth(int u, int v) const { return frame_.depth_m[static_cast<std::size_t>(v) * w_ + u]; }
  Vec3f point(int u, int v) const {
    const float z = depth(u, v);
    return Vec3f((u + 0.5f - cx_) * inv_fx_ * z, (v + 0.5f - cy_) * inv_fy_ * z, z);
  }
  bool usable(int u, int v) const {
    if (u < 0 || v < 0 || u >= w_ || v >= h_) return false;
    const float z = depth(u, v);
    return std::isfinite(z) && z > 0.f;
  }
  // A neighbour is on the same surface when its depth differs by at most 10 % (a plane at 85°
  // incidence changes depth by ~2.6 % per pixel at the default field of view).
  bool tangent(int u, int v, int du, int dv, Vec3f& out) const {
    const float z = depth(u, v);
    const bool plus = usable(u + du, v + dv) && std::abs(depth(u + du, v + dv) - z) <= 0.1f * z;
    const bool minus = usable(u - du, v - dv) && std::abs(depth(u - du, v - dv) - z) <= 0.1f * z;
    if (plus && minus) {
      out = point(u + du, v + dv) - point(u - du, v - dv);
    } else if (plus) {
      out = point(u + du, v + dv) - point(u, v);
    } else if (minus) {
      out = point(u, v) - point(u - du, v - dv);
    } else {
      return false;
    }
    return true;
  }

  const sim::DepthFrame& frame_;
  int w_, h_;
  float inv_fx_, inv_fy_, cx_, cy_;
};

}  // namespace

std::vector<Vec3f> estimate_depth_normals(const sim::DepthFrame& frame) {
  const int w = frame.width(), h = frame.height();
  std::vector<Vec3f> normals(frame.intrinsics.pixels(), Vec3f::Zero());
  const Eigen::Matrix3f rot = frame.pose.rotation().cast<float>();
  const DepthNormals estimator(frame);
  tbb::parallel_for(tbb::blocked_range<int>(0, h), [&](const tbb::blocked_range<int>& rows) {
    for (int v = rows.begin(); v != rows.end(); ++v) {
      for (int u = 0; u < w; ++u) {
        const Vec3f n = estimator.camera_normal(u, v);
        if (!n.isZero()) normals[static_cast<std::size_t>(v) * w + u] = rot * n;
      }
    }
  });
  return normals;
}

namespace {

/// Everything the projective update of one frame needs, in float and in the camera's terms.
struct FrameSetup {
  int w = 0, h = 0;
  const float* depth = nullptr;
  float fx = 0.f, fy = 0.f, cx = 0.f, cy = 0.f;
  Eigen::Matrix3f rot_t;  ///< world → camera
  Vec3d cam = Vec3d::Zero();
  float v = 0.f, tau = 0.f, max_range = 0.f, no_hit_range = 0.f, floor_z = 0.f;
  float band = 0.f, best_range = 0.f, max_weight = 0.f;
  bool carve = false, floor_on = false, best_view = false, need_cosine = false;
  bool incidence_weighting = false, dropoff = false, inverse_square = false;
};

/// Per-pixel z intervals [near, far] (camera z, m) in which voxels projecting to that pixel can
/// be updated, as min-near / max-far tiles of 8×8 pixels and coarser levels (each 2×2 of the
/// one below). A box of voxels needs updating only if its z range meets the interval of the
/// tiles its projection covers: this is the frustum's block selection.
class ReachTiles {
 public:
  static constexpr int kTileShift = 3;
  static constexpr int kTile = 8;

  /// Per pixel: hits within the max range give [0 (carving) or z − τ, z + τ]; pixels with no hit
  /// within it give [0, no_hit_reach(rx, ry)] when that is positive (rx, ry: the pixel's ray at
  /// z = 1). The 1 % margins at the max range keep pixels near it on both sides of the test.
  template <typename NoHitReach>
  ReachTiles(const FrameSetup& s, NoHitReach&& no_hit_reach) {
    const int w = s.w, h = s.h;
    const float inv_fx = 1.f / s.fx, inv_fy = 1.f / s.fy, tau = s.tau;
    std::vector<float> rxs(static_cast<std::size_t>(w));
    for (int u = 0; u < w; ++u) rxs[static_cast<std::size_t>(u)] = (u + 0.5f - s.cx) * inv_fx;
    const float max2 = s.max_range * s.max_range;
    const float hit_limit = 1.0201f * max2, miss_limit = 0.9801f * max2;
    constexpr float inf = std::numeric_limits<float>::infinity();
    const bool carve = s.carve;
    const float* depth = s.depth;
    using simd::F4, simd::M4;
    const F4 inf4 = simd::splat(inf), neg_inf4 = simd::splat(-inf), zero4 = simd::splat(0.f);
    const F4 hit_limit4 = simd::splat(hit_limit), miss_limit4 = simd::splat(miss_limit);
    int tw = (w + kTile - 1) / kTile, th = (h + kTile - 1) / kTile;
    Level base{tw, th, std::vector<Tile>(static_cast<std::size_t>(tw) * th)};
    std::vector<float> rx2s(static_cast<std::size_t>(w));
    for (int u = 0; u < w; ++u) {
      rx2s[static_cast<std::size_t>(u)] =
          rxs[static_cast<std::size_t>(u)] * rxs[static_cast<std::size_t>(u)];
    }
    // Per tile of a row of tiles: the SIMD lanes keep the least and greatest depth of a hit
    // (z ± τ and max(z − τ, 0) are monotonic in z, so their bounds follow from those once per
    // tile); the pixels past the last four of a tile's row are taken one by one.
    struct Acc {
      F4 zmin4, zmax4;
      M4 sure4;
      float lo, hi, free;
      bool any_miss;
    };
    parallel_for_range(tbb::blocked_range<int>(0, th), [&](const tbb::blocked_range<int>& rows) {
      std::vector<Acc> accs(static_cast<std::size_t>(tw));
      for (int ty = rows.begin(); ty != rows.end(); ++ty) {
        const int v0 = ty * kTile, v1 = std::min(h, v0 + kTile);
        for (Acc& a : accs) a = {inf4, neg_inf4, simd::mask(true), inf, -inf, inf, false};
        // Pixel rows across all tiles of the row of tiles (four pixels at a time).
        for (int v = v0; v < v1; ++v) {
          const float ry = (v + 0.5f - s.cy) * inv_fy, ry2 = ry * ry + 1.f;
          const F4 ry2v = simd::splat(ry2);
          const float* depth_row = depth + static_cast<std::size_t>(v) * w;
          for (int tx = 0; tx < tw; ++tx) {
            Acc& a = accs[static_cast<std::size_t>(tx)];
            const int u0 = tx * kTile, n = std::min(w, u0 + kTile) - u0;
            const float* row = depth_row + u0;
            const float* rx2_row = rx2s.data() + u0;
            int i = 0;
            for (; i + 4 <= n; i += 4) {
              // A free-only pixel (negative depth −d) bounds like a hit at d.
              const F4 z = simd::abs(simd::load(row + i)), rx2 = simd::load(rx2_row + i);
              const F4 range2 = z * z * (rx2 + ry2v);  // +inf when no hit
              const M4 positive = z > zero4;
              const M4 hit = positive & (range2 <= hit_limit4);
              a.sure4 = a.sure4 & positive & (range2 <= miss_limit4);
              a.zmin4 = simd::min(a.zmin4, simd::select(hit, z, inf4));
              a.zmax4 = simd::max(a.zmax4, simd::select(hit, z, neg_inf4));
            }
            for (; i < n; ++i) {
              const float z = std::abs(row[i]);
              const float range2 = z * z * (rx2_row[i] + ry2);  // +inf when no hit
              const bool hit = z > 0.f && range2 <= hit_limit;
              const bool sure_hit = z > 0.f && range2 <= miss_limit;
              a.any_miss |= !sure_hit;
              a.lo = std::min(a.lo, hit ? (carve ? 0.f : std::max(0.f, z - tau)) : inf);
              a.hi = std::max(a.hi, hit ? z + tau : -inf);
              a.free = std::min(a.free, hit ? z - tau : inf);
            }
          }
        }
        for (int tx = 0; tx < tw; ++tx) {
          const int u0 = tx * kTile, u1 = std::min(w, u0 + kTile);
          const Acc& a = accs[static_cast<std::size_t>(tx)];
          const F4 zmin4 = a.zmin4, zmax4 = a.zmax4;
          const M4 sure4 = a.sure4;
          float lo = a.lo, hi = a.hi, free = a.free;
          bool any_miss = a.any_miss;
          alignas(16) float zmin_l[4], zmax_l[4];
          simd::store(zmin_l, zmin4);
          simd::store(zmax_l, zmax4);
          const float zmin =
              std::min(std::min(zmin_l[0], zmin_l[1]), std::min(zmin_l[2], zmin_l[3]));
          const float zmax =
              std::max(std::max(zmax_l[0], zmax_l[1]), std::max(zmax_l[2], zmax_l[3]));
          if (zmin < inf) {  // a hit among the SIMD lanes
            lo = std::min(lo, carve ? 0.f : std::max(0.f, zmin - tau));
            hi = std::max(hi, zmax + tau);
            free = std::min(free, zmin - tau);
          }
          any_miss |= simd::bits(sure4) != 0xFu;
          if (any_miss && s.carve && !s.floor_on) {
            // Without a floor every ray with no hit carves to the same range.
            const double reach = no_hit_reach(0.f, 0.f);
            if (reach > 0.0) {
              lo = 0.f;
              hi = std::max(hi, static_cast<float>(reach));
            }
          } else if (any_miss && s.carve) {
            for (int v = v0; v < v1; ++v) {
              const float ry = (v + 0.5f - s.cy) * inv_fy, ry2 = ry * ry + 1.f;
              for (int u = u0; u < u1; ++u) {
                const float z = std::abs(s.depth[static_cast<std::size_t>(v) * w + u]);
                const float rx = rxs[static_cast<std::size_t>(u)];
                if (z > 0.f && z * z * (rx * rx + ry2) <= miss_limit) continue;
                const double reach = no_hit_reach(rx, ry);
                if (reach > 0.0) {
                  lo = 0.f;
                  hi = std::max(hi, static_cast<float>(reach));
                }
              }
            }
          }
          base.tiles[static_cast<std::size_t>(ty) * tw + tx] = {lo, -hi, s.carve ? free : -inf,
                                                                any_miss ? -1.f : 0.f};
        }
      }
    });
    // Windows: per tile, the minimum over the 2^j × 2^j tiles from it (clipped to the image),
    // so the bounds of a rectangle of at most 2^(j+1) tiles a side are four look-ups.
    for (int j = 1; j <= kWindowLevels; ++j) {
      const std::vector<Tile>& below = j == 1 ? base.tiles : windows_.back();
      const int d = 1 << (j - 1);
      std::vector<Tile> up(below.size());
      parallel_for_range(tbb::blocked_range<int>(0, th), [&](const tbb::blocked_range<int>& rows) {
        for (int y = rows.begin(); y != rows.end(); ++y) {
          const Tile* r0 = below.data() + static_cast<std::size_t>(y) * tw;
          const Tile* r1 = y + d < th ? r0 + static_cast<std::size_t>(d) * tw : r0;
          Tile* out = up.data() + static_cast<std::size_t>(y) * tw;
          for (int x = 0; x < tw; ++x) {
            const int xd = x + d < tw ? x + d : x;
            out[x].store(simd::min(simd::min(r0[x].load(), r0[xd].load()),
                                   simd::min(r1[x].load(), r1[xd].load())));
          }
        }
      });
      windows_.push_back(std::move(up));
    }
    levels_.push_back(std::move(base));
    while (levels_.back().tw > 1 || levels_.back().th > 1) {
      const Level& below = levels_.back();
      tw = (below.tw + 1) / 2;
      th = (below.th + 1) / 2;
      Level up{tw, th, std::vector<Tile>(static_cast<std::size_t>(tw) * th)};
      for (int y = 0; y < below.th; ++y) {
        for (int x = 0; x < below.tw; ++x) {
          const std::size_t i = static_cast<std::size_t>(y) * below.tw + x;
          const std::size_t j = static_cast<std::size_t>(y / 2) * tw + x / 2;
          up.tiles[j].store(simd::min(up.tiles[j].load(), below.tiles[i].load()));
        }
      }
      levels_.push_back(std::move(up));
    }
  }

  /// The farthest reach of the whole frame (−inf when nothing is updated).
  float far_max() const { return -levels_.back().tiles[0].neg_far; }

  /// Min near and max far over the pixel rectangle [u0, u1] × [v0, v1] (inclusive, clipped).
  /// `free`: the camera z before which the pixels of the rectangle with a hit within the max
  /// range saw free space (τ before the hit; −inf when not carving); `miss`: whether some pixel
  /// had no hit within the max range.
  void query(int u0, int u1, int v0, int v1, float& near, float& far, float& free,
             bool& miss) const {
    // Tiles of level l are kTile·2^l pixels wide: shifts, as the pixels are never negative.
    static_assert(kTile == 1 << kTileShift);
    {
      const int tx0 = u0 >> kTileShift, tx1 = u1 >> kTileShift;
      const int ty0 = v0 >> kTileShift, ty1 = v1 >> kTileShift;
      const int span = std::max(tx1 - tx0, ty1 - ty0);  // tiles a side, minus one
      if (span < 2 << kWindowLevels) {
        // The smallest window 2^j with 2^(j+1) > span: four windows cover the rectangle.
        const int j = span == 0 ? 0 : std::bit_width(static_cast<unsigned>(span)) - 1;
        const int d = 1 << j;
        const std::vector<Tile>& win =
            j == 0 ? levels_[0].tiles : windows_[static_cast<std::size_t>(j - 1)];
        const int tw = levels_[0].tw;
        const int xa = tx0, xb = std::max(tx0, tx1 - d + 1);
        const int ya = ty0, yb = std::max(ty0, ty1 - d + 1);
        const Tile* ra = win.data() + static_cast<std::size_t>(ya) * tw;
        const Tile* rb = win.data() + static_cast<std::size_t>(yb) * tw;
        Tile t;
        t.store(simd::min(simd::min(ra[xa].load(), ra[xb].load()),
                          simd::min(rb[xa].load(), rb[xb].load())));
        near = t.near;
        far = -t.neg_far;
        free = t.free;
        miss = t.miss < 0.f;
        return;
      }
    }
    int l = 0, sh = kTileShift;
    while (l + 1 < static_cast<int>(levels_.size()) &&
           ((u1 >> sh) - (u0 >> sh) > 3 || (v1 >> sh) - (v0 >> sh) > 3)) {
      ++l;
      ++sh;
    }
    const Level& lv = levels_[static_cast<std::size_t>(l)];
    simd::F4 acc = Tile{}.load();
    const int tx0 = u0 >> sh, tx1 = u1 >> sh;
    for (int ty = v0 >> sh; ty <= (v1 >> sh); ++ty) {
      const Tile* row = lv.tiles.data() + static_cast<std::size_t>(ty) * lv.tw;
      for (int tx = tx0; tx <= tx1; ++tx) acc = simd::min(acc, row[tx].load());
    }
    Tile t;
    t.store(acc);
    near = t.near;
    far = -t.neg_far;
    free = t.free;
    miss = t.miss < 0.f;
  }

 private:
  /// One tile's bounds, combined by a plain minimum (SIMD): the far end is stored negated, a
  /// missing hit as −1. Default: nothing reached.
  struct alignas(16) Tile {
    float near = std::numeric_limits<float>::infinity();
    float neg_far = std::numeric_limits<float>::infinity();
    float free = std::numeric_limits<float>::infinity();
    float miss = 0.f;
    simd::F4 load() const { return simd::load_aligned(&near); }
    void store(simd::F4 x) { simd::store(&near, x); }
  };
  static_assert(sizeof(Tile) == 4 * sizeof(float));
  struct Level {
    int tw, th;
    std::vector<Tile> tiles;
  };
  std::vector<Level> levels_;
  static constexpr int kWindowLevels = 3;
  /// windows_[j − 1]: per tile, the 2^j × 2^j tiles from it (j = 1 … kWindowLevels).
  std::vector<std::vector<Tile>> windows_;
};

/// One block a frame may update, and which of its eight 4³ octants may hold updated voxels.
struct BlockCandidate {
  Vec3i index;
  std::uint8_t octants;  ///< bit i: octant (i & 1, i >> 1 & 1, i >> 2 & 1) in half-block units
  /// Octants every voxel of which projects into the image in front of its pixel's free-space
  /// limit: each gets the free-space update (d = τ), no depth lookup needed.
  std::uint8_t free_octants;
  /// Octants (a superset of free_octants) every voxel of which that projects into the image is in
  /// front of its pixel's free-space limit: the image test alone picks the voxels to update.
  std::uint8_t edge_free_octants;
  /// Octants whose voxels all project into the image (in front of the camera).
  std::uint8_t inside_octants;
  /// Per octant, its rows of four voxels along x (bit 4·z + y, local to the octant) that update
  /// nothing (beyond the camera-z interval of the pixels the octant covers), and those every
  /// voxel of which in the image is free space (in front of those pixels' free-space limit).
  std::array<std::uint16_t, 8> skip_rows, free_rows;
};

/// The blocks whose voxels a frame may update: an octree descent over the blocks of the frustum's
/// bounding box, down to the octants of single blocks, keeping the boxes whose projection covers
/// pixels whose z interval meets the box's z range. Conservative (every voxel the projective
/// update can change lies in a kept octant). Subtrees run in parallel and are concatenated in
/// a fixed order, so the result does not depend on the thread count.
class BlockSelector {
 public:
  BlockSelector(const FrameSetup& s, const ReachTiles& tiles, double voxel_size)
      : s_(s), tiles_(tiles), voxel_(voxel_size), block_(voxel_size * kBlockSide) {}

  /// The candidates into `out`; `parts`: per-subtree lists (kept between frames, as `out`, so
  /// their memory is not allocated anew each frame).
  void select(const Vec3i& lo, const Vec3i& hi, std::vector<std::vector<BlockCandidate>>& parts,
              std::vector<BlockCandidate>& out) const {
    // The top two levels of the octree, serially: up to 64 subtrees.
    std::vector<std::pair<Vec3i, Vec3i>> boxes = {{lo, hi}}, next;
    for (int level = 0; level < 2; ++level) {
      next.clear();
      for (const auto& [a, b] : boxes) {
        if (a == b) {
          next.emplace_back(a, b);
        } else {
          split(a, b, [&](const Vec3i& ca, const Vec3i& cb) { next.emplace_back(ca, cb); });
        }
      }
      boxes.swap(next);
    }
    if (parts.size() < boxes.size()) parts.resize(boxes.size());
    parallel_for_range(tbb::blocked_range<std::size_t>(0, boxes.size(), 1),
                       [&](const tbb::blocked_range<std::size_t>& range) {
                         for (std::size_t i = range.begin(); i != range.end(); ++i) {
                           parts[i].clear();
                           descend(boxes[i].first, boxes[i].second, parts[i]);
                         }
                       });
    out.clear();
    for (std::size_t i = 0; i < boxes.size(); ++i) {
      out.insert(out.end(), parts[i].begin(), parts[i].end());
    }
  }

 private:
  /// A box's corners seen from the camera: z range, image rectangle, farthest distance.
  struct Footprint {
    float z_lo, z_hi, u_lo, u_hi, v_lo, v_hi, dist2_max;
    bool straddles;  ///< a corner at or behind the camera plane: rectangle unbounded

    /// From the lane-wise minimum and maximum of the corners' (z, u, v, distance²) (see
    /// corners(): the (u, v) of corners at or behind the camera plane are unused).
    static Footprint of(simd::F4 lo, simd::F4 hi) {
      alignas(16) float l[4], h[4];
      simd::store(l, lo);
      simd::store(h, hi);
      return {l[0], h[0], l[1], h[1], l[2], h[2], std::max(0.f, h[3]), l[0] <= 1e-3f};
    }
  };

  /// Four points in camera coordinates (SIMD lanes) as (z, u, v, distance²) each, their
  /// projection (u, v) being 0 at or behind the camera plane.
  void corners(simd::F4 x, simd::F4 y, simd::F4 z, simd::F4* out) const {
    using simd::F4;
    const simd::M4 front = z > simd::splat(1e-3f);
    const F4 inv_z = simd::splat(1.f) / z, zero = simd::splat(0.f);
    alignas(16) float zs[4], us[4], vs[4], d2s[4];
    simd::store(zs, z);
    simd::store(us, simd::select(front, simd::splat(s_.fx) * x * inv_z + simd::splat(s_.cx), zero));
    simd::store(vs, simd::select(front, simd::splat(s_.fy) * y * inv_z + simd::splat(s_.cy), zero));
    simd::store(d2s, x * x + (y * y + z * z));  // as Eigen's squaredNorm()
    for (int k = 0; k < 4; ++k) out[k] = simd::set4(zs[k], us[k], vs[k], d2s[k]);
  }

  /// True when the box of voxel centres [a, e] (world, m) may hold a voxel the frame updates.
  /// `free_space` (optional) tells whether every voxel of it gets the free-space update.
  bool needed(const Vec3d& a_world, const Vec3d& e_world, bool* free_space = nullptr) const {
    using simd::F4, simd::M4;
    const Vec3f c0 = s_.rot_t * (a_world - s_.cam).cast<float>();
    const Eigen::Matrix3f edges = s_.rot_t * (e_world - a_world).cast<float>().asDiagonal();
    // The eight corners c0 (+ edge 0 when k & 1) (+ edge 1 when k & 2) (+ edge 2 when k & 4),
    // summed in that order, four at a time (SIMD): the halves k < 4 and k ≥ 4 differ by edge 2.
    const M4 m0 = simd::set4(0.f, 1.f, 0.f, 1.f) > simd::splat(0.f);
    const M4 m1 = simd::set4(0.f, 0.f, 1.f, 1.f) > simd::splat(0.f);
    std::array<F4, 8> pts;
    for (int half = 0; half < 2; ++half) {
      F4 xyz[3];
      for (int i = 0; i < 3; ++i) {
        F4 c = simd::splat(c0[i]);
        c = simd::select(m0, c + simd::splat(edges(i, 0)), c);
        c = simd::select(m1, c + simd::splat(edges(i, 1)), c);
        if (half) c = c + simd::splat(edges(i, 2));
        xyz[i] = c;
      }
      corners(xyz[0], xyz[1], xyz[2], pts.data() + 4 * half);
    }
    F4 lo = pts[0], hi = pts[0];
    for (int k = 1; k < 8; ++k) {
      lo = simd::min(lo, pts[k]);
      hi = simd::max(hi, pts[k]);
    }
    return needed(Footprint::of(lo, hi), free_space);
  }

  /// The camera-z bounds of the pixels a footprint covers: voxels beyond [near, far] update
  /// nothing, those in front of `free` (−inf: none) are free space when they are in the image.
  struct Limits {
    float near, far, free;
  };

  bool needed(const Footprint& f, bool* free_space, Limits* limits = nullptr) const {
    if (f.z_hi <= 1e-6f || f.z_lo > s_.max_range) return false;
    int u0 = 0, u1 = s_.w - 1, v0 = 0, v1 = s_.h - 1;
    if (!f.straddles) {
      if (f.u_hi < 0.f || f.v_hi < 0.f || f.u_lo >= s_.w || f.v_lo >= s_.h) return false;
      u0 = std::max(0, static_cast<int>(f.u_lo));
      v0 = std::max(0, static_cast<int>(f.v_lo));
      u1 = std::min(s_.w - 1, static_cast<int>(f.u_hi));
      v1 = std::min(s_.h - 1, static_cast<int>(f.v_hi));
    }
    float near, far, free;
    bool miss;
    tiles_.query(u0, u1, v0, v1, near, far, free, miss);
    const bool needed = near <= far && f.z_hi >= near && f.z_lo <= far;
    if (free_space) {
      // Pixels with a hit carve up to τ before it; those without carve within the no-hit range
      // (at least; farther down to the floor). The pixels are those of the image the box covers.
      const bool freeable = needed && s_.carve && !f.straddles && f.z_lo > 1e-6f &&
                            f.dist2_max <= s_.max_range * s_.max_range &&
                            (!miss || f.dist2_max <= s_.no_hit_range * s_.no_hit_range);
      if (limits) *limits = {near, far, freeable ? free : -std::numeric_limits<float>::infinity()};
      *free_space = freeable && f.z_hi < free && inside(f);
    }
    return needed;
  }

  /// Whether the footprint lies wholly inside the image (in front of the camera).
  bool inside(const Footprint& f) const {
    return !f.straddles && f.u_lo >= 0.f && f.v_lo >= 0.f && f.u_hi < s_.w && f.v_hi < s_.h;
  }

  /// The octants of block b that may hold updated voxels, those wholly in free space (or in
  /// free space where in the image), those wholly in the image, and per octant the rows to skip
  /// or update as free space (row_masks()). An octant's box is that of its voxel centres,
  /// widened by 1/64 voxel on every side (float rounding of the corners against the voxels' own
  /// projections never crosses that). Four octants at a time (SIMD lanes: the octants of one
  /// half of the block along z), corner by corner.
  void octants(const Vec3i& b, BlockCandidate& cand) const {
    using simd::F4;
    const Vec3f c0 = s_.rot_t * (b.cast<double>() * block_ - s_.cam).cast<float>();
    const auto v = static_cast<float>(voxel_);
    const Vec3f ex = s_.rot_t.col(0) * v, ey = s_.rot_t.col(1) * v, ez = s_.rot_t.col(2) * v;
    constexpr float kLo = 0.5f - 1.f / 64, kSpan = kBlockSide / 2 - 1 + 2.f / 64;
    constexpr float kHalf = kBlockSide / 2;
    // Lower corners of octants (i & 1, i >> 1 & 1) in voxels along x and y.
    const F4 ax = simd::set4(kLo, kLo + kHalf, kLo, kLo + kHalf);
    const F4 ay = simd::set4(kLo, kLo, kLo + kHalf, kLo + kHalf);
    const F4 front_z = simd::splat(1e-3f), one = simd::splat(1.f), zero = simd::splat(0.f);
    const F4 fx = simd::splat(s_.fx), fy = simd::splat(s_.fy), cx = simd::splat(s_.cx),
             cy = simd::splat(s_.cy);
    cand.index = b;
    cand.octants = cand.free_octants = cand.edge_free_octants = cand.inside_octants = 0;
    cand.skip_rows.fill(0);
    cand.free_rows.fill(0);
    for (int zh = 0; zh < 2; ++zh) {
      const float az = kLo + zh * kHalf;
      F4 base[3];
      for (int i = 0; i < 3; ++i) {
        base[i] =
            simd::splat(c0[i] + az * ez[i]) + ax * simd::splat(ex[i]) + ay * simd::splat(ey[i]);
      }
      constexpr float inf = std::numeric_limits<float>::infinity();
      F4 z_lo = simd::splat(inf), z_hi = simd::splat(-inf), u_lo = z_lo, u_hi = z_hi, v_lo = z_lo,
         v_hi = z_hi, d2_hi = z_hi;
      for (int k = 0; k < 8; ++k) {
        F4 q[3];
        for (int i = 0; i < 3; ++i) {
          float off = 0.f;
          if (k & 1) off += kSpan * ex[i];
          if (k & 2) off += kSpan * ey[i];
          if (k & 4) off += kSpan * ez[i];
          q[i] = base[i] + simd::splat(off);
        }
        const simd::M4 front = q[2] > front_z;
        const F4 inv_z = one / q[2];
        const F4 u = simd::select(front, fx * q[0] * inv_z + cx, zero);
        const F4 vv = simd::select(front, fy * q[1] * inv_z + cy, zero);
        const F4 d2 = q[0] * q[0] + (q[1] * q[1] + q[2] * q[2]);
        z_lo = simd::min(z_lo, q[2]);
        z_hi = simd::max(z_hi, q[2]);
        u_lo = simd::min(u_lo, u);
        u_hi = simd::max(u_hi, u);
        v_lo = simd::min(v_lo, vv);
        v_hi = simd::max(v_hi, vv);
        d2_hi = simd::max(d2_hi, d2);
      }
      alignas(16) float zl[4], zu[4], ul[4], uu[4], vl[4], vu[4], dd[4];
      simd::store(zl, z_lo);
      simd::store(zu, z_hi);
      simd::store(ul, u_lo);
      simd::store(uu, u_hi);
      simd::store(vl, v_lo);
      simd::store(vu, v_hi);
      simd::store(dd, d2_hi);
      for (int k = 0; k < 4; ++k) {
        Footprint f;
        f.z_lo = zl[k];
        f.z_hi = zu[k];
        f.u_lo = ul[k];
        f.u_hi = uu[k];
        f.v_lo = vl[k];
        f.v_hi = vu[k];
        f.dist2_max = std::max(0.f, dd[k]);
        f.straddles = zl[k] <= 1e-3f;  // as Footprint::of()
        bool free = false;
        const int o = 4 * zh + k;
        Limits lim;
        if (!needed(f, &free, &lim)) continue;
        cand.octants |= 1u << o;
        if (free) {
          cand.free_octants |= 1u << o;
          continue;
        }
        if (f.z_hi < lim.free) cand.edge_free_octants |= 1u << o;
        if (inside(f)) cand.inside_octants |= 1u << o;
        row_masks(c0, ex, ey, ez, o, lim, cand);
      }
    }
  }

  /// The rows of octant o to skip and those wholly free (see BlockCandidate), by the camera z of
  /// their voxel centres against the octant's limits, with a margin for the rounding of these
  /// z against those integrate_block() computes. c0: the block's corner, e*: voxel steps.
  static void row_masks(const Vec3f& c0, const Vec3f& ex, const Vec3f& ey, const Vec3f& ez, int o,
                        const Limits& lim, BlockCandidate& cand) {
    using simd::F4;
    auto margin = [](float z) { return 1e-4f * std::abs(z) + 1e-4f; };
    const F4 near = simd::splat(lim.near - margin(lim.near));
    const F4 far = simd::splat(lim.far + margin(lim.far));
    const F4 free = simd::splat(lim.free - margin(lim.free));
    constexpr int kHalf = kBlockSide / 2;
    const int ox = (o & 1) * kHalf, oy = ((o >> 1) & 1) * kHalf, oz = ((o >> 2) & 1) * kHalf;
    const float x0 = (ox + 0.5f) * ex.z(), x3 = (ox + 3.5f) * ex.z();
    const auto foy = static_cast<float>(oy);
    const F4 ys = (simd::set4(foy, foy + 1.f, foy + 2.f, foy + 3.f) + simd::splat(0.5f)) *
                  simd::splat(ey.z());
    unsigned skip = 0, frees = 0;
    for (int k = 0; k < kHalf; ++k) {
      const F4 z = simd::splat(c0.z() + (oz + k + 0.5f) * ez.z()) + ys;
      const F4 lo = z + simd::splat(std::min(x0, x3)), hi = z + simd::splat(std::max(x0, x3));
      skip |= simd::bits((lo > far) | (hi < near)) << (kHalf * k);
      frees |= simd::bits(hi < free) << (kHalf * k);
    }
    cand.skip_rows[static_cast<std::size_t>(o)] = static_cast<std::uint16_t>(skip);
    cand.free_rows[static_cast<std::size_t>(o)] = static_cast<std::uint16_t>(frees);
  }

  void descend(const Vec3i& lo, const Vec3i& hi, std::vector<BlockCandidate>& out) const {
    const Vec3d half = Vec3d::Constant(0.5 * voxel_);
    bool free_space = false;
    if (!needed(lo.cast<double>() * block_ + half,
                (hi + Vec3i::Ones()).cast<double>() * block_ - half,
                lo == hi ? &free_space : nullptr)) {
      return;
    }
    if (free_space) {
      out.push_back({lo, 0xFF, 0xFF, 0xFF, 0xFF, {}, {}});
      return;
    }
    if (lo == hi) {
      // The octants of the block: 4³ voxels each.
      BlockCandidate cand;
      octants(lo, cand);
      if (cand.octants) out.push_back(cand);
      return;
    }
    split(lo, hi, [&](const Vec3i& a, const Vec3i& b) { descend(a, b, out); });
  }

  /// Calls f(a, b) for the (up to 8) octree children of the box of blocks [lo, hi], in order.
  template <typename F>
  static void split(const Vec3i& lo, const Vec3i& hi, F&& f) {
    const Vec3i mid = lo + (hi - lo) / 2;  // lo ≤ mid < hi along every axis longer than one
    for (int k = 0; k < 8; ++k) {
      Vec3i a, b;
      bool empty = false;
      for (int i = 0; i < 3; ++i) {
        const bool upper = (k >> i) & 1;
        if (upper && lo[i] == hi[i]) empty = true;
        a[i] = upper ? mid[i] + 1 : lo[i];
        b[i] = upper ? hi[i] : (lo[i] == hi[i] ? lo[i] : mid[i]);
      }
      if (!empty) f(a, b);
    }
  }

  const FrameSetup& s_;
  const ReachTiles& tiles_;
  double voxel_, block_;
};

/// The weights of the band update of the voxels `mask` selects among four consecutive ones
/// (SIMD, no branches per voxel), each projecting to pixel (uf, vf) inside the image ((iu, iv)
/// its pixel) with measured depth zm (a hit within the max range) at signed distance
/// sdf ∈ [−τ, τ]. Voxels in front of the surface (sdf < τ) next to a depth discontinuity (a
/// depth step above max(τ, 5 % of the depth) between the 2×2 pixels around the projection, a
/// continuous surface at 80° incidence steps ~1.3 % per pixel) are skipped: their nearest pixel
/// may have seen another surface (a silhouette). The weight: `wts` (inverse square or 1), the
/// drop-off behind the surface, and for the voxels in front the incidence cosine against the
/// normal estimated from the depth image as DepthNormals does (tangents from the x and y
/// neighbours on the same surface), as grazing views stretch projective distances by 1/cos.
/// Returns the lanes to update, with their weights and cosines (−1: none).
[[gnu::always_inline]] inline unsigned band_lanes(const FrameSetup& s, unsigned mask,
                                                  const std::int32_t* iu, const std::int32_t* iv,
                                                  simd::F4 uf, simd::F4 vf, simd::F4 zm,
                                                  simd::F4 sdf, simd::F4& wt, simd::F4& cosine) {
  using simd::F4, simd::M4;
  constexpr float inf = std::numeric_limits<float>::infinity();
  const int w = s.w, h = s.h;
  // The 2×2 pixels around each projection, and the four neighbours of its pixel (+inf outside
  // the image: never on the same surface). Every lane reads (the others' pixels are clamped
  // into the image too), into registers: lanes assembled from memory written lane by lane
  // would wait for the stores.
  const F4 half = simd::splat(0.5f);
  std::int32_t qu[4], qv[4];
  simd::truncate(qu, uf - half);
  simd::truncate(qv, vf - half);
  struct Pixels {
    float q00, q01, q10, q11, zr, zl, zd, zu;
  };
  auto read = [&](int k) __attribute__((always_inline)) {
    // floor(uf − 0.5) and its truncation agree once clamped to ≥ 0 (uf ≥ 0).
    const int u0 = std::clamp(static_cast<int>(qu[k]), 0, w - 2);
    const int v0 = std::clamp(static_cast<int>(qv[k]), 0, h - 2);
    const float* row = s.depth + static_cast<std::size_t>(v0) * w + u0;
    const int u = iu[k], v = iv[k];
    const float* d = s.depth + static_cast<std::size_t>(v) * w + u;
    return Pixels{row[0],
                  row[1],
                  row[w],
                  row[w + 1],
                  u + 1 < w ? d[1] : inf,
                  u > 0 ? d[-1] : inf,
                  v + 1 < h ? d[w] : inf,
                  v > 0 ? d[-w] : inf};
  };
  const Pixels p0 = read(0), p1 = read(1), p2 = read(2), p3 = read(3);
  auto lanes = [&](float Pixels::*field) {
    return simd::set4(p0.*field, p1.*field, p2.*field, p3.*field);
  };
  const F4 tau = simd::splat(s.tau), zero = simd::splat(0.f);
  const M4 measured = sdf < tau;
  // !(|Δ| ≤ limit) also catches +inf (no hit).
  const F4 limit_q = simd::max(simd::splat(0.05f) * zm, tau);
  const M4 continuous = (simd::abs(lanes(&Pixels::q00) - zm) <= limit_q) &
                        (simd::abs(lanes(&Pixels::q01) - zm) <= limit_q) &
                        (simd::abs(lanes(&Pixels::q10) - zm) <= limit_q) &
                        (simd::abs(lanes(&Pixels::q11) - zm) <= limit_q);
  if (s.dropoff && s.tau > s.v) {
    wt = simd::select(sdf < simd::splat(-s.v), wt * ((tau + sdf) / (tau - simd::splat(s.v))), wt);
  }
  cosine = simd::splat(-1.f);
  if (s.need_cosine) {
    const F4 z = zm, limit = simd::splat(0.1f) * z;
    const F4 zr4 = lanes(&Pixels::zr), zl4 = lanes(&Pixels::zl);
    const F4 zd4 = lanes(&Pixels::zd), zu4 = lanes(&Pixels::zu);
    const M4 right = simd::abs(zr4 - z) <= limit, left = simd::abs(zl4 - z) <= limit;
    const M4 down = simd::abs(zd4 - z) <= limit, up = simd::abs(zu4 - z) <= limit;
    const F4 inv_fx = simd::splat(1.f / s.fx), inv_fy = simd::splat(1.f / s.fy);
    const F4 rx = (simd::trunc_float(uf) + half - simd::splat(s.cx)) * inv_fx;
    const F4 ry = (simd::trunc_float(vf) + half - simd::splat(s.cy)) * inv_fy;
    // Tangent along x: from the left (or centre) point to the right (or centre) one.
    const F4 za = simd::select(right, zr4, z), zb = simd::select(left, zl4, z);
    const F4 rxa = simd::select(right, rx + inv_fx, rx), rxb = simd::select(left, rx - inv_fx, rx);
    const F4 tx0 = rxa * za - rxb * zb, tx1 = ry * (za - zb), tx2 = za - zb;
    const F4 zc = simd::select(down, zd4, z), ze = simd::select(up, zu4, z);
    const F4 ryc = simd::select(down, ry + inv_fy, ry), rye = simd::select(up, ry - inv_fy, ry);
    const F4 ty0 = rx * (zc - ze), ty1 = ryc * zc - rye * ze, ty2 = zc - ze;
    // n = tx × ty; cos = |n·ray| / √(|n|² |ray|²), ray = (rx, ry, 1), summed as Eigen does.
    const F4 n0 = tx1 * ty2 - tx2 * ty1, n1 = tx2 * ty0 - tx0 * ty2, n2 = tx0 * ty1 - tx1 * ty0;
    const F4 one = simd::splat(1.f);
    const F4 denom2 = (n0 * n0 + (n1 * n1 + n2 * n2)) * (rx * rx + (ry * ry + one * one));
    const F4 c = simd::abs(n0 * rx + (n1 * ry + n2 * one)) / simd::sqrt(denom2);
    const M4 known = (right | left) & (down | up) & (denom2 > zero) & measured;
    cosine = simd::select(known, c, cosine);
    if (s.incidence_weighting) {
      wt = simd::select(measured, wt * simd::max(cosine, simd::splat(0.05f)), wt);
    }
  }
  const M4 update = simd::and_not(wt > zero, simd::and_not(measured, continuous));
  return simd::bits(update) & mask;
}

/// The update of the voxels `mask` selects among four consecutive ones by distances sdf with
/// weights wt, as update_voxel does (weighted running mean, direction sums, weight cap), the
/// arithmetic for the four at once.
[[gnu::always_inline]] inline void update_lanes(TsdfVoxel* vox, unsigned mask, simd::F4 sdf,
                                                simd::F4 wt, simd::F4 dx, simd::F4 dy, simd::F4 dz,
                                                float max_weight) {
  using simd::F4;
  const F4 max_w = simd::splat(max_weight), one = simd::splat(1.f);
#ifdef SWEEPMAP_SSE2
  // The four voxels' (distance, weight, Σx, Σy) transposed into lanes and back (SSE), Σz apart;
  // the best-view fields are never loaded into float lanes.
  static_assert(sizeof(TsdfVoxel) == 6 * sizeof(float) && offsetof(TsdfVoxel, distance_m) == 0 &&
                offsetof(TsdfVoxel, weight) == 4 && offsetof(TsdfVoxel, direction_sum) == 8);
  auto floats = [vox](int k) { return reinterpret_cast<float*>(vox + k); };
  __m128 d_old = _mm_loadu_ps(floats(0)), w_old = _mm_loadu_ps(floats(1)),
         x_old = _mm_loadu_ps(floats(2)), y_old = _mm_loadu_ps(floats(3));
  _MM_TRANSPOSE4_PS(d_old, w_old, x_old, y_old);
  const F4 z_old = simd::set4(vox[0].direction_sum.z(), vox[1].direction_sum.z(),
                              vox[2].direction_sum.z(), vox[3].direction_sum.z());
  const F4 wo{w_old};
  const F4 total = wo + wt;
  const simd::M4 capped = total > max_w;
  // Past the cap the direction sums are rescaled with the weight (rare: no division otherwise).
  const F4 scale = simd::bits(capped) ? simd::select(capped, max_w / total, one) : one;
  __m128 d_new = ((F4{d_old} * wo + sdf * wt) / total).x, w_new = simd::min(total, max_w).x;
  __m128 x_new = ((F4{x_old} + dx * wt) * scale).x, y_new = ((F4{y_old} + dy * wt) * scale).x;
  alignas(16) float z_new[4];
  simd::store(z_new, (z_old + dz * wt) * scale);
  _MM_TRANSPOSE4_PS(d_new, w_new, x_new, y_new);
  const __m128 rows[4] = {d_new, w_new, x_new, y_new};
  if (mask == 0xFu) {  // the common case, without a loop over the lanes
    for (int k = 0; k < 4; ++k) {
      _mm_storeu_ps(floats(k), rows[k]);
      vox[k].direction_sum.z() = z_new[k];
    }
    return;
  }
  for (unsigned m = mask; m != 0; m &= m - 1) {
    const int k = std::countr_zero(m);
    _mm_storeu_ps(floats(k), rows[k]);
    vox[k].direction_sum.z() = z_new[k];
  }
#else
  const F4 w_old = simd::set4(vox[0].weight, vox[1].weight, vox[2].weight, vox[3].weight);
  const F4 d_old =
      simd::set4(vox[0].distance_m, vox[1].distance_m, vox[2].distance_m, vox[3].distance_m);
  const F4 total = w_old + wt;
  alignas(16) float d_new[4], w_new[4], sx[4], sy[4], sz[4], scale[4];
  simd::store(d_new, (d_old * w_old + sdf * wt) / total);
  simd::store(w_new, simd::min(total, max_w));
  // Past the cap the direction sums are rescaled with the weight (rare: no division otherwise).
  const simd::M4 capped = total > max_w;
  simd::store(scale, simd::bits(capped) ? simd::select(capped, max_w / total, one) : one);
  simd::store(sx, dx * wt);
  simd::store(sy, dy * wt);
  simd::store(sz, dz * wt);
  for (unsigned m = mask; m != 0; m &= m - 1) {
    const int k = std::countr_zero(m);
    TsdfVoxel& v = vox[k];
    v.distance_m = d_new[k];
    v.weight = w_new[k];
    v.direction_sum = (v.direction_sum + Vec3f(sx[k], sy[k], sz[k])) * scale[k];
  }
#endif
}

/// Projective update of one block: the voxel centres of its needed octants, four (a row of an
/// octant) at a time. Rows the candidate marks as updating nothing are skipped; the rows of an
/// octant wholly in free space, and rows marked free in an octant wholly in the image, get the
/// free-space update without projection; rows marked free elsewhere get it where they project
/// into the image; the others are projected and their four voxels classified at once (SIMD,
/// no branches): free space (a hit more than τ behind the voxel, or a ray without hit that
/// carves this far) gets the free-space update (d = τ, no depth-image work), the truncation
/// band the full update, the rest nothing. `next` (optional): the block updated after this one,
/// prefetched meanwhile. Returns the number of voxels updated.
std::size_t integrate_block(const FrameSetup& s, const BlockCandidate& cand, double voxel_size,
                            TsdfLayer::BlockT& block, const TsdfLayer::BlockT* next) {
  const Vec3i& b = cand.index;
  const Vec3d x0 = (b * kBlockSide).cast<double>() * voxel_size + Vec3d::Constant(0.5 * voxel_size);
  const Vec3f p0 = (x0 - s.cam).cast<float>();  // first voxel centre, from the camera (world)
  const Vec3f c0 = s.rot_t * p0;
  const Vec3f step_x = s.rot_t.col(0) * s.v, step_y = s.rot_t.col(1) * s.v,
              step_z = s.rot_t.col(2) * s.v;
  const float tau = s.tau, v = s.v;
  const float u_max = static_cast<float>(s.w) - 1.f, v_max = static_cast<float>(s.h) - 1.f;
  const float fw = static_cast<float>(s.w), fh = static_cast<float>(s.h);
  std::size_t count = 0;
  constexpr int kHalf = kBlockSide / 2;
  constexpr unsigned kAll = (1u << kHalf) - 1;
  static_assert(kHalf == 4, "a row of an octant is one F4");
  using simd::F4, simd::M4;
  const F4 max_range_v = simd::splat(s.max_range), tau_v = simd::splat(tau),
           neg_tau_v = simd::splat(-tau), no_hit_v = simd::splat(s.no_hit_range);
  const F4 zero = simd::splat(0.f), one = simd::splat(1.f), min_z = simd::splat(1e-6f);
  const F4 fw_v = simd::splat(fw), fh_v = simd::splat(fh);
  const F4 u_max_v = simd::splat(u_max), v_max_v = simd::splat(v_max);
  const F4 fx_v = simd::splat(s.fx), fy_v = simd::splat(s.fy), cx_v = simd::splat(s.cx),
           cy_v = simd::splat(s.cy), min_wz = simd::splat(0.1f);
  const M4 carve_m = simd::mask(s.carve);
  const std::size_t w = static_cast<std::size_t>(s.w);
  std::array<Vec3f, kBlockSide> c_y, c_z;
  for (int i = 0; i < kBlockSide; ++i) {
    c_y[i] = c0 + static_cast<float>(i) * step_y;
    c_z[i] = static_cast<float>(i) * step_z;
  }
  // The next block (when given) is fetched an eighth per octant, spread over this one's update.
  constexpr std::size_t kLine = 64, kEighth = sizeof(TsdfLayer::BlockT) / 8;
  static_assert(kEighth % kLine == 0);
  for (int octant = 0; octant < 8; ++octant) {
    if (next) {
      const char* bytes = reinterpret_cast<const char*>(next) + octant * kEighth;
      for (std::size_t off = 0; off < kEighth; off += kLine) __builtin_prefetch(bytes + off, 1);
    }
    if (!((cand.octants >> octant) & 1)) continue;
    const int ox = (octant & 1) * kHalf, oy = ((octant >> 1) & 1) * kHalf,
              oz = ((octant >> 2) & 1) * kHalf;
    const bool free_octant = (cand.free_octants >> octant) & 1;
    const bool edge_free_octant = (cand.edge_free_octants >> octant) & 1;
    const bool inside_octant = (cand.inside_octants >> octant) & 1;
    // Rows beyond the octant's z bounds (with a margin for rounding) are skipped or wholly free.
    const unsigned skip_rows = cand.skip_rows[static_cast<std::size_t>(octant)];
    const unsigned free_rows = cand.free_rows[static_cast<std::size_t>(octant)];
    const auto fox = static_cast<float>(ox);
    const F4 lxs = simd::set4(fox, fox + 1.f, fox + 2.f, fox + 3.f);
    const F4 pxs = simd::splat(p0.x()) + lxs * simd::splat(v);
    const F4 pxs2 = pxs * pxs;
    const F4 czs_x = lxs * simd::splat(step_x.z());
    const F4 cxs_x = lxs * simd::splat(step_x.x()), cys_x = lxs * simd::splat(step_x.y());
    for (int lz = oz; lz < oz + kHalf; ++lz) {
      const float pz = p0.z() + lz * v;
      const bool row_above_floor =
          s.floor_on && s.carve && pz < 0.f && static_cast<float>(x0.z()) + lz * v >= s.floor_z;
      const M4 above_floor_m = simd::mask(row_above_floor);
      for (int ly = oy; ly < oy + kHalf; ++ly) {
        // c0 + ly·step_y + lz·step_z, summed in that order.
        const Vec3f c_row = c_y[ly] + c_z[lz];
        const F4 cz = simd::splat(c_row.z()) + czs_x;
        const float py = p0.y() + ly * v;
        TsdfVoxel* row_voxels = &block.at(local_linear(ox, ly, lz));
        // Ranges camera → voxel, with Eigen's square root (EIGEN_FAST_MATH: not always the
        // correctly rounded one), as the maps have always been computed with it.
        auto ranges = [&] {
          Eigen::Array4f r;
          simd::store(r.data(), pxs2 + simd::splat(py * py + pz * pz));
          r = r.sqrt();
          return simd::load(r.data());
        };
        // Unit directions camera → voxel, and the weights: only for rows that update a voxel.
        auto directions = [&](F4 rvs, F4& dx, F4& dy, F4& dz, F4& wts) {
          const F4 inv_rs = one / rvs;
          dx = pxs * inv_rs;
          dy = simd::splat(py) * inv_rs;
          dz = simd::splat(pz) * inv_rs;
          wts = one;
          if (s.inverse_square) {
            const F4 m = simd::max(cz, min_wz);
            wts = one / (m * m);
          }
        };
        F4 dx, dy, dz, wts;
        auto update_free = [&] {
          directions(ranges(), dx, dy, dz, wts);
          update_lanes(row_voxels, kAll, tau_v, wts, dx, dy, dz, s.max_weight);
          count += kHalf;
        };
        if (free_octant) {
          update_free();
          continue;
        }
        const unsigned row_bit = 1u << (kHalf * (lz - oz) + (ly - oy));
        if (skip_rows & row_bit) continue;
        const bool free_row = edge_free_octant || (free_rows & row_bit);
        if (free_row && inside_octant) {
          update_free();
          continue;
        }
        const F4 inv_zs = one / cz;
        const F4 ufv = fx_v * (simd::splat(c_row.x()) + cxs_x) * inv_zs + cx_v;
        const F4 vfv = fy_v * (simd::splat(c_row.y()) + cys_x) * inv_zs + cy_v;
        // The four lanes at once (SIMD): which voxels are free space, which are in the band.
        const M4 in_image =
            (cz > min_z) & (ufv >= zero) & (vfv >= zero) & (ufv < fw_v) & (vfv < fh_v);
        const unsigned image_mask = simd::bits(in_image);
        if (!image_mask) continue;
        const F4 rvs = ranges();
        if (free_row) {  // the voxels in the image are free space
          directions(rvs, dx, dy, dz, wts);
          update_lanes(row_voxels, image_mask, tau_v, wts, dx, dy, dz, s.max_weight);
          count += static_cast<std::size_t>(simd::count(image_mask));
          continue;
        }
        const unsigned valid_mask = simd::bits(in_image & (rvs <= max_range_v));
        if (!valid_mask) continue;
        // Clamped into the image (max first: NaN → 0) so every lane's load is safe.
        alignas(16) std::int32_t ius[kHalf], ivs[kHalf];
        simd::truncate(ius, simd::min(simd::max(ufv, zero), u_max_v));
        simd::truncate(ivs, simd::min(simd::max(vfv, zero), v_max_v));
        auto depth_at = [&](int k) {
          return s.depth[static_cast<std::size_t>(ivs[k]) * w + static_cast<std::size_t>(ius[k])];
        };
        const F4 zmv = simd::set4(depth_at(0), depth_at(1), depth_at(2), depth_at(3));
        const F4 to_range = rvs * inv_zs;  // depth → range
        const F4 hit_range = zmv * to_range;
        // +inf (no hit) and NaN fail the range test.
        const M4 hit = (zmv > zero) & (hit_range <= max_range_v);
        const F4 sdf = (zmv - cz) * to_range;
        const M4 free_hit = hit & carve_m & (sdf >= tau_v);
        // A free-only pixel (depth −d: free space to d, no surface seen there) carves like a hit
        // at d and puts no band.
        const M4 free_only = zmv < zero;
        const M4 free_short = free_only & carve_m & ((zero - zmv) * to_range <= max_range_v) &
                              ((zero - zmv - cz) * to_range >= tau_v);
        // Rays with no hit carve down to the stated floor, or within the plain no-hit range.
        const M4 free_miss = simd::and_not(above_floor_m | (rvs <= no_hit_v), hit | free_only);
        const M4 band = simd::and_not(hit & (sdf >= neg_tau_v) & (sdf <= tau_v), free_hit);
        const unsigned free_mask = valid_mask & simd::bits(free_hit | free_miss | free_short);
        const unsigned band_mask = valid_mask & simd::bits(band);
        if (!(free_mask | band_mask)) continue;
        directions(rvs, dx, dy, dz, wts);
        if (free_mask) {
          update_lanes(row_voxels, free_mask, tau_v, wts, dx, dy, dz, s.max_weight);
          count += static_cast<std::size_t>(simd::count(free_mask));
        }
        if (band_mask) {
          F4 wt = wts, cosine;
          const unsigned upd = band_lanes(s, band_mask, ius, ivs, ufv, vfv, zmv, sdf, wt, cosine);
          if (!upd) continue;
          update_lanes(row_voxels, upd, sdf, wt, dx, dy, dz, s.max_weight);
          count += static_cast<std::size_t>(simd::count(upd));
          if (!s.best_view) continue;
          const unsigned best =
              upd & simd::bits((sdf < tau_v) & (simd::abs(sdf) <= simd::splat(s.band)) &
                               (hit_range <= simd::splat(s.best_range)) & (cosine >= zero));
          if (!best) continue;
          alignas(16) float cos_l[4], range_l[4];
          simd::store(cos_l, cosine);
          simd::store(range_l, hit_range);
          for (unsigned m = best; m != 0; m &= m - 1) {
            const int k = std::countr_zero(m);
            update_best_view(row_voxels[k], cos_l[k], range_l[k]);
          }
        }
      }
    }
  }
  return count;
}

}  // namespace

IntegrationStats TsdfMap::integrate(const sim::DepthFrame& frame) {
  const TsdfParams& p = params_;
  const int w = frame.width(), h = frame.height();
  if (w <= 0 || h <= 0 || frame.depth_m.size() != frame.intrinsics.pixels()) {
    throw InputError("map: depth frame of " + std::to_string(frame.depth_m.size()) +
                     " values does not match its " + std::to_string(w) + "x" + std::to_string(h) +
                     " intrinsics");
  }
  if (!frame.pose.position_m.allFinite() ||
      frame.pose.position_m.cwiseAbs().maxCoeff() > kMaxCoordinate) {
    throw InputError("map: camera position is not finite or farther than 1000 km from the origin");
  }
  FrameSetup s;
  s.w = w;
  s.h = h;
  s.depth = frame.depth_m.data();
  s.fx = static_cast<float>(frame.intrinsics.fx());
  s.fy = static_cast<float>(frame.intrinsics.fy());
  s.cx = static_cast<float>(frame.intrinsics.cx());
  s.cy = static_cast<float>(frame.intrinsics.cy());
  const Eigen::Matrix3d rot = frame.pose.rotation();
  s.rot_t = rot.transpose().cast<float>();
  s.cam = frame.pose.position_m;
  const double max_range = p.max_range_m;
  const double no_hit_range = p.carve_free_space ? std::min(p.no_hit_range_m, max_range) : 0.0;
  s.v = static_cast<float>(p.voxel_size_m);
  s.tau = static_cast<float>(p.truncation_m());
  s.max_range = static_cast<float>(max_range);
  s.no_hit_range = static_cast<float>(no_hit_range);
  s.carve = p.carve_free_space;
  s.floor_on = std::isfinite(p.no_hit_floor_z_m) && s.cam.z() > p.no_hit_floor_z_m;
  s.floor_z = s.floor_on ? static_cast<float>(p.no_hit_floor_z_m) : 0.f;
  s.band = static_cast<float>(p.best_view_band_voxels * p.voxel_size_m);
  s.best_range = static_cast<float>(p.best_view_range_m);
  s.best_view = p.best_view_range_m > 0.0;
  s.need_cosine = s.best_view || p.incidence_weighting;
  s.incidence_weighting = p.incidence_weighting;
  s.dropoff = p.weight_dropoff;
  s.inverse_square = p.weight_model == WeightModel::InverseSquare;
  s.max_weight = static_cast<float>(p.max_weight);
  const double block_size = layer_.block_size();
  IntegrationStats stats;

  run_in_arena(p.max_threads, [&] {
    // 1. Per pixel, the camera-z interval its voxels can be updated in: from the camera (when
    //    carving) or the near end of the truncation band, to the far end of the band, or for a
    //    pixel with no hit within range to where its ray stops carving (the floor or the no-hit
    //    range). Conservative in z: |Δrange| ≥ |Δz| along any ray.
    const double inv_fx = 1.0 / s.fx, inv_fy = 1.0 / s.fy;
    auto no_hit_reach = [&](double rx, double ry) {
      if (!s.carve) return -1.0;
      double reach = no_hit_range;
      if (s.floor_on) {
        const Vec3d d = rot * Vec3d(rx, ry, 1.0).normalized();
        if (d.z() < -1e-9) {
          reach = std::max(reach, std::min(max_range, (s.cam.z() - p.no_hit_floor_z_m) / -d.z()));
        }
      }
      return reach > 0.0 ? reach : -1.0;
    };
    const ReachTiles tiles(s, no_hit_reach);
    const float reach = std::min(tiles.far_max(), s.max_range);
    if (!(reach > 0.f)) return;

    // 2. Blocks: the frustum to that reach (camera and the image corners' rays at z = reach)
    //    bounds the search; an octree descent keeps the blocks some pixel reaches.
    Vec3d lo = s.cam, hi = s.cam;
    for (const double u : {0.0, static_cast<double>(w)}) {
      for (const double vv : {0.0, static_cast<double>(h)}) {
        const Vec3d corner = s.cam + rot * Vec3d((u - s.cx) * inv_fx, (vv - s.cy) * inv_fy, 1.0) *
                                         static_cast<double>(reach);
        lo = lo.cwiseMin(corner);
        hi = hi.cwiseMax(corner);
      }
    }
    auto block_of = [&](const Vec3d& x) {
      return Vec3i(static_cast<int>(std::floor(x.x() / block_size)),
                   static_cast<int>(std::floor(x.y() / block_size)),
                   static_cast<int>(std::floor(x.z() / block_size)));
    };
    const BlockSelector selector(s, tiles, p.voxel_size_m);
    // The candidate lists are kept per thread between frames, so no memory is allocated for them
    // per frame once they have grown (fresh pages cost page faults). Local ones when this thread
    // is already integrating a frame (TBB can run another arena's task inside a wait).
    thread_local std::vector<std::vector<BlockCandidate>> kept_parts;
    thread_local std::vector<BlockCandidate> kept_candidates;
    thread_local bool kept_in_use = false;
    std::vector<std::vector<BlockCandidate>> local_parts;
    std::vector<BlockCandidate> local_candidates;
    const bool keep = !kept_in_use;
    struct InUse {
      bool on;
      ~InUse() {
        if (on) kept_in_use = false;
      }
    } in_use{keep};
    if (keep) kept_in_use = true;
    selector.select(block_of(lo), block_of(hi), keep ? kept_parts : local_parts,
                    keep ? kept_candidates : local_candidates);
    const std::vector<BlockCandidate>& blocks = keep ? kept_candidates : local_candidates;

    // 3. Projective update, parallel over blocks: each voxel belongs to exactly one task.
    //    Blocks not in the map yet are integrated into a spare block of the thread, kept when
    //    some voxel was updated (the hash map is not thread-safe: inserted serially below).
    std::vector<std::uint32_t> counts(blocks.size(), 0);
    std::vector<std::unique_ptr<TsdfLayer::BlockT>> created(blocks.size());
    // The blocks in the map first, in a loop of independent finds (their memory accesses overlap;
    // concurrent finds are safe: the hash map is only read until the serial insert below).
    std::vector<TsdfLayer::BlockT*> existing(blocks.size());
    parallel_for_range(tbb::blocked_range<std::size_t>(0, blocks.size(), 256),
                       [&](const tbb::blocked_range<std::size_t>& range) {
                         for (std::size_t i = range.begin(); i != range.end(); ++i)
                           existing[i] = layer_.find_block(blocks[i].index);
                       });
    tbb::enumerable_thread_specific<std::unique_ptr<TsdfLayer::BlockT>> spares;
    parallel_for_range(tbb::blocked_range<std::size_t>(0, blocks.size(), 4),
                       [&](const tbb::blocked_range<std::size_t>& range) {
                         auto& spare = spares.local();
                         for (std::size_t bi = range.begin(); bi != range.end(); ++bi) {
                           TsdfLayer::BlockT* block = existing[bi];
                           if (!block) {
                             if (!spare) spare = std::make_unique<TsdfLayer::BlockT>();
                             block = spare.get();
                           }
                           // The next block's voxels stream in while this one is updated.
                           const TsdfLayer::BlockT* next =
                               bi + 1 != range.end() ? existing[bi + 1] : nullptr;
                           counts[bi] = static_cast<std::uint32_t>(
                               integrate_block(s, blocks[bi], p.voxel_size_m, *block, next));
                           // A spare no voxel of which was updated is still pristine: reused.
                           if (!existing[bi] && counts[bi] > 0) created[bi] = std::move(spare);
                         }
                       });
    for (std::size_t i = 0; i < blocks.size(); ++i) {
      if (counts[i] == 0) continue;
      stats.voxels_updated += counts[i];
      ++stats.blocks_touched;
      if (created[i]) {
        layer_.blocks().emplace(blocks[i].index, std::move(created[i]));
        ++stats.blocks_allocated;
      }
    }
  });
  return stats;
}

namespace {

/// One ray of a point cloud after grouping: mean end point, its origin, how many points.
struct GroupedRay {
  Vec3d origin;
  Vec3d end;
  Vec3f normal;  ///< zero when unknown
  float count;
};

/// One voxel update produced by a ray, applied later in (voxel, ray) order.
struct PendingUpdate {
  Vec3i voxel;
  std::uint32_t ray;
  float sdf;
  float weight;
  Vec3f dir;
  float cosine;  ///< < 0: no best-view update
  float range_m;
};

}  // namespace

IntegrationStats TsdfMap::integrate_points(std::span<const Vec3d> points,
                                           std::span<const Vec3d> origins,
                                           std::span<const Vec3f> normals) {
  const TsdfParams& p = params_;
  if (origins.size() != 1 && origins.size() != points.size()) {
    throw InputError("map: point cloud of " + std::to_string(points.size()) + " points has " +
                     std::to_string(origins.size()) +
                     " sensor origins; give one per point or a single one");
  }
  if (!normals.empty() && normals.size() != points.size()) {
    throw InputError("map: point cloud of " + std::to_string(points.size()) + " points has " +
                     std::to_string(normals.size()) + " normals; give one per point or none");
  }
  IntegrationStats stats;
  if (points.empty()) return stats;
  const double v = p.voxel_size_m, tau = p.truncation_m(), max_range = p.max_range_m;
  const double band = p.best_view_band_voxels * v, best_range = p.best_view_range_m;
  const auto max_weight = static_cast<float>(p.max_weight);
  const double no_hit_range = p.carve_free_space ? std::min(p.no_hit_range_m, max_range) : 0.0;

  // Group the points that share an origin and an end voxel into one ray (Voxblox's "merged"
  // idea): dense clouds then cost one traversal per voxel, not per point.
  struct Key {
    Vec3d origin;
    Vec3i voxel;
    std::uint32_t point;
  };
  std::vector<Key> keys;
  keys.reserve(points.size());
  std::vector<Vec3d> ends(points.begin(), points.end());
  for (std::size_t i = 0; i < points.size(); ++i) {
    const Vec3d& o = origins.size() == 1 ? origins[0] : origins[i];
    if (!o.allFinite() || o.cwiseAbs().maxCoeff() > kMaxCoordinate) {
      throw InputError("map: sensor origin " + std::to_string(i) +
                       " is not finite or farther than 1000 km from the origin");
    }
    if (!points[i].allFinite()) continue;
    // Points beyond the max range only say "free up to there": keep their direction.
    const Vec3d d = points[i] - o;
    if (d.norm() > 2.0 * max_range) ends[i] = o + d * (2.0 * max_range / d.norm());
    keys.push_back({o, layer_.voxel_index(ends[i]), static_cast<std::uint32_t>(i)});
  }
  auto same_group = [](const Key& a, const Key& b) {
    return a.origin == b.origin && a.voxel == b.voxel;
  };
  auto vec_less = [](const Vec3d& a, const Vec3d& b) {
    if (a.x() != b.x()) return a.x() < b.x();
    if (a.y() != b.y()) return a.y() < b.y();
    return a.z() < b.z();
  };
  std::sort(keys.begin(), keys.end(), [&](const Key& a, const Key& b) {
    if (a.origin != b.origin) return vec_less(a.origin, b.origin);
    if (a.voxel != b.voxel) return detail::index_less(a.voxel, b.voxel);
    return a.point < b.point;
  });
  std::vector<GroupedRay> rays;
  for (std::size_t i = 0; i < keys.size();) {
    std::size_t j = i;
    Vec3d sum = Vec3d::Zero();
    Vec3f nsum = Vec3f::Zero();
    for (; j < keys.size() && same_group(keys[i], keys[j]); ++j) {
      sum += ends[keys[j].point];
      if (!normals.empty()) nsum += normals[keys[j].point];
    }
    const float n = nsum.norm();
    rays.push_back({keys[i].origin, sum / static_cast<double>(j - i),
                    n > 0.f ? Vec3f(nsum / n) : Vec3f::Zero(), static_cast<float>(j - i)});
    i = j;
  }

  run_in_arena(p.max_threads, [&] {
    constexpr std::size_t kChunk = 2048;
    for (std::size_t first = 0; first < rays.size(); first += kChunk) {
      const std::size_t last = std::min(rays.size(), first + kChunk);
      tbb::enumerable_thread_specific<std::vector<PendingUpdate>> local;
      tbb::parallel_for(
          tbb::blocked_range<std::size_t>(first, last),
          [&](const tbb::blocked_range<std::size_t>& range) {
            auto& out = local.local();
            for (std::size_t r = range.begin(); r != range.end(); ++r) {
              const GroupedRay& ray = rays[r];
              const Vec3d delta = ray.end - ray.origin;
              const double length = delta.norm();
              if (!(length > 1e-9)) continue;
              const Vec3d dir = delta / length;
              const bool hit = length <= max_range;
              if (!hit && !(no_hit_range > 0.0)) continue;
              const double start = p.carve_free_space ? 0.0 : std::max(0.0, length - tau);
              const double end = hit ? length + tau : no_hit_range;
              const Vec3f dir_f = dir.cast<float>();
              const float cosine = ray.normal.isZero() ? -1.f : std::abs(ray.normal.dot(dir_f));
              detail::walk_cells(
                  ray.origin + dir * start, ray.origin + dir * end, v, [&](const Vec3i& g) {
                    const Vec3d x = layer_.voxel_center(g);
                    const double along = (x - ray.origin).dot(dir);
                    if (along <= 0.0 || along > (hit ? max_range : no_hit_range)) return;
                    double sdf = hit ? length - along : tau;
                    if (sdf < -tau) return;
                    if (sdf > tau && !p.carve_free_space) return;
                    const double sdf_c = std::min(sdf, tau);
                    const float wt = ray.count * update_weight(p, along, sdf_c, v, tau);
                    if (!(wt > 0.f)) return;
                    const bool best = hit && cosine >= 0.f && best_range > 0.0 &&
                                      std::abs(sdf) <= band && length <= best_range;
                    out.push_back({g, static_cast<std::uint32_t>(r), static_cast<float>(sdf_c), wt,
                                   dir_f, best ? cosine : -1.f, static_cast<float>(length)});
                  });
            }
          });
      std::vector<PendingUpdate> updates;
      for (auto& part : local) updates.insert(updates.end(), part.begin(), part.end());
      // (block, voxel, ray) order: deterministic results whatever the thread count.
      auto block_less = [](const PendingUpdate& a, const PendingUpdate& b) {
        const Vec3i ba = block_of_voxel(a.voxel), bb = block_of_voxel(b.voxel);
        if (ba != bb) return detail::index_less(ba, bb);
        if (a.voxel != b.voxel) return detail::index_less(a.voxel, b.voxel);
        return a.ray < b.ray;
      };
      std::sort(updates.begin(), updates.end(), block_less);
      std::vector<std::size_t> starts;
      std::vector<TsdfLayer::BlockT*> ptrs;
      for (std::size_t i = 0; i < updates.size(); ++i) {
        const Vec3i b = block_of_voxel(updates[i].voxel);
        if (i == 0 || b != block_of_voxel(updates[i - 1].voxel)) {
          starts.push_back(i);
          TsdfLayer::BlockT* block = layer_.find_block(b);
          if (!block) {
            block = &layer_.allocate_block(b);
            ++stats.blocks_allocated;
          }
          ptrs.push_back(block);
        }
      }
      starts.push_back(updates.size());
      stats.blocks_touched += ptrs.size();
      stats.voxels_updated += updates.size();
      tbb::parallel_for(tbb::blocked_range<std::size_t>(0, ptrs.size()),
                        [&](const tbb::blocked_range<std::size_t>& range) {
                          for (std::size_t bi = range.begin(); bi != range.end(); ++bi) {
                            for (std::size_t k = starts[bi]; k < starts[bi + 1]; ++k) {
                              const PendingUpdate& u = updates[k];
                              TsdfVoxel& vox = ptrs[bi]->at(local_linear(u.voxel));
                              update_voxel(vox, u.sdf, u.weight, u.dir, max_weight);
                              if (u.cosine >= 0.f) update_best_view(vox, u.cosine, u.range_m);
                            }
                          }
                        });
    }
  });
  return stats;
}

std::vector<HeldVoxel> held_obstacles(const TsdfMap& map, float max_distance_m) {
  std::vector<HeldVoxel> out;
  const TsdfLayer& layer = map.layer();
  for (const Vec3i& b : layer.sorted_block_indices()) {
    const auto* block = layer.find_block(b);
    for (int i = 0; i < kBlockVoxels; ++i) {
      const TsdfVoxel& v = block->at(i);
      if (v.observed() && v.distance_m < max_distance_m)
        out.push_back({TsdfLayer::global_voxel(b, i), v.distance_m});
    }
  }
  return out;
}

RestoreStats restore_obstacles(TsdfMap& map, std::span<const HeldVoxel> held) {
  RestoreStats stats;
  for (const HeldVoxel& h : held) {
    TsdfVoxel* v = map.layer().find_voxel(h.voxel);
    if (v && v->distance_m > h.distance_m) {
      if (h.distance_m <= 0.f && v->distance_m > 0.f) ++stats.flipped;
      v->distance_m = h.distance_m;
      ++stats.lowered;
    }
  }
  return stats;
}

IntegrationStats SurfaceHold::integrate(const sim::DepthFrame& frame) {
  if (every_ > 0 && in_batch_ == 0)
    held_ = held_obstacles(map_, static_cast<float>(map_.voxel_size()));
  const IntegrationStats stats = map_.integrate(frame);
  if (every_ > 0 && ++in_batch_ >= every_) finish();
  return stats;
}

void SurfaceHold::finish() {
  if (every_ > 0 && in_batch_ > 0) flipped_ += restore_obstacles(map_, held_).flipped;
  in_batch_ = 0;
}

std::size_t unobserve_floorless_free(TsdfMap& map, std::span<const HeldVoxel> held) {
  const float surface = static_cast<float>(map.voxel_size());
  std::unordered_set<Vec3i, IndexHash> ceiling;
  ceiling.reserve(held.size());
  for (const HeldVoxel& h : held)
    if (h.distance_m <= surface) ceiling.insert(h.voxel);
  // Block columns: (bx, by) → the blocks' z range.
  std::map<std::pair<int, int>, std::pair<int, int>> columns;
  for (const auto& [b, block] : map.layer().blocks()) {
    auto [it, fresh] = columns.try_emplace({b.x(), b.y()}, b.z(), b.z());
    if (!fresh) {
      it->second.first = std::min(it->second.first, b.z());
      it->second.second = std::max(it->second.second, b.z());
    }
  }
  std::size_t reset = 0;
  std::vector<std::uint8_t> floor;
  for (const auto& [xy, zr] : columns) {
    const int z0 = zr.first * kBlockSide, z1 = (zr.second + 1) * kBlockSide - 1;
    floor.assign(static_cast<std::size_t>(z1 - z0 + 1), 0);
    for (int lx = 0; lx < kBlockSide; ++lx) {
      for (int ly = 0; ly < kBlockSide; ++ly) {
        const int x = xy.first * kBlockSide + lx, y = xy.second * kBlockSide + ly;
        // Bottom up: is there a surface below, reached through observed voxels only?
        bool on_floor = false;
        for (int z = z0; z <= z1; ++z) {
          const TsdfVoxel* v = map.layer().find_voxel(Vec3i(x, y, z));
          if (!v || !v->observed())
            on_floor = false;
          else if (v->distance_m <= surface)
            on_floor = true;
          floor[z - z0] = on_floor ? 1 : 0;
        }
        // Top down: beneath a held surface, free voxels without such a floor go back to unknown.
        bool beneath = false;
        for (int z = z1; z >= z0; --z) {
          const Vec3i g(x, y, z);
          if (!beneath && ceiling.count(g)) {
            beneath = true;
            continue;
          }
          if (!beneath || floor[z - z0]) continue;
          TsdfVoxel* v = map.layer().find_voxel(g);
          if (v && v->observed() && v->distance_m > surface) {
            v->weight = 0.f;
            ++reset;
          }
        }
      }
    }
  }
  return reset;
}

}  // namespace sweepmap::map
