#include <sweepmap/eval/coverage.hpp>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <atomic>
#include <cmath>
#include <unordered_map>

namespace sweepmap::eval {
namespace {

/// Samples bucketed in a uniform grid of cell size R, so a camera only looks at its neighbours.
class SampleGrid {
 public:
  SampleGrid(const std::vector<SurfaceSample>& samples, double cell) : cell_(cell) {
    for (std::uint32_t i = 0; i < samples.size(); ++i) {
      cells_[key(cell_index(samples[i].position.cast<double>()))].push_back(i);
    }
  }
  template <typename F>
  void for_each_near(const Vec3d& p, F&& f) const {
    const Vec3i c = cell_index(p);
    for (int dx = -1; dx <= 1; ++dx) {
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dz = -1; dz <= 1; ++dz) {
          const auto it = cells_.find(key(c + Vec3i(dx, dy, dz)));
          if (it == cells_.end()) continue;
          for (std::uint32_t i : it->second) f(i);
        }
      }
    }
  }

 private:
  Vec3i cell_index(const Vec3d& p) const {
    return Vec3i(static_cast<int>(std::floor(p.x() / cell_)),
                 static_cast<int>(std::floor(p.y() / cell_)),
                 static_cast<int>(std::floor(p.z() / cell_)));
  }
  static std::uint64_t key(const Vec3i& c) {
    return (static_cast<std::uint64_t>(c.x() & 0x1FFFFF) << 42) |
           (static_cast<std::uint64_t>(c.y() & 0x1FFFFF) << 21) |
           static_cast<std::uint64_t>(c.z() & 0x1FFFFF);
  }
  double cell_;
  std::unordered_map<std::uint64_t, std::vector<std::uint32_t>> cells_;
};

}  // namespace

double CoverageResult::fraction_at(double t_s) const {
  if (first_covered_s.empty()) return 0.0;
  std::size_t n = 0;
  for (float t : first_covered_s) n += t <= t_s;
  return static_cast<double>(n) / first_covered_s.size();
}

CoverageResult score_coverage(const sim::RayCaster& world,
                              const std::vector<SurfaceSample>& samples,
                              const std::vector<TimedCaptures>& captures,
                              const CoverageParams& params, Progress* progress) {
  CoverageResult result;
  const std::size_t n = samples.size();
  std::vector<std::atomic<float>> first(n);
  for (auto& f : first) f.store(std::numeric_limits<float>::infinity(), std::memory_order_relaxed);
  const SampleGrid grid(samples, std::max(params.range_m, 1.0));
  const double cos_t = std::cos(deg2rad(params.theta_t_deg));
  const double r2 = params.range_m * params.range_m;

  std::vector<std::pair<const sim::Capture*, double>> all;
  for (const auto& tc : captures) {
    if (!tc.captures) continue;
    for (const auto& c : *tc.captures) all.emplace_back(&c, tc.time_offset_s + c.t_s);
  }
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, all.size(), 1), [&](const auto& r) {
    for (std::size_t k = r.begin(); k != r.end(); ++k) {
      const sim::Capture& cap = *all[k].first;
      const float t = static_cast<float>(all[k].second);
      const Vec3d cam = cap.pose.position_m;
      const Eigen::Matrix3d rot_t = cap.pose.rotation().transpose();
      const sim::CameraIntrinsics& K = params.camera;
      grid.for_each_near(cam, [&](std::uint32_t i) {
        if (first[i].load(std::memory_order_relaxed) <= t) return;  // already seen earlier
        const Vec3d p = samples[i].position.cast<double>();
        const Vec3d to_cam = cam - p;
        const double d2 = to_cam.squaredNorm();
        if (d2 > r2 || d2 < 1e-12) return;
        const double d = std::sqrt(d2);
        // Incidence against the surface, whichever side the camera is on.
        if (std::abs(samples[i].normal.cast<double>().dot(to_cam)) < cos_t * d) return;
        const Vec3d c = rot_t * (p - cam);
        if (c.z() <= 1e-6) return;
        const double u = K.fx() * c.x() / c.z() + K.cx(), v = K.fy() * c.y() / c.z() + K.cy();
        if (!sim::inside_image(K, u, v)) return;
        const Vec3f dir = (-to_cam / d).cast<float>();
        const float tmax = static_cast<float>(d - params.occlusion_tolerance_m);
        if (tmax > 0.f && world.occluded(cam.cast<float>(), dir, 0.f, tmax)) return;
        // Keep the earliest time (min), whatever the order the threads arrive in.
        float prev = first[i].load(std::memory_order_relaxed);
        while (t < prev && !first[i].compare_exchange_weak(prev, t, std::memory_order_relaxed)) {
        }
      });
      if (progress) progress->advance();
    }
  });
  result.covered.resize(n);
  result.first_covered_s.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    result.first_covered_s[i] = first[i].load();
    result.covered[i] = std::isfinite(result.first_covered_s[i]) ? 1 : 0;
    result.covered_count += result.covered[i];
  }
  return result;
}

}  // namespace sweepmap::eval
