// Sweeps per cluster: principal axis, half length and height (4.9–4.11), stand-off (4.12) with
// the safety inflation and the R cap (stacked passes), ESDF checks of the segment and of the
// line of sight with rotation of the observation direction, the in-view fraction by
// construction.
#include <sweepmap/core/error.hpp>
#include <sweepmap/map/esdf.hpp>
#include <sweepmap/sweep/sweep.hpp>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <Eigen/Eigenvalues>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <optional>
#include <typeinfo>

namespace sweepmap::sweep {
namespace {

/// Camera orientation looking along `view`; `axis` fixes the yaw when looking straight up/down.
struct Aim {
  double pitch_deg = 0.0, yaw_deg = 0.0;
};

Aim aim_along(const Vec3d& view, const Vec3d& axis) {
  Aim a;
  a.pitch_deg = rad2deg(std::asin(std::clamp(view.z(), -1.0, 1.0)));
  const double h = std::hypot(view.x(), view.y());
  if (h > 0.05) {
    a.yaw_deg = rad2deg(std::atan2(view.y(), view.x()));
  } else {
    // right = (sin y, −cos y, 0) along the sweep axis: the across-sweep FoV is the vertical one.
    a.yaw_deg = rad2deg(std::atan2(axis.x(), -axis.y()));
  }
  return a;
}

sim::CameraPose pose_of(const Vec3d& p, const Aim& a) {
  sim::CameraPose pose;
  pose.position_m = p;
  pose.body_yaw_deg = 0.0;
  pose.gimbal_yaw_deg = a.yaw_deg;
  pose.gimbal_pitch_deg = a.pitch_deg;
  return pose;
}

/// Distances sampled along one line of the checks: on the ESDF, Esdf::distance (query()'s value
/// without the gradient the checks do not use) through a block cache, as the samples of a line
/// fall in the same few blocks; any other field (a subclass too) is asked directly.
class LineSampler {
 public:
  /// `cache`: a block cache to use instead of the sampler's own (it outlives the sampler).
  explicit LineSampler(const map::DistanceField& field, map::EsdfBlockCache* cache = nullptr)
      : field_(field),
        esdf_(typeid(field) == typeid(map::Esdf) ? static_cast<const map::Esdf*>(&field) : nullptr),
        cache_(cache ? cache : &own_) {}

  std::optional<double> distance(const Vec3d& p) {
    if (esdf_) return esdf_->distance(p, *cache_);
    const auto s = field_.query(p);
    return s ? std::optional<double>(s->distance_m) : std::nullopt;
  }

 private:
  const map::DistanceField& field_;
  const map::Esdf* esdf_;
  map::EsdfBlockCache own_;
  map::EsdfBlockCache* cache_;
};

struct Checker {
  const map::DistanceField& field;
  double step, safety, vs;
  /// One task's block cache, kept across its lines (they stay near one cluster); null: each
  /// line has its own.
  map::EsdfBlockCache* cache = nullptr;

