// Candidate views, their visibility on the prior and the greedy set cover (views.hpp).
#include <sweepmap/map/distance_field.hpp>
#include <sweepmap/map/mesh.hpp>
#include <sweepmap/sim/raycaster.hpp>
#include <sweepmap/sweep/views.hpp>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <numbers>
#include <optional>
#include <queue>
#include <unordered_map>

namespace sweepmap::sweep {
namespace {

/// A hash grid over the groups' positions with cells of the resolution range, so a camera's
/// candidates are the 27 cells around it.
class GroupGrid {
 public:
  GroupGrid(std::span<const TargetGroup> g, double cell) : cell_(cell) {
    for (std::size_t i = 0; i < g.size(); ++i)
      cells_[key(g[i].position_m)].push_back(static_cast<int>(i));
  }
  template <class F>
  void near(const Vec3d& p, F&& f) const {
    const auto k = key(p);
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dz = -1; dz <= 1; ++dz) {
          auto it = cells_.find({k[0] + dx, k[1] + dy, k[2] + dz});
          if (it == cells_.end()) continue;
          for (int i : it->second) f(i);
        }
  }

 private:
  struct Hash {
    std::size_t operator()(const std::array<int, 3>& k) const {
      return (static_cast<std::size_t>(k[0]) * 73856093u) ^
             (static_cast<std::size_t>(k[1]) * 19349663u) ^
             (static_cast<std::size_t>(k[2]) * 83492791u);
    }
  };
  std::array<int, 3> key(const Vec3d& p) const {
    return {static_cast<int>(std::floor(p.x() / cell_)),
            static_cast<int>(std::floor(p.y() / cell_)),
            static_cast<int>(std::floor(p.z() / cell_))};
  }
  double cell_;
  std::unordered_map<std::array<int, 3>, std::vector<int>, Hash> cells_;
};

}  // namespace

struct PriorOccluder::Impl {
  std::optional<sim::RayCaster> caster;
};

PriorOccluder::PriorOccluder(const map::TsdfMap& prior) : impl_(std::make_unique<Impl>()) {
  const map::SurfaceMesh surface = map::extract_mesh(prior);
  if (surface.triangles.empty()) return;
  scene::TriangleMesh mesh;
  mesh.vertices = surface.vertices;
  mesh.triangles = surface.triangles;
  mesh.face_normals.reserve(surface.triangles.size());
  for (const auto& t : surface.triangles) {
    const Vec3f a = surface.vertices[t[0]], b = surface.vertices[t[1]], c = surface.vertices[t[2]];
    const Vec3f n = (b - a).cross(c - a);
    mesh.face_normals.push_back(n.norm() > 0.f ? Vec3f(n.normalized()) : Vec3f::UnitZ());
  }
  impl_->caster.emplace(mesh);
}

PriorOccluder::~PriorOccluder() = default;

bool PriorOccluder::clear(const Vec3d& from, const Vec3d& to, double end_gap_m) const {
  if (!impl_->caster) return true;
  const Vec3d d = to - from;
  const double dist = d.norm();
  if (dist <= end_gap_m) return true;
  return !impl_->caster->occluded(from.cast<float>(), (d / dist).cast<float>(), 0.f,
                                  static_cast<float>(dist - end_gap_m));
}

SightTest PriorOccluder::sight_test(double end_gap_m) const {
  return
      [this, end_gap_m](const Vec3d& from, const Vec3d& to) { return clear(from, to, end_gap_m); };
}

SightTest field_sight(const map::DistanceField& field, double min_distance_m, double end_gap_m) {
  return [&field, min_distance_m, end_gap_m](const Vec3d& from, const Vec3d& to) {
    const Vec3d d = to - from;
    const double dist = d.norm(), end = dist - end_gap_m;
    if (end <= 0.0) return true;
    const Vec3d dir = d / dist;
    const double min_step = 0.5 * min_distance_m;
    for (double t = 0.0; t < end;) {
      const auto q = field.query(from + dir * t);
      if (!q || q->distance_m < min_distance_m) return false;
      t += std::max(q->distance_m - 0.5 * min_distance_m, min_step);
    }
    return true;
  };
}

