// Perception-aware DBSCAN (thesis §4.3): density rule 4.6, normal rule 4.7–4.8 with a running
// mean normal and running μ_d, σ_d, then the merge step for small clusters.
#include <sweepmap/cluster/dbscan.hpp>
#include <sweepmap/core/error.hpp>

#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/point_types.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <bit>
#include <chrono>
#include <cmath>
#include <map>
#include <memory>
#include <numeric>
#include <queue>
#include <unordered_map>

namespace sweepmap::cluster {
namespace {

/// Radius queries over a fixed point set.
class RadiusIndex {
 public:
  virtual ~RadiusIndex() = default;
  /// Indices of the points within the radius of point i (i itself excluded), into `out`.
  virtual void query(std::uint32_t i, std::vector<std::uint32_t>& out) const = 0;
  /// How many points lie within the radius of point i (i excluded).
  virtual std::size_t count(std::uint32_t i, std::vector<std::uint32_t>& scratch) const {
    query(i, scratch);
    return scratch.size();
  }
  /// For the expansion: like query(), but may leave out points passed to mark_labelled() (they
  /// are skipped by the caller anyway). Not thread-safe together with mark_labelled().
  virtual void query_unlabelled(std::uint32_t i, std::vector<std::uint32_t>& out) const {
    query(i, out);
  }
  virtual void mark_labelled(std::uint32_t) {}
  /// For the expansion: query_unlabelled() may leave out a hidden point until it is shown again
  /// (both false when the index cannot hide points).
  virtual bool hide_supported() const { return false; }
  virtual void hide(std::uint32_t) {}
  virtual void show(std::uint32_t) {}
  /// Neighbour counts of all points at once (in parallel); false when not provided.
  virtual bool count_all(std::vector<std::uint32_t>&) const { return false; }
};

/// The voxel hash itself as the index, when every point is a voxel centre (the targets of an
/// analysis are): blocks of 8³ voxels hold one occupancy byte per x-row and the point index per
/// voxel; a query walks the rows of the ball's integer stencil (|offset| ≤ radius in voxels, at
/// most 8), three blocks side by side per row, and visits only the set bits. Counting is a
/// popcount per row.
class LatticeIndex final : public RadiusIndex {
 public:
  /// Builds the index; `ok()` is false when the points are not distinct voxel centres of
  /// `voxel_size` or the radius exceeds one block.
  LatticeIndex(std::span<const Vec3d> p, double voxel_size, double radius_voxels) {
    if (!(radius_voxels <= static_cast<double>(kSide)) || p.empty()) return;
    const double inv = 1.0 / voxel_size;
    const std::size_t n = p.size();
    where_.resize(n);
    std::unordered_map<Vec3i, std::int32_t, IndexHash> blocks;
    blocks.reserve(n / 16 + 16);
    std::vector<Vec3i> voxel(n);
    Vec3i last_block(0, 0, 0);
    std::int32_t last = -1;
    for (std::size_t i = 0; i < n; ++i) {
      const Vec3d u = p[i] * inv - Vec3d::Constant(0.5);
      const Vec3d r = u.array().round();
      if (((u - r).array().abs() > 1e-3).any() || (r.array().abs() > 1e8).any()) return;
      voxel[i] = r.cast<int>();
      const Vec3i b(voxel[i].x() >> 3, voxel[i].y() >> 3, voxel[i].z() >> 3);
      // Points sorted by voxel (as analysis targets are) come in runs along x: hash once a run.
      if (last < 0 || b != last_block) {
        const auto [it, fresh] = blocks.emplace(b, static_cast<std::int32_t>(keys_.size()));
        if (fresh) keys_.push_back(b);
        last = it->second;
        last_block = b;
      }
      where_[i].block = last;
    }
    rows_.assign(keys_.size(), {});
    slots_.resize(keys_.size());
    for (std::size_t i = 0; i < n; ++i) {
      const Vec3i& g = voxel[i];
      const std::int32_t k = where_[i].block;
      const int lx = g.x() & 7, ly = g.y() & 7, lz = g.z() & 7;
      std::uint8_t& row = rows_[k][ly + 8 * lz];
      if (row & (1u << lx)) return;  // two points in one voxel
      row = static_cast<std::uint8_t>(row | (1u << lx));
      slots_[k][lx + 8 * (ly + 8 * lz)] = static_cast<std::uint32_t>(i);
      where_[i] = {k, static_cast<std::uint8_t>(lx), static_cast<std::uint8_t>(ly),
                   static_cast<std::uint8_t>(lz)};
    }
    rows_present_.assign(keys_.size(), 0);
    for (std::size_t k = 0; k < keys_.size(); ++k)
      for (int b = 0; b < 64; ++b)
        if (rows_[k][b]) rows_present_[k] |= std::uint64_t{1} << b;
    neighbours_.resize(keys_.size());
    for (std::size_t k = 0; k < keys_.size(); ++k)
      for (int dz = -1; dz <= 1; ++dz)
        for (int dy = -1; dy <= 1; ++dy)
          for (int dx = -1; dx <= 1; ++dx) {
            const auto it = blocks.find(keys_[k] + Vec3i(dx, dy, dz));
            neighbours_[k][(dx + 1) + 3 * ((dy + 1) + 3 * (dz + 1))] =
                it == blocks.end() ? -1 : it->second;
          }
    // The ball's integer stencil: per row offset (dy, dz) its half width w (|dx| ≤ w), or −1.
    const double r2 = radius_voxels * radius_voxels + 1e-9;
    const int r = static_cast<int>(std::floor(radius_voxels + 1e-9));
    half_width_.fill(-1);
    for (int dz = -r; dz <= r; ++dz)
      for (int dy = -r; dy <= r; ++dy) {
        const double rem = r2 - dy * dy - dz * dz;
        if (rem < 0.0) continue;
        int w = static_cast<int>(std::floor(std::sqrt(rem)));
        while (static_cast<double>((w + 1) * (w + 1)) <= rem) ++w;
        while (w > 0 && static_cast<double>(w * w) > rem) --w;
        half_width_[(dy + kSide) + kSpan * (dz + kSide)] = static_cast<std::int8_t>(w);
        stencil_.push_back({dy, dz, w, (1u << (2 * w + 1)) - 1u});
      }
    // For a query voxel at (y, z) of its block: the rows of each of the 3 × 3 block columns
    // (along x) the stencil reaches, as 64-bit row masks (bit ly + 8·lz).
    for (int z = 0; z < kSide; ++z)
      for (int y = 0; y < kSide; ++y)
        for (const Row& row : stencil_) {
          const int yy = y + row.dy, zz = z + row.dz;
          const int oy = yy < 0 ? 0 : (yy >= kSide ? 2 : 1),
                    oz = zz < 0 ? 0 : (zz >= kSide ? 2 : 1);
          reach_[y + 8 * z][oy + 3 * oz] |= std::uint64_t{1} << ((yy & 7) + 8 * (zz & 7));
        }
    ok_ = true;
  }
  bool ok() const { return ok_; }

