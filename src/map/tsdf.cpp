// TSDF integration: projective for depth frames, grouped rays for point clouds.
#include <sweepmap/core/error.hpp>
#include <sweepmap/map/tsdf.hpp>

#include "grid_walk.hpp"

#include <tbb/blocked_range.h>
#include <tbb/combinable.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/info.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <map>
#include <memory>
#include <mutex>
#include <numeric>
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
  /// |cos| of the incidence at pixel (u, v): the normal against the pixel's ray; −1 if unknown.
  float incidence_cosine(int u, int v) const {
    const Vec3f n = camera_normal(u, v);
    if (n.isZero()) return -1.f;
    const Vec3f ray((u + 0.5f - cx_) * inv_fx_, (v + 0.5f - cy_) * inv_fy_, 1.f);
    return std::abs(n.dot(ray)) / ray.norm();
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
  const double v = p.voxel_size_m, tau = p.truncation_m(), max_range = p.max_range_m;
  const double band = p.best_view_band_voxels * v, best_range = p.best_view_range_m;
  const bool best_view = best_range > 0.0;
  const auto max_weight = static_cast<float>(p.max_weight);
  const Eigen::Matrix3d rot = frame.pose.rotation();
  const Eigen::Matrix3d rot_t = rot.transpose();
  const Vec3d cam = frame.pose.position_m;
  const double fx = frame.intrinsics.fx(), fy = frame.intrinsics.fy();
  const double cx = frame.intrinsics.cx(), cy = frame.intrinsics.cy();
  const double no_hit_range = p.carve_free_space ? std::min(p.no_hit_range_m, max_range) : 0.0;
  const bool floor_on = std::isfinite(p.no_hit_floor_z_m) && cam.z() > p.no_hit_floor_z_m;
  const double no_hit_range_any = floor_on && p.carve_free_space ? max_range : no_hit_range;
  // How far a ray with no hit carves: down to the floor when it reaches it, else the range.
  auto no_hit_reach = [&](const Vec3d& dir) {
    if (!p.carve_free_space) return 0.0;
    if (floor_on && dir.z() < -1e-9) {
      return std::max(no_hit_range, std::min(max_range, (cam.z() - p.no_hit_floor_z_m) / -dir.z()));
    }
    return no_hit_range;
  };
  const double block_size = layer_.block_size();
  IntegrationStats stats;

  run_in_arena(p.max_threads, [&] {
    // Incidence cosines come from normals estimated from the depth image, computed on demand
    // for the voxels in the band only (a small share of the pixels is ever asked).
    const DepthNormals depth_normals(frame);
    const bool need_cosine = best_view || p.incidence_weighting;
    // 1. Blocks crossed by the rays: the truncation band of every other pixel in x and y (rays
    //    2 px apart are far closer than a block is wide), and the free space in
    //    front of it along every stride-th pixel and the image border. Marked in a bitmap over
    //    the cube the rays can reach (a sorted list when that cube would be huge).
    const double inv_fx = 1.0 / fx, inv_fy = 1.0 / fy;
    double reach = 0.0;
    {
      const double corner_len = Vec3d(cx * inv_fx, cy * inv_fy, 1.0).norm();
      float z_max = 0.f;
      bool misses = false;
      for (const float z : frame.depth_m) {
        if (std::isfinite(z) && z > 0.f) {
          z_max = std::max(z_max, z);
        } else {
          misses = true;
        }
      }
      reach = std::min(max_range, z_max * corner_len + tau);
      if (misses || z_max * corner_len > max_range) {
        reach = std::max(reach, no_hit_range);
        // The farthest no-hit ray down to the floor leaves through a corner of the image (the
        // range to a plane is linear-fractional over the image).
        if (floor_on && p.carve_free_space) {
          for (const double u : {0.0, static_cast<double>(w)}) {
            for (const double vv : {0.0, static_cast<double>(h)}) {
              const Vec3d d = rot * Vec3d((u - cx) * inv_fx, (vv - cy) * inv_fy, 1.0).normalized();
              reach = std::max(reach, no_hit_reach(d));
            }
          }
        }
      }
    }
    const int stride = p.carve_stride_px > 0
                           ? p.carve_stride_px
                           : std::clamp(static_cast<int>(0.5 * block_size * std::min(fx, fy) /
                                                         std::max(reach, 1e-3)),
                                        2, 16);
    const Vec3i b_lo =
        layer_.voxel_index(cam - Vec3d::Constant(reach + block_size)).unaryExpr([](int g) {
          return g >> kBlockShift;
        });
    const Vec3i b_hi =
        layer_.voxel_index(cam + Vec3d::Constant(reach + block_size)).unaryExpr([](int g) {
          return g >> kBlockShift;
        });
    const Vec3i dims = b_hi - b_lo + Vec3i::Ones();
    const double cells_d = static_cast<double>(dims.x()) * dims.y() * dims.z();
    const bool use_bitmap = cells_d <= 64.0 * 1024 * 1024;
    std::vector<std::uint8_t> marks(use_bitmap ? static_cast<std::size_t>(cells_d) : 0, 0);
    tbb::enumerable_thread_specific<std::vector<Vec3i>> overflow;
    tbb::parallel_for(tbb::blocked_range<int>(0, h), [&](const tbb::blocked_range<int>& rows) {
      auto& out = overflow.local();
      detail::RecentCache cache;
      auto add = [&](const Vec3i& b) {
        const Vec3i r = b - b_lo;
        if (use_bitmap && (r.array() >= 0).all() && (r.array() < dims.array()).all()) {
          const std::size_t i =
              (static_cast<std::size_t>(r.z()) * dims.y() + r.y()) * dims.x() + r.x();
          std::atomic_ref<std::uint8_t>(marks[i]).store(1, std::memory_order_relaxed);
        } else if (cache.insert(b)) {
          out.push_back(b);
        }
      };
      for (int vv = rows.begin(); vv != rows.end(); ++vv) {
        const double ry = (vv + 0.5 - cy) * inv_fy;
        for (int u = 0; u < w; ++u) {
          const double z = frame.depth_m[static_cast<std::size_t>(vv) * w + u];
          const bool carve_px =
              p.carve_free_space && ((u % stride == 0 && vv % stride == 0) || u == 0 || vv == 0 ||
                                     u == w - 1 || vv == h - 1);
          const bool band_px = ((u | vv) & 1) == 0 || u == w - 1 || vv == h - 1;
          if (!carve_px && !band_px) continue;
          const bool hit = std::isfinite(z) && z > 0.0;
          if (!hit && !(carve_px && no_hit_range_any > 0.0)) continue;
          const Vec3d ray_c((u + 0.5 - cx) * inv_fx, ry, 1.0);
          const double len = ray_c.norm();
          const Vec3d dir = rot * (ray_c / len);
          const double range = z * len;
          if (hit && range <= max_range) {
            const double start = carve_px ? 0.0 : std::max(0.0, range - tau);
            const double end = std::min(range + tau, max_range);
            if (!carve_px && end - start <= block_size) {
              // A segment shorter than a block lies in the (at most 2×2×2) blocks spanned by
              // its end points: marking those is exact enough and much cheaper than a walk.
              const Vec3d a = (cam + dir * start) / block_size, e = (cam + dir * end) / block_size;
              const Vec3i ba(static_cast<int>(std::floor(a.x())),
                             static_cast<int>(std::floor(a.y())),
                             static_cast<int>(std::floor(a.z())));
              const Vec3i be(static_cast<int>(std::floor(e.x())),
                             static_cast<int>(std::floor(e.y())),
                             static_cast<int>(std::floor(e.z())));
              const Vec3i lo = ba.cwiseMin(be), hi = ba.cwiseMax(be);
              for (int bz = lo.z(); bz <= hi.z(); ++bz) {
                for (int by = lo.y(); by <= hi.y(); ++by) {
                  for (int bx = lo.x(); bx <= hi.x(); ++bx) add(Vec3i(bx, by, bz));
                }
              }
            } else {
              detail::walk_cells(cam + dir * start, cam + dir * end, block_size, add);
            }
          } else if (carve_px && no_hit_range_any > 0.0) {
            const double end = no_hit_reach(dir);
            if (end > 0.0) detail::walk_cells(cam, cam + dir * end, block_size, add);
          }
        }
      }
    });
    std::vector<Vec3i> blocks;
    for (int z = 0; z < (use_bitmap ? dims.z() : 0); ++z) {
      for (int y = 0; y < dims.y(); ++y) {
        const std::size_t row = (static_cast<std::size_t>(z) * dims.y() + y) * dims.x();
        for (int x = 0; x < dims.x(); ++x) {
          if (marks[row + x]) blocks.push_back(b_lo + Vec3i(x, y, z));
        }
      }
    }
    std::vector<Vec3i> extra;
    for (auto& part : overflow) extra.insert(extra.end(), part.begin(), part.end());
    std::sort(extra.begin(), extra.end(), detail::index_less);
    extra.erase(std::unique(extra.begin(), extra.end()), extra.end());
    blocks.insert(blocks.end(), extra.begin(), extra.end());

    // 2. Allocation (serial: the hash map is not thread-safe).
    std::vector<TsdfLayer::BlockT*> ptrs(blocks.size());
    for (std::size_t i = 0; i < blocks.size(); ++i) {
      TsdfLayer::BlockT* b = layer_.find_block(blocks[i]);
      if (!b) {
        b = &layer_.allocate_block(blocks[i]);
        ++stats.blocks_allocated;
      }
      ptrs[i] = b;
    }
    stats.blocks_touched = blocks.size();

    // A depth step above max(τ, 5 % of the depth) between the 2×2 pixels around a projection
    // marks a discontinuity (a continuous surface at 80° incidence steps ~1.3 % per pixel).
    auto near_discontinuity = [&](double uf, double vf, double zm) {
      const int u0 = std::clamp(static_cast<int>(std::floor(uf - 0.5)), 0, w - 2);
      const int v0 = std::clamp(static_cast<int>(std::floor(vf - 0.5)), 0, h - 2);
      const double limit = std::max(tau, 0.05 * zm);
      for (int dv = 0; dv < 2; ++dv) {
        for (int du = 0; du < 2; ++du) {
          const double z = frame.depth_m[static_cast<std::size_t>(v0 + dv) * w + u0 + du];
          if (!(std::abs(z - zm) <= limit)) return true;  // also catches +inf (no hit)
        }
      }
      return false;
    };

    // 3. Projective update, parallel over blocks: each voxel belongs to exactly one task.
    tbb::combinable<std::size_t> updated([] { return std::size_t{0}; });
    const Vec3d step_x = rot_t.col(0) * v, step_y = rot_t.col(1) * v, step_z = rot_t.col(2) * v;
    tbb::parallel_for(
        tbb::blocked_range<std::size_t>(0, blocks.size(), 4),
        [&](const tbb::blocked_range<std::size_t>& range) {
          std::size_t count = 0;
          for (std::size_t bi = range.begin(); bi != range.end(); ++bi) {
            const Vec3i origin_voxel = blocks[bi] * kBlockSide;
            const Vec3d x0 = layer_.voxel_center(origin_voxel);
            const Vec3d c0 = rot_t * (x0 - cam);
            TsdfLayer::BlockT& block = *ptrs[bi];
            for (int lz = 0; lz < kBlockSide; ++lz) {
              for (int ly = 0; ly < kBlockSide; ++ly) {
                for (int lx = 0; lx < kBlockSide; ++lx) {
                  const Vec3d c = c0 + lx * step_x + ly * step_y + lz * step_z;
                  if (c.z() <= 1e-6) continue;
                  const double inv_z = 1.0 / c.z();
                  const double uf = fx * c.x() * inv_z + cx, vf = fy * c.y() * inv_z + cy;
                  if (!(uf >= 0.0 && vf >= 0.0 && uf < w && vf < h)) continue;
                  const double rv = c.norm();
                  if (rv > max_range) continue;
                  const std::size_t pix = static_cast<std::size_t>(vf) * w + static_cast<int>(uf);
                  const double zm = frame.depth_m[pix];
                  const double hit_range = zm * rv * inv_z;  // range to the surface along this ray
                  double sdf;
                  bool measured = false;
                  if (std::isfinite(zm) && zm > 0.0 && hit_range <= max_range) {
                    sdf = (zm - c.z()) * rv * inv_z;
                    if (sdf < -tau) continue;
                    if (sdf > tau && !p.carve_free_space) continue;
                    // Inside the band, skip voxels that project next to a depth discontinuity (a
                    // silhouette): their nearest pixel may have seen another surface.
                    if (sdf < tau && near_discontinuity(uf, vf, zm)) continue;
                    measured = true;
                  } else {
                    // Down to the stated floor, or within the plain no-hit range.
                    const bool above_floor = floor_on && p.carve_free_space &&
                                             x0.z() + lz * v >= p.no_hit_floor_z_m &&
                                             (rot * c).z() < 0.0;
                    if (!above_floor && rv > no_hit_range) continue;
                    sdf = tau;
                  }
                  const double sdf_c = std::min(sdf, tau);
                  float wt = update_weight(p, c.z(), sdf_c, v, tau);
                  // Grazing views stretch projective distances by 1/cos: trust them less.
                  float cosine = -1.f;
                  if (need_cosine && measured && sdf < tau) {
                    cosine =
                        depth_normals.incidence_cosine(static_cast<int>(uf), static_cast<int>(vf));
                  }
                  if (p.incidence_weighting && measured && sdf < tau) wt *= std::max(cosine, 0.05f);
                  if (!(wt > 0.f)) continue;
                  const int li = local_linear(lx, ly, lz);
                  TsdfVoxel& vox = block.at(li);
                  const Vec3f dir = (rot * (c / rv)).cast<float>();
                  update_voxel(vox, static_cast<float>(sdf_c), wt, dir, max_weight);
                  if (best_view && measured && std::abs(sdf) <= band && hit_range <= best_range &&
                      cosine >= 0.f) {
                    update_best_view(vox, cosine, static_cast<float>(hit_range));
                  }
                  ++count;
                }
              }
            }
          }
          updated.local() += count;
        });
    stats.voxels_updated = updated.combine(std::plus<>());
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
