// ESDF from a TSDF: surface sites, then a bucketed nearest-site wavefront over compact blocks.
#include <sweepmap/core/error.hpp>
#include <sweepmap/map/esdf.hpp>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <cstdint>
#include <cstdlib>
#include <string>
#include <unordered_map>
#include <vector>

namespace sweepmap::map {
namespace {

constexpr std::uint32_t kNone = std::numeric_limits<std::uint32_t>::max();

/// The observed blocks of a TSDF with compact ids and their 27-neighbourhoods, so that voxel
/// neighbours across block borders are two array look-ups instead of a hash query.
struct CompactBlocks {
  std::vector<Vec3i> index;                          ///< block index per compact id
  std::vector<const TsdfLayer::BlockT*> tsdf;        ///< TSDF block per compact id
  std::vector<std::array<std::int32_t, 27>> around;  ///< compact id of each neighbour, −1 none

  static int slot(int dx, int dy, int dz) { return (dx + 1) + 3 * (dy + 1) + 9 * (dz + 1); }

  /// Voxel id (block id · 512 + local) of the neighbour at offset (dx, dy, dz) of voxel
  /// (b, x, y, z), or kNone when its block is absent.
  std::uint32_t neighbour(std::uint32_t b, int x, int y, int z, int dx, int dy, int dz) const {
    int nx = x + dx, ny = y + dy, nz = z + dz;
    const int bx = nx < 0 ? -1 : (nx >= kBlockSide ? 1 : 0);
    const int by = ny < 0 ? -1 : (ny >= kBlockSide ? 1 : 0);
    const int bz = nz < 0 ? -1 : (nz >= kBlockSide ? 1 : 0);
    const std::int32_t nb = around[b][slot(bx, by, bz)];
    if (nb < 0) return kNone;
    nx -= bx * kBlockSide;
    ny -= by * kBlockSide;
    nz -= bz * kBlockSide;
    return static_cast<std::uint32_t>(nb) * kBlockVoxels + local_linear(nx, ny, nz);
  }
};

CompactBlocks compact_blocks(const TsdfLayer& layer) {
  CompactBlocks cb;
  std::unordered_map<Vec3i, std::int32_t, IndexHash> id;
  for (const Vec3i& b : layer.sorted_block_indices()) {
    const TsdfLayer::BlockT* block = layer.find_block(b);
    const bool any = std::any_of(block->voxels.begin(), block->voxels.end(),
                                 [](const TsdfVoxel& v) { return v.observed(); });
    if (!any) continue;
    id.emplace(b, static_cast<std::int32_t>(cb.index.size()));
    cb.index.push_back(b);
    cb.tsdf.push_back(block);
  }
  cb.around.resize(cb.index.size());
  for (std::size_t i = 0; i < cb.index.size(); ++i) {
    for (int dz = -1; dz <= 1; ++dz) {
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dx = -1; dx <= 1; ++dx) {
          const auto it = id.find(cb.index[i] + Vec3i(dx, dy, dz));
          cb.around[i][CompactBlocks::slot(dx, dy, dz)] = it == id.end() ? -1 : it->second;
        }
      }
    }
  }
  return cb;
}

}  // namespace