  void query(std::uint32_t i, std::vector<std::uint32_t>& out) const override {
    out.clear();
    visit(rows_, rows_present_, i, [&](int blk, int lin) { out.push_back(slots_[blk][lin]); });
  }
  std::size_t count(std::uint32_t i, std::vector<std::uint32_t>&) const override {
    std::size_t c = 0;
    rows(rows_, rows_present_, i,
         [&](const std::array<std::int32_t, 3>&, std::uint32_t bits, int, int) {
           // Byte-table popcount: the library is built for baseline x86-64 (no POPCNT).
           c += kBits[bits & 0xFF] + kBits[(bits >> 8) & 0xFF] + kBits[bits >> 16];
         });
    return c;
  }
  void query_unlabelled(std::uint32_t i, std::vector<std::uint32_t>& out) const override {
    out.clear();
    if (unlabelled_.empty()) return query(i, out);
    visit(unlabelled_, unlabelled_present_, i,
          [&](int blk, int lin) { out.push_back(slots_[blk][lin]); });
  }
  void mark_labelled(std::uint32_t i) override { clear_bit(i); }
  bool hide_supported() const override { return true; }
  void hide(std::uint32_t i) override { clear_bit(i); }
  void show(std::uint32_t i) override {
    const Where& at = where_[i];
    const int byte = at.y + 8 * at.z;
    unlabelled_[at.block][byte] |= static_cast<std::uint8_t>(1u << at.x);
    unlabelled_present_[at.block] |= std::uint64_t{1} << byte;
  }
  /// Neighbour counts of all points, block by block: the rows of a block's 3³ neighbourhood
  /// are gathered once into 24-bit words, then each point's count is a popcount per stencil row.
  bool count_all(std::vector<std::uint32_t>& counts) const override {
    counts.assign(where_.size(), 0);
    tbb::parallel_for(
        tbb::blocked_range<std::size_t>(0, keys_.size(), 16),
        [&](const tbb::blocked_range<std::size_t>& r) {
          std::array<std::uint32_t, 24 * 24> words;
          for (std::size_t k = r.begin(); k < r.end(); ++k) {
            const auto& nb = neighbours_[k];
            for (int z = 0; z < 24; ++z)
              for (int y = 0; y < 24; ++y) {
                const int oy = y >> 3, oz = z >> 3, ly = y & 7, lz = z & 7;
                std::uint32_t w = 0;
                for (int ox = 0; ox < 3; ++ox) {
                  const std::int32_t b = nb[ox + 3 * (oy + 3 * oz)];
                  if (b >= 0) w |= static_cast<std::uint32_t>(rows_[b][ly + 8 * lz]) << (8 * ox);
                }
                words[y + 24 * z] = w;
              }
            for (int lin = 0; lin < 512; ++lin) {
              const int lx = lin & 7, ly = (lin >> 3) & 7, lz = lin >> 6;
              if (!(rows_[k][ly + 8 * lz] & (1u << lx))) continue;
              std::uint32_t c = 0;
              const std::uint32_t* centre = &words[(ly + 8) + 24 * (lz + 8)];
              for (const Row& row : stencil_) {
                const std::uint32_t bits =
                    centre[row.dy + 24 * row.dz] & (row.mask << (lx + kSide - row.w));
                c += kBits[bits & 0xFF] + kBits[(bits >> 8) & 0xFF] + kBits[bits >> 16];
              }
              counts[slots_[k][lin]] = c - 1;  // not itself
            }
          }
        });
    return true;
  }

