// Analysis of the prior map: surface (4.1), well / poorly observed (4.2 or the best-view rule),
// free (4.3), accessible unobserved (4.4), targets (4.5), normals smoothed.
#include <sweepmap/analysis/analysis.hpp>
#include <sweepmap/core/error.hpp>
#include <sweepmap/io/ply.hpp>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <numeric>
#include <optional>
#include <span>
#include <unordered_map>

namespace sweepmap::analysis {
namespace {

using map::kBlockSide;
using map::TsdfLayer;
using map::TsdfVoxel;
using BlockT = TsdfLayer::BlockT;

/// What a voxel is, for the windows: never observed, free (4.3), or observed and not free.
enum : std::uint8_t { kMissing = 0, kUnobserved = 1, kFree = 2, kOccupied = 3 };

using BlockStates = std::array<std::uint8_t, map::kBlockVoxels>;

/// Every allocated block of the TSDF with its voxels' states (one byte each) and what it holds,
/// computed once in parallel: the windows around a block then copy bytes instead of reading
/// every neighbour's voxels again, and the neighbours are found in one hash.
struct BlockTable {
  std::vector<Vec3i> keys;  ///< sorted (z, y, x)
  std::vector<const BlockT*> blocks;
  std::vector<BlockStates> states;
  std::vector<std::uint16_t> unobserved;  ///< unobserved voxels per block
  std::vector<std::uint8_t> surface;      ///< per block: a voxel with |d| < v_s is observed
  std::unordered_map<Vec3i, std::uint32_t, map::IndexHash> where;

  BlockTable(const TsdfLayer& layer, float vs) : keys(layer.sorted_block_indices()) {
    const std::size_t n = keys.size();
    blocks.resize(n);
    states.resize(n);
    unobserved.assign(n, 0);
    surface.assign(n, 0);
    where.reserve(n);
    for (std::size_t k = 0; k < n; ++k) {
      blocks[k] = layer.find_block(keys[k]);
      where.emplace(keys[k], static_cast<std::uint32_t>(k));
    }
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 64),
                      [&](const tbb::blocked_range<std::size_t>& r) {
                        for (std::size_t k = r.begin(); k < r.end(); ++k) {
                          const BlockT& blk = *blocks[k];
                          int unobs = 0;
                          bool surf = false;
                          for (int i = 0; i < map::kBlockVoxels; ++i) {
                            const TsdfVoxel& v = blk.at(i);
                            std::uint8_t st = kUnobserved;
                            if (v.observed()) {
                              st = v.distance_m > vs ? kFree : kOccupied;
                              surf = surf || std::abs(v.distance_m) < vs;
                            }
                            unobs += st == kUnobserved;
                            states[k][i] = st;
                          }
                          unobserved[k] = static_cast<std::uint16_t>(unobs);
                          surface[k] = surf;
                        }
                      });
  }
  std::int32_t find(const Vec3i& b) const {
    const auto it = where.find(b);
    return it == where.end() ? -1 : static_cast<std::int32_t>(it->second);
  }
};

/// The 3×3×3 blocks around one block, so voxel lookups next to a block need no hashing.
struct Neighbourhood {
  std::array<const BlockT*, 27> blocks{};
  std::array<const BlockStates*, 27> states{};
  Vec3i centre;
  Neighbourhood(const BlockTable& table, const Vec3i& b) : centre(b) {
    for (int dz = -1; dz <= 1; ++dz)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const int slot = (dx + 1) + 3 * ((dy + 1) + 3 * (dz + 1));
          const std::int32_t k = table.find(b + Vec3i(dx, dy, dz));
          blocks[slot] = k >= 0 ? table.blocks[k] : nullptr;
          states[slot] = k >= 0 ? &table.states[k] : nullptr;
        }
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
  const BlockTable* table;
  const map::TsdfMap& tsdf;
  const map::Esdf& esdf;
  const AnalysisParams& p;
  double vs;
  double cos_t;
  double gap_m;
  int pad;       ///< padding of the state window: the unobserved-normal radius
  int esdf_pad;  ///< padding of the ESDF window: the normal radius + 1 (0: use the ESDF)
  /// UnobservedNormal::MeanDirection: the stencil's offsets in the state window and their unit
  /// directions (FreeMoment needs none: it sums rows of the window).
  std::vector<std::pair<int, Vec3f>> stencil;
};

