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
#include <bit>
#include <chrono>
#include <cmath>
#include <numeric>
#include <optional>
#include <span>

namespace sweepmap::analysis {
namespace {

using map::kBlockSide;
using map::TsdfLayer;
using map::TsdfVoxel;
using BlockT = TsdfLayer::BlockT;

/// What a voxel is, for the windows: never observed, free (4.3), or observed and not free.
enum : std::uint8_t { kMissing = 0, kUnobserved = 1, kFree = 2, kOccupied = 3 };

using BlockStates = std::array<std::uint8_t, map::kBlockVoxels>;

/// Block index → position in a sorted key array, by open addressing (linear probing): the
/// neighbour tables below make a few hundred thousand look-ups, which a node-based hash map
/// pays for in cache misses.
class BlockIndex {
 public:
  explicit BlockIndex(const std::vector<Vec3i>& keys) {
    int bits = 4;
    while ((std::size_t{1} << bits) < 2 * keys.size()) ++bits;
    shift_ = 64 - bits;
    mask_ = (std::size_t{1} << bits) - 1;
    slots_.assign(mask_ + 1, Slot{Vec3i::Zero(), -1});
    for (std::size_t k = 0; k < keys.size(); ++k) {
      std::size_t h = home(keys[k]);
      while (slots_[h].value >= 0) h = (h + 1) & mask_;
      slots_[h] = {keys[k], static_cast<std::int32_t>(k)};
    }
  }
  std::int32_t find(const Vec3i& b) const {
    for (std::size_t h = home(b);; h = (h + 1) & mask_) {
      const Slot& s = slots_[h];
      if (s.value < 0) return -1;
      if (s.key == b) return s.value;
    }
  }

 private:
  struct Slot {
    Vec3i key;
    std::int32_t value;
  };
  /// The top bits of a multiplicative hash: neighbouring blocks land far apart.
  std::size_t home(const Vec3i& b) const {
    const std::uint64_t h =
        (static_cast<std::uint64_t>(static_cast<std::uint32_t>(b.x())) |
         static_cast<std::uint64_t>(static_cast<std::uint32_t>(b.y()) & 0x1FFFFF) << 21 |
         static_cast<std::uint64_t>(static_cast<std::uint32_t>(b.z()) & 0x1FFFFF) << 42) *
        0x9E3779B97F4A7C15ull;
    return static_cast<std::size_t>(h >> shift_);
  }
  std::vector<Slot> slots_;
  std::size_t mask_ = 0;
  int shift_ = 60;
};

/// Every allocated block of the TSDF with its voxels' states (one byte each), what it holds
/// and its 3³ neighbours, computed once in parallel: the windows around a block then copy bytes
/// instead of reading every neighbour's voxels again, and no later step hashes a block index.
struct BlockTable {
  std::vector<Vec3i> keys;  ///< sorted (z, y, x)
  std::vector<const BlockT*> blocks;
  std::vector<BlockStates> states;
  std::vector<std::uint16_t> unobserved;  ///< unobserved voxels per block
  std::vector<std::uint16_t> free;        ///< free voxels (4.3) per block
  std::vector<std::uint8_t> surface;      ///< per block: a voxel with |d| < v_s is observed
  /// The 3³ blocks around block k (slot (dx + 1) + 3·((dy + 1) + 3·(dz + 1))), −1: missing.
  std::vector<std::array<std::int32_t, 27>> neighbours;
  BlockIndex where;