 private:
  static constexpr int kSide = 8;
  void clear_bit(std::uint32_t i) {
    if (unlabelled_.empty()) {
      unlabelled_ = rows_;
      unlabelled_present_ = rows_present_;
    }
    const Where& at = where_[i];
    const int byte = at.y + 8 * at.z;
    std::uint8_t& row = unlabelled_[at.block][byte];
    row &= static_cast<std::uint8_t>(~(1u << at.x));
    if (!row) unlabelled_present_[at.block] &= ~(std::uint64_t{1} << byte);
  }
  struct Where {
    std::int32_t block;
    std::uint8_t x, y, z;
  };
  struct Row {
    int dy, dz, w;
    std::uint32_t mask;  ///< 2w + 1 low bits
  };
  struct IndexHash {
    std::size_t operator()(const Vec3i& b) const {
      const std::uint64_t h =
          static_cast<std::uint64_t>(static_cast<std::uint32_t>(b.x())) * 0x9E3779B185EBCA87ull ^
          static_cast<std::uint64_t>(static_cast<std::uint32_t>(b.y())) * 0xC2B2AE3D27D4EB4Full ^
          static_cast<std::uint64_t>(static_cast<std::uint32_t>(b.z())) * 0x165667B19E3779F9ull;
      return static_cast<std::size_t>(h ^ (h >> 29));
    }
  };

  /// Calls f(blocks of the row, bits, local y, local z) for every stencil row of point i: bit
  /// 8·k + x is voxel x of block k of the row (k = 0, 1, 2: the blocks at x-offsets −1, 0, +1).
  using Rows = std::vector<std::array<std::uint8_t, 64>>;
  static constexpr std::array<std::uint8_t, 256> kBits = [] {
    std::array<std::uint8_t, 256> t{};
    for (int b = 0; b < 256; ++b) t[b] = static_cast<std::uint8_t>((b & 1) + t[b >> 1]);
    return t;
  }();

  /// Rows are visited in the order (dz, dy) and bits by x, whatever the occupancy: the
  /// expansion's result depends on the order its candidates come in. Rows that are empty in all
  /// three blocks of their column (from the per-block masks `present`) are skipped unread: on a
  /// surface most of the ball's rows are.
  template <typename F>
  void rows(const Rows& bitmap, const std::vector<std::uint64_t>& present, std::uint32_t i,
            F&& f) const {
    static constexpr std::array<std::uint8_t, 64> kEmpty{};
    const Where& at = where_[i];
    const auto& nb = neighbours_[at.block];
    const auto& reach = reach_[at.y + 8 * at.z];
    const int x = at.x;
    for (int oz = 0; oz < 3; ++oz) {
      std::array<std::uint64_t, 3> m{};
      std::uint64_t any = 0;
      for (int oy = 0; oy < 3; ++oy) {
        const int col = 3 * (oy + 3 * oz);
        std::uint64_t rows_here = 0;
        for (int ox = 0; ox < 3; ++ox)
          if (nb[col + ox] >= 0) rows_here |= present[nb[col + ox]];
        m[oy] = rows_here & reach[oy + 3 * oz];
        any |= m[oy];
      }
      while (any) {
        const int lz = std::countr_zero(any) >> 3;
        any &= ~(std::uint64_t{0xFF} << (8 * lz));
        const int dz = lz + kSide * (oz - 1) - at.z;
        for (int oy = 0; oy < 3; ++oy) {
          auto bytes = static_cast<std::uint32_t>((m[oy] >> (8 * lz)) & 0xFF);
          if (!bytes) continue;
          const int col = 3 * (oy + 3 * oz);
          const std::array<std::int32_t, 3> blk{nb[col], nb[col + 1], nb[col + 2]};
          const std::uint8_t* r0 = blk[0] >= 0 ? bitmap[blk[0]].data() : kEmpty.data();
          const std::uint8_t* r1 = blk[1] >= 0 ? bitmap[blk[1]].data() : kEmpty.data();
          const std::uint8_t* r2 = blk[2] >= 0 ? bitmap[blk[2]].data() : kEmpty.data();
          while (bytes) {
            const int ly = std::countr_zero(bytes);
            bytes &= bytes - 1;
            const int byte = ly + 8 * lz, dy = ly + kSide * (oy - 1) - at.y;
            const int w = half_width_[(dy + kSide) + kSpan * (dz + kSide)];
            const std::uint32_t word = static_cast<std::uint32_t>(r0[byte]) |
                                       static_cast<std::uint32_t>(r1[byte]) << 8 |
                                       static_cast<std::uint32_t>(r2[byte]) << 16;
            std::uint32_t bits = word & (((1u << (2 * w + 1)) - 1u) << (x + kSide - w));
            if (dy == 0 && dz == 0) bits &= ~(1u << (x + kSide));
            if (bits) f(blk, bits, ly, lz);
          }
        }
      }
    }
  }
  template <typename F>
  void visit(const Rows& bitmap, const std::vector<std::uint64_t>& present, std::uint32_t i,
             F&& f) const {
    rows(bitmap, present, i,
         [&](const std::array<std::int32_t, 3>& blk, std::uint32_t bits, int ly, int lz) {
           while (bits) {
             const int k = std::countr_zero(bits);
             bits &= bits - 1;
             f(blk[k >> 3], (k & 7) + 8 * (ly + 8 * lz));
           }
         });
  }

