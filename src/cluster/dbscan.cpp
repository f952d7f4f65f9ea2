// Perception-aware DBSCAN (thesis §4.3): density rule 4.6, normal rule 4.7–4.8 with a running
// mean normal and running μ_d, σ_d, then the merge step for small clusters.
#include <sweepmap/cluster/dbscan.hpp>
#include <sweepmap/core/error.hpp>

#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/point_types.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <chrono>
#include <cmath>
#include <deque>
#include <map>
#include <memory>
#include <numeric>
#include <unordered_map>

namespace sweepmap::cluster {
namespace {

/// Radius queries over a fixed point set.
class RadiusIndex {
 public:
  virtual ~RadiusIndex() = default;
  /// Indices of the points within the radius of point i (i itself excluded), into `out`.
  virtual void query(std::uint32_t i, std::vector<std::uint32_t>& out) const = 0;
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
  if (params.index == NeighbourIndex::PclKdTree)
    index = std::make_unique<PclIndex>(positions, radius);
  else
    index = std::make_unique<GridIndex>(positions, radius);
  std::vector<std::uint8_t> core(n, 0);
  std::vector<float> spread(n, 0.f);  // mean cosine distance of the neighbours' normals
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 1024),
                    [&](const tbb::blocked_range<std::size_t>& r) {
                      std::vector<std::uint32_t> nb;
                      for (std::size_t i = r.begin(); i < r.end(); ++i) {
                        index->query(static_cast<std::uint32_t>(i), nb);
                        core[i] = static_cast<int>(nb.size()) > out.min_neighbours;
                        if (!params.seed_by_flatness) continue;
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
  std::deque<std::uint32_t> queue;
  std::vector<Cluster> clusters;
  for (const std::uint32_t seed : seeds) {
    if (label[seed] != kUnvisited || !core[seed]) continue;
    const int id = static_cast<int>(clusters.size());
    Cluster c;
    c.id = id;
    Growing g;
    g.add(normals[seed].cast<double>(), 0.0);
    label[seed] = id;
    c.members.push_back(seed);
    queue.assign(1, seed);
    while (!queue.empty()) {
      const std::uint32_t q = queue.front();
      queue.pop_front();
      index->query(q, nb);
      for (const std::uint32_t j : nb) {
        if (label[j] != kUnvisited) continue;
        const Vec3d nc = g.mean_normal();
        const double d = cosine_distance(normals[j].cast<double>(), nc);
        double tol = params.tau;
        if (static_cast<int>(g.n) >= params.warmup_members)
          tol = std::min(std::max(g.mean + 2.0 * g.sigma(), params.min_relative_tolerance),
                         params.tau);
        if (!(d < tol)) continue;
        label[j] = id;
        g.add(normals[j].cast<double>(), d);
        c.members.push_back(j);
        if (core[j]) queue.push_back(j);
      }
    }
    clusters.push_back(std::move(c));
  }
  for (auto& c : clusters) finish_cluster(c, positions, normals);

  // Merge: small clusters join the adjacent big cluster with the closest mean normal.
  std::vector<int> target(clusters.size(), -1);
  std::vector<std::uint8_t> big(clusters.size(), 0);
  for (std::size_t k = 0; k < clusters.size(); ++k)
    big[k] = static_cast<int>(clusters[k].members.size()) >= params.min_cluster_size;
  for (std::size_t k = 0; k < clusters.size(); ++k) {
    if (big[k]) {
      target[k] = static_cast<int>(k);
      continue;
    }
    std::map<int, int> adjacent;  // ordered: deterministic ties
    for (const auto m : clusters[k].members) {
      index->query(m, nb);
      for (const auto j : nb)
        if (label[j] >= 0 && big[label[j]]) ++adjacent[label[j]];
    }
    double best = params.merge_max_cosine;
    for (const auto& [other, count] : adjacent) {
      const double d = cosine_distance(clusters[k].mean_normal, clusters[other].mean_normal);
      if (d < best) {
        best = d;
        target[k] = other;
      }
    }
    if (target[k] >= 0)
      ++out.merged;
    else
      ++out.dropped;
  }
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
  for (auto& c : out.clusters) finish_cluster(c, positions, normals);
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

}  // namespace sweepmap::cluster