  BlockTable(const TsdfLayer& layer, float vs) : where(sorted_keys(layer, keys, blocks)) {
    const std::size_t n = keys.size();
    states.resize(n);
    unobserved.assign(n, 0);
    free.assign(n, 0);
    surface.assign(n, 0);
    neighbours.resize(n);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 64),
                      [&](const tbb::blocked_range<std::size_t>& r) {
                        for (std::size_t k = r.begin(); k < r.end(); ++k) {
                          const BlockT& blk = *blocks[k];
                          int unobs = 0, nfree = 0;
                          bool surf = false;
                          for (int i = 0; i < map::kBlockVoxels; ++i) {
                            const TsdfVoxel& v = blk.at(i);
                            std::uint8_t st = kUnobserved;
                            if (v.observed()) {
                              st = v.distance_m > vs ? kFree : kOccupied;
                              surf = surf || std::abs(v.distance_m) < vs;
                            }
                            unobs += st == kUnobserved;
                            nfree += st == kFree;
                            states[k][i] = st;
                          }
                          unobserved[k] = static_cast<std::uint16_t>(unobs);
                          free[k] = static_cast<std::uint16_t>(nfree);
                          surface[k] = surf;
                          for (int dz = -1; dz <= 1; ++dz)
                            for (int dy = -1; dy <= 1; ++dy)
                              for (int dx = -1; dx <= 1; ++dx)
                                neighbours[k][(dx + 1) + 3 * ((dy + 1) + 3 * (dz + 1))] =
                                    where.find(keys[k] + Vec3i(dx, dy, dz));
                        }
                      });
  }
  std::int32_t find(const Vec3i& b) const { return where.find(b); }

 private:
  /// Fills `keys` (sorted) and `blocks` from the layer in one pass over its map.
  static const std::vector<Vec3i>& sorted_keys(const TsdfLayer& layer, std::vector<Vec3i>& keys,
                                               std::vector<const BlockT*>& blocks) {
    std::vector<std::pair<Vec3i, const BlockT*>> all;
    all.reserve(layer.num_blocks());
    for (const auto& [b, ptr] : layer.blocks()) all.emplace_back(b, ptr.get());
    tbb::parallel_sort(all.begin(), all.end(), [](const auto& a, const auto& c) {
      if (a.first.z() != c.first.z()) return a.first.z() < c.first.z();
      if (a.first.y() != c.first.y()) return a.first.y() < c.first.y();
      return a.first.x() < c.first.x();
    });
    keys.resize(all.size());
    blocks.resize(all.size());
    for (std::size_t k = 0; k < all.size(); ++k) {
      keys[k] = all[k].first;
      blocks[k] = all[k].second;
    }
    return keys;
  }
};

