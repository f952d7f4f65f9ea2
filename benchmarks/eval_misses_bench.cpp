// Why a plan misses what it misses: runs `sweepmap plan`'s mission on a scene and sorts every
// observable sample it leaves uncovered by what the planner knew about it, so the work left on a
// scene can be aimed at the cause that holds the most coverage.
//
//   build/bin/eval_misses_bench SCENE [--drones K] [--seed N] [--config FILE] [--stride S]
//                               [--ply FILE]
//
// The mission is Mission::run with the CLI's defaults (--no-fine; the config file as
// `sweepmap plan --config` reads it). Every S-th uncovered sample (default 1) is sorted by round
// 1's analysis of the prior, in this order (with `plan.sweep_rounds` > 1 in the config: round 1's
// analysis, every round's photos and the last round's planning field):
// - "prior: well observed": the nearest analysis voxel within 1.5 voxels is a surface the recon saw
//   well on the prior, so nothing was planned for it.
// - "target seen on the prior": the nearest such voxel is a target (poorly observed or accessible
//   unobserved) that a plan photo sees well on the prior (the planner's own test: incidence below
//   θ_t to the prior's normal, within R, inside the image, a clear line of sight on the planning
//   field). Among the photos that do, the one that fails the fewest of the scorer's tests against
//   the truth names why the sample stays uncovered: incidence (the true normal is not the prior's),
//   occlusion (the truth blocks the line), range, image; "several" when no photo fails only one.
// - "target no photo sees": a target that no plan photo sees on the prior (no task was placed or
//   kept for it).
// - "no prior surface, a known-free view": no analysis voxel within 1.5 voxels, but a camera
//   position in known free air keeping the planning distance (the planning field, where unknown
//   space counts as a surface) sees the sample well in the truth: along one of 200 directions in
//   the 45° cone on either side of its surface, unoccluded, within R, every 0.5 m. "A pass can
//   fly" when a gap view's level 2 m pass through it keeps that distance too
//   (sweep::level_pass_clear), "point only" when only the point does (a layer of air thinner than
//   a pass needs, such as between the ground and a shadow).
// - "no prior surface, unknown air only": neither; only a flight into air the prior never saw (or
//   nothing: see eval_coverable_bench for the ceiling from reachable air) could see it.
// Figures are percentages of all observable samples, so the rows add up to 100 % − coverage.
// --ply writes the sorted samples (in the scene file's frame) coloured by cause, and the covered
// ones in light grey, to look at them in a viewer; the colours are listed with the figures.
#include <sweepmap/io/ply.hpp>
#include <sweepmap/pipeline/execution.hpp>
#include <sweepmap/pipeline/mission.hpp>
#include <sweepmap/pipeline/params.hpp>
#include <sweepmap/scene/load.hpp>
#include <sweepmap/sim/camera_model.hpp>
#include <sweepmap/sim/raycaster.hpp>
#include <sweepmap/sweep/views.hpp>

#include <tbb/parallel_for.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <string>
#include <unordered_map>
#include <vector>