SightTest field_sight_near_unknown(const map::DistanceField& planning,
                                   const map::DistanceField& surfaces, double min_distance_m,
                                   double end_gap_m, double unknown_m) {
  if (unknown_m <= end_gap_m) return field_sight(planning, min_distance_m, end_gap_m);
  SightTest far = field_sight(planning, min_distance_m, unknown_m);
  return [far = std::move(far), &surfaces, min_distance_m, end_gap_m, unknown_m](const Vec3d& from,
                                                                                 const Vec3d& to) {
    if (!far(from, to)) return false;
    const Vec3d d = to - from;
    const double dist = d.norm();
    if (dist <= end_gap_m) return true;
    const Vec3d dir = d / dist;
    // Steps of half the blocking distance: a surface the prior saw cannot fall between two.
    const double step = 0.5 * min_distance_m;
    for (double t = std::max(0.0, dist - unknown_m); t < dist - end_gap_m; t += step) {
      const auto q = surfaces.query(from + dir * t);
      if (q && q->distance_m < min_distance_m) return false;
    }
    return true;
  };
}

std::vector<TargetGroup> group_targets(std::span<const Vec3d> positions,
                                       std::span<const Vec3d> normals,
                                       std::span<const double> weights, double cell_m) {
  std::map<std::array<int, 4>, TargetGroup> groups;  // ordered: deterministic
  for (std::size_t i = 0; i < positions.size(); ++i) {
    const Vec3d& n = normals[i];
    const double w = weights.empty() ? 1.0 : weights[i];
    int axis = 0;
    n.cwiseAbs().maxCoeff(&axis);
    const int face = axis * 2 + (n[axis] < 0 ? 1 : 0);
    const std::array<int, 4> key{static_cast<int>(std::floor(positions[i].x() / cell_m)),
                                 static_cast<int>(std::floor(positions[i].y() / cell_m)),
                                 static_cast<int>(std::floor(positions[i].z() / cell_m)), face};
    auto [it, fresh] = groups.try_emplace(key);
    TargetGroup& g = it->second;
    if (fresh) g.normal = Vec3d::Zero();
    g.position_m += positions[i] * w;
    g.normal += n * w;
    g.weight += w;
  }
  std::vector<TargetGroup> out;
  out.reserve(groups.size());
  for (auto& [key, g] : groups) {
    if (g.weight <= 0.0 || g.normal.norm() < 1e-9) continue;
    g.position_m /= g.weight;
    g.normal.normalize();
    out.push_back(g);
  }
  return out;
}

std::vector<TargetGroup> regroup(std::span<const TargetGroup> groups, double cell_m,
                                 std::span<const std::uint8_t> only) {
  std::vector<Vec3d> p, n;
  std::vector<double> w;
  for (std::size_t i = 0; i < groups.size(); ++i) {
    if (!only.empty() && !only[i]) continue;
    p.push_back(groups[i].position_m);
    n.push_back(groups[i].normal);
    w.push_back(groups[i].weight);
  }
  return group_targets(p, n, w, cell_m);
}

bool level_pass_clear(const map::DistanceField& field, const Vec3d& centre, double half_length_m,
                      double clearance_m) {
  const double need = clearance_m + 0.25 * half_length_m;
  const auto clear = [&](const Vec3d& q) {
    const auto d = field.query(q);
    return d && d->distance_m >= need;
  };
  if (!clear(centre)) return false;
  for (int k = 0; k < 16; ++k) {
    const double a = k * std::numbers::pi / 8.0;
    const Vec3d u(std::cos(a), std::sin(a), 0.0);
    for (int i = 1; i <= 4; ++i)
      if (!clear(centre + u * (0.25 * i * half_length_m))) return false;
  }
  return true;
}

std::vector<CandidateView> candidate_views(std::span<const TargetGroup> seeds,
                                           const ViewParams& params, const PlaceTest& admissible) {
  std::vector<CandidateView> views;
  // The first admissible stand-off along `dir` becomes the seed's view, looking back along it.
  auto place = [&](const TargetGroup& s, const Vec3d& dir) {
    for (const double d : params.standoffs_m) {
      const Vec3d c = s.position_m + dir * d;
      if (c.z() < params.min_z_m || c.z() > params.max_z_m || !admissible(c)) continue;
      CandidateView v;
      v.pose.position_m = c;
      const Vec3d look = -dir;
      v.pose.body_yaw_deg =
          look.head<2>().norm() > 1e-6 ? rad2deg(std::atan2(look.y(), look.x())) : 0.0;
      v.pose.gimbal_yaw_deg = 0.0;
      v.pose.gimbal_pitch_deg = std::clamp(rad2deg(std::asin(std::clamp(look.z(), -1.0, 1.0))),
                                           params.min_pitch_deg, params.max_pitch_deg);
      views.push_back(std::move(v));
      return true;
    }
    return false;
  };
  for (const auto& s : seeds) {
    const double level = s.normal.head<2>().norm();
    const double elevation = std::atan2(s.normal.z(), level);
    for (const double lift : params.lifts_deg) {
      Vec3d dir = s.normal;
      if (lift != 0.0) {
        // A vertical normal has no azimuth to keep, and a raise past the vertical is not one.
        const double e = elevation + deg2rad(lift);
        if (level < 1e-3 || e > deg2rad(89.0)) continue;
        dir << s.normal.x() / level * std::cos(e), s.normal.y() / level * std::cos(e), std::sin(e);
      }
      if (place(s, dir)) break;
    }
  }
  return views;
}