  bool ok_ = false;
  std::vector<Where> where_;
  std::vector<Vec3i> keys_;
  Rows rows_;
  std::vector<std::uint64_t> rows_present_;  ///< per block: bit b set when rows_[k][b] ≠ 0
  Rows unlabelled_;  ///< rows_ without the points marked labelled (empty until the first)
  std::vector<std::uint64_t> unlabelled_present_;  ///< rows_present_ of unlabelled_
  std::vector<std::array<std::uint32_t, 512>> slots_;
  std::vector<std::array<std::int32_t, 27>> neighbours_;
  std::vector<Row> stencil_;
  static constexpr int kSpan = 2 * kSide + 1;
  std::array<std::int8_t, kSpan * kSpan> half_width_;     ///< per (dy, dz): w, or −1 outside
  std::array<std::array<std::uint64_t, 9>, 64> reach_{};  ///< per query (y, z), per column
};

/// Cells one radius wide in a hash: a query scans the 27 cells around the point.
class GridIndex final : public RadiusIndex {
 public:
  GridIndex(std::span<const Vec3d> p, double radius)
      : p_(p), r2_(radius * radius), inv_(1.0 / radius) {
    std::vector<std::pair<std::uint64_t, std::uint32_t>> keyed(p.size());
    for (std::size_t i = 0; i < p.size(); ++i)
      keyed[i] = {key(cell(p[i])), static_cast<std::uint32_t>(i)};
    std::sort(keyed.begin(), keyed.end());
    order_.resize(p.size());
    cells_.reserve(p.size() / 8 + 16);
    for (std::size_t i = 0; i < keyed.size();) {
      std::size_t j = i;
      while (j < keyed.size() && keyed[j].first == keyed[i].first) {
        order_[j] = keyed[j].second;
        ++j;
      }
      cells_.emplace(keyed[i].first,
                     std::make_pair(static_cast<std::uint32_t>(i), static_cast<std::uint32_t>(j)));
      i = j;
    }
  }

  void query(std::uint32_t i, std::vector<std::uint32_t>& out) const override {
    out.clear();
    const Vec3i c = cell(p_[i]);
    const Vec3d& q = p_[i];
    for (int dz = -1; dz <= 1; ++dz)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const auto it = cells_.find(key(c + Vec3i(dx, dy, dz)));
          if (it == cells_.end()) continue;
          for (std::uint32_t k = it->second.first; k < it->second.second; ++k) {
            const std::uint32_t j = order_[k];
            if (j != i && (p_[j] - q).squaredNorm() <= r2_) out.push_back(j);
          }
        }
  }

 private:
  Vec3i cell(const Vec3d& x) const {
    return Vec3i(static_cast<int>(std::floor(x.x() * inv_)),
                 static_cast<int>(std::floor(x.y() * inv_)),
                 static_cast<int>(std::floor(x.z() * inv_)));
  }
  static std::uint64_t key(const Vec3i& c) {
    const auto u = [](int v) { return static_cast<std::uint64_t>(v + (1 << 20)) & 0x1FFFFF; };
    return u(c.x()) | (u(c.y()) << 21) | (u(c.z()) << 42);
  }

  std::span<const Vec3d> p_;
  double r2_, inv_;
  std::vector<std::uint32_t> order_;
  std::unordered_map<std::uint64_t, std::pair<std::uint32_t, std::uint32_t>> cells_;
};

/// PCL's FLANN kd-tree.
class PclIndex final : public RadiusIndex {
 public:
  PclIndex(std::span<const Vec3d> p, double radius) : radius_(radius) {
    auto cloud = std::make_shared<pcl::PointCloud<pcl::PointXYZ>>();
    cloud->resize(p.size());
    for (std::size_t i = 0; i < p.size(); ++i)
      (*cloud)[i] = pcl::PointXYZ(static_cast<float>(p[i].x()), static_cast<float>(p[i].y()),
                                  static_cast<float>(p[i].z()));
    tree_.setSortedResults(false);
    tree_.setInputCloud(cloud);
  }
  void query(std::uint32_t i, std::vector<std::uint32_t>& out) const override {
    thread_local pcl::Indices idx;
    thread_local std::vector<float> d2;
    out.clear();
    tree_.radiusSearch(static_cast<pcl::index_t>(i), radius_, idx, d2);
    for (const auto j : idx)
      if (static_cast<std::uint32_t>(j) != i) out.push_back(static_cast<std::uint32_t>(j));
    std::sort(out.begin(), out.end());  // FLANN's order is not part of its contract
  }