bool in_region(const Context& c, const Vec3i& g) {
  if (c.p.region.empty()) return true;
  return c.p.region.contains(c.tsdf.layer().voxel_center(g));
}

/// Copies the voxels of a block and its 26 neighbours into a dense window padded by `pad`
/// (≤ kBlockSide) voxels on every side: out[(x + pad) + side·((y + pad) + side·(z + pad))] for
/// local coordinates −pad..kBlockSide − 1 + pad. `value(block or nullptr, linear)` gives a cell.
template <typename BlockPtr, typename T, typename F>
void fill_window(const std::array<BlockPtr, 27>& blocks, int pad, std::vector<T>& out, F&& value) {
  const int side = kBlockSide + 2 * pad;
  out.resize(static_cast<std::size_t>(side) * side * side);
  T* const o = out.data();
  const auto lo = [&](int b) { return b < 0 ? kBlockSide - pad : 0; };
  const auto hi = [&](int b) { return b > 0 ? pad : kBlockSide; };
  for (int bz = -1; bz <= 1; ++bz)
    for (int by = -1; by <= 1; ++by)
      for (int bx = -1; bx <= 1; ++bx) {
        const auto blk = blocks[(bx + 1) + 3 * ((by + 1) + 3 * (bz + 1))];
        for (int z = lo(bz); z < hi(bz); ++z)
          for (int y = lo(by); y < hi(by); ++y) {
            const int row = (kBlockSide * by + y + pad) * side +
                            (kBlockSide * bz + z + pad) * side * side + kBlockSide * bx + pad;
            for (int x = lo(bx); x < hi(bx); ++x)
              o[row + x] = value(blk, map::local_linear(x, y, z));
          }
      }
}

/// Per-thread scratch of analyse_block.
struct Scratch {
  std::vector<std::uint8_t> state;
  std::vector<float> esdf;                 ///< NaN: unknown
  std::vector<Vec3d> normals;              ///< ESDF gradient directions (NaN x: none)
  std::vector<std::uint8_t> has_gradient;  ///< 0 none, 1 in `normals`, 2 not computed yet
  std::vector<std::uint8_t> dx, dy;        ///< dilation passes
  std::vector<std::uint8_t> near_free;     ///< per block voxel: a 26-neighbour (or itself) is free
  /// Per x-row of the state window: prefix sums of the free voxels and of their x (window
  /// coordinates), stride side + 1 (FreeMoment normals).
  std::vector<std::int32_t> row_count, row_x;
};

/// Prefix sums along x of the free voxels of the state window, for free_moment().
void free_row_sums(Scratch& s, int side) {
  const std::size_t rows = static_cast<std::size_t>(side) * side, stride = side + 1;
  s.row_count.resize(rows * stride);
  s.row_x.resize(rows * stride);
  for (std::size_t r = 0; r < rows; ++r) {
    const std::uint8_t* st = &s.state[r * side];
    std::int32_t* cnt = &s.row_count[r * stride];
    std::int32_t* sx = &s.row_x[r * stride];
    cnt[0] = sx[0] = 0;
    for (int x = 0; x < side; ++x) {
      const std::int32_t f = st[x] == kFree;
      cnt[x + 1] = cnt[x] + f;
      sx[x + 1] = sx[x] + f * x;
    }
  }
}