  /// Smallest distance along the segment (−inf when it crosses unknown space).
  double segment_clearance(const Vec3d& a, const Vec3d& b) const {
    const double len = (b - a).norm();
    const int n = std::max(1, static_cast<int>(std::ceil(len / step)));
    double best = std::numeric_limits<double>::infinity();
    LineSampler sampler(field, cache);
    for (int i = 0; i <= n; ++i) {
      const auto d = sampler.distance(a + (b - a) * (static_cast<double>(i) / n));
      if (!d) return -std::numeric_limits<double>::infinity();
      best = std::min(best, *d);
    }
    return best;
  }
  /// Line of sight from the camera to a surface point, ignoring the last `stop_m` (the target's
  /// own surface) and treating unknown space as transparent.
  bool sight_clear(const Vec3d& cam, const Vec3d& target, double stop_m) const {
    const Vec3d d = target - cam;
    const double len = d.norm() - stop_m;
    if (len <= 0.0) return true;
    const Vec3d u = d.normalized();
    LineSampler sampler(field, cache);
    for (double t = 0.0; t <= len; t += step) {
      const auto s = sampler.distance(cam + u * t);
      if (s && *s < 0.25 * vs) return false;
    }
    return true;
  }
};

/// Geometry of one cluster (4.9–4.11), centred on the middle of its extent.
struct Frame {
  Vec3d centre, n, l, h;
  double half_len = 0.0, half_h = 0.0;
  double hmin = 0.0, hmax = 0.0;
};

Frame frame_of(const cluster::Cluster& c, std::span<const Vec3d> p, const SweepParams& P) {
  Frame f;
  f.n = c.mean_normal;
  if (P.fit_plane_normal) {
    // The members' plane (smallest spread of their positions) when it agrees with the mean
    // normal: the frontier normals of unobserved voxels are noisy, their positions less so.
    Eigen::Matrix3d cov3 = Eigen::Matrix3d::Zero();
    for (const auto m : c.members) {
      const Vec3d q = p[m] - c.centroid;
      cov3 += q * q.transpose();
    }
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es3(cov3);
    Vec3d fit = es3.eigenvectors().col(0);
    if (fit.dot(c.mean_normal) < 0.0) fit = -fit;
    const auto ev = es3.eigenvalues();
    if (fit.dot(c.mean_normal) > std::cos(deg2rad(P.plane_fit_max_deg)) && ev(0) < 0.25 * ev(1))
      f.n = fit.normalized();
  }
  const Eigen::Matrix3d proj = Eigen::Matrix3d::Identity() - f.n * f.n.transpose();
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto m : c.members) {
    const Vec3d q = proj * (p[m] - c.centroid);
    cov += q * q.transpose();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(cov);
  Vec3d l = proj * es.eigenvectors().col(2);  // largest spread ⟂ n
  if (l.norm() < 1e-9) l = f.n.unitOrthogonal();
  l.normalize();
  if (l.dot(Vec3d(1.0, 1e-3, 1e-6)) < 0.0) l = -l;  // a fixed sign: deterministic output
  f.l = l;
  f.h = l.cross(f.n).normalized();  // 4.10
  double lmin = 1e300, lmax = -1e300, hmin = 1e300, hmax = -1e300;
  for (const auto m : c.members) {
    const Vec3d q = p[m] - c.centroid;
    lmin = std::min(lmin, l.dot(q));
    lmax = std::max(lmax, l.dot(q));
    hmin = std::min(hmin, f.h.dot(q));
    hmax = std::max(hmax, f.h.dot(q));
  }
  f.centre = c.centroid + l * (0.5 * (lmin + lmax)) + f.h * (0.5 * (hmin + hmax));
  f.half_len = 0.5 * (lmax - lmin);  // 4.9 about the middle of the extent
  f.half_h = 0.5 * (hmax - hmin);    // 4.11
  f.hmin = hmin - 0.5 * (hmin + hmax);
  f.hmax = hmax - 0.5 * (hmin + hmax);
  return f;
}

/// Stand-off factor k: d_o = h*·k covers the half height with the camera looking along `view`.
double fov_factor(const Vec3d& view, const Vec3d& l, const Vec3d& h,
                  const sim::CameraIntrinsics& cam) {
  const Eigen::Matrix3d r = pose_of(Vec3d::Zero(), aim_along(view, l)).rotation();
  const double a = std::abs(h.dot(r.col(0))), b = std::abs(h.dot(r.col(1)));
  return std::max(a / std::tan(0.5 * deg2rad(cam.hfov_deg)),
                  b / std::tan(0.5 * deg2rad(cam.vfov_deg)));
}

Vec3d rotate(const Vec3d& v, const Vec3d& axis, double deg) {
  return Eigen::AngleAxisd(deg2rad(deg), axis) * v;
}

struct PassResult {
  bool ok = false;
  std::vector<Sweep> s;  ///< one sweep, or the free pieces of a line that is blocked in places
  std::string reason;
};

/// The pieces of the line a + t·(b − a), t ∈ [0, 1], whose every sample keeps `clearance` (as
/// [t0, t1] pairs), each at least `min_len_m` long.
std::vector<std::pair<double, double>> free_pieces(const Checker& chk, const Vec3d& a,
                                                   const Vec3d& b, double clearance,
                                                   double min_len_m) {
  std::vector<std::pair<double, double>> out;
  const double len = (b - a).norm();
  const int n = std::max(1, static_cast<int>(std::ceil(len / chk.step)));
  int start = -1;
  LineSampler sampler(chk.field, chk.cache);
  auto close = [&](int last) {
    if (start < 0) return;
    const double t0 = static_cast<double>(start) / n, t1 = static_cast<double>(last) / n;
    if ((t1 - t0) * len >= min_len_m) out.emplace_back(t0, t1);
    start = -1;
  };
  for (int i = 0; i <= n; ++i) {
    const auto q = sampler.distance(a + (b - a) * (static_cast<double>(i) / n));
    const bool ok = q && *q >= clearance;
    if (ok && start < 0) start = i;
    if (!ok) close(i - 1);
  }
  close(n);
  return out;
}

/// Fills the sweep fields of a pass flown along [a, b] looking along `view`.
Sweep make_pass(const Frame& f, const Vec3d& a, const Vec3d& b, const Vec3d& view, double angle,
                double standoff, double clear) {
  Sweep s;
  s.entry_m = a;
  s.exit_m = b;
  s.normal = f.n;
  s.view_dir = view;
  s.axis = f.l;
  s.half_length_m = 0.5 * (b - a).norm();
  s.half_height_m = f.half_h;
  s.standoff_m = standoff;
  s.rotation_deg = angle;
  s.min_clearance_m = clear;
  const Aim aim = aim_along(view, f.l);
  s.gimbal_pitch_deg = aim.pitch_deg;
  s.camera_yaw_deg = aim.yaw_deg;
  const double body =
      std::hypot(f.l.x(), f.l.y()) > 0.05 ? rad2deg(std::atan2(f.l.y(), f.l.x())) : aim.yaw_deg;
  double gy = aim.yaw_deg - body;
  while (gy > 180.0) gy -= 360.0;
  while (gy <= -180.0) gy += 360.0;
  s.gimbal_yaw_deg = gy;
  return s;
}

/// Places one pass: centre on the surface, half length, stand-off; rotates when blocked. When
/// no direction gives a line that is free over its whole length (a ground pass crossing
/// buildings, a facade pass meeting an awning), the free pieces of the line that keeps the most
/// free length are flown as separate sweeps.
PassResult place_pass(const Frame& f, const Vec3d& centre, const std::vector<double>& standoffs,
                      const SweepParams& P, const Checker& chk) {
  PassResult r;
  const Vec3d base_view = -f.n;
  std::vector<std::pair<Vec3d, double>> candidates{{base_view, 0.0}};
  for (double a = P.rotation_step_deg; a <= P.max_rotation_deg + 1e-9; a += P.rotation_step_deg) {
    // "Up" first: the rotation about l that lifts the camera (−view gains height).
    Vec3d up = rotate(base_view, f.l, a), down = rotate(base_view, f.l, -a);
    if ((-up).z() < (-down).z()) std::swap(up, down);
    candidates.push_back({up, a});
    candidates.push_back({rotate(base_view, f.h, a), a});
    candidates.push_back({rotate(base_view, f.h, -a), a});
    candidates.push_back({down, a});
  }
  const double half = std::max(f.half_len, P.min_half_length_m);
  // A piece shorter than this is not worth a sweep's run-in and braking.
  const double min_piece = std::max(P.min_piece_m, 2.0 * P.min_half_length_m);
  bool segment_ever_free = false;
  struct Split {
    double free_len = 0.0;
    Vec3d view = Vec3d::Zero();
    double angle = 0.0, standoff = 0.0;
    std::vector<std::pair<Vec3d, Vec3d>> pieces;
  } best;
  // Sight from the line to the surface abreast of it at line parameter s ∈ [−1, 1].
  auto sight = [&](const Vec3d& mid, double s) {
    return chk.sight_clear(mid + f.l * (s * f.half_len), centre + f.l * (s * f.half_len),
                           2.0 * chk.vs);
  };
  for (const double standoff : standoffs)
    for (const auto& [view, angle] : candidates) {
      const Vec3d mid = centre - view * standoff;
      const Vec3d a = mid - f.l * half, b = mid + f.l * half;
      const double clear = chk.segment_clearance(a, b);
      if (clear < P.safety_radius_m) {
        if (!P.split_blocked_passes || f.half_len <= 0.0) continue;
        Split cand;
        cand.view = view;
        cand.angle = angle;
        cand.standoff = standoff;
        for (const auto& [t0, t1] : free_pieces(chk, a, b, P.safety_radius_m, min_piece)) {
          // Sight at both ends and the middle of the piece, mapped to the line's parameter.
          const double s0 = 2.0 * t0 - 1.0, s1 = 2.0 * t1 - 1.0;
          if (!sight(mid, s0) || !sight(mid, 0.5 * (s0 + s1)) || !sight(mid, s1)) continue;
          cand.pieces.emplace_back(a + (b - a) * t0, a + (b - a) * t1);
          cand.free_len += (t1 - t0) * (b - a).norm();
        }
        if (cand.free_len > best.free_len + 1e-9) best = std::move(cand);
        continue;
      }
      segment_ever_free = true;
      if (!sight(mid, -1.0) || !sight(mid, 0.0) || !sight(mid, 1.0)) continue;
      r.s.push_back(make_pass(f, a, b, view, angle, standoff, clear));
      r.ok = true;
      return r;
    }
  if (!best.pieces.empty()) {
    for (const auto& [a, b] : best.pieces)
      r.s.push_back(
          make_pass(f, a, b, best.view, best.angle, best.standoff, chk.segment_clearance(a, b)));
    r.ok = true;
    return r;
  }
  r.reason = segment_ever_free ? "line of sight blocked for every observation direction tried"
                               : "segment within the safety radius (or in unknown space) for "
                                 "every observation direction tried";
  return r;
}

/// Fraction of the pass's targets inside the frustum, within R and unoccluded from the point
/// of the line abreast of them (at most `cap` targets checked, evenly strided).
double in_view_fraction(const Sweep& s, const std::vector<std::uint32_t>& members,
                        std::span<const Vec3d> p, const SweepParams& P, const Checker& chk) {
  if (members.empty()) return 0.0;
  constexpr std::size_t cap = 256;
  const std::size_t stride = std::max<std::size_t>(1, members.size() / cap);
  const Vec3d mid = 0.5 * (s.entry_m + s.exit_m);
  const Aim aim{s.gimbal_pitch_deg, s.camera_yaw_deg};
  const double range = P.range_m();
  std::size_t seen = 0, checked = 0;
  for (std::size_t k = 0; k < members.size(); k += stride) {
    const Vec3d& q = p[members[k]];
    const double t = std::clamp(s.axis.dot(q - mid), -s.half_length_m, s.half_length_m);
    const Vec3d cam = mid + s.axis * t;
    ++checked;
    double u = 0, v = 0, z = 0;
    if (!sim::project(P.camera, pose_of(cam, aim), q, u, v, z)) continue;
    if (!sim::inside_image(P.camera, u, v) || (q - cam).norm() > range) continue;
    if (!chk.sight_clear(cam, q, 2.0 * chk.vs)) continue;
    ++seen;
  }
  return static_cast<double>(seen) / static_cast<double>(checked);
}

struct ClusterSweeps {
  std::vector<Sweep> sweeps;
  std::vector<Unplaced> unplaced;
  std::size_t seen_targets = 0;
};

ClusterSweeps sweeps_of(const cluster::Cluster& c, std::span<const Vec3d> p, double vs,
                        const SweepParams& P, const Checker& chk) {
  ClusterSweeps out;
  const Frame f = frame_of(c, p, P);
  const double k = fov_factor(-f.n, f.l, f.h, P.camera);
  const double inflation = P.inflation_voxels * vs;
  const double floor_m = std::max(P.min_standoff_m, P.safety_radius_m + vs);
  const double cap = P.range_m() - P.range_margin_m;
  double standoff = std::max(f.half_h * k + inflation, floor_m);  // 4.12 + inflation
  int passes = 1;
  double pass_half = f.half_h;
  if (standoff > cap) {
    // Stacked passes: each covers a band of half height pass_half at the capped stand-off.
    standoff = std::max(cap, floor_m);
    pass_half = std::max(standoff - inflation, 0.5 * standoff) / k;
    const double band = 2.0 * pass_half, step = band * (1.0 - P.pass_overlap);
    passes = 1 + static_cast<int>(std::ceil(std::max(0.0, 2.0 * f.half_h - band) / step - 1e-9));
  }
  std::vector<double> offsets(passes, 0.0);
  if (passes > 1)
    for (int i = 0; i < passes; ++i)
      offsets[i] = (f.hmin + pass_half) +
                   (f.hmax - f.hmin - 2.0 * pass_half) * i / static_cast<double>(passes - 1);
  // Members to passes: the nearest pass centre along h.
  std::vector<std::vector<std::uint32_t>> share(passes);
  for (const auto m : c.members) {
    const double y = f.h.dot(p[m] - f.centre);
    int best = 0;
    for (int i = 1; i < passes; ++i)
      if (std::abs(y - offsets[i]) < std::abs(y - offsets[best])) best = i;
    share[best].push_back(m);
  }
  for (int i = 0; i < passes; ++i) {
    // Blocked at the full stand-off in every direction: back off without the inflation, then
    // to half of that (the in-view fraction reports what the closer pass still sees).
    std::vector<double> standoffs{standoff};
    for (const double s : {standoff - inflation, 0.5 * (standoff - inflation)})
      if (s >= floor_m && s < standoffs.back() - 1e-9) standoffs.push_back(s);
    PassResult r = place_pass(f, f.centre + f.h * offsets[i], standoffs, P, chk);
    if (!r.ok) {
      out.unplaced.push_back({c.id, i, r.reason});
      continue;
    }
    // Members to pieces: the nearest piece along l.
    std::vector<std::vector<std::uint32_t>> piece_share(r.s.size());
    for (const auto m : share[i]) {
      std::size_t nearest = 0;
      double gap_best = std::numeric_limits<double>::infinity();
      for (std::size_t j = 0; j < r.s.size(); ++j) {
        const Vec3d mid = 0.5 * (r.s[j].entry_m + r.s[j].exit_m);
        const double gap = std::max(0.0, std::abs(f.l.dot(p[m] - mid)) - r.s[j].half_length_m);
        if (gap < gap_best) {
          gap_best = gap;
          nearest = j;
        }
      }
      piece_share[nearest].push_back(m);
    }
    for (std::size_t j = 0; j < r.s.size(); ++j) {
      Sweep& s = r.s[j];
      s.cluster = c.id;
      s.pass = i;
      s.passes = passes;
      const Vec3d mid = 0.5 * (s.entry_m + s.exit_m);
      s.centroid_m = f.centre + f.h * offsets[i] + f.l * f.l.dot(mid - f.centre);
      s.targets = piece_share[j].size();
      s.targets_in_view = in_view_fraction(s, piece_share[j], p, P, chk);
      if (s.targets_in_view < P.min_in_view) {
        out.unplaced.push_back({c.id, i, "too few of its targets in view from the line"});
        continue;
      }
      out.sweeps.push_back(s);
    }
  }
  // Passes that found their free line in the same place (rotated towards the same street) are
  // flown once: a pass whose line runs within a few metres of a kept one's, looking the same
  // way, is dropped (the one seeing more targets is kept).
  std::vector<std::size_t> order(out.sweeps.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  auto seen = [&](const Sweep& s) { return s.targets_in_view * static_cast<double>(s.targets); };
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    return seen(out.sweeps[a]) > seen(out.sweeps[b]);
  });
  std::vector<Sweep> kept;
  for (const std::size_t i : order) {
    const Sweep& s = out.sweeps[i];
    bool duplicate = false;
    for (const Sweep& o : kept) {
      const double near =
          std::max(P.duplicate_distance_m, 0.25 * std::min(s.standoff_m, o.standoff_m));
      if (s.view_dir.dot(o.view_dir) < std::cos(deg2rad(15.0))) continue;
      if (point_segment_distance(s.entry_m, o.entry_m, o.exit_m) < near &&
          point_segment_distance(s.exit_m, o.entry_m, o.exit_m) < near) {
        duplicate = true;
        break;
      }
    }
    if (duplicate) {
      out.unplaced.push_back({c.id, s.pass, "flown by another pass of its cluster"});
      continue;
    }
    kept.push_back(s);
  }
  std::sort(kept.begin(), kept.end(), [](const Sweep& a, const Sweep& b) {
    return a.pass != b.pass ? a.pass < b.pass : a.entry_m.dot(a.axis) < b.entry_m.dot(b.axis);
  });
  out.sweeps = std::move(kept);
  for (const Sweep& s : out.sweeps)
    out.seen_targets += static_cast<std::size_t>(std::lround(s.targets_in_view * s.targets));
  return out;
}

}  // namespace