Esdf::Esdf(const TsdfMap& tsdf, const EsdfParams& params)
    : layer_(tsdf.voxel_size()), max_distance_m_(params.max_distance_voxels * tsdf.voxel_size()) {
  if (!(params.max_distance_voxels > 0.0)) {
    throw InputError("esdf: max distance must be positive (default 20 voxels)");
  }
  const double v = tsdf.voxel_size();
  const CompactBlocks cb = compact_blocks(tsdf.layer());
  const std::size_t nblocks = cb.index.size();
  const std::size_t n = nblocks * kBlockVoxels;
  auto tsdf_voxel = [&](std::uint32_t id) -> const TsdfVoxel& {
    return cb.tsdf[id / kBlockVoxels]->at(static_cast<int>(id % kBlockVoxels));
  };
  auto center = [&](std::uint32_t id) {
    const Vec3i g = cb.index[id / kBlockVoxels] * kBlockSide +
                    local_coords(static_cast<int>(id % kBlockVoxels));
    return Vec3f(((g.cast<float>() + Vec3f::Constant(0.5f)) * static_cast<float>(v)));
  };

  // 1. Surface sites, found per block in parallel, then numbered in block order.
  const float band = static_cast<float>(params.surface_band_voxels * v);
  std::vector<std::vector<std::pair<std::uint32_t, Vec3f>>> block_sites(nblocks);
  tbb::parallel_for(std::size_t{0}, nblocks, [&](std::size_t b) {
    const auto bid = static_cast<std::uint32_t>(b);
    for (int li = 0; li < kBlockVoxels; ++li) {
      const TsdfVoxel& vox = cb.tsdf[b]->at(li);
      if (!vox.observed()) continue;
      if (std::abs(vox.distance_m) >= band) {
        if (!params.unknown_is_surface || vox.distance_m < 0.f) continue;
        // A free voxel on the boundary of unknown space: a site on the shared face.
        const Vec3i l = local_coords(li);
        for (int k = 0; k < 6; ++k) {
          Vec3i o = Vec3i::Zero();
          o[k / 2] = k % 2 == 0 ? -1 : 1;
          const std::uint32_t nid = cb.neighbour(bid, l.x(), l.y(), l.z(), o.x(), o.y(), o.z());
          if (nid != kNone && tsdf_voxel(nid).observed()) continue;
          block_sites[b].emplace_back(
              bid * kBlockVoxels + li,
              center(bid * kBlockVoxels + li) + o.cast<float>() * static_cast<float>(0.5 * v));
          break;
        }
        continue;
      }
      const Vec3i l = local_coords(li);
      const bool negative = vox.distance_m < 0.f;
      bool crossing = vox.distance_m == 0.f;
      Vec3f grad = Vec3f::Zero();
      for (int axis = 0; axis < 3; ++axis) {
        float values[2];
        bool have[2] = {false, false};
        for (int s = 0; s < 2; ++s) {
          Vec3i o = Vec3i::Zero();
          o[axis] = s == 0 ? -1 : 1;
          const std::uint32_t nid = cb.neighbour(bid, l.x(), l.y(), l.z(), o.x(), o.y(), o.z());
          if (nid == kNone) continue;
          const TsdfVoxel& nv = tsdf_voxel(nid);
          if (!nv.observed()) continue;
          have[s] = true;
          values[s] = nv.distance_m;
          if ((nv.distance_m < 0.f) != negative) crossing = true;
        }
        if (have[0] && have[1]) {
          grad[axis] = (values[1] - values[0]) / static_cast<float>(2.0 * v);
        } else if (have[1]) {
          grad[axis] = (values[1] - vox.distance_m) / static_cast<float>(v);
        } else if (have[0]) {
          grad[axis] = (vox.distance_m - values[0]) / static_cast<float>(v);
        }
      }
      if (!crossing) continue;
      // Newton step onto the zero level: exact for a linear field, and it undoes the
      // stretching of projective distances (|∇d| = 1/cos of the incidence).
      Vec3f site = center(bid * kBlockVoxels + li);
      const float g2 = grad.squaredNorm();
      if (g2 > 0.25f) {
        Vec3f step = grad * (vox.distance_m / g2);
        const float len = step.norm();
        if (len > band) step *= band / len;
        site -= step;
      }
      block_sites[b].emplace_back(bid * kBlockVoxels + li, site);
    }
  });

  // Squared distances: comparisons need no square root.
  std::vector<float> dist2(n, std::numeric_limits<float>::infinity());
  std::vector<std::uint32_t> nearest(n, kNone);
  std::vector<Vec3f> sites;
  const float max_d = static_cast<float>(max_distance_m_);
  const float max_d2 = max_d * max_d;
  const float bucket_width = static_cast<float>(0.5 * v);
  const std::size_t nbuckets = static_cast<std::size_t>(max_d / bucket_width) + 2;
  std::vector<std::vector<std::uint32_t>> buckets(nbuckets);
  auto bucket_of = [&](float d2) {
    return std::min(nbuckets - 1, static_cast<std::size_t>(std::sqrt(d2) / bucket_width));
  };
  for (const auto& list : block_sites) {
    for (const auto& [id, pos] : list) {
      const auto s = static_cast<std::uint32_t>(sites.size());
      sites.push_back(pos);
      const float d2 = (center(id) - pos).squaredNorm();
      dist2[id] = d2;
      nearest[id] = s;
      buckets[bucket_of(d2)].push_back(id);
    }
  }
  block_sites.clear();
  stats_.sites = sites.size();

  // The 26 neighbour offsets, as voxel steps and as linear steps inside one block.
  struct Offset {
    int dx, dy, dz;
    int linear;
    Vec3f step;
  };
  std::vector<Offset> offsets;
  for (int dz = -1; dz <= 1; ++dz) {
    for (int dy = -1; dy <= 1; ++dy) {
      for (int dx = -1; dx <= 1; ++dx) {
        const int manhattan = std::abs(dx) + std::abs(dy) + std::abs(dz);
        if (manhattan == 0 || (!params.full_neighbourhood && manhattan > 1)) continue;
        offsets.push_back({dx, dy, dz, local_linear(dx + 1, dy + 1, dz + 1) - local_linear(1, 1, 1),
                           Vec3f(dx, dy, dz) * static_cast<float>(v)});
      }
    }
  }

  // 2. Wavefront in (approximately) increasing distance: each voxel hands its site to its
  //    neighbours (6 or 26) when that brings them closer; optionally unobserved voxels of
  //    allocated blocks carry sites too (their distance is not reported).
  for (std::size_t k = 0; k < nbuckets; ++k) {
    for (std::size_t i = 0; i < buckets[k].size(); ++i) {
      const std::uint32_t id = buckets[k][i];
      if (dist2[id] > max_d2) continue;
      const std::uint32_t s = nearest[id];
      const Vec3f site = sites[s];
      const std::uint32_t b = id / kBlockVoxels;
      const Vec3i l = local_coords(static_cast<int>(id % kBlockVoxels));
      const bool interior = (l.array() > 0).all() && (l.array() < kBlockSide - 1).all();
      const Vec3f x = center(id);
      for (const Offset& o : offsets) {
        const std::uint32_t nid =
            interior ? static_cast<std::uint32_t>(static_cast<std::int64_t>(id) + o.linear)
                     : cb.neighbour(b, l.x(), l.y(), l.z(), o.dx, o.dy, o.dz);
        if (nid == kNone || nearest[nid] == s) continue;
        if (!params.through_unknown && !tsdf_voxel(nid).observed()) continue;
        const float d2 = (x + o.step - site).squaredNorm();
        if (d2 * (1.f + 1e-6f) >= dist2[nid]) continue;
        dist2[nid] = d2;
        nearest[nid] = s;
        if (d2 <= max_d2) buckets[std::max(k, bucket_of(d2))].push_back(nid);
      }
    }
    std::vector<std::uint32_t>().swap(buckets[k]);
  }

  // 3. Output: signed, clamped to the horizon, unknown where the TSDF never observed.
  std::vector<EsdfLayer::BlockT*> out(nblocks);
  for (std::size_t b = 0; b < nblocks; ++b) out[b] = &layer_.allocate_block(cb.index[b]);
  std::vector<std::size_t> known(nblocks, 0), reached(nblocks, 0);
  tbb::parallel_for(std::size_t{0}, nblocks, [&](std::size_t b) {
    for (int li = 0; li < kBlockVoxels; ++li) {
      const std::size_t id = b * kBlockVoxels + li;
      const TsdfVoxel& vox = cb.tsdf[b]->at(li);
      if (!vox.observed()) continue;
      const float d = dist2[id] <= max_d2 ? std::sqrt(dist2[id]) : max_d;
      if (dist2[id] <= max_d2) ++reached[b];
      out[b]->at(li).distance_m = vox.distance_m < 0.f ? -d : d;
      ++known[b];
    }
  });
  for (std::size_t b = 0; b < nblocks; ++b) {
    stats_.voxels_known += known[b];
    stats_.voxels_propagated += reached[b];
  }
}