namespace {

using namespace sweepmap;

enum Cause : int {
  kWell,
  kSeenIncidence,
  kSeenOcclusion,
  kSeenRange,
  kSeenImage,
  kSeenSeveral,
  kNotSeen,
  kKnownPass,
  kKnownPoint,
  kUnknownOnly,
  kCauses
};

constexpr std::array<const char*, kCauses> kNames{
    "prior: well observed",
    "target seen on the prior; truth fails: incidence",
    "target seen on the prior; truth fails: occlusion",
    "target seen on the prior; truth fails: range",
    "target seen on the prior; truth fails: image",
    "target seen on the prior; truth fails: several",
    "target no photo sees on the prior",
    "no prior surface, a known-free view a pass can fly",
    "no prior surface, a known-free view point only",
    "no prior surface, unknown air only"};

constexpr std::array<io::Rgb, kCauses> kColors{{{0, 160, 0},
                                                {255, 140, 0},
                                                {160, 80, 0},
                                                {255, 220, 0},
                                                {200, 200, 200},
                                                {120, 60, 20},
                                                {255, 0, 255},
                                                {0, 120, 255},
                                                {0, 220, 220},
                                                {220, 0, 0}}};

/// Unit directions in the cone of half angle 44° around +z (a Fibonacci spiral).
std::vector<Vec3d> cone_directions(int n) {
  std::vector<Vec3d> out;
  const double c = std::cos(deg2rad(44.0));
  for (int i = 0; i < n; ++i) {
    const double z = 1.0 - (1.0 - c) * (i + 0.5) / n;
    const double phi = i * 2.399963229728653, s = std::sqrt(1.0 - z * z);
    out.emplace_back(s * std::cos(phi), s * std::sin(phi), z);
  }
  return out;
}

/// Voxel-keyed lookup of points (the analysis voxels) for nearest-neighbour queries.
class PointGrid {
 public:
  PointGrid(const std::vector<Vec3d>& points, double cell) : points_(points), cell_(cell) {
    for (std::size_t i = 0; i < points.size(); ++i) cells_[key(cell_of(points[i]))].push_back(i);
  }
  /// Index of the nearest point within `radius` (≤ one cell) of q, or −1.
  long nearest(const Vec3d& q, double radius) const {
    const Eigen::Vector3i c = cell_of(q);
    long best = -1;
    double best2 = radius * radius;
    for (int dz = -1; dz <= 1; ++dz)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const auto it = cells_.find(key(c + Eigen::Vector3i(dx, dy, dz)));
          if (it == cells_.end()) continue;
          for (const std::size_t i : it->second) {
            const double d2 = (points_[i] - q).squaredNorm();
            if (d2 <= best2) {
              best2 = d2;
              best = static_cast<long>(i);
            }
          }
        }
    return best;
  }

 private:
  Eigen::Vector3i cell_of(const Vec3d& q) const { return (q / cell_).array().floor().cast<int>(); }
  static std::uint64_t key(const Eigen::Vector3i& c) {
    return (static_cast<std::uint64_t>(static_cast<std::uint32_t>(c.x()) & 0x1FFFFF)) |
           (static_cast<std::uint64_t>(static_cast<std::uint32_t>(c.y()) & 0x1FFFFF) << 21) |
           (static_cast<std::uint64_t>(static_cast<std::uint32_t>(c.z()) & 0x1FFFFF) << 42);
  }
  const std::vector<Vec3d>& points_;
  double cell_;
  std::unordered_map<std::uint64_t, std::vector<std::size_t>> cells_;
};

}  // namespace

