// Analysis of the prior map: surface (4.1), well / poorly observed (4.2 or the best-view rule),
// free (4.3), accessible unobserved (4.4), targets (4.5), normals smoothed.
#include <sweepmap/analysis/analysis.hpp>
#include <sweepmap/core/error.hpp>
#include <sweepmap/io/ply.hpp>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <numeric>
#include <unordered_map>

namespace sweepmap::analysis {
namespace {

using map::kBlockSide;
using map::TsdfLayer;
using map::TsdfVoxel;
using BlockT = TsdfLayer::BlockT;

/// The 3×3×3 blocks around one block, so voxel lookups next to a block need no hashing.
struct Neighbourhood {
  std::array<const BlockT*, 27> blocks{};
  Vec3i centre;
  Neighbourhood(const TsdfLayer& layer, const Vec3i& b) : centre(b) {
    for (int dz = -1; dz <= 1; ++dz)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx)
          blocks[(dx + 1) + 3 * ((dy + 1) + 3 * (dz + 1))] =
              layer.find_block(b + Vec3i(dx, dy, dz));
  }
  /// Voxel at local coordinates (−8..15 per axis) relative to the centre block; nullptr when the
  /// block is missing.
  const TsdfVoxel* at(int x, int y, int z) const {
    const int bx = x < 0 ? 0 : (x >= kBlockSide ? 2 : 1);
    const int by = y < 0 ? 0 : (y >= kBlockSide ? 2 : 1);
    const int bz = z < 0 ? 0 : (z >= kBlockSide ? 2 : 1);
    const BlockT* blk = blocks[bx + 3 * (by + 3 * bz)];
    if (!blk) return nullptr;
    constexpr int m = kBlockSide - 1;
    return &blk->at(map::local_linear(x & m, y & m, z & m));
  }
};

struct Entry {
  Vec3i g;
  Vec3f n;
  VoxelKind kind;
};

/// An unobserved voxel in a block that was never allocated, seen from a free neighbour.
struct Orphan {
  Vec3i g;
  Vec3f dir;  ///< towards the free neighbour (unit)
  float esdf_m;
};

bool index_less(const Vec3i& a, const Vec3i& c) {
  if (a.z() != c.z()) return a.z() < c.z();
  if (a.y() != c.y()) return a.y() < c.y();
  return a.x() < c.x();
}

struct BlockResult {
  std::vector<Entry> entries;
  std::vector<Orphan> orphans;
  std::size_t free = 0, no_normal = 0;
};

struct Context {
  const map::TsdfMap& tsdf;
  const map::Esdf& esdf;
  const AnalysisParams& p;
  double vs;
  double cos_t;
  double gap_m;
};

bool in_region(const Context& c, const Vec3i& g) {
  if (c.p.region.empty()) return true;
  return c.p.region.contains(c.tsdf.layer().voxel_center(g));
}

float esdf_at(const Context& c, const Vec3i& g) {
  const auto d = c.esdf.voxel_distance(g);
  return d ? static_cast<float>(*d) : std::numeric_limits<float>::infinity();
}

void classify_surface(const Context& c, const TsdfVoxel& v, const Vec3i& g, BlockResult& out) {
  const auto n = c.esdf.normal(g, c.p.esdf_normal_radius);
  if (!n) {
    ++out.no_normal;
    return;
  }
  bool well = false;
  if (c.p.rule == PoorRule::BestView) {
    well = v.has_best_view() && v.best_range_m() <= c.p.range_m && v.best_cos() >= c.cos_t;
  } else {
    const Vec3f o = v.mean_direction();
    well = -o.dot(n->cast<float>()) >= c.cos_t;
  }
  if (c.p.min_weight > 0.0 && v.weight < c.p.min_weight) well = false;
  if (well && !c.p.keep_well_observed) return;
  out.entries.push_back(
      {g, n->cast<float>(), well ? VoxelKind::WellObserved : VoxelKind::PoorlyObserved});
}

bool is_free(const TsdfVoxel* v, double vs) {
  return v && v->observed() && v->distance_m > vs;
}

void analyse_block(const Context& c, const Vec3i& b, BlockResult& out) {
  const TsdfLayer& layer = c.tsdf.layer();
  const Neighbourhood nb(layer, b);
  const BlockT& blk = *nb.blocks[13];
  const Vec3i base = b * kBlockSide;
  for (int i = 0; i < map::kBlockVoxels; ++i) {
    const TsdfVoxel& v = blk.at(i);
    const Vec3i l = map::local_coords(i);
    const Vec3i g = base + l;
    if (v.observed()) {
      if (std::abs(v.distance_m) < c.vs) {
        if (in_region(c, g)) classify_surface(c, v, g, out);
        continue;
      }
      if (v.distance_m <= c.vs) continue;
      ++out.free;
      // Border voxels look into missing blocks for orphaned unobserved neighbours.
      const bool border = (l.array() == 0).any() || (l.array() == kBlockSide - 1).any();
      if (!border) continue;
      float e = -1.f;
      for (int dz = -1; dz <= 1; ++dz)
        for (int dy = -1; dy <= 1; ++dy)
          for (int dx = -1; dx <= 1; ++dx) {
            if (!dx && !dy && !dz) continue;
            const int x = l.x() + dx, y = l.y() + dy, z = l.z() + dz;
            const bool outside =
                x < 0 || y < 0 || z < 0 || x >= kBlockSide || y >= kBlockSide || z >= kBlockSide;
            if (!outside || nb.at(x, y, z)) continue;
            if (e < 0.f) e = esdf_at(c, g);
            out.orphans.push_back({g + Vec3i(dx, dy, dz), Vec3f(-dx, -dy, -dz).normalized(), e});
          }
      continue;
    }
    // Unobserved (w = w_0): accessible when a 26-neighbour is free (4.4).
    // The ESDF of the first free neighbour (within √3 voxels of the others') tells whether a
    // surface is near.
    Vec3i first(0, 0, 0);
    bool found = false;
    for (int dz = -1; dz <= 1 && !found; ++dz)
      for (int dy = -1; dy <= 1 && !found; ++dy)
        for (int dx = -1; dx <= 1 && !found; ++dx) {
          if (!dx && !dy && !dz) continue;
          if (is_free(nb.at(l.x() + dx, l.y() + dy, l.z() + dz), c.vs)) {
            first = Vec3i(dx, dy, dz);
            found = true;
          }
        }
    if (!found || esdf_at(c, g + first) > c.gap_m || !in_region(c, g)) continue;
    // Its normal: the mean direction towards the free voxels around it (thesis: over N_26;
    // here over a (2r+1)³ window, which is far less noisy on a ragged carving boundary).
    Vec3f dir = Vec3f::Zero();
    const int r = std::clamp(c.p.unobserved_normal_radius, 1, kBlockSide);
    for (int dz = -r; dz <= r; ++dz)
      for (int dy = -r; dy <= r; ++dy)
        for (int dx = -r; dx <= r; ++dx) {
          if (!dx && !dy && !dz) continue;
          if (is_free(nb.at(l.x() + dx, l.y() + dy, l.z() + dz), c.vs))
            dir += Vec3f(dx, dy, dz).normalized();
        }
    if (dir.squaredNorm() < 1e-12f) continue;
    out.entries.push_back({g, dir.normalized(), VoxelKind::Unobserved});
  }
}

/// Groups the orphans by voxel into unobserved entries.
void add_orphans(const Context& c, std::vector<Orphan>& orphans, std::vector<Entry>& out) {
  std::sort(orphans.begin(), orphans.end(),
            [](const Orphan& a, const Orphan& o) { return index_less(a.g, o.g); });
  for (std::size_t i = 0; i < orphans.size();) {
    std::size_t j = i;
    Vec3f dir = Vec3f::Zero();
    float nearest = std::numeric_limits<float>::infinity();
    while (j < orphans.size() && orphans[j].g == orphans[i].g) {
      dir += orphans[j].dir;
      nearest = std::min(nearest, orphans[j].esdf_m);
      ++j;
    }
    if (dir.squaredNorm() > 1e-12f && nearest <= c.gap_m && in_region(c, orphans[i].g))
      out.push_back({orphans[i].g, dir.normalized(), VoxelKind::Unobserved});
    i = j;
  }
}

/// The entries' indices in blocks of 8³ (−1: none), for neighbour lookups without hashing per
/// voxel.
struct IndexBlocks {
  std::unordered_map<Vec3i, std::uint32_t, map::IndexHash> where;
  std::vector<Vec3i> keys;
  std::vector<std::array<std::int32_t, map::kBlockVoxels>> slots;
  explicit IndexBlocks(const std::vector<Vec3i>& voxels) {
    for (std::size_t i = 0; i < voxels.size(); ++i) {
      const Vec3i b = map::block_of_voxel(voxels[i]);
      auto [it, fresh] = where.emplace(b, static_cast<std::uint32_t>(slots.size()));
      if (fresh) {
        keys.push_back(b);
        slots.emplace_back();
        slots.back().fill(-1);
      }
      slots[it->second][map::local_linear(voxels[i])] = static_cast<std::int32_t>(i);
    }
  }
  const std::array<std::int32_t, map::kBlockVoxels>* find(const Vec3i& b) const {
    const auto it = where.find(b);
    return it == where.end() ? nullptr : &slots[it->second];
  }
};

/// One smoothing pass: each target's normal becomes the mean of its own and its 26-neighbours'
/// normals that lie within 60° of it. TBB over blocks.
void smooth_normals(Analysis& a) {
  const IndexBlocks ib(a.voxels);
  std::vector<Vec3f> out(a.normals);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, ib.keys.size(), 8),
                    [&](const tbb::blocked_range<std::size_t>& r) {
                      for (std::size_t k = r.begin(); k < r.end(); ++k) {
                        std::array<const std::array<std::int32_t, map::kBlockVoxels>*, 27> nb{};
                        for (int dz = -1; dz <= 1; ++dz)
                          for (int dy = -1; dy <= 1; ++dy)
                            for (int dx = -1; dx <= 1; ++dx)
                              nb[(dx + 1) + 3 * ((dy + 1) + 3 * (dz + 1))] =
                                  ib.find(ib.keys[k] + Vec3i(dx, dy, dz));
                        const auto& own = ib.slots[k];
                        for (int lin = 0; lin < map::kBlockVoxels; ++lin) {
                          const std::int32_t i = own[lin];
                          if (i < 0 || !a.is_target(i)) continue;
                          const Vec3i l = map::local_coords(lin);
                          const Vec3f& ni = a.normals[i];
                          Vec3f sum = ni;
                          for (int dz = -1; dz <= 1; ++dz)
                            for (int dy = -1; dy <= 1; ++dy)
                              for (int dx = -1; dx <= 1; ++dx) {
                                if (!dx && !dy && !dz) continue;
                                const int x = l.x() + dx, y = l.y() + dy, z = l.z() + dz;
                                const int bx = x < 0 ? 0 : (x >= kBlockSide ? 2 : 1);
                                const int by = y < 0 ? 0 : (y >= kBlockSide ? 2 : 1);
                                const int bz = z < 0 ? 0 : (z >= kBlockSide ? 2 : 1);
                                const auto* blk = nb[bx + 3 * (by + 3 * bz)];
                                if (!blk) continue;
                                constexpr int m = kBlockSide - 1;
                                const std::int32_t j =
                                    (*blk)[map::local_linear(x & m, y & m, z & m)];
                                if (j < 0 || !a.is_target(j)) continue;
                                const Vec3f& nj = a.normals[j];
                                if (nj.dot(ni) > 0.5f) sum += nj;
                              }
                          out[i] = sum.normalized();
                        }
                      }
                    });
  a.normals = std::move(out);
}

}  // namespace