namespace {

/// The distances at the 8 voxel centres around p (c[i][j][k], i along x) and p's fractions
/// between them; false where one is unknown. `find` maps a block index to its block (or null).
template <typename FindBlock>
bool corner_distances(double v, const Vec3d& p, FindBlock&& find, double (&c)[2][2][2], Vec3d& f) {
  const Vec3d q = p / v - Vec3d::Constant(0.5);
  const Vec3d base_d(std::floor(q.x()), std::floor(q.y()), std::floor(q.z()));
  f = q - base_d;
  const Vec3i base = base_d.cast<int>();
  constexpr int m = kBlockSide - 1;
  if ((base.x() & m) != m && (base.y() & m) != m && (base.z() & m) != m) {
    // All eight corners in one block (most samples): one lookup, fixed strides.
    const EsdfLayer::BlockT* block = find(block_of_voxel(base));
    if (!block) return false;
    const EsdfVoxel* e = &block->at(local_linear(base));
    constexpr int sy = kBlockSide, sz = kBlockSide * kBlockSide;
    for (int k = 0; k < 2; ++k)
      for (int j = 0; j < 2; ++j)
        for (int i = 0; i < 2; ++i) {
          const EsdfVoxel& x = e[i + sy * j + sz * k];
          if (!x.known()) return false;
          c[i][j][k] = x.distance_m;
        }
    return true;
  }
  for (int k = 0; k < 2; ++k) {
    for (int j = 0; j < 2; ++j) {
      for (int i = 0; i < 2; ++i) {
        const Vec3i g = base + Vec3i(i, j, k);
        const EsdfLayer::BlockT* block = find(block_of_voxel(g));
        if (!block) return false;
        const EsdfVoxel& e = block->at(local_linear(g));
        if (!e.known()) return false;
        c[i][j][k] = e.distance_m;
      }
    }
  }
  return true;
}

/// Trilinear interpolation of the corners: the value and the partial sums its gradient uses.
struct Trilinear {
  double c00, c10, c01, c11, c0, c1, value;
};
Trilinear trilinear(const double (&c)[2][2][2], const Vec3d& f) {
  const double fx = f.x(), fy = f.y(), fz = f.z();
  Trilinear t;
  t.c00 = c[0][0][0] * (1 - fx) + c[1][0][0] * fx;
  t.c10 = c[0][1][0] * (1 - fx) + c[1][1][0] * fx;
  t.c01 = c[0][0][1] * (1 - fx) + c[1][0][1] * fx;
  t.c11 = c[0][1][1] * (1 - fx) + c[1][1][1] * fx;
  t.c0 = t.c00 * (1 - fy) + t.c10 * fy;
  t.c1 = t.c01 * (1 - fy) + t.c11 * fy;
  t.value = t.c0 * (1 - fz) + t.c1 * fz;
  return t;
}

}  // namespace

