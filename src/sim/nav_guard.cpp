// The navigation sensor's scans and the reflex that keeps the unflown path clear of what they saw.
#include <sweepmap/sim/nav_guard.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <unordered_map>
#include <unordered_set>
#include <vector>

namespace sweepmap::sim {
namespace {

std::uint64_t cell_key(const Vec3d& p, double size) {
  const auto c = [&](double x) {
    return static_cast<std::uint64_t>(static_cast<std::int64_t>(std::floor(x / size)) + (1 << 20)) &
           0x1FFFFFu;
  };
  return (c(p.x()) << 42) | (c(p.y()) << 21) | c(p.z());
}

/// The scan's ray directions: rings of elevation `step` apart, each with as many azimuths as
/// keep about `step` between neighbours.
std::vector<Vec3f> scan_directions(double step_deg) {
  std::vector<Vec3f> dirs;
  const double step = step_deg * std::numbers::pi / 180.0;
  const int rings = std::max(1, static_cast<int>(std::round(std::numbers::pi / step)));
  for (int r = 0; r < rings; ++r) {
    const double el = -0.5 * std::numbers::pi + (r + 0.5) * std::numbers::pi / rings;
    const int n =
        std::max(1, static_cast<int>(std::round(2.0 * std::numbers::pi * std::cos(el) / step)));
    for (int k = 0; k < n; ++k) {
      const double az = (k + 0.5 * (r % 2)) * 2.0 * std::numbers::pi / n;
      dirs.emplace_back(static_cast<float>(std::cos(el) * std::cos(az)),
                        static_cast<float>(std::cos(el) * std::sin(az)),
                        static_cast<float>(std::sin(el)));
    }
  }
  return dirs;
}

/// The drone's local obstacle map: sensed hits, one per small cell, bucketed in cells of the
/// keep-out distance so that a point within it lies in the 27 cells around a query.
class LocalMap {
 public:
  LocalMap(double keep_out_m, double spacing_m) : bucket_(keep_out_m), spacing_(spacing_m) {}

  void add(const Vec3d& p) {
    if (!seen_.insert(cell_key(p, spacing_)).second) return;
    buckets_[cell_key(p, bucket_)].push_back(static_cast<std::uint32_t>(points_.size()));
    points_.push_back(p);
  }
  std::size_t size() const { return points_.size(); }

  /// Nearest point among those with index ≥ `since` within the keep-out distance; returns
  /// whether one was found closer than `best_d2` (updated with it and its position).
  bool nearest(const Vec3d& q, std::size_t since, double& best_d2, Vec3d& best) const {
    bool found = false;
    for (int dz = -1; dz <= 1; ++dz) {
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dx = -1; dx <= 1; ++dx) {
          const Vec3d c = q + Vec3d(dx, dy, dz) * bucket_;
          const auto it = buckets_.find(cell_key(c, bucket_));
          if (it == buckets_.end()) continue;
          const auto& ids = it->second;
          for (auto k = ids.rbegin(); k != ids.rend() && *k >= since; ++k) {
            const double d2 = (points_[*k] - q).squaredNorm();
            if (d2 < best_d2) {
              best_d2 = d2;
              best = points_[*k];
              found = true;
            }
          }
        }
      }
    }
    return found;
  }

 private:
  double bucket_, spacing_;
  std::vector<Vec3d> points_;
  std::unordered_map<std::uint64_t, std::vector<std::uint32_t>> buckets_;
  std::unordered_set<std::uint64_t> seen_;
};

}  // namespace