Analysis analyse(const map::TsdfMap& tsdf, const map::Esdf& esdf, const AnalysisParams& params) {
  if (!(params.theta_t_deg > 0.0 && params.theta_t_deg < 90.0))
    throw InputError("analysis: theta_t_deg must lie in (0, 90), got " +
                     std::to_string(params.theta_t_deg));
  if (!(params.range_m > 0.0))
    throw InputError("analysis: range_m (the resolution range R) must be positive");
  const auto t0 = std::chrono::steady_clock::now();
  const double vs = tsdf.voxel_size();
  const Context c{tsdf,
                  esdf,
                  params,
                  vs,
                  std::cos(deg2rad(params.theta_t_deg)),
                  params.unobserved_surface_gap_voxels * vs};
  const std::vector<Vec3i> blocks = tsdf.layer().sorted_block_indices();
  std::vector<BlockResult> results(blocks.size());
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, blocks.size(), 16),
                    [&](const tbb::blocked_range<std::size_t>& r) {
                      for (std::size_t i = r.begin(); i < r.end(); ++i)
                        analyse_block(c, blocks[i], results[i]);
                    });
  Analysis a;
  a.voxel_size_m = vs;
  std::vector<Entry> entries;
  std::vector<Orphan> orphans;
  for (auto& r : results) {
    entries.insert(entries.end(), r.entries.begin(), r.entries.end());
    orphans.insert(orphans.end(), r.orphans.begin(), r.orphans.end());
    a.free += r.free;
    a.no_normal += r.no_normal;
  }
  results.clear();
  add_orphans(c, orphans, entries);
  std::sort(entries.begin(), entries.end(),
            [](const Entry& x, const Entry& y) { return index_less(x.g, y.g); });
  a.voxels.reserve(entries.size());
  for (const Entry& e : entries) {
    a.voxels.push_back(e.g);
    a.positions.push_back(tsdf.layer().voxel_center(e.g));
    a.normals.push_back(e.n);
    a.kinds.push_back(e.kind);
    switch (e.kind) {
      case VoxelKind::WellObserved:
        ++a.well_observed;
        break;
      case VoxelKind::PoorlyObserved:
        ++a.poorly_observed;
        break;
      case VoxelKind::Unobserved:
        ++a.unobserved;
        break;
    }
  }
  a.surface = a.well_observed + a.poorly_observed;
  for (int pass = 0; pass < params.smoothing_passes; ++pass) smooth_normals(a);
  a.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return a;
}

Targets targets_of(const Analysis& a) {
  Targets t;
  t.voxel_size_m = a.voxel_size_m;
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (!a.is_target(i)) continue;
    t.voxels.push_back(a.voxels[i]);
    t.positions.push_back(a.positions[i]);
    t.normals.push_back(a.normals[i]);
    t.kinds.push_back(a.kinds[i]);
    t.source.push_back(static_cast<std::uint32_t>(i));
  }
  return t;
}

void write_analysis_ply(const std::filesystem::path& path, const Analysis& a,
                        const Vec3d& origin_m) {
  io::PointCloud cloud;
  cloud.positions.reserve(a.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    cloud.positions.push_back(a.positions[i] + origin_m);
    cloud.normals.push_back(a.normals[i]);
    switch (a.kinds[i]) {
      case VoxelKind::WellObserved:
        cloud.colors.push_back({40, 200, 60});
        break;
      case VoxelKind::PoorlyObserved:
        cloud.colors.push_back({220, 40, 40});
        break;
      case VoxelKind::Unobserved:
        cloud.colors.push_back({40, 80, 230});
        break;
    }
  }
  io::write_ply(path, cloud);
}

}  // namespace sweepmap::analysis