SweepSet make_sweeps(const cluster::Clustering& c, std::span<const Vec3d> positions,
                     std::span<const Vec3f> /*normals*/, double voxel_size_m,
                     const map::DistanceField& field, const SweepParams& params) {
  if (!(voxel_size_m > 0.0)) throw InputError("make_sweeps: voxel size must be positive");
  if (!(params.gsd_m > 0.0) || !(params.rotation_step_deg > 0.0) || params.pass_overlap < 0.0 ||
      params.pass_overlap >= 1.0)
    throw InputError(
        "make_sweeps: gsd_m and rotation_step_deg must be positive and "
        "pass_overlap in [0, 1)");
  const auto t0 = std::chrono::steady_clock::now();
  const Checker chk{field, params.sample_step_m > 0.0 ? params.sample_step_m : voxel_size_m,
                    params.safety_radius_m, voxel_size_m};
  std::vector<ClusterSweeps> per(c.clusters.size());
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, c.clusters.size(), 1),
                    [&](const tbb::blocked_range<std::size_t>& r) {
                      map::EsdfBlockCache cache;
                      Checker local = chk;
                      local.cache = &cache;
                      for (std::size_t i = r.begin(); i < r.end(); ++i)
                        per[i] = sweeps_of(c.clusters[i], positions, voxel_size_m, params, local);
                    });
  SweepSet out;
  std::size_t seen = 0, total = 0;
  for (std::size_t i = 0; i < per.size(); ++i) {
    total += c.clusters[i].members.size();
    seen += per[i].seen_targets;
    for (auto& s : per[i].sweeps) {
      s.id = static_cast<int>(out.sweeps.size());
      out.sweeps.push_back(s);
    }
    out.unplaced.insert(out.unplaced.end(), per[i].unplaced.begin(), per[i].unplaced.end());
  }
  out.targets_in_view = total ? static_cast<double>(seen) / static_cast<double>(total) : 0.0;
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

}  // namespace sweepmap::sweep