NavGuardReport guard_trajectory(traj::DroneTrajectory& trajectory, const RayCaster& world,
                                const NavGuardParams& gp) {
  NavGuardReport report;
  auto& s = trajectory.samples;
  if (s.size() < 2) return report;
  const double keep_out = gp.safety_radius_m + gp.margin_m;
  LocalMap local(keep_out, gp.point_spacing_m);
  const std::vector<Vec3f> dirs = scan_directions(gp.step_deg);
  std::vector<Ray> rays(dirs.size());
  std::vector<Hit> hits(dirs.size());

  // Per sample: its nearest sensed point so far (squared distance, position) and how many of the
  // map's points that covers; a pushed sample is checked again against all of them.
  const std::size_t n = s.size();
  std::vector<double> best_d2(n, keep_out * keep_out);
  std::vector<Vec3d> best_p(n, Vec3d::Zero());
  std::vector<std::size_t> checked(n, 0);
  std::vector<Vec3d> shift(n, Vec3d::Zero());
  auto refresh = [&](std::size_t j) {
    local.nearest(s[j].p, checked[j], best_d2[j], best_p[j]);
    checked[j] = local.size();
  };
  auto reset = [&](std::size_t j) {
    best_d2[j] = keep_out * keep_out;
    checked[j] = 0;
  };

  const double t_begin = s.front().t_s, t_end = s.back().t_s;
  std::size_t i = 0;
  for (double t_scan = t_begin; t_scan <= t_end + 1e-9; t_scan += gp.scan_interval_s) {
    while (i + 1 < n && s[i].t_s < t_scan - 1e-9) ++i;
    // The scan, from where the drone is.
    const Vec3f origin = s[i].p.cast<float>();
    for (std::size_t k = 0; k < dirs.size(); ++k) {
      rays[k] = {origin, dirs[k], 0.f, static_cast<float>(gp.range_m)};
    }
    world.intersect(rays, hits);
    for (std::size_t k = 0; k < dirs.size(); ++k) {
      if (hits[k].hit()) local.add((origin + dirs[k] * hits[k].distance_m).cast<double>());
    }
    ++report.scans;

    // The unflown look-ahead: [t_scan + reaction, t_scan + lookahead].
    const double t_fixed = t_scan + gp.reaction_s;
    std::size_t lo = i;
    while (lo < n && s[lo].t_s < t_fixed) ++lo;
    std::size_t hi = lo;
    while (hi < n && s[hi].t_s <= t_scan + gp.lookahead_s) ++hi;
    if (lo >= hi) continue;
    bool clear = false;
    for (int push = 0; push <= gp.max_pushes; ++push) {
      std::size_t worst = n;
      double worst_d2 = keep_out * keep_out;
      for (std::size_t j = lo; j < hi; ++j) {
        refresh(j);
        if (best_d2[j] < worst_d2 - 1e-12) {
          worst_d2 = best_d2[j];
          worst = j;
        }
      }
      if (worst == n) {
        clear = true;
        break;
      }
      if (push == gp.max_pushes) break;
      // A bump along the path: the stretch of offending samples around the worst one moves
      // straight away from the worst one's nearest sensed point by what it lacks (plus 0.2 m, as
      // closer scans see more), and raised-cosine ramps on either side join it to the path.
      const double d = std::sqrt(worst_d2);
      Vec3d away = s[worst].p - best_p[worst];
      away = away.norm() > 1e-6 ? Vec3d(away / away.norm()) : Vec3d::UnitZ();
      const double amplitude = keep_out - d + 0.2;
      const Vec3d delta = away * amplitude;
      std::size_t first = worst, last = worst;
      while (first > lo && best_d2[first - 1] < keep_out * keep_out) --first;
      while (last + 1 < hi && best_d2[last + 1] < keep_out * keep_out) ++last;
      const double ramp =
          std::max(0.5, std::numbers::pi *
                            std::sqrt(amplitude / (2.0 * gp.ramp_accel_fraction * gp.a_max_mps2)));
      // The left ramp starts no earlier than the fixed part ends and lasts at least half a
      // second: when the offending stretch begins sooner, its first samples get part of the push.
      const double ta = std::max(s[first].t_s, t_fixed + 0.5);
      const double tb = std::max(s[last].t_s, ta);
      const double left = std::min(ramp, ta - t_fixed);
      for (std::size_t j = lo; j < n; ++j) {
        const double t = s[j].t_s;
        if (t < ta - left) continue;
        if (t > tb + ramp) break;
        double w = 1.0, w1 = 0.0, w2 = 0.0;
        if (t < ta || t > tb) {
          const double T = t < ta ? left : ramp;
          const double x = std::numbers::pi * (t < ta ? t - ta : t - tb) / T;
          w = 0.5 * (1.0 + std::cos(x));
          w1 = -0.5 * std::numbers::pi / T * std::sin(x);
          w2 = -0.5 * (std::numbers::pi / T) * (std::numbers::pi / T) * std::cos(x);
        }
        s[j].p += delta * w;
        s[j].v += delta * w1;
        s[j].a += delta * w2;
        shift[j] += delta * w;
        report.max_shift_m = std::max(report.max_shift_m, shift[j].norm());
        reset(j);
      }
      ++report.pushes;
    }
    if (!clear) ++report.unresolved;
  }
  report.points = local.size();
  trajectory.length_m = 0.0;
  for (std::size_t k = 1; k < n; ++k) trajectory.length_m += (s[k].p - s[k - 1].p).norm();
  return report;
}

}  // namespace sweepmap::sim