int main(int argc, char** argv) {
  std::string scene_path, config, ply;
  int drones = 4, stride = 1;
  long seed = -1;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--drones" && i + 1 < argc) {
      drones = std::atoi(argv[++i]);
    } else if (a == "--seed" && i + 1 < argc) {
      seed = std::atol(argv[++i]);
    } else if (a == "--config" && i + 1 < argc) {
      config = argv[++i];
    } else if (a == "--ply" && i + 1 < argc) {
      ply = argv[++i];
    } else if (a == "--stride" && i + 1 < argc) {
      stride = std::atoi(argv[++i]);
    } else if (scene_path.empty() && a.rfind("--", 0) != 0) {
      scene_path = a;
    } else {
      scene_path.clear();
      break;
    }
  }
  if (scene_path.empty() || drones < 1 || stride < 1) {
    std::fprintf(stderr,
                 "usage: eval_misses_bench SCENE [--drones K] [--seed N] [--config FILE] "
                 "[--stride S] [--ply FILE]\n");
    return 2;
  }
  if (!ply.empty()) {
    // Before the mission, which can take minutes: the PLY goes into an existing directory.
    const std::filesystem::path dir = std::filesystem::path(ply).parent_path();
    if (!dir.empty() && !std::filesystem::is_directory(dir)) {
      std::fprintf(stderr, "eval_misses_bench: --ply %s: directory '%s' does not exist\n",
                   ply.c_str(), dir.string().c_str());
      return 2;
    }
  }
  try {
    PipelineParams p;
    if (!config.empty()) p = load_params_json(config);
    p.drones = drones;
    if (seed >= 0) p.seed = static_cast<std::uint64_t>(seed);
    p.fine_tsdf = false;
    validate_params(p);
    const auto loaded = scene::load_scene(scene_path);
    const Mission mission(p, true);
    const MissionResult r = mission.run(loaded.mesh);
    const sim::RayCaster world(loaded.mesh);
    const double vs = r.params.voxel_m;
    const double clearance = plan_radius_m(r.params);

    // The planner's own test of a photo against a target (TaskCoverage in pipeline/mission.cpp).
    sweep::ViewParams vp;
    vp.camera = camera_of(r.params);
    vp.range_m = r.params.gsd_m * vp.camera.fx();
    vp.theta_t_deg = r.params.theta_t_deg;
    vp.near_m = 1.5 * vs;
    const sweep::SightTest sight = sweep::field_sight(*r.plan_esdf, 0.5 * vs, vp.near_m);
    std::vector<sim::CameraPose> poses;
    for (const DronePlan& d : r.drones)
      for (const sim::Capture& c : d.captures) poses.push_back(c.pose);

    const analysis::Analysis& an = r.analysis;
    std::vector<long> target_of(an.size(), -1);
    for (std::size_t t = 0; t < r.targets.size(); ++t) target_of[r.targets.source[t]] = long(t);
    std::vector<sweep::TargetGroup> groups(r.targets.size());
    for (std::size_t t = 0; t < r.targets.size(); ++t) {
      groups[t].position_m = r.targets.positions[t];
      groups[t].normal = r.targets.normals[t].cast<double>();
      groups[t].weight = 1.0;
    }
    std::vector<std::uint8_t> seen;
    sweep::mark_seen(poses, groups, vp, sight, seen);

    const PointGrid grid(an.positions, 1.5 * vs);
    const auto cone = cone_directions(200);
    const auto& samples = r.scores.sample_points;
    const auto& covered = r.scores.detail.covered;
    const double cos_t = std::cos(deg2rad(r.params.theta_t_deg));
    const double range = vp.range_m;
    std::vector<std::size_t> missed;
    for (std::size_t k = 0, m = 0; k < samples.size(); ++k)
      if (!covered[k] && m++ % static_cast<std::size_t>(stride) == 0) missed.push_back(k);
    std::vector<std::uint8_t> cause(missed.size(), kUnknownOnly);

    tbb::parallel_for(std::size_t{0}, missed.size(), [&](std::size_t i) {
      const eval::SurfaceSample& s = samples[missed[i]];
      const Vec3d x = s.position.cast<double>();
      const Vec3d n_true = s.normal.cast<double>().normalized();
      const long a = grid.nearest(x, 1.5 * vs);
      if (a >= 0) {
        const long t = target_of[static_cast<std::size_t>(a)];
        if (t < 0) {
          cause[i] = kWell;
          return;
        }
        if (!seen[static_cast<std::size_t>(t)]) {
          cause[i] = kNotSeen;
          return;
        }
        // The photos that see the target on the prior: which of the scorer's tests fail?
        int best_fails = 99, best = kSeenSeveral;
        const sweep::TargetGroup& g = groups[static_cast<std::size_t>(t)];
        for (const sim::CameraPose& pose : poses) {
          if ((pose.position_m - g.position_m).squaredNorm() > range * range) continue;
          if (!sweep::sees_well(pose, g, vp, sight)) continue;
          const Vec3d d = x - pose.position_m;
          const double dist = d.norm();
          int fails = 0, which = kSeenSeveral;
          auto fail = [&](int c) {
            ++fails;
            which = c;
          };
          if (dist > range) fail(kSeenRange);
          if (std::abs(d.dot(n_true)) / dist < cos_t) fail(kSeenIncidence);
          double u = 0.0, v = 0.0, depth = 0.0;
          if (!sim::project(vp.camera, pose, x, u, v, depth) || !sim::inside_image(vp.camera, u, v))
            fail(kSeenImage);
          if (world.occluded(pose.position_m.cast<float>(), (d / dist).cast<float>(), 0.f,
                             static_cast<float>(dist - 0.05)))
            fail(kSeenOcclusion);
          if (fails < best_fails) {
            best_fails = fails;
            best = fails == 1 ? which : kSeenSeveral;
          }
        }
        cause[i] = static_cast<std::uint8_t>(best);
        return;
      }
      // No prior surface near: is there a view from known free air?
      bool point = false;
      for (const int side : {1, -1}) {
        const Eigen::Quaterniond q =
            Eigen::Quaterniond::FromTwoVectors(Vec3d::UnitZ(), side * n_true);
        for (const Vec3d& c : cone) {
          const Vec3d u = q * c;
          const auto hit =
              world.intersect((x + 0.02 * u).cast<float>(), u.cast<float>(), 0.f, float(range));
          const double free = hit.hit() ? static_cast<double>(hit.distance_m) : range;
          for (double t = 1.0; t <= free - 0.5; t += 0.5) {
            const auto f = r.plan_esdf->query(x + t * u);
            if (!f || f->distance_m < clearance) continue;
            point = true;
            if (sweep::level_pass_clear(*r.plan_esdf, x + t * u, 1.0, clearance)) {
              cause[i] = kKnownPass;
              return;
            }
          }
        }
      }
      if (point) cause[i] = kKnownPoint;
    });

    std::array<std::size_t, kCauses> count{};
    for (const std::uint8_t c : cause) ++count[c];
    const double scale = 100.0 * static_cast<double>(stride) / static_cast<double>(samples.size());
    std::printf(
        "%s: K = %d, seed %llu: mission %.1f s, coverage %.2f %%, %zu of %zu observable samples "
        "uncovered (every %d-th sorted), voxel %.2f m, planning distance %.2f m\n",
        scene_path.c_str(), drones, static_cast<unsigned long long>(r.params.seed),
        r.mission_time_s, 100.0 * r.scores.coverage, samples.size() - r.scores.detail.covered_count,
        samples.size(), stride, vs, clearance);
    for (int c = 0; c < kCauses; ++c) {
      std::string rgb;
      if (!ply.empty())
        for (const int v : kColors[c]) rgb += (rgb.empty() ? " (rgb " : " ") + std::to_string(v);
      if (!rgb.empty()) rgb += ")";
      std::printf("  %-50s %6.2f %% of the samples%s\n", kNames[c],
                  scale * static_cast<double>(count[c]), rgb.c_str());
    }
    if (!ply.empty()) {
      io::PointCloud cloud;
      for (std::size_t k = 0; k < samples.size(); ++k) {
        if (!covered[k]) continue;
        cloud.positions.push_back(samples[k].position.cast<double>() + loaded.mesh.origin_m);
        cloud.normals.push_back(samples[k].normal);
        cloud.colors.push_back({210, 210, 210});
      }
      for (std::size_t i = 0; i < missed.size(); ++i) {
        const eval::SurfaceSample& s = samples[missed[i]];
        cloud.positions.push_back(s.position.cast<double>() + loaded.mesh.origin_m);
        cloud.normals.push_back(s.normal);
        cloud.colors.push_back(kColors[cause[i]]);
      }
      io::write_ply(ply, cloud);
      std::printf("wrote %s (%zu sorted samples, %zu covered)\n", ply.c_str(), missed.size(),
                  cloud.positions.size() - missed.size());
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "eval_misses_bench: %s\n", e.what());
    return 1;
  }
  return 0;
}