bool sees_well(const sim::CameraPose& pose, const TargetGroup& g, const ViewParams& params,
               const SightTest& sight) {
  const Vec3d c = pose.position_m;
  const Vec3d d = g.position_m - c;
  const double dist = d.norm();
  if (dist > params.range_m || dist <= params.near_m) return false;
  if (-d.dot(g.normal) / dist < std::cos(deg2rad(params.theta_t_deg))) return false;
  double u = 0.0, w = 0.0, depth = 0.0;
  if (!sim::project(params.camera, pose, g.position_m, u, w, depth) ||
      !sim::inside_image(params.camera, u, w)) {
    return false;
  }
  return sight(c, g.position_m);
}

void compute_visibility(std::span<CandidateView> views, std::span<const TargetGroup> groups,
                        const ViewParams& params, const SightTest& sight,
                        std::span<const std::uint8_t> eligible) {
  const GroupGrid grid(groups, params.range_m);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, views.size()), [&](const auto& rg) {
    for (std::size_t v = rg.begin(); v != rg.end(); ++v) {
      CandidateView& view = views[v];
      view.sees.clear();
      grid.near(view.pose.position_m, [&](int i) {
        if (!eligible.empty() && !eligible[i]) return;
        if (sees_well(view.pose, groups[i], params, sight)) view.sees.push_back(i);
      });
      std::sort(view.sees.begin(), view.sees.end());
    }
  });
}

void mark_seen(std::span<const sim::CameraPose> poses, std::span<const TargetGroup> groups,
               const ViewParams& params, const SightTest& sight, std::vector<std::uint8_t>& seen) {
  seen.resize(groups.size(), 0);
  std::vector<CandidateView> views(poses.size());
  for (std::size_t i = 0; i < poses.size(); ++i) views[i].pose = poses[i];
  std::vector<std::uint8_t> unseen(groups.size());
  for (std::size_t i = 0; i < groups.size(); ++i) unseen[i] = seen[i] ? 0 : 1;
  compute_visibility(views, groups, params, sight, unseen);
  for (const auto& v : views)
    for (int i : v.sees) seen[i] = 1;
}

Cover greedy_cover(std::span<const CandidateView> views, std::span<const TargetGroup> groups,
                   std::vector<std::uint8_t>& covered, const CoverParams& params) {
  Cover out;
  covered.resize(groups.size(), 0);
  {
    std::vector<std::uint8_t> seeable(groups.size(), 0);
    for (const auto& v : views)
      for (int i : v.sees) seeable[i] = 1;
    for (std::size_t i = 0; i < groups.size(); ++i) {
      if (covered[i]) continue;
      out.total += groups[i].weight;
      if (seeable[i]) out.coverable += groups[i].weight;
    }
  }
  auto gain_of = [&](const CandidateView& v) {
    double g = 0.0;
    for (int i : v.sees) g += covered[i] ? 0.0 : groups[i].weight;
    return g;
  };
  // A view's gain only drops as groups get covered, so a stale entry is re-scored when popped.
  std::priority_queue<std::pair<double, int>> queue;  // (gain, −index)
  for (std::size_t v = 0; v < views.size(); ++v)
    queue.push({gain_of(views[v]), -static_cast<int>(v)});
  const double min_gain = std::max(params.min_gain * out.total, params.min_gain_weight);
  while (!queue.empty() && static_cast<int>(out.chosen.size()) < params.max_views &&
         out.got < params.goal_fraction * out.coverable) {
    const auto [stale, neg] = queue.top();
    queue.pop();
    const int v = -neg;
    const double g = gain_of(views[v]);
    if (g < stale - 1e-9) {
      queue.push({g, neg});
      continue;
    }
    if (g < min_gain || g <= 0.0) break;
    out.chosen.push_back(v);
    for (int i : views[v].sees) covered[i] = 1;
    out.got += g;
  }
  return out;
}

}  // namespace sweepmap::sweep