/// Σ (q − p) over the free voxels q of the (2r+1)³ window around window cell p = (x, y, z): the
/// first moment of the free space around p, (2r+1)² row look-ups.
Vec3f free_moment(const Scratch& s, int side, int r, int x, int y, int z) {
  const int stride = side + 1;
  std::int32_t mx = 0, my = 0, mz = 0;
  for (int dz = -r; dz <= r; ++dz)
    for (int dy = -r; dy <= r; ++dy) {
      const int row = ((y + dy) + side * (z + dz)) * stride;
      const std::int32_t n = s.row_count[row + x + r + 1] - s.row_count[row + x - r];
      mx += s.row_x[row + x + r + 1] - s.row_x[row + x - r] - x * n;
      my += dy * n;
      mz += dz * n;
    }
  return Vec3f(static_cast<float>(mx), static_cast<float>(my), static_cast<float>(mz));
}

/// s.near_free[linear] = some voxel of the 3³ around it is free, from the state window.
void dilate_free(Scratch& s, int pad, int side) {
  constexpr int n = kBlockSide, m = kBlockSide + 2;  // centre, centre ± 1
  const auto free_at = [&](int x, int y, int z) {
    return s.state[(x + pad) + side * ((y + pad) + side * (z + pad))] == kFree;
  };
  s.dx.assign(static_cast<std::size_t>(n) * m * m, 0);
  for (int z = -1; z <= n; ++z)
    for (int y = -1; y <= n; ++y)
      for (int x = 0; x < n; ++x)
        s.dx[x + n * ((y + 1) + m * (z + 1))] =
            free_at(x - 1, y, z) | free_at(x, y, z) | free_at(x + 1, y, z);
  s.dy.assign(static_cast<std::size_t>(n) * n * m, 0);
  for (int z = 0; z < m; ++z)
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x)
        s.dy[x + n * (y + n * z)] = s.dx[x + n * (y + m * z)] | s.dx[x + n * ((y + 1) + m * z)] |
                                    s.dx[x + n * ((y + 2) + m * z)];
  s.near_free.assign(map::kBlockVoxels, 0);
  for (int z = 0; z < n; ++z)
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x)
        s.near_free[map::local_linear(x, y, z)] = s.dy[x + n * (y + n * z)] |
                                                  s.dy[x + n * (y + n * (z + 1))] |
                                                  s.dy[x + n * (y + n * (z + 2))];
}

/// Unit ESDF gradient at window cell i (Esdf::gradient_at on the window): central differences,
/// one-sided next to unknown voxels.
bool window_gradient(const std::vector<float>& e, int i, int side, Vec3d& out) {
  const float centre = e[i];
  if (std::isnan(centre)) return false;
  const int step[3] = {1, side, side * side};
  Vec3d grad;
  for (int axis = 0; axis < 3; ++axis) {
    const float plus = e[i + step[axis]], minus = e[i - step[axis]];
    const bool hp = !std::isnan(plus), hm = !std::isnan(minus);
    if (hp && hm)
      grad[axis] = (static_cast<double>(plus) - static_cast<double>(minus)) / 2.0;
    else if (hp)
      grad[axis] = static_cast<double>(plus) - static_cast<double>(centre);
    else if (hm)
      grad[axis] = static_cast<double>(centre) - static_cast<double>(minus);
    else
      return false;
  }
  const double norm = grad.norm();
  if (!(norm > 1e-9)) return false;
  out = grad / norm;
  return true;
}

void classify_surface(const Context& c, const TsdfVoxel& v, const Vec3i& g,
                      const std::optional<Vec3d>& n, BlockResult& out) {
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

/// Orphaned unobserved neighbours of a free voxel on the block's border (in missing blocks).
void add_border_orphans(const Context& c, const Neighbourhood& nb, const Vec3i& l, const Vec3i& g,
                        const float* esdf_window, int esdf_side, int esdf_pad, BlockResult& out) {
  float e = -1.f;
  for (int dz = -1; dz <= 1; ++dz)
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx) {
        if (!dx && !dy && !dz) continue;
        const int x = l.x() + dx, y = l.y() + dy, z = l.z() + dz;
        const bool outside =
            x < 0 || y < 0 || z < 0 || x >= kBlockSide || y >= kBlockSide || z >= kBlockSide;
        if (!outside || nb.at(x, y, z)) continue;
        if (e < 0.f) {
          if (esdf_window) {
            const float w =
                esdf_window[(l.x() + esdf_pad) +
                            esdf_side * ((l.y() + esdf_pad) + esdf_side * (l.z() + esdf_pad))];
            e = std::isnan(w) ? std::numeric_limits<float>::infinity() : w;
          } else {
            const auto d = c.esdf.voxel_distance(g);
            e = d ? static_cast<float>(*d) : std::numeric_limits<float>::infinity();
          }
        }
        out.orphans.push_back({g + Vec3i(dx, dy, dz), Vec3f(-dx, -dy, -dz).normalized(), e});
      }
}