/// The 3×3×3 blocks around one block, so voxel lookups next to a block need no hashing.
struct Neighbourhood {
  std::array<const BlockT*, 27> blocks{};
  std::array<const BlockStates*, 27> states{};
  Vec3i centre;
  Neighbourhood(const BlockTable& table, std::size_t k) : centre(table.keys[k]) {
    for (int slot = 0; slot < 27; ++slot) {
      const std::int32_t j = table.neighbours[k][slot];
      blocks[slot] = j >= 0 ? table.blocks[j] : nullptr;
      states[slot] = j >= 0 ? &table.states[j] : nullptr;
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

bool index_less(const Vec3i& a, const Vec3i& c) {
  if (a.z() != c.z()) return a.z() < c.z();
  if (a.y() != c.y()) return a.y() < c.y();
  return a.x() < c.x();
}

struct BlockResult {
  std::vector<Entry> entries;
  /// Unobserved voxels in never-allocated blocks next to a free voxel of this block whose ESDF
  /// distance is within the surface gap (the orphans that can count; see add_orphans).
  std::vector<Vec3i> orphans;
  std::size_t no_normal = 0;
  std::size_t shadowed = 0;
};

struct Context {
  const BlockTable* table;
  /// The ESDF block at each TSDF block of the table (nullptr: none); empty when the ESDF has
  /// blocks the TSDF has not (then the ESDF's own hash is asked).
  std::vector<const map::EsdfLayer::BlockT*> esdf_blocks;
  const map::TsdfMap& tsdf;
  const map::Esdf& esdf;
  const AnalysisParams& p;
  double vs;
  double cos_t;
  double gap_m;
  int pad;       ///< padding of the state window: the unobserved-normal radius
  int esdf_pad;  ///< padding of the ESDF window: the normal radius + 1 (0: use the ESDF)
  /// UnobservedNormal::MeanDirection: the unit direction of every offset of the (2r+1)³
  /// stencil, r = pad, at (dx + r) + (2r + 1)·((dy + r) + (2r + 1)·(dz + r)) (FreeMoment needs
  /// none: it sums rows of the window).
  std::vector<Vec3f> stencil;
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
  /// Per x-row of the state window: bit x set when the cell is free (MeanDirection normals).
  std::vector<std::uint32_t> free_bits;
};

/// s.free_bits from the state window (side ≤ 24 cells a row).
void free_row_bits(Scratch& s, int side) {
  const std::size_t rows = static_cast<std::size_t>(side) * side;
  s.free_bits.resize(rows);
  for (std::size_t r = 0; r < rows; ++r) {
    const std::uint8_t* st = &s.state[r * side];
    std::uint32_t bits = 0;
    for (int x = 0; x < side; ++x) bits |= static_cast<std::uint32_t>(st[x] == kFree) << x;
    s.free_bits[r] = bits;
  }
}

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

/// Unobserved neighbours, in never-allocated blocks, of a free voxel on the block's border
/// ("orphans"), when the voxel's ESDF distance is within the surface gap. An orphan counts only
/// when one of its free neighbours is that near a surface (4.4 with the gap rule), so the far
/// ones (the edge of the carved frustum high in the air, most of them) are not listed here;
/// add_orphans() gathers the directions of all free neighbours of those that are.
void add_border_orphans(const Context& c, const Neighbourhood& nb, const Vec3i& l, const Vec3i& g,
                        const float* esdf_window, int esdf_side, int esdf_pad, BlockResult& out) {
  float e;
  if (esdf_window) {
    const float w = esdf_window[(l.x() + esdf_pad) +
                                esdf_side * ((l.y() + esdf_pad) + esdf_side * (l.z() + esdf_pad))];
    e = std::isnan(w) ? std::numeric_limits<float>::infinity() : w;
  } else {
    const auto d = c.esdf.voxel_distance(g);
    e = d ? static_cast<float>(*d) : std::numeric_limits<float>::infinity();
  }
  if (!(e <= c.gap_m)) return;
  for (int dz = -1; dz <= 1; ++dz)
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx) {
        if (!dx && !dy && !dz) continue;
        const int x = l.x() + dx, y = l.y() + dy, z = l.z() + dz;
        const bool outside =
            x < 0 || y < 0 || z < 0 || x >= kBlockSide || y >= kBlockSide || z >= kBlockSide;
        if (!outside || nb.at(x, y, z)) continue;
        out.orphans.push_back(g + Vec3i(dx, dy, dz));
      }
}

/// The state of voxel g from the table (kMissing when its block was never allocated).
std::uint8_t state_at(const BlockTable& t, const Vec3i& g) {
  const std::int32_t k = t.find(map::block_of_voxel(g));
  return k < 0 ? std::uint8_t{kMissing} : t.states[k][map::local_linear(g)];
}

/// Is unobserved voxel g in the shadow of a surface (AnalysisParams::shadow_depth_m): does its
/// column, up through unobserved voxels only, reach an observed surface or inside voxel within
/// shadow_depth_m?
bool shadowed(const Context& c, const Vec3i& g) {
  if (!(c.p.shadow_depth_m > 0.0)) return false;
  const int steps = std::max(1, static_cast<int>(std::floor(c.p.shadow_depth_m / c.vs)));
  for (int s = 1; s <= steps; ++s) {
    const std::uint8_t st = state_at(*c.table, g + Vec3i(0, 0, s));
    if (st == kOccupied) return true;
    if (st == kFree) return false;
  }
  return false;
}

Scratch& thread_scratch() {
  thread_local Scratch s;
  return s;
}

void analyse_block(const Context& c, std::size_t k, BlockResult& out) {
  const BlockTable& table = *c.table;
  const Vec3i& b = table.keys[k];
  const Neighbourhood nb(table, k);
  const BlockT& blk = *nb.blocks[13];
  const Vec3i base = b * kBlockSide;
  const float vs = static_cast<float>(c.vs);
  const bool surface = table.surface[k];
  const int unobserved_count = table.unobserved[k];
  const bool unobserved = unobserved_count > 0;
  bool all_neighbours = true;
  for (const BlockT* p : nb.blocks) all_neighbours = all_neighbours && p;

  // Fast path: free space and inside, all neighbours present: nothing to classify (the free
  // voxels were counted by the table).
  if (!surface && !unobserved && all_neighbours) return;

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
    if (!c.esdf_blocks.empty()) {
      for (int slot = 0; slot < 27; ++slot) {
        const std::int32_t j = table.neighbours[k][slot];
        eb[slot] = j >= 0 ? c.esdf_blocks[j] : nullptr;
      }
    } else {
      for (int dz = -1; dz <= 1; ++dz)
        for (int dy = -1; dy <= 1; ++dy)
          for (int dx = -1; dx <= 1; ++dx)
            eb[(dx + 1) + 3 * ((dy + 1) + 3 * (dz + 1))] =
                c.esdf.layer().find_block(b + Vec3i(dx, dy, dz));
    }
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
  bool row_bits = false;  // free_row_bits() done for this block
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
    if (!found || !in_region(c, g)) continue;
    // Near a surface the recon saw, or in the shadow of one.
    const bool by_shadow = esdf_of(l + first) > c.gap_m;
    if (by_shadow && !shadowed(c, g)) continue;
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
      // Σ over the free cells of the stencil, in its order (dz, dy, then dx ascending): the
      // same sum as over all cells with the others weighted 0, without visiting them.
      if (!row_bits) {
        free_row_bits(s, side);
        row_bits = true;
      }
      const int r = pad, w = 2 * r + 1;
      const std::uint32_t window = (1u << w) - 1u;
      const Vec3f* unit = c.stencil.data();
      for (int dz = -r; dz <= r; ++dz)
        for (int dy = -r; dy <= r; ++dy, unit += w) {
          // Row (y + dy, z + dz) of the window, cells x − r .. x + r (window x = l.x + pad + dx).
          std::uint32_t bits =
              (s.free_bits[(l.y() + pad + dy) + side * (l.z() + pad + dz)] >> l.x()) & window;
          if (!dy && !dz) bits &= ~(1u << r);  // not the voxel itself
          while (bits) {
            const int j = std::countr_zero(bits);
            bits &= bits - 1;
            dir += unit[j];
          }
        }
    }
    if (dir.squaredNorm() < 1e-12f) continue;
    out.entries.push_back({g, dir.normalized(), VoxelKind::Unobserved});
    out.shadowed += by_shadow;
  }
}