 private:
  double radius_;
  pcl::KdTreeFLANN<pcl::PointXYZ> tree_;
};

/// The order in which LatticeIndex lists the neighbours of a point: by offset z, then y, then x.
bool stencil_less(const Vec3i& a, const Vec3i& b) {
  if (a.z() != b.z()) return a.z() < b.z();
  if (a.y() != b.y()) return a.y() < b.y();
  return a.x() < b.x();
}

/// The running statistics of one growing cluster.
struct Growing {
  Vec3d normal_sum = Vec3d::Zero();
  std::size_t n = 0;
  double mean = 0.0, m2 = 0.0;  // Welford over the members' cosine distances at insertion
  Vec3d mean_normal() const { return normal_sum.normalized(); }
  void add(const Vec3d& normal, double d) {
    normal_sum += normal;
    ++n;
    const double delta = d - mean;
    mean += delta / static_cast<double>(n);
    m2 += delta * (d - mean);
  }
  double sigma() const { return n > 1 ? std::sqrt(m2 / static_cast<double>(n - 1)) : 0.0; }
};

void finish_cluster(Cluster& c, std::span<const Vec3d> p, std::span<const Vec3f> nrm) {
  if (!std::is_sorted(c.members.begin(), c.members.end()))
    std::sort(c.members.begin(), c.members.end());
  Vec3d sum = Vec3d::Zero(), cen = Vec3d::Zero();
  for (const auto m : c.members) {
    sum += nrm[m].cast<double>();
    cen += p[m];
  }
  c.mean_normal = sum.norm() > 1e-12 ? Vec3d(sum.normalized()) : Vec3d::UnitZ();
  c.centroid = cen / static_cast<double>(std::max<std::size_t>(1, c.members.size()));
  double s = 0.0, s2 = 0.0;
  for (const auto m : c.members) {
    const double d = cosine_distance(nrm[m].cast<double>(), c.mean_normal);
    s += d;
    s2 += d * d;
  }
  const double n = static_cast<double>(std::max<std::size_t>(1, c.members.size()));
  c.mu_d = s / n;
  c.sigma_d = std::sqrt(std::max(0.0, s2 / n - c.mu_d * c.mu_d));
}

/// finish_cluster() of every cluster, in parallel (each cluster's own arithmetic, so the result
/// does not depend on the scheduling).
void finish_clusters(std::vector<Cluster>& clusters, std::span<const Vec3d> p,
                     std::span<const Vec3f> nrm) {
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, clusters.size(), 4),
                    [&](const tbb::blocked_range<std::size_t>& r) {
                      for (std::size_t k = r.begin(); k < r.end(); ++k)
                        finish_cluster(clusters[k], p, nrm);
                    });
}

/// Edge clusters (see DbscanParams::split_edge_clusters) go to the two clusters they lie
/// between; true when any was split.
bool split_edge_clusters(const RadiusIndex& index, std::span<const Vec3f> normals,
                         double bisector_max_deg, Clustering& out,
                         std::span<const Vec3d> positions) {
  const double cos_bisector = std::cos(deg2rad(bisector_max_deg));
  bool any = false;
  std::vector<std::uint32_t> nb;
  for (auto& c : out.clusters) {
    if (c.members.empty()) continue;
    // The clusters around it, from a sample of its members.
    const std::size_t step = std::max<std::size_t>(1, c.members.size() / 256);
    std::map<int, std::size_t> adjacent;   // ordered: deterministic
    std::vector<std::vector<int>> around;  // per sampled member: the other clusters near it
    for (std::size_t k = 0; k < c.members.size(); k += step) {
      index.query(c.members[k], nb);
      std::vector<int> seen;
      for (const auto j : nb) {
        const int l = out.labels[j];
        if (l >= 0 && l != c.id && std::find(seen.begin(), seen.end(), l) == seen.end()) {
          seen.push_back(l);
          ++adjacent[l];
        }
      }
      around.push_back(std::move(seen));
    }
    const std::size_t sampled = around.size();
    // Two bigger neighbours meeting at ≥ 60° whose bisector is this cluster's normal.
    int a = -1, b = -1;
    std::size_t best = 0;
    for (auto i = adjacent.begin(); i != adjacent.end(); ++i) {
      const Cluster& ca = out.clusters[i->first];
      if (ca.members.size() <= c.members.size() || i->second * 20 < sampled) continue;
      for (auto j = std::next(i); j != adjacent.end(); ++j) {
        const Cluster& cb = out.clusters[j->first];
        if (cb.members.size() <= c.members.size() || j->second * 20 < sampled) continue;
        if (ca.mean_normal.dot(cb.mean_normal) > 0.5) continue;
        const Vec3d bisector = (ca.mean_normal + cb.mean_normal).normalized();
        if (bisector.dot(c.mean_normal) < cos_bisector) continue;
        if (i->second + j->second > best) {
          best = i->second + j->second;
          a = i->first;
          b = j->first;
        }
      }
    }
    if (a < 0) continue;
    any = true;
    ++out.edge_split;
    // Each member goes to the side most of its neighbours are on (its normal breaks ties and
    // decides when neither side is near): an edge voxel belongs to the facade it is next to.
    std::vector<int> to(c.members.size());
    for (std::size_t k = 0; k < c.members.size(); ++k) {
      const std::uint32_t m = c.members[k];
      index.query(m, nb);
      std::size_t na = 0, nbb = 0;
      for (const auto j : nb) {
        na += out.labels[j] == a;
        nbb += out.labels[j] == b;
      }
      const Vec3d n = normals[m].cast<double>();
      const bool closer_a =
          n.dot(out.clusters[a].mean_normal) >= n.dot(out.clusters[b].mean_normal);
      to[k] = na != nbb ? (na > nbb ? a : b) : (closer_a ? a : b);
    }
    for (std::size_t k = 0; k < c.members.size(); ++k) {
      out.labels[c.members[k]] = to[k];
      out.clusters[to[k]].members.push_back(c.members[k]);
    }
    c.members.clear();
    finish_cluster(out.clusters[a], positions, normals);
    finish_cluster(out.clusters[b], positions, normals);
  }
  return any;
}

