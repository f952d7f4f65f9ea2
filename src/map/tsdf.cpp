// TSDF integration: projective for depth frames, grouped rays for point clouds.
#include <sweepmap/core/error.hpp>
#include <sweepmap/map/tsdf.hpp>

#include "grid_walk.hpp"

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/info.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <memory>
#include <mutex>
#include <string>

namespace sweepmap::map {
namespace {

/// Positions beyond this (m) would overflow voxel indices at fine voxel sizes.
constexpr double kMaxCoordinate = 1e6;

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

inline void update_best_view(TsdfVoxel& vox, float cosine, float range_m) {
  const auto q = static_cast<std::uint16_t>(std::lround(std::clamp(cosine, 0.f, 1.f) * 65535.f));
  vox.best_cos_q = std::max(vox.best_cos_q, q);
  const auto cm = static_cast<std::uint16_t>(std::min(65534.f, std::round(range_m * 100.f)));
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
    int tw = (w + kTile - 1) / kTile, th = (h + kTile - 1) / kTile;
    Level base{tw,
               th,
               std::vector<float>(static_cast<std::size_t>(tw) * th),
               std::vector<float>(static_cast<std::size_t>(tw) * th),
               std::vector<float>(static_cast<std::size_t>(tw) * th),
               std::vector<std::uint8_t>(static_cast<std::size_t>(tw) * th)};
    tbb::parallel_for(tbb::blocked_range<int>(0, th), [&](const tbb::blocked_range<int>& rows) {
      for (int ty = rows.begin(); ty != rows.end(); ++ty) {
        const int v0 = ty * kTile, v1 = std::min(h, v0 + kTile);
        for (int tx = 0; tx < tw; ++tx) {
          const int u0 = tx * kTile, u1 = std::min(w, u0 + kTile);
          float lo = inf, hi = -inf, free = inf;
          bool any_miss = false;
          for (int v = v0; v < v1; ++v) {
            const float ry = (v + 0.5f - s.cy) * inv_fy, ry2 = ry * ry + 1.f;
            const float* row = depth + static_cast<std::size_t>(v) * w + u0;
            const float* rx_row = rxs.data() + u0;
            const int n = u1 - u0;
            for (int i = 0; i < n; ++i) {  // branch-free: vectorised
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
          base.near_min[static_cast<std::size_t>(ty) * tw + tx] = lo;
          base.far_max[static_cast<std::size_t>(ty) * tw + tx] = hi;
          base.free_min[static_cast<std::size_t>(ty) * tw + tx] = s.carve ? free : -inf;
          base.miss[static_cast<std::size_t>(ty) * tw + tx] = any_miss;
        }
      }
    });
    levels_.push_back(std::move(base));
    while (levels_.back().tw > 1 || levels_.back().th > 1) {
      const Level& below = levels_.back();
      tw = (below.tw + 1) / 2;
      th = (below.th + 1) / 2;
      Level up{tw,
               th,
               std::vector<float>(static_cast<std::size_t>(tw) * th,
                                  std::numeric_limits<float>::infinity()),
               std::vector<float>(static_cast<std::size_t>(tw) * th,
                                  -std::numeric_limits<float>::infinity()),
               std::vector<float>(static_cast<std::size_t>(tw) * th,
                                  std::numeric_limits<float>::infinity()),
               std::vector<std::uint8_t>(static_cast<std::size_t>(tw) * th, 0)};
      for (int y = 0; y < below.th; ++y) {
        for (int x = 0; x < below.tw; ++x) {
          const std::size_t i = static_cast<std::size_t>(y) * below.tw + x;
          const std::size_t j = static_cast<std::size_t>(y / 2) * tw + x / 2;
          up.near_min[j] = std::min(up.near_min[j], below.near_min[i]);
          up.far_max[j] = std::max(up.far_max[j], below.far_max[i]);
          up.free_min[j] = std::min(up.free_min[j], below.free_min[i]);
          up.miss[j] |= below.miss[i];
        }
      }
      levels_.push_back(std::move(up));
    }
  }

  /// The farthest reach of the whole frame (−inf when nothing is updated).
  float far_max() const { return levels_.back().far_max[0]; }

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
    near = std::numeric_limits<float>::infinity();
    far = -near;
    free = near;
    miss = false;
    for (int ty = v0 / s; ty <= v1 / s; ++ty) {
      for (int tx = u0 / s; tx <= u1 / s; ++tx) {
        const std::size_t i = static_cast<std::size_t>(ty) * lv.tw + tx;
        near = std::min(near, lv.near_min[i]);
        far = std::max(far, lv.far_max[i]);
        free = std::min(free, lv.free_min[i]);
        miss |= lv.miss[i] != 0;
      }
    }
  }

 private:
  struct Level {
    int tw, th;
    std::vector<float> near_min, far_max, free_min;
    std::vector<std::uint8_t> miss;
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

/// Projective update of one block: every voxel centre is projected into the image and updated
/// from its pixel. Returns the number of voxels updated.
std::size_t integrate_block(const FrameSetup& s, const BlockCandidate& cand, double voxel_size,
                            TsdfLayer::BlockT& block) {
  const Vec3i& b = cand.index;
  const Vec3d x0 = (b * kBlockSide).cast<double>() * voxel_size + Vec3d::Constant(0.5 * voxel_size);
  const Vec3f p0 = (x0 - s.cam).cast<float>();  // first voxel centre, from the camera (world)
  const Vec3f c0 = s.rot_t * p0;
  const Vec3f step_x = s.rot_t.col(0) * s.v, step_y = s.rot_t.col(1) * s.v,
              step_z = s.rot_t.col(2) * s.v;
  const float tau = s.tau, v = s.v;
  const float dropoff_span = tau - v;
  std::size_t count = 0;
  constexpr int kHalf = kBlockSide / 2;
  for (int octant = 0; octant < 8; ++octant) {
    if (!((cand.octants >> octant) & 1)) continue;
    const int ox = (octant & 1) * kHalf, oy = ((octant >> 1) & 1) * kHalf,
              oz = ((octant >> 2) & 1) * kHalf;
    const bool free_octant = (cand.free_octants >> octant) & 1;
    for (int lz = oz; lz < oz + kHalf; ++lz) {
      for (int ly = oy; ly < oy + kHalf; ++ly) {
        const Vec3f c_row = c0 + static_cast<float>(ly) * step_y + static_cast<float>(lz) * step_z;
        const float py = p0.y() + ly * v, pz = p0.z() + lz * v;
        const bool row_above_floor =
            s.floor_on && s.carve && pz < 0.f && static_cast<float>(x0.z()) + lz * v >= s.floor_z;
        TsdfVoxel* row_voxels = &block.at(local_linear(0, ly, lz));
        // The four voxels of the octant's row at once (SIMD): projection and range.
        const Eigen::Array4f lxs = Eigen::Array4f(0.f, 1.f, 2.f, 3.f) + static_cast<float>(ox);
        const Eigen::Array4f cz = c_row.z() + lxs * step_x.z();
        const Eigen::Array4f inv_zs = cz.inverse();
        const Eigen::Array4f ufs = s.fx * (c_row.x() + lxs * step_x.x()) * inv_zs + s.cx;
        const Eigen::Array4f vfs = s.fy * (c_row.y() + lxs * step_x.y()) * inv_zs + s.cy;
        const Eigen::Array4f pxs = p0.x() + lxs * v;
        const Eigen::Array4f rvs = (pxs.square() + (py * py + pz * pz)).sqrt();
        const Eigen::Array4f inv_rs = rvs.inverse();
        if (free_octant) {
          for (int k = 0; k < kHalf; ++k) {
            float wt = 1.f;
            if (s.inverse_square) {
              const float zc = std::max(cz[k], 0.1f);
              wt = 1.f / (zc * zc);
            }
            const float inv_r = inv_rs[k];
            update_voxel(row_voxels[ox + k], tau, wt, Vec3f(pxs[k] * inv_r, py * inv_r, pz * inv_r),
                         s.max_weight);
          }
          count += kHalf;
          continue;
        }
        for (int k = 0; k < kHalf; ++k) {
          const int lx = ox + k;
          const float czk = cz[k], uf = ufs[k], vf = vfs[k], rv = rvs[k];
          if (czk <= 1e-6f) continue;
          if (!(uf >= 0.f && vf >= 0.f && uf < s.w && vf < s.h)) continue;
          if (rv > s.max_range) continue;
          const float inv_z = inv_zs[k];
          const float zm =
              s.depth[static_cast<std::size_t>(vf) * s.w + static_cast<std::size_t>(uf)];
          const float to_range = rv * inv_z;  // depth → range along this voxel's ray
          const float hit_range = zm * to_range;
          float sdf;
          bool measured = false;
          if (zm > 0.f && hit_range <= s.max_range) {  // +inf (no hit) fails the range test
            sdf = (zm - czk) * to_range;
            if (sdf < -tau) continue;
            if (sdf > tau && !s.carve) continue;
            // Inside the band, skip voxels that project next to a depth discontinuity (a
            // silhouette): their nearest pixel may have seen another surface.
            if (sdf < tau && near_discontinuity(s, uf, vf, zm)) continue;
            measured = sdf < tau;
          } else {
            // Down to the stated floor, or within the plain no-hit range.
            if (!row_above_floor && rv > s.no_hit_range) continue;
            sdf = tau;
          }
          const float sdf_c = std::min(sdf, tau);
          float wt = 1.f;
          if (s.inverse_square) {
            const float zc = std::max(czk, 0.1f);
            wt = 1.f / (zc * zc);
          }
          if (s.dropoff && sdf_c < -v && tau > v) wt *= (tau + sdf_c) / dropoff_span;
          // Grazing views stretch projective distances by 1/cos: trust them less.
          float cosine = -1.f;
          if (measured && s.need_cosine) {
            cosine = incidence_cosine(s, static_cast<int>(uf), static_cast<int>(vf));
            if (s.incidence_weighting) wt *= std::max(cosine, 0.05f);
          }
          if (!(wt > 0.f)) continue;
          TsdfVoxel& vox = row_voxels[lx];
          const float inv_r = inv_rs[k];
          update_voxel(vox, sdf_c, wt, Vec3f(pxs[k] * inv_r, py * inv_r, pz * inv_r), s.max_weight);
          if (s.best_view && measured && std::abs(sdf) <= s.band && hit_range <= s.best_range &&
              cosine >= 0.f) {
            update_best_view(vox, cosine, hit_range);
          }
          ++count;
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