/// The orphans as unobserved entries. An orphan g (an unobserved voxel of a never-allocated
/// block with a free 26-neighbour) counts when the nearest ESDF distance of its free neighbours
/// is within the gap (the blocks listed only those) and it lies in the region; its normal is the
/// mean unit direction towards all its free neighbours, summed in a fixed offset order.
void add_orphans(const Context& c, std::vector<Vec3i>& orphans, std::vector<Entry>& out) {
  tbb::parallel_sort(orphans.begin(), orphans.end(), index_less);
  orphans.erase(std::unique(orphans.begin(), orphans.end()), orphans.end());
  const BlockTable& table = *c.table;
  std::vector<Entry> found(orphans.size());
  std::vector<std::uint8_t> keep(orphans.size(), 0);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, orphans.size(), 256),
                    [&](const tbb::blocked_range<std::size_t>& r) {
                      for (std::size_t i = r.begin(); i < r.end(); ++i) {
                        const Vec3i& g = orphans[i];
                        if (!in_region(c, g)) continue;
                        Vec3f dir = Vec3f::Zero();
                        for (int dz = -1; dz <= 1; ++dz)
                          for (int dy = -1; dy <= 1; ++dy)
                            for (int dx = -1; dx <= 1; ++dx) {
                              if (!dx && !dy && !dz) continue;
                              const Vec3i q = g + Vec3i(dx, dy, dz);
                              if (state_at(table, q) == kFree)
                                dir += Vec3f(dx, dy, dz).normalized();
                            }
                        if (dir.squaredNorm() > 1e-12f) {
                          found[i] = {g, dir.normalized(), VoxelKind::Unobserved};
                          keep[i] = 1;
                        }
                      }
                    });
  for (std::size_t i = 0; i < orphans.size(); ++i)
    if (keep[i]) out.push_back(found[i]);
}