std::optional<DistanceSample> Esdf::query(const Vec3d& p) const {
  const double v = layer_.voxel_size();
  const EsdfLayer::BlockT* cached = nullptr;
  Vec3i cached_index(std::numeric_limits<int>::min(), 0, 0);
  auto find = [&](const Vec3i& b) {
    if (b != cached_index) {
      cached = layer_.find_block(b);
      cached_index = b;
    }
    return cached;
  };
  double c[2][2][2];
  Vec3d f;
  if (!corner_distances(v, p, find, c, f)) return std::nullopt;
  const Trilinear t = trilinear(c, f);
  const double fy = f.y(), fz = f.z();
  // The value and its exact derivative.
  DistanceSample s;
  s.distance_m = t.value;
  const double gx =
      ((c[1][0][0] - c[0][0][0]) * (1 - fy) * (1 - fz) + (c[1][1][0] - c[0][1][0]) * fy * (1 - fz) +
       (c[1][0][1] - c[0][0][1]) * (1 - fy) * fz + (c[1][1][1] - c[0][1][1]) * fy * fz);
  const double gy = ((t.c10 - t.c00) * (1 - fz) + (t.c11 - t.c01) * fz);
  const double gz = t.c1 - t.c0;
  const Vec3d g = Vec3d(gx, gy, gz) / v;
  const double norm = g.norm();
  s.gradient = norm > 1e-9 ? Vec3d(g / norm) : Vec3d::Zero();
  return s;
}

std::optional<double> Esdf::distance(const Vec3d& p, EsdfBlockCache& cache) const {
  double c[2][2][2];
  Vec3d f;
  auto find = [&](const Vec3i& b) { return cache.find(layer_, b); };
  if (!corner_distances(layer_.voxel_size(), p, find, c, f)) return std::nullopt;
  return trilinear(c, f).value;
}

std::optional<Vec3d> Esdf::gradient_at(const Vec3i& g) const {
  const auto center = voxel_distance(g);
  if (!center) return std::nullopt;
  Vec3d grad;
  for (int axis = 0; axis < 3; ++axis) {
    Vec3i o = Vec3i::Zero();
    o[axis] = 1;
    const auto plus = voxel_distance(g + o), minus = voxel_distance(g - o);
    if (plus && minus) {
      grad[axis] = (*plus - *minus) / 2.0;
    } else if (plus) {
      grad[axis] = *plus - *center;
    } else if (minus) {
      grad[axis] = *center - *minus;
    } else {
      return std::nullopt;
    }
  }
  const double norm = grad.norm();
  if (!(norm > 1e-9)) return std::nullopt;
  return Vec3d(grad / norm);
}

std::optional<Vec3d> Esdf::normal(const Vec3i& g, int smooth_radius) const {
  if (smooth_radius <= 0) return gradient_at(g);
  Vec3d sum = Vec3d::Zero();
  for (int dz = -smooth_radius; dz <= smooth_radius; ++dz) {
    for (int dy = -smooth_radius; dy <= smooth_radius; ++dy) {
      for (int dx = -smooth_radius; dx <= smooth_radius; ++dx) {
        if (const auto n = gradient_at(g + Vec3i(dx, dy, dz))) sum += *n;
      }
    }
  }
  const double norm = sum.norm();
  if (!(norm > 1e-9)) return std::nullopt;
  return Vec3d(sum / norm);
}

}  // namespace sweepmap::map