/// One boundary-refinement pass (see DbscanParams::reassign_passes); false when nothing moved.
bool reassign_boundary(const RadiusIndex& index, std::span<const Vec3f> normals, double min_cosine,
                       Clustering& out, std::span<const Vec3d> positions) {
  const std::size_t n = out.labels.size();
  std::vector<int> next(out.labels);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 1024),
                    [&](const tbb::blocked_range<std::size_t>& r) {
                      std::vector<std::uint32_t> nb;
                      for (std::size_t i = r.begin(); i < r.end(); ++i) {
                        const int own = out.labels[i];
                        if (own < 0) continue;
                        const Vec3d ni = normals[i].cast<double>();
                        double best = cosine_distance(ni, out.clusters[own].mean_normal);
                        if (best < min_cosine) continue;
                        index.query(static_cast<std::uint32_t>(i), nb);
                        for (const auto j : nb) {
                          const int l = out.labels[j];
                          if (l < 0 || l == next[i]) continue;
                          const double d = cosine_distance(ni, out.clusters[l].mean_normal);
                          if (d < best) {
                            best = d;
                            next[i] = l;
                          }
                        }
                      }
                    });
  std::size_t moved = 0;
  for (std::size_t i = 0; i < n; ++i) moved += next[i] != out.labels[i];
  if (!moved) return false;
  out.reassigned += moved;
  out.labels = std::move(next);
  for (auto& c : out.clusters) c.members.clear();
  for (std::size_t i = 0; i < n; ++i)
    if (out.labels[i] >= 0)
      out.clusters[out.labels[i]].members.push_back(static_cast<std::uint32_t>(i));
  finish_clusters(out.clusters, positions, normals);
  return true;
}

}  // namespace