/// Where each block's entries are (they come in ascending local index, analyse_block's order):
/// an occupancy byte per x-row and the number of entries before the row, so a voxel's entry is
/// found with a table popcount instead of a hash or a 512-slot array per block.
struct EntryRanks {
  std::vector<std::array<std::uint8_t, 64>> bits;
  std::vector<std::array<std::uint16_t, 64>> before;
  std::vector<std::size_t> offset;  ///< first entry of block k in the flat arrays

  static constexpr std::array<std::uint8_t, 256> kBits = [] {
    std::array<std::uint8_t, 256> t{};
    for (int b = 0; b < 256; ++b) t[b] = static_cast<std::uint8_t>((b & 1) + t[b >> 1]);
    return t;
  }();

  explicit EntryRanks(const std::vector<BlockResult>& results) {
    const std::size_t n = results.size();
    bits.resize(n);
    before.resize(n);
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
  const EntryRanks ranks(results);
  const std::size_t total = ranks.offset.back();
  std::vector<Vec3f> cur(total), next;
  std::vector<std::uint8_t> target(total);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, results.size(), 64),
                    [&](const tbb::blocked_range<std::size_t>& r) {
                      for (std::size_t k = r.begin(); k < r.end(); ++k)
                        for (std::size_t i = 0; i < results[k].entries.size(); ++i) {
                          cur[ranks.offset[k] + i] = results[k].entries[i].n;
                          target[ranks.offset[k] + i] =
                              results[k].entries[i].kind != VoxelKind::WellObserved;
                        }
                    });
  // Only the targets' normals change: both buffers hold the others from the start.
  next = cur;
  // Per block, the targets of the block and of the one-voxel shell around it, as a 10³ window
  // of flat indices (−1: none), so the 26 neighbours of a target are plain loads.
  constexpr int kWin = kBlockSide + 2;
  const auto wslot = [](int x, int y, int z) {
    return (x + 1) + kWin * ((y + 1) + kWin * (z + 1));
  };
  for (int pass = 0; pass < passes; ++pass) {
    tbb::parallel_for(
        tbb::blocked_range<std::size_t>(0, results.size(), 32),
        [&](const tbb::blocked_range<std::size_t>& r) {
          std::array<std::int32_t, kWin * kWin * kWin> win;
          for (std::size_t k = r.begin(); k < r.end(); ++k) {
            const auto& entries = results[k].entries;
            const std::size_t first = ranks.offset[k];
            bool any = false;
            for (std::size_t i = 0; i < entries.size() && !any; ++i) any = target[first + i];
            if (!any) continue;
            win.fill(-1);
            for (std::size_t i = 0; i < entries.size(); ++i) {
              if (!target[first + i]) continue;
              const Vec3i l = map::local_coords(map::local_linear(entries[i].g));
              win[wslot(l.x(), l.y(), l.z())] = static_cast<std::int32_t>(first + i);
            }
            // The neighbours' voxels facing this block: x (y, z) = 7 of the block before, 0 of
            // the block after, all of a block level with it.
            const auto& nb = table.neighbours[k];
            for (int bz = -1; bz <= 1; ++bz)
              for (int by = -1; by <= 1; ++by)
                for (int bx = -1; bx <= 1; ++bx) {
                  const std::int32_t j = nb[(bx + 1) + 3 * ((by + 1) + 3 * (bz + 1))];
                  if (j < 0 || (!bx && !by && !bz)) continue;
                  const int z0 = bz < 0 ? kBlockSide - 1 : 0, z1 = bz > 0 ? 1 : kBlockSide;
                  const int y0 = by < 0 ? kBlockSide - 1 : 0, y1 = by > 0 ? 1 : kBlockSide;
                  const unsigned xmask = bx < 0 ? 0x80u : (bx > 0 ? 0x01u : 0xFFu);
                  for (int z = z0; z < z1; ++z)
                    for (int y = y0; y < y1; ++y) {
                      unsigned bits = ranks.bits[j][y + kBlockSide * z] & xmask;
                      while (bits) {
                        const int x = std::countr_zero(bits);
                        bits &= bits - 1;
                        const std::int64_t e = ranks.find(j, map::local_linear(x, y, z));
                        if (target[e])
                          win[wslot(x + kBlockSide * bx, y + kBlockSide * by,
                                    z + kBlockSide * bz)] = static_cast<std::int32_t>(e);
                      }
                    }
                }
            for (std::size_t i = 0; i < entries.size(); ++i) {
              const std::size_t self = first + i;
              if (!target[self]) continue;
              const Vec3i l = map::local_coords(map::local_linear(entries[i].g));
              const std::int32_t* centre = &win[wslot(l.x(), l.y(), l.z())];
              const Vec3f& ni = cur[self];
              Vec3f sum = ni;
              for (int dz = -1; dz <= 1; ++dz)
                for (int dy = -1; dy <= 1; ++dy)
                  for (int dx = -1; dx <= 1; ++dx) {
                    if (!dx && !dy && !dz) continue;
                    const std::int32_t j = centre[dx + kWin * (dy + kWin * dz)];
                    if (j < 0) continue;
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

/// Drops the entries within `open_column_border_m` (Chebyshev, in columns) of the scene's edge.
/// A column is open when it holds no observed surface or inside voxel and its lowest observed
/// voxel is free within two voxels of the no-hit floor. Beyond the edge whole areas are open;
/// at the foot of a facade a strip a column or two wide can look the same (rays that pass low
/// and end a little further on), so only open columns that fill a 5 × 5 (and ≥ 1.5 m) square
/// count: the open set's morphological opening. Of the entries near it, those at the floor in a
/// column seen free there go. Returns the number dropped.
std::size_t drop_beyond_edge(const Context& c, std::vector<Entry>& entries) {
  const AnalysisParams& p = c.p;
  if (!std::isfinite(p.open_floor_z_m) || !(p.open_column_border_m > 0.0) || entries.empty())
    return 0;
  const TsdfLayer& layer = c.tsdf.layer();
  const float vs = static_cast<float>(c.vs);
  const int r = static_cast<int>(std::ceil(p.open_column_border_m / c.vs - 1e-9));
  const int q = std::max(2, static_cast<int>(std::ceil(0.75 / c.vs - 1e-9)));  // core half side
  const int pad = r + 2 * q;
  Vec3i lo = entries.front().g, hi = lo;
  for (const Entry& e : entries) {
    lo = lo.cwiseMin(e.g);
    hi = hi.cwiseMax(e.g);
  }
  int ztop = hi.z();
  for (const Vec3i& k : c.table->keys) ztop = std::max(ztop, k.z() * kBlockSide + kBlockSide - 1);
  const int zfloor = layer.voxel_index(Vec3d(0.0, 0.0, p.open_floor_z_m)).z();
  const int x0 = lo.x() - pad, y0 = lo.y() - pad;
  const int nx = hi.x() - lo.x() + 2 * pad + 1, ny = hi.y() - lo.y() + 2 * pad + 1;
  const std::size_t w = static_cast<std::size_t>(nx) + 1;
  // Summed-area tables over the column grid (x − x0, y − y0), a row and a column of zeros first.
  std::vector<std::uint32_t> open(w * (ny + 1), 0), core(w * (ny + 1), 0);
  std::vector<std::uint8_t> floor_free(static_cast<std::size_t>(nx) * ny, 0);
  tbb::parallel_for(tbb::blocked_range<int>(0, ny, 8), [&](const tbb::blocked_range<int>& rows) {
    for (int j = rows.begin(); j < rows.end(); ++j)
      for (int i = 0; i < nx; ++i) {
        const int x = x0 + i, y = y0 + j;
        int z = zfloor - 1;
        const TsdfVoxel* v = nullptr;
        for (; z <= zfloor + 2; ++z) {
          v = layer.find_voxel(Vec3i(x, y, z));
          if (v && v->observed()) break;
        }
        if (z > zfloor + 2 || v->distance_m < vs) continue;  // nothing seen, or matter
        floor_free[static_cast<std::size_t>(j) * nx + i] = 1;
        bool matter = false;
        for (++z; z <= ztop && !matter; ++z) {
          const TsdfVoxel* u = layer.find_voxel(Vec3i(x, y, z));
          matter = u && u->observed() && u->distance_m < vs;
        }
        if (!matter) open[(j + 1) * w + i + 1] = 1;
      }
  });
  const auto integrate = [&](std::vector<std::uint32_t>& t) {
    for (int j = 1; j <= ny; ++j)
      for (std::size_t i = 1; i < w; ++i)
        t[j * w + i] += t[(j - 1) * w + i] + t[j * w + i - 1] - t[(j - 1) * w + i - 1];
  };
  // Window sum of columns [i − h, i + h] × [j − h, j + h] (grid coordinates, window inside).
  const auto window = [&](const std::vector<std::uint32_t>& t, int i, int j, int h) {
    const std::size_t i0 = i - h, j0 = j - h, i1 = i + h + 1, j1 = j + h + 1;
    return t[j1 * w + i1] + t[j0 * w + i0] - t[j0 * w + i1] - t[j1 * w + i0];
  };
  integrate(open);
  const std::uint32_t full = static_cast<std::uint32_t>((2 * q + 1) * (2 * q + 1));
  for (int j = q; j < ny - q; ++j)
    for (int i = q; i < nx - q; ++i)
      core[(j + 1) * w + i + 1] = window(open, i, j, q) == full ? 1 : 0;
  integrate(core);
  // Within r of the opening (the union of the cores' squares) is within r + q of a core. What
  // goes there is the carving's own floor: voxels within 1.5 voxels of it, in columns seen free
  // at the floor. Below the floor no ray carved, so along the open area's border the map shows
  // a band of "accessible unobserved" voxels that no surface explains. Higher voxels stay (the
  // underside of a shell whose rim stands above the floor, a wall facing the open side), as do
  // the floor voxels of columns whose ground was seen.
  const int zmax = layer.voxel_index(Vec3d(0.0, 0.0, p.open_floor_z_m + 1.5 * c.vs)).z();
  const std::size_t before = entries.size();
  std::erase_if(entries, [&](const Entry& e) {
    const int i = e.g.x() - x0, j = e.g.y() - y0;
    return e.g.z() <= zmax && floor_free[static_cast<std::size_t>(j) * nx + i] &&
           window(core, i, j, r + q) > 0;
  });
  return before - entries.size();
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
            {},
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
    const int r = c.pad;
    for (int dz = -r; dz <= r; ++dz)
      for (int dy = -r; dy <= r; ++dy)
        for (int dx = -r; dx <= r; ++dx)
          c.stencil.push_back(dx || dy || dz ? Vec3f(dx, dy, dz).normalized() : Vec3f::Zero());
  }
  // The ESDF's blocks at the TSDF's (an ESDF built from this TSDF has no others: checked by
  // count, else every window asks the ESDF's hash).
  {
    std::vector<const map::EsdfLayer::BlockT*> eb(table.keys.size());
    std::size_t found = 0;
    for (std::size_t k = 0; k < table.keys.size(); ++k) {
      eb[k] = esdf.layer().find_block(table.keys[k]);
      found += eb[k] != nullptr;
    }
    if (found == esdf.layer().num_blocks()) c.esdf_blocks = std::move(eb);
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
  for (const std::uint16_t f : table.free) a.free += f;
  std::vector<std::size_t> first(results.size() + 1, 0);
  std::vector<Vec3i> orphans;
  for (std::size_t k = 0; k < results.size(); ++k) {
    first[k + 1] = first[k] + results[k].entries.size();
    orphans.insert(orphans.end(), results[k].orphans.begin(), results[k].orphans.end());
    a.no_normal += results[k].no_normal;
    a.shadowed += results[k].shadowed;
  }
  std::vector<Entry> entries;
  entries.reserve(first.back() + orphans.size());  // the orphans' entries come after
  entries.resize(first.back());
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, results.size(), 64),
                    [&](const tbb::blocked_range<std::size_t>& r) {
                      for (std::size_t k = r.begin(); k < r.end(); ++k)
                        std::copy(results[k].entries.begin(), results[k].entries.end(),
                                  entries.begin() + static_cast<std::ptrdiff_t>(first[k]));
                    });
  results.clear();
  add_orphans(c, orphans, entries);
  a.beyond_edge = drop_beyond_edge(c, entries);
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