Scratch& thread_scratch() {
  thread_local Scratch s;
  return s;
}

void analyse_block(const Context& c, std::size_t k, BlockResult& out) {
  const BlockTable& table = *c.table;
  const Vec3i& b = table.keys[k];
  const Neighbourhood nb(table, b);
  const BlockT& blk = *nb.blocks[13];
  const Vec3i base = b * kBlockSide;
  const float vs = static_cast<float>(c.vs);
  const bool surface = table.surface[k];
  const int unobserved_count = table.unobserved[k];
  const bool unobserved = unobserved_count > 0;
  bool all_neighbours = true;
  for (const BlockT* p : nb.blocks) all_neighbours = all_neighbours && p;

  // Fast path: free space and inside, all neighbours present: nothing to classify.
  if (!surface && !unobserved && all_neighbours) {
    for (int i = 0; i < map::kBlockVoxels; ++i) out.free += blk.at(i).distance_m > vs;
    return;
  }

  Scratch& s = thread_scratch();
  const int pad = c.pad, side = kBlockSide + 2 * pad;
  if (unobserved)
    fill_window(nb.states, pad, s.state, [](const BlockStates* p, int lin) {
      return p ? (*p)[lin] : std::uint8_t{kMissing};
    });
  // The ESDF around the block: for the surface normals and the unobserved voxels' gap test.
  const int epad = c.esdf_pad, eside = kBlockSide + 2 * epad;
  const bool esdf_window = epad > 0;
  if (esdf_window) {
    std::array<const map::EsdfLayer::BlockT*, 27> eb{};
    for (int dz = -1; dz <= 1; ++dz)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx)
          eb[(dx + 1) + 3 * ((dy + 1) + 3 * (dz + 1))] =
              c.esdf.layer().find_block(b + Vec3i(dx, dy, dz));
    fill_window(eb, epad, s.esdf, [](const map::EsdfLayer::BlockT* p, int lin) {
      return p ? p->at(lin).distance_m : std::numeric_limits<float>::quiet_NaN();
    });
  }
  const int r_e = std::max(0, c.p.esdf_normal_radius);
  if (surface && esdf_window) {
    // Gradient directions over the block and r_e around it, computed when first needed (only
    // around the surface voxels, a thin shell of the block).
    const int gside = kBlockSide + 2 * r_e;
    s.normals.resize(static_cast<std::size_t>(gside) * gside * gside);
    s.has_gradient.assign(s.normals.size(), 2);
  }
  const auto esdf_of = [&](const Vec3i& l) {
    float e;
    if (esdf_window) {
      e = s.esdf[(l.x() + epad) + eside * ((l.y() + epad) + eside * (l.z() + epad))];
    } else {
      const auto d = c.esdf.voxel_distance(base + l);
      e = d ? static_cast<float>(*d) : std::numeric_limits<float>::quiet_NaN();
    }
    return std::isnan(e) ? std::numeric_limits<float>::infinity() : e;
  };

  // Blocks with many unobserved voxels: which voxels have a free 26-neighbour, by a separable
  // dilation of the free voxels (cheaper than 26 probes per voxel).
  std::span<const std::uint8_t> near_free;
  bool row_sums = false;  // free_row_sums() done for this block
  if (unobserved_count > 128) {
    dilate_free(s, pad, side);
    near_free = s.near_free;
  }
  for (int i = 0; i < map::kBlockVoxels; ++i) {
    const TsdfVoxel& v = blk.at(i);
    const Vec3i l = map::local_coords(i);
    const Vec3i g = base + l;
    if (v.observed()) {
      if (std::abs(v.distance_m) < vs) {
        if (!in_region(c, g)) continue;
        std::optional<Vec3d> n;
        if (esdf_window) {
          // Esdf::normal(g, r_e) from the precomputed gradients.
          const int gside = kBlockSide + 2 * r_e;
          Vec3d sum = Vec3d::Zero();
          for (int dz = -r_e; dz <= r_e; ++dz)
            for (int dy = -r_e; dy <= r_e; ++dy)
              for (int dx = -r_e; dx <= r_e; ++dx) {
                const int gi =
                    (l.x() + dx + r_e) + gside * ((l.y() + dy + r_e) + gside * (l.z() + dz + r_e));
                if (s.has_gradient[gi] == 2) {
                  const int gx = l.x() + dx + r_e, gy = l.y() + dy + r_e, gz = l.z() + dz + r_e;
                  const int ei = (gx + 1) + eside * ((gy + 1) + eside * (gz + 1));
                  s.has_gradient[gi] = window_gradient(s.esdf, ei, eside, s.normals[gi]);
                }
                if (s.has_gradient[gi]) sum += s.normals[gi];
              }
          const double norm = sum.norm();
          if (norm > 1e-9) n = Vec3d(sum / norm);
        } else {
          n = c.esdf.normal(g, r_e);
        }
        classify_surface(c, v, g, n, out);
        continue;
      }
      if (v.distance_m <= vs) continue;
      ++out.free;
      // Border voxels look into missing blocks for orphaned unobserved neighbours.
      if (all_neighbours) continue;
      const bool border = (l.array() == 0).any() || (l.array() == kBlockSide - 1).any();
      if (border)
        add_border_orphans(c, nb, l, g, esdf_window ? s.esdf.data() : nullptr, eside, epad, out);
      continue;
    }
    // Unobserved (w = w_0): accessible when a 26-neighbour is free (4.4).
    // The ESDF of the first free neighbour (within √3 voxels of the others') tells whether a
    // surface is near.
    if (!near_free.empty() && !near_free[i]) continue;
    const int wi = (l.x() + pad) + side * ((l.y() + pad) + side * (l.z() + pad));
    Vec3i first(0, 0, 0);
    bool found = false;
    for (int dz = -1; dz <= 1 && !found; ++dz)
      for (int dy = -1; dy <= 1 && !found; ++dy)
        for (int dx = -1; dx <= 1 && !found; ++dx) {
          if (s.state[wi + dx + side * (dy + side * dz)] == kFree && (dx || dy || dz)) {
            first = Vec3i(dx, dy, dz);
            found = true;
          }
        }
    if (!found || esdf_of(l + first) > c.gap_m || !in_region(c, g)) continue;
    // Its normal: towards the free voxels around it, over a (2r+1)³ window (the thesis: the mean
    // direction over N_26), which is far less noisy on a ragged carving boundary.
    Vec3f dir = Vec3f::Zero();
    if (c.p.unobserved_normal == UnobservedNormal::FreeMoment) {
      if (!row_sums) {
        free_row_sums(s, side);
        row_sums = true;
      }
      dir = free_moment(s, side, pad, l.x() + pad, l.y() + pad, l.z() + pad);
    } else {
      for (const auto& [offset, unit] : c.stencil)
        dir += unit * static_cast<float>(s.state[wi + offset] == kFree);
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

/// Where each block's entries are (they come in ascending local index, analyse_block's order):
/// an occupancy byte per x-row and the number of entries before the row, so a voxel's entry is
/// found with a table popcount instead of a hash or a 512-slot array per block.
struct EntryRanks {
  std::vector<std::array<std::uint8_t, 64>> bits;
  std::vector<std::array<std::uint16_t, 64>> before;
  std::vector<std::size_t> offset;  ///< first entry of block k in the flat arrays
  std::vector<std::array<std::int32_t, 27>> neighbours;  ///< the 3³ blocks around block k

  static constexpr std::array<std::uint8_t, 256> kBits = [] {
    std::array<std::uint8_t, 256> t{};
    for (int b = 0; b < 256; ++b) t[b] = static_cast<std::uint8_t>((b & 1) + t[b >> 1]);
    return t;
  }();

  EntryRanks(const BlockTable& table, const std::vector<BlockResult>& results) {
    const std::size_t n = results.size();
    bits.resize(n);
    before.resize(n);
    neighbours.resize(n);
    offset.resize(n + 1, 0);
    for (std::size_t k = 0; k < n; ++k) offset[k + 1] = offset[k] + results[k].entries.size();
    tbb::parallel_for(
        tbb::blocked_range<std::size_t>(0, n, 64), [&](const tbb::blocked_range<std::size_t>& r) {
          for (std::size_t k = r.begin(); k < r.end(); ++k) {
            bits[k].fill(0);
            for (const Entry& e : results[k].entries) {
              const int lin = map::local_linear(e.g);
              bits[k][lin >> 3] = static_cast<std::uint8_t>(bits[k][lin >> 3] | (1u << (lin & 7)));
            }
            std::uint16_t sum = 0;
            for (int row = 0; row < 64; ++row) {
              before[k][row] = sum;
              sum = static_cast<std::uint16_t>(sum + kBits[bits[k][row]]);
            }
            for (int dz = -1; dz <= 1; ++dz)
              for (int dy = -1; dy <= 1; ++dy)
                for (int dx = -1; dx <= 1; ++dx)
                  neighbours[k][(dx + 1) + 3 * ((dy + 1) + 3 * (dz + 1))] =
                      table.find(table.keys[k] + Vec3i(dx, dy, dz));
          }
        });
  }
  /// Flat index of the entry of block k at local index lin, or −1.
  std::int64_t find(std::int32_t k, int lin) const {
    const std::uint8_t row = bits[k][lin >> 3];
    const unsigned bit = 1u << (lin & 7);
    if (!(row & bit)) return -1;
    return static_cast<std::int64_t>(offset[k] + before[k][lin >> 3] + kBits[row & (bit - 1)]);
  }
};

/// Normal smoothing over the blocks' entries: each target's normal becomes the mean of its own
/// and its 26-neighbours' target normals that lie within 60° of it (Jacobi passes, so the
/// result does not depend on the order). TBB over blocks; writes the normals back.
void smooth_normals(const BlockTable& table, std::vector<BlockResult>& results, int passes) {
  const EntryRanks ranks(table, results);
  const std::size_t total = ranks.offset.back();
  std::vector<Vec3f> cur(total), next(total);
  std::vector<std::uint8_t> target(total);
  for (std::size_t k = 0; k < results.size(); ++k)
    for (std::size_t i = 0; i < results[k].entries.size(); ++i) {
      cur[ranks.offset[k] + i] = results[k].entries[i].n;
      target[ranks.offset[k] + i] = results[k].entries[i].kind != VoxelKind::WellObserved;
    }
  for (int pass = 0; pass < passes; ++pass) {
    tbb::parallel_for(
        tbb::blocked_range<std::size_t>(0, results.size(), 32),
        [&](const tbb::blocked_range<std::size_t>& r) {
          for (std::size_t k = r.begin(); k < r.end(); ++k) {
            const auto& nb = ranks.neighbours[k];
            const std::size_t first = ranks.offset[k];
            for (std::size_t i = 0; i < results[k].entries.size(); ++i) {
              const std::size_t self = first + i;
              next[self] = cur[self];
              if (!target[self]) continue;
              const Vec3i l = map::local_coords(map::local_linear(results[k].entries[i].g));
              const Vec3f& ni = cur[self];
              Vec3f sum = ni;
              for (int dz = -1; dz <= 1; ++dz)
                for (int dy = -1; dy <= 1; ++dy)
                  for (int dx = -1; dx <= 1; ++dx) {
                    if (!dx && !dy && !dz) continue;
                    const int x = l.x() + dx, y = l.y() + dy, z = l.z() + dz;
                    const int bx = x < 0 ? 0 : (x >= kBlockSide ? 2 : 1);
                    const int by = y < 0 ? 0 : (y >= kBlockSide ? 2 : 1);
                    const int bz = z < 0 ? 0 : (z >= kBlockSide ? 2 : 1);
                    const std::int32_t blk = nb[bx + 3 * (by + 3 * bz)];
                    if (blk < 0) continue;
                    constexpr int m = kBlockSide - 1;
                    const std::int64_t j = ranks.find(blk, map::local_linear(x & m, y & m, z & m));
                    if (j < 0 || !target[j]) continue;
                    const Vec3f& nj = cur[j];
                    if (nj.dot(ni) > 0.5f) sum += nj;
                  }
              next[self] = sum.normalized();
            }
          }
        });
    std::swap(cur, next);
  }
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, results.size(), 64),
                    [&](const tbb::blocked_range<std::size_t>& r) {
                      for (std::size_t k = r.begin(); k < r.end(); ++k)
                        for (std::size_t i = 0; i < results[k].entries.size(); ++i)
                          results[k].entries[i].n = cur[ranks.offset[k] + i];
                    });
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
  const BlockTable table(tsdf.layer(), static_cast<float>(vs));
  Context c{&table,
            tsdf,
            esdf,
            params,
            vs,
            std::cos(deg2rad(params.theta_t_deg)),
            params.unobserved_surface_gap_voxels * vs,
            std::clamp(params.unobserved_normal_radius, 1, kBlockSide),
            std::max(0, params.esdf_normal_radius) < kBlockSide
                ? std::max(0, params.esdf_normal_radius) + 1
                : 0,
            {}};
  if (params.unobserved_normal == UnobservedNormal::MeanDirection) {
    const int r = c.pad, side = kBlockSide + 2 * r;
    for (int dz = -r; dz <= r; ++dz)
      for (int dy = -r; dy <= r; ++dy)
        for (int dx = -r; dx <= r; ++dx)
          if (dx || dy || dz)
            c.stencil.emplace_back(dx + side * (dy + side * dz), Vec3f(dx, dy, dz).normalized());
  }
  std::vector<BlockResult> results(table.keys.size());
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, table.keys.size(), 16),
                    [&](const tbb::blocked_range<std::size_t>& r) {
                      for (std::size_t i = r.begin(); i < r.end(); ++i)
                        analyse_block(c, i, results[i]);
                    });
  // Normals smoothed over neighbours (orphans, in blocks the map never allocated, keep theirs).
  if (params.smoothing_passes > 0) smooth_normals(table, results, params.smoothing_passes);
  Analysis a;
  a.voxel_size_m = vs;
  std::size_t n_entries = 0, n_orphans = 0;
  for (const auto& r : results) {
    n_entries += r.entries.size();
    n_orphans += r.orphans.size();
  }
  std::vector<Entry> entries;
  std::vector<Orphan> orphans;
  entries.reserve(n_entries + n_orphans / 4 + 16);
  orphans.reserve(n_orphans);
  for (auto& r : results) {
    entries.insert(entries.end(), r.entries.begin(), r.entries.end());
    orphans.insert(orphans.end(), r.orphans.begin(), r.orphans.end());
    a.free += r.free;
    a.no_normal += r.no_normal;
  }
  results.clear();
  add_orphans(c, orphans, entries);
  tbb::parallel_sort(entries.begin(), entries.end(),
                     [](const Entry& x, const Entry& y) { return index_less(x.g, y.g); });
  const std::size_t n = entries.size();
  a.voxels.resize(n);
  a.positions.resize(n);
  a.normals.resize(n);
  a.kinds.resize(n);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 4096),
                    [&](const tbb::blocked_range<std::size_t>& r) {
                      for (std::size_t i = r.begin(); i < r.end(); ++i) {
                        const Entry& e = entries[i];
                        a.voxels[i] = e.g;
                        a.positions[i] = tsdf.layer().voxel_center(e.g);
                        a.normals[i] = e.n;
                        a.kinds[i] = e.kind;
                      }
                    });
  for (const Entry& e : entries) {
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