Clustering perception_dbscan(std::span<const Vec3d> positions, std::span<const Vec3f> normals,
                             double voxel_size_m, const DbscanParams& params) {
  if (positions.size() != normals.size())
    throw InputError("perception_dbscan: positions and normals differ in length");
  if (!(voxel_size_m > 0.0) || !(params.radius_voxels > 0.0) || !(params.tau > 0.0))
    throw InputError("perception_dbscan: voxel size, radius_voxels and tau must be positive");
  const auto t0 = std::chrono::steady_clock::now();
  const std::size_t n = positions.size();
  Clustering out;
  out.min_neighbours = params.min_neighbours >= 0
                           ? params.min_neighbours
                           : std::max(2, static_cast<int>(std::ceil(10.0 * voxel_size_m - 1e-9)));
  out.labels.assign(n, -1);
  if (n == 0) return out;

  // Density (4.6), in parallel.
  const double radius = params.radius_voxels * voxel_size_m;
  std::unique_ptr<RadiusIndex> index;
  if (params.index == NeighbourIndex::PclKdTree) {
    index = std::make_unique<PclIndex>(positions, radius);
  } else if (params.index == NeighbourIndex::VoxelLattice) {
    auto lattice = std::make_unique<LatticeIndex>(positions, voxel_size_m, params.radius_voxels);
    if (lattice->ok())
      index = std::move(lattice);
    else
      index = std::make_unique<GridIndex>(positions, radius);
  } else {
    index = std::make_unique<GridIndex>(positions, radius);
  }
  std::vector<std::uint8_t> core(n, 0);
  std::vector<float> spread(n, 0.f);  // mean cosine distance of the neighbours' normals
  std::vector<std::uint32_t> counts;
  const bool counted = !params.seed_by_flatness && index->count_all(counts);
  if (counted)
    for (std::size_t i = 0; i < n; ++i) core[i] = static_cast<int>(counts[i]) > out.min_neighbours;
  if (!counted)
    tbb::parallel_for(
        tbb::blocked_range<std::size_t>(0, n, 1024), [&](const tbb::blocked_range<std::size_t>& r) {
          std::vector<std::uint32_t> nb;
          for (std::size_t i = r.begin(); i < r.end(); ++i) {
            if (!params.seed_by_flatness) {
              core[i] = static_cast<int>(index->count(static_cast<std::uint32_t>(i), nb)) >
                        out.min_neighbours;
              continue;
            }
            index->query(static_cast<std::uint32_t>(i), nb);
            core[i] = static_cast<int>(nb.size()) > out.min_neighbours;
            float s = 0.f;
            for (const auto j : nb) s += 1.f - normals[i].dot(normals[j]);
            spread[i] = nb.empty() ? 2.f : s / static_cast<float>(nb.size());
          }
        });
  // Seeds in order of local normal agreement (flat interiors first, edges last), ties by index:
  // a cluster seeded on an edge would take both sides of it during its warm-up.
  std::vector<std::uint32_t> seeds(n);
  std::iota(seeds.begin(), seeds.end(), 0u);
  if (params.seed_by_flatness)
    std::stable_sort(seeds.begin(), seeds.end(),
                     [&](std::uint32_t a, std::uint32_t b) { return spread[a] < spread[b]; });
  out.index_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  // Expansion with the normal rule (4.7–4.8).
  constexpr int kUnvisited = -2;
  std::vector<int> label(n, kUnvisited);
  std::vector<std::uint32_t> nb;
  std::vector<std::uint32_t> queue;  // FIFO: members [head, end) wait for their neighbours
  std::vector<Cluster> clusters;
  // The cluster's mean normal and tolerance change only when a member joins: computed then,
  // not for every candidate.
  const auto tolerance = [&](const Growing& g) {
    if (static_cast<int>(g.n) < params.warmup_members) return params.tau;
    return std::min(std::max(g.mean + 2.0 * g.sigma(), params.min_relative_tolerance), params.tau);
  };
  // |n_j| of every point, once: cosine_distance(n_j, n_c) below divides by |n_j|·|n_c| and the
  // expansion tests each rejected candidate again from every member near it.
  std::vector<double> norm(n);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 4096),
                    [&](const tbb::blocked_range<std::size_t>& r) {
                      for (std::size_t i = r.begin(); i < r.end(); ++i) {
                        const Vec3d a = normals[i].cast<double>();
                        norm[i] = a.norm();
                      }
                    });
  // Candidates far outside the tolerance are hidden from the queries while the cluster's mean
  // normal cannot have turned enough to take them: tol ≤ τ, and d_j = 1 − n̂_j·n̂_c moves by at
  // most |Δn̂_c|, so a candidate rejected with d_j ≥ τ + s stays rejected until the path length
  // of n̂_c since then reaches s. It is shown again then (and when the cluster ends), so every
  // decision is the one the full test would take: the result is unchanged, with far fewer
  // candidates tested (most are the points of a neighbouring surface).
  using Hidden = std::pair<double, std::uint32_t>;  // (path length to show it at, point)
  std::priority_queue<Hidden, std::vector<Hidden>, std::greater<>> hidden;
  constexpr double kSlackMargin = 1e-9;  // far above the rounding of d_j and the path length
  // Voxel coordinates, to place a candidate shown again in a query's list (the lattice index
  // hides points only when the points are voxel centres).
  std::vector<Vec3i> cell;
  double ball2 = 0.0;
  if (params.hide_far_candidates && index->hide_supported()) {
    cell.resize(n);
    const double inv = 1.0 / voxel_size_m;
    for (std::size_t i = 0; i < n; ++i)
      cell[i] = (positions[i] * inv - Vec3d::Constant(0.5)).array().round().cast<int>();
    ball2 = params.radius_voxels * params.radius_voxels + 1e-9;
  }
  for (const std::uint32_t seed : seeds) {
    if (label[seed] != kUnvisited || !core[seed]) continue;
    const int id = static_cast<int>(clusters.size());
    Cluster c;
    c.id = id;
    Growing g;
    g.add(normals[seed].cast<double>(), 0.0);
    label[seed] = id;
    index->mark_labelled(seed);
    c.members.push_back(seed);
    queue.assign(1, seed);
    Vec3d nc = g.mean_normal();
    double nc_norm = nc.norm();
    double tol = tolerance(g);
    double path = 0.0;  // path length of n̂_c so far
    for (std::size_t head = 0; head < queue.size(); ++head) {
      const std::uint32_t q = queue[head];
      index->query_unlabelled(q, nb);
      for (std::size_t at = 0; at < nb.size(); ++at) {
        const std::uint32_t j = nb[at];
        if (label[j] != kUnvisited) continue;
        // cosine_distance(n_j, n_c) with both norms at hand.
        const Vec3d nj = normals[j].cast<double>();
        const double d = 1.0 - nj.dot(nc) / std::max(1e-12, norm[j] * nc_norm);
        if (!(d < tol)) {
          const double slack = d - params.tau - kSlackMargin;
          if (slack > 0.0 && !cell.empty()) {
            index->hide(j);
            ++out.hidden;
            hidden.emplace(path + slack, j);
          }
          continue;
        }
        label[j] = id;
        index->mark_labelled(j);
        g.add(nj, d);
        const Vec3d before = nc / nc_norm;
        nc = g.mean_normal();
        nc_norm = nc.norm();
        tol = tolerance(g);
        path += (nc / nc_norm - before).norm();
        while (!hidden.empty() && hidden.top().first <= path) {
          // Shown while this query's candidates are being tested: one that the full query
          // would list after the current candidate goes into the rest of the list at its place
          // (the list is in stencil order), as the full test would reach it there.
          const std::uint32_t k = hidden.top().second;
          hidden.pop();
          index->show(k);
          const Vec3i o = cell[k] - cell[q];
          if (o.squaredNorm() > ball2) continue;
          const auto after = [&](std::uint32_t a, std::uint32_t b) {
            return stencil_less(cell[a] - cell[q], cell[b] - cell[q]);
          };
          if (!after(j, k)) continue;
          nb.insert(std::upper_bound(nb.begin() + static_cast<std::ptrdiff_t>(at) + 1, nb.end(), k,
                                     [&](std::uint32_t a, std::uint32_t b) { return after(a, b); }),
                    k);
        }
        c.members.push_back(j);
        if (core[j]) queue.push_back(j);
      }
    }
    for (; !hidden.empty(); hidden.pop()) index->show(hidden.top().second);
    clusters.push_back(std::move(c));
  }
  // The members in index order (they joined in the expansion's order): one pass, no sorting.
  for (auto& c : clusters) c.members.clear();
  for (std::size_t i = 0; i < n; ++i)
    if (label[i] >= 0) clusters[label[i]].members.push_back(static_cast<std::uint32_t>(i));
  finish_clusters(clusters, positions, normals);

  // Merge: small clusters join the adjacent big cluster with the closest mean normal.
  std::vector<int> target(clusters.size(), -1);
  std::vector<std::uint8_t> big(clusters.size(), 0);
  for (std::size_t k = 0; k < clusters.size(); ++k)
    big[k] = static_cast<int>(clusters[k].members.size()) >= params.min_cluster_size;
  // Each small cluster's choice reads only the labels and the big clusters: in parallel.
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, clusters.size(), 8),
                    [&](const tbb::blocked_range<std::size_t>& r) {
                      std::vector<std::uint32_t> around;
                      for (std::size_t k = r.begin(); k < r.end(); ++k) {
                        if (big[k]) {
                          target[k] = static_cast<int>(k);
                          continue;
                        }
                        std::map<int, int> adjacent;  // ordered: deterministic ties
                        for (const auto m : clusters[k].members) {
                          index->query(m, around);
                          for (const auto j : around)
                            if (label[j] >= 0 && big[label[j]]) ++adjacent[label[j]];
                        }
                        double best = params.merge_max_cosine;
                        for (const auto& [other, count] : adjacent) {
                          const double d =
                              cosine_distance(clusters[k].mean_normal, clusters[other].mean_normal);
                          if (d < best) {
                            best = d;
                            target[k] = other;
                          }
                        }
                      }
                    });
  for (std::size_t k = 0; k < clusters.size(); ++k)
    if (!big[k]) ++(target[k] >= 0 ? out.merged : out.dropped);
  // Relabel: surviving big clusters keep their seed order, ids 0..m−1.
  std::vector<int> new_id(clusters.size(), -1);
  for (std::size_t k = 0; k < clusters.size(); ++k) {
    if (!big[k]) continue;
    new_id[k] = static_cast<int>(out.clusters.size());
    Cluster c;
    c.id = new_id[k];
    out.clusters.push_back(std::move(c));
  }
  for (std::size_t i = 0; i < n; ++i) {
    const int l = label[i];
    if (l < 0 || target[l] < 0) {
      out.labels[i] = -1;
      ++out.noise;
      continue;
    }
    out.labels[i] = new_id[target[l]];
    out.clusters[out.labels[i]].members.push_back(static_cast<std::uint32_t>(i));
  }
  finish_clusters(out.clusters, positions, normals);
  const bool split =
      params.split_edge_clusters &&
      split_edge_clusters(*index, normals, params.edge_bisector_max_deg, out, positions);
  for (int pass = 0; pass < params.reassign_passes; ++pass)
    if (!reassign_boundary(*index, normals, params.reassign_min_cosine, out, positions)) break;
  if (params.reassign_passes > 0 || split) {
    // A cluster the refinement emptied goes; the others keep their order, ids 0..m−1.
    std::vector<int> id(out.clusters.size(), -1);
    std::vector<Cluster> kept;
    for (auto& c : out.clusters) {
      if (c.members.empty()) continue;
      id[c.id] = static_cast<int>(kept.size());
      c.id = id[c.id];
      kept.push_back(std::move(c));
    }
    out.clusters = std::move(kept);
    for (auto& l : out.labels)
      if (l >= 0) l = id[l];
  }
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

}  // namespace sweepmap::cluster
