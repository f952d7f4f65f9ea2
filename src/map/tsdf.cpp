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
#include <cstdint>
#include <cstring>
#include <map>
#include <memory>
#include <mutex>
#include <string>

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
    const F4 tau4 = simd::splat(tau);
    const F4 hit_limit4 = simd::splat(hit_limit), miss_limit4 = simd::splat(miss_limit);
    int tw = (w + kTile - 1) / kTile, th = (h + kTile - 1) / kTile;
    Level base{tw, th, std::vector<Tile>(static_cast<std::size_t>(tw) * th)};
    tbb::parallel_for(tbb::blocked_range<int>(0, th), [&](const tbb::blocked_range<int>& rows) {
      for (int ty = rows.begin(); ty != rows.end(); ++ty) {
        const int v0 = ty * kTile, v1 = std::min(h, v0 + kTile);
        for (int tx = 0; tx < tw; ++tx) {
          const int u0 = tx * kTile, u1 = std::min(w, u0 + kTile);
          // Four pixels at a time (SIMD), the rest of a row one by one.
          F4 lo4 = inf4, hi4 = neg_inf4, free4 = inf4;
          M4 sure4 = simd::mask(true);
          float lo = inf, hi = -inf, free = inf;
          bool any_miss = false;
          for (int v = v0; v < v1; ++v) {
            const float ry = (v + 0.5f - s.cy) * inv_fy, ry2 = ry * ry + 1.f;
            const float* row = depth + static_cast<std::size_t>(v) * w + u0;
            const float* rx_row = rxs.data() + u0;
            const int n = u1 - u0;
            const F4 ry2v = simd::splat(ry2);
            int i = 0;
            for (; i + 4 <= n; i += 4) {
              const F4 z = simd::load(row + i), rx = simd::load(rx_row + i);
              const F4 range2 = z * z * (rx * rx + ry2v);  // +inf when no hit
              const M4 positive = z > zero4;
              const M4 hit = positive & (range2 <= hit_limit4);
              sure4 = sure4 & positive & (range2 <= miss_limit4);
              const F4 near = carve ? zero4 : simd::max(z - tau4, zero4);
              lo4 = simd::min(lo4, simd::select(hit, near, inf4));
              hi4 = simd::max(hi4, simd::select(hit, z + tau4, neg_inf4));
              free4 = simd::min(free4, simd::select(hit, z - tau4, inf4));
            }
            for (; i < n; ++i) {
              const float z = row[i], rx = rx_row[i];
              const float range2 = z * z * (rx * rx + ry2);  // +inf when no hit
              const bool hit = z > 0.f && range2 <= hit_limit;
              const bool sure_hit = z > 0.f && range2 <= miss_limit;
              any_miss |= !sure_hit;
              lo = std::min(lo, hit ? (carve ? 0.f : std::max(0.f, z - tau)) : inf);
              hi = std::max(hi, hit ? z + tau : -inf);
              free = std::min(free, hit ? z - tau : inf);
            }
          }
          float lo_l[4], hi_l[4], free_l[4];
          simd::store(lo_l, lo4);
          simd::store(hi_l, hi4);
          simd::store(free_l, free4);
          for (int k = 0; k < 4; ++k) {
            lo = std::min(lo, lo_l[k]);
            hi = std::max(hi, hi_l[k]);
            free = std::min(free, free_l[k]);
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
                const float z = s.depth[static_cast<std::size_t>(v) * w + u];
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
    int l = 0, s = kTile;
    while (l + 1 < static_cast<int>(levels_.size()) &&
           (u1 / s - u0 / s > 3 || v1 / s - v0 / s > 3)) {
      ++l;
      s *= 2;
    }
    const Level& lv = levels_[static_cast<std::size_t>(l)];
    simd::F4 acc = Tile{}.load();
    for (int ty = v0 / s; ty <= v1 / s; ++ty) {
      const Tile* row = lv.tiles.data() + static_cast<std::size_t>(ty) * lv.tw;
      for (int tx = u0 / s; tx <= u1 / s; ++tx) acc = simd::min(acc, row[tx].load());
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
};

/// One block a frame may update, and which of its eight 4³ octants may hold updated voxels.
struct BlockCandidate {
  Vec3i index;
  std::uint8_t octants;  ///< bit i: octant (i & 1, i >> 1 & 1, i >> 2 & 1) in half-block units
  /// Octants every voxel of which projects into the image in front of its pixel's free-space
  /// limit: each gets the free-space update (d = τ), no depth lookup needed.
  std::uint8_t free_octants;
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

  std::vector<BlockCandidate> select(const Vec3i& lo, const Vec3i& hi) const {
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
    std::vector<std::vector<BlockCandidate>> parts(boxes.size());
    tbb::parallel_for(std::size_t{0}, boxes.size(),
                      [&](std::size_t i) { descend(boxes[i].first, boxes[i].second, parts[i]); });
    std::vector<BlockCandidate> out;
    for (const auto& part : parts) out.insert(out.end(), part.begin(), part.end());
    return out;
  }

 private:
  /// A box's corners seen from the camera: z range, image rectangle, farthest distance.
  struct Footprint {
    float z_lo = std::numeric_limits<float>::infinity(), z_hi = -z_lo;
    float u_lo = z_lo, u_hi = z_hi, v_lo = z_lo, v_hi = z_hi;
    float dist2_max = 0.f;
    bool straddles = false;  ///< a corner at or behind the camera plane: rectangle unbounded

    void add(const Vec3f& c, float u, float v) {
      dist2_max = std::max(dist2_max, c.squaredNorm());
      z_lo = std::min(z_lo, c.z());
      z_hi = std::max(z_hi, c.z());
      if (c.z() <= 1e-3f) {
        straddles = true;
        return;
      }
      u_lo = std::min(u_lo, u);
      u_hi = std::max(u_hi, u);
      v_lo = std::min(v_lo, v);
      v_hi = std::max(v_hi, v);
    }
  };

  /// Camera coordinates of a point and its projection (meaningless when c.z ≤ 0).
  void project(const Vec3f& c, float& u, float& v) const {
    const float inv_z = 1.f / c.z();
    u = s_.fx * c.x() * inv_z + s_.cx;
    v = s_.fy * c.y() * inv_z + s_.cy;
  }

  /// True when the box of voxel centres [a, e] (world, m) may hold a voxel the frame updates.
  /// `free_space` (optional) tells whether every voxel of it gets the free-space update.
  bool needed(const Vec3d& a_world, const Vec3d& e_world, bool* free_space = nullptr) const {
    const Vec3f c0 = s_.rot_t * (a_world - s_.cam).cast<float>();
    const Eigen::Matrix3f edges = s_.rot_t * (e_world - a_world).cast<float>().asDiagonal();
    Footprint f;
    for (int k = 0; k < 8; ++k) {
      Vec3f c = c0;
      if (k & 1) c += edges.col(0);
      if (k & 2) c += edges.col(1);
      if (k & 4) c += edges.col(2);
      float u = 0.f, v = 0.f;
      if (c.z() > 1e-3f) project(c, u, v);
      f.add(c, u, v);
    }
    return needed(f, free_space);
  }

  bool needed(const Footprint& f, bool* free_space) const {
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
      // (at least; farther down to the floor).
      *free_space = needed && s_.carve && !f.straddles && f.u_lo >= 0.f && f.v_lo >= 0.f &&
                    f.u_hi < s_.w && f.v_hi < s_.h && f.z_lo > 1e-6f && f.z_hi < free &&
                    f.dist2_max <= s_.max_range * s_.max_range &&
                    (!miss || f.dist2_max <= s_.no_hit_range * s_.no_hit_range);
    }
    return needed;
  }

  /// The octants of block b that may hold updated voxels, and those wholly in free space. The
  /// octants' corners are the 3×3×3 lattice of the block's corners and midpoints.
  void octants(const Vec3i& b, std::uint8_t& needed_mask, std::uint8_t& free_mask) const {
    const Vec3f c0 = s_.rot_t * (b.cast<double>() * block_ - s_.cam).cast<float>();
    const float half = static_cast<float>(0.5 * block_);
    const Vec3f ex = s_.rot_t.col(0) * half, ey = s_.rot_t.col(1) * half,
                ez = s_.rot_t.col(2) * half;
    std::array<Vec3f, 27> c;
    std::array<float, 27> us, vs;
    for (int k = 0; k < 27; ++k) {
      c[k] = c0 + static_cast<float>(k % 3) * ex + static_cast<float>(k / 3 % 3) * ey +
             static_cast<float>(k / 9) * ez;
      us[k] = vs[k] = 0.f;
      if (c[k].z() > 1e-3f) project(c[k], us[k], vs[k]);
    }
    needed_mask = free_mask = 0;
    for (int o = 0; o < 8; ++o) {
      Footprint f;
      const int base = (o & 1) + 3 * ((o >> 1) & 1) + 9 * ((o >> 2) & 1);
      for (int k = 0; k < 8; ++k) {
        const int i = base + (k & 1) + 3 * ((k >> 1) & 1) + 9 * ((k >> 2) & 1);
        f.add(c[i], us[i], vs[i]);
      }
      bool free = false;
      if (needed(f, &free)) needed_mask |= 1u << o;
      if (free) free_mask |= 1u << o;
    }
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
      out.push_back({lo, 0xFF, 0xFF});
      return;
    }
    if (lo == hi) {
      // The octants of the block: 4³ voxels each.
      std::uint8_t needed_octants = 0, free_octants = 0;
      octants(lo, needed_octants, free_octants);
      if (needed_octants) out.push_back({lo, needed_octants, free_octants});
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

/// |cos| of the incidence at pixel (u, v) (inside the image): the normal estimated from the
/// depth image as DepthNormals does (tangents from the x and y neighbours on the same surface),
/// against the pixel's ray; −1 when it cannot be estimated. Branch-light: the band's hot path.
inline float incidence_cosine(const FrameSetup& s, int u, int v) {
  const float* d = s.depth + static_cast<std::size_t>(v) * s.w + u;
  const float z = d[0];
  if (!(z > 0.f) || !std::isfinite(z)) return -1.f;
  constexpr float inf = std::numeric_limits<float>::infinity();
  // Neighbours outside the image read as +inf: never on the same surface (also no hit, ≤ 0).
  const float zr = u + 1 < s.w ? d[1] : inf, zl = u > 0 ? d[-1] : inf;
  const float zd = v + 1 < s.h ? d[s.w] : inf, zu = v > 0 ? d[-s.w] : inf;
  const float limit = 0.1f * z;
  const bool right = std::abs(zr - z) <= limit, left = std::abs(zl - z) <= limit;
  const bool down = std::abs(zd - z) <= limit, up = std::abs(zu - z) <= limit;
  if (!(right || left) || !(down || up)) return -1.f;
  const float inv_fx = 1.f / s.fx, inv_fy = 1.f / s.fy;
  const float rx = (u + 0.5f - s.cx) * inv_fx, ry = (v + 0.5f - s.cy) * inv_fy;
  // Tangent along x: from the left (or centre) point to the right (or centre) one.
  const float za = right ? zr : z, zb = left ? zl : z;
  const float rxa = right ? rx + inv_fx : rx, rxb = left ? rx - inv_fx : rx;
  const Vec3f tx(rxa * za - rxb * zb, ry * (za - zb), za - zb);
  const float zc = down ? zd : z, ze = up ? zu : z;
  const float ryc = down ? ry + inv_fy : ry, rye = up ? ry - inv_fy : ry;
  const Vec3f ty(rx * (zc - ze), ryc * zc - rye * ze, zc - ze);
  const Vec3f n = tx.cross(ty);
  const Vec3f ray(rx, ry, 1.f);
  const float denom2 = n.squaredNorm() * ray.squaredNorm();
  if (!(denom2 > 0.f)) return -1.f;
  return std::abs(n.dot(ray)) / std::sqrt(denom2);
}

/// A depth step above max(τ, 5 % of the depth) between the 2×2 pixels around a projection
/// marks a discontinuity (a continuous surface at 80° incidence steps ~1.3 % per pixel).
inline bool near_discontinuity(const FrameSetup& s, float uf, float vf, float zm) {
  const int u0 = std::clamp(static_cast<int>(std::floor(uf - 0.5f)), 0, s.w - 2);
  const int v0 = std::clamp(static_cast<int>(std::floor(vf - 0.5f)), 0, s.h - 2);
  const float limit = std::max(s.tau, 0.05f * zm);
  const float* row = s.depth + static_cast<std::size_t>(v0) * s.w + u0;
  // !(|Δ| ≤ limit) also catches +inf (no hit).
  return !(std::abs(row[0] - zm) <= limit) || !(std::abs(row[1] - zm) <= limit) ||
         !(std::abs(row[s.w] - zm) <= limit) || !(std::abs(row[s.w + 1] - zm) <= limit);
}

/// The band update of one voxel that projects to pixel (uf, vf) with measured depth zm (a hit
/// within the max range) at signed distance sdf ∈ [−τ, τ]: discontinuity test, weights,
/// incidence and best view. Returns whether the voxel was updated.
inline bool update_band_voxel(const FrameSetup& s, TsdfVoxel& vox, float czk, float uf, float vf,
                              float zm, float sdf, float hit_range, const Vec3f& dir) {
  const float tau = s.tau, v = s.v;
  // Skip voxels that project next to a depth discontinuity (a silhouette): their nearest pixel
  // may have seen another surface.
  if (sdf < tau && near_discontinuity(s, uf, vf, zm)) return false;
  const bool measured = sdf < tau;
  float wt = 1.f;
  if (s.inverse_square) {
    const float zc = std::max(czk, 0.1f);
    wt = 1.f / (zc * zc);
  }
  if (s.dropoff && sdf < -v && tau > v) wt *= (tau + sdf) / (tau - v);
  // Grazing views stretch projective distances by 1/cos: trust them less.
  float cosine = -1.f;
  if (measured && s.need_cosine) {
    cosine = incidence_cosine(s, static_cast<int>(uf), static_cast<int>(vf));
    if (s.incidence_weighting) wt *= std::max(cosine, 0.05f);
  }
  if (!(wt > 0.f)) return false;
  update_voxel(vox, sdf, wt, dir, s.max_weight);
  if (s.best_view && measured && std::abs(sdf) <= s.band && hit_range <= s.best_range &&
      cosine >= 0.f) {
    update_best_view(vox, cosine, hit_range);
  }
  return true;
}

/// The free-space update (d = τ) of the voxels `mask` selects among four consecutive ones, as
/// update_voxel does, with the weights' arithmetic for the four at once.
[[gnu::always_inline]] inline void update_free_lanes(TsdfVoxel* vox, unsigned mask, float tau,
                                                     const Eigen::Array4f& wts,
                                                     const Eigen::Array4f& dx,
                                                     const Eigen::Array4f& dy,
                                                     const Eigen::Array4f& dz, float max_weight) {
  const Eigen::Array4f w_old(vox[0].weight, vox[1].weight, vox[2].weight, vox[3].weight);
  const Eigen::Array4f d_old(vox[0].distance_m, vox[1].distance_m, vox[2].distance_m,
                             vox[3].distance_m);
  const Eigen::Array4f total = w_old + wts;
  const Eigen::Array4f d_new = (d_old * w_old + tau * wts) / total;
  const Eigen::Array4f w_new = total.min(max_weight);
  // Past the cap the direction sums are rescaled with the weight (rare: no division otherwise).
  Eigen::Array4f scale = Eigen::Array4f::Ones();
  if ((total > max_weight).any()) scale = (total > max_weight).select(max_weight / total, 1.f);
  const Eigen::Array4f sx = dx * wts, sy = dy * wts, sz = dz * wts;
  for (unsigned m = mask; m != 0; m &= m - 1) {
    const int k = std::countr_zero(m);
    TsdfVoxel& v = vox[k];
    v.distance_m = d_new[k];
    v.weight = w_new[k];
    v.direction_sum = (v.direction_sum + Vec3f(sx[k], sy[k], sz[k])) * scale[k];
  }
}

/// Projective update of one block: the voxel centres of its needed octants, four (a row of an
/// octant) at a time. The rows of an octant wholly in free space get the free-space update
/// without projection; the others are projected and their four voxels classified at once (SIMD,
/// no branches): free space (a hit more than τ behind the voxel, or a ray without hit that
/// carves this far) gets the free-space update (d = τ, no depth-image work), the truncation
/// band the full update, the rest nothing. Returns the number of voxels updated.
std::size_t integrate_block(const FrameSetup& s, const BlockCandidate& cand, double voxel_size,
                            TsdfLayer::BlockT& block) {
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
  const F4 zero = simd::splat(0.f), min_z = simd::splat(1e-6f);
  const F4 fw_v = simd::splat(fw), fh_v = simd::splat(fh);
  const F4 u_max_v = simd::splat(u_max), v_max_v = simd::splat(v_max);
  const M4 carve_m = simd::mask(s.carve);
  for (int octant = 0; octant < 8; ++octant) {
    if (!((cand.octants >> octant) & 1)) continue;
    const int ox = (octant & 1) * kHalf, oy = ((octant >> 1) & 1) * kHalf,
              oz = ((octant >> 2) & 1) * kHalf;
    const bool free_octant = (cand.free_octants >> octant) & 1;
    const Eigen::Array4f lxs = Eigen::Array4f(0.f, 1.f, 2.f, 3.f) + static_cast<float>(ox);
    const Eigen::Array4f pxs = p0.x() + lxs * v;
    const Eigen::Array4f pxs2 = pxs.square();
    const Eigen::Array4f czs_x = lxs * step_x.z();
    for (int lz = oz; lz < oz + kHalf; ++lz) {
      const float pz = p0.z() + lz * v;
      const bool row_above_floor =
          s.floor_on && s.carve && pz < 0.f && static_cast<float>(x0.z()) + lz * v >= s.floor_z;
      for (int ly = oy; ly < oy + kHalf; ++ly) {
        const Vec3f c_row = c0 + static_cast<float>(ly) * step_y + static_cast<float>(lz) * step_z;
        const Eigen::Array4f cz = c_row.z() + czs_x;
        const float py = p0.y() + ly * v;
        TsdfVoxel* row_voxels = &block.at(local_linear(ox, ly, lz));
        const Eigen::Array4f rvs = (pxs2 + (py * py + pz * pz)).sqrt();
        const Eigen::Array4f inv_rs = rvs.inverse();
        // Unit directions camera → voxel.
        const Eigen::Array4f dx = pxs * inv_rs, dy = py * inv_rs, dz = pz * inv_rs;
        Eigen::Array4f wts = Eigen::Array4f::Ones();
        if (s.inverse_square) wts = cz.max(0.1f).square().inverse();
        if (free_octant) {
          update_free_lanes(row_voxels, kAll, tau, wts, dx, dy, dz, s.max_weight);
          count += kHalf;
          continue;
        }
        const Eigen::Array4f inv_zs = cz.inverse();
        const Eigen::Array4f ufs = s.fx * (c_row.x() + lxs * step_x.x()) * inv_zs + s.cx;
        const Eigen::Array4f vfs = s.fy * (c_row.y() + lxs * step_x.y()) * inv_zs + s.cy;
        // The four lanes at once (SIMD): which voxels are free space, which are in the band.
        const F4 czv = simd::load(cz.data()), ufv = simd::load(ufs.data()),
                 vfv = simd::load(vfs.data()), rvv = simd::load(rvs.data());
        const M4 valid = (czv > min_z) & (ufv >= zero) & (vfv >= zero) & (ufv < fw_v) &
                         (vfv < fh_v) & (rvv <= max_range_v);
        // Clamped into the image (max first: NaN → 0) so every lane's load is safe.
        std::int32_t ius[kHalf], ivs[kHalf];
        simd::truncate(ius, simd::min(simd::max(ufv, zero), u_max_v));
        simd::truncate(ivs, simd::min(simd::max(vfv, zero), v_max_v));
        auto depth_at = [&](int k) {
          return s.depth[static_cast<std::size_t>(ivs[k]) * static_cast<std::size_t>(s.w) +
                         static_cast<std::size_t>(ius[k])];
        };
        const F4 zmv = simd::set4(depth_at(0), depth_at(1), depth_at(2), depth_at(3));
        const F4 to_range = rvv * simd::load(inv_zs.data());  // depth → range
        const F4 hit_range = zmv * to_range;
        // +inf (no hit) and NaN fail the range test.
        const M4 hit = (zmv > zero) & (hit_range <= max_range_v);
        const F4 sdf = (zmv - czv) * to_range;
        const M4 free_hit = hit & carve_m & (sdf >= tau_v);
        // Rays with no hit carve down to the stated floor, or within the plain no-hit range.
        const M4 free_miss = simd::and_not(simd::mask(row_above_floor) | (rvv <= no_hit_v), hit);
        const M4 band = simd::and_not(hit & (sdf >= neg_tau_v) & (sdf <= tau_v), free_hit);
        const unsigned free_mask = simd::bits(valid & (free_hit | free_miss));
        const unsigned band_mask = simd::bits(valid & band);
        float zms[kHalf], sdfs[kHalf], hit_ranges[kHalf];
        if (band_mask) {
          simd::store(zms, zmv);
          simd::store(sdfs, sdf);
          simd::store(hit_ranges, hit_range);
        }
        if (free_mask) {
          update_free_lanes(row_voxels, free_mask, tau, wts, dx, dy, dz, s.max_weight);
          count += static_cast<std::size_t>(std::popcount(free_mask));
        }
        for (unsigned m = band_mask; m != 0; m &= m - 1) {
          const int k = std::countr_zero(m);
          count += update_band_voxel(s, row_voxels[k], cz[k], ufs[k], vfs[k], zms[k], sdfs[k],
                                     hit_ranges[k], Vec3f(dx[k], dy[k], dz[k]));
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
    const std::vector<BlockCandidate> blocks = selector.select(block_of(lo), block_of(hi));

    // 3. Projective update, parallel over blocks: each voxel belongs to exactly one task.
    //    Blocks not in the map yet are integrated into a spare block of the thread, kept when
    //    some voxel was updated (the hash map is not thread-safe: inserted serially below).
    std::vector<std::uint32_t> counts(blocks.size(), 0);
    std::vector<std::unique_ptr<TsdfLayer::BlockT>> created(blocks.size());
    tbb::enumerable_thread_specific<std::unique_ptr<TsdfLayer::BlockT>> spares;
    tbb::parallel_for(
        tbb::blocked_range<std::size_t>(0, blocks.size(), 4),
        [&](const tbb::blocked_range<std::size_t>& range) {
          auto& spare = spares.local();
          // Concurrent finds are safe: the hash map is only read until the serial insert below.
          TsdfLayer::BlockT* next = layer_.find_block(blocks[range.begin()].index);
          for (std::size_t bi = range.begin(); bi != range.end(); ++bi) {
            TsdfLayer::BlockT* const existing = next;
            next = bi + 1 != range.end() ? layer_.find_block(blocks[bi + 1].index) : nullptr;
            if (next) {
              // The next block's voxels stream in while this one is updated.
              const char* bytes = reinterpret_cast<const char*>(next);
              for (std::size_t off = 0; off < sizeof(TsdfLayer::BlockT); off += 64)
                __builtin_prefetch(bytes + off, 1);
            }
            TsdfLayer::BlockT* block = existing;
            if (!block) {
              if (!spare) spare = std::make_unique<TsdfLayer::BlockT>();
              block = spare.get();
            }
            counts[bi] =
                static_cast<std::uint32_t>(integrate_block(s, blocks[bi], p.voxel_size_m, *block));
            // A spare no voxel of which was updated is still pristine: reused.
            if (!existing && counts[bi] > 0) created[bi] = std::move(spare);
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

}  // namespace sweepmap::map
