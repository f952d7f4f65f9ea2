#include <sweepmap/eval/surface_samples.hpp>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <random>

namespace sweepmap::eval {

std::vector<SurfaceSample> sample_surface(const scene::TriangleMesh& mesh,
                                          const SamplingParams& params) {
  std::vector<double> cumulative(mesh.num_triangles());
  double total = 0.0;
  for (std::size_t t = 0; t < mesh.num_triangles(); ++t) {
    total += mesh.area(t);
    cumulative[t] = total;
  }
  const auto count = static_cast<std::size_t>(std::llround(total * params.density_per_m2));
  std::vector<SurfaceSample> out;
  if (count == 0 || total <= 0.0) return out;
  out.reserve(count);
  std::mt19937_64 rng(params.seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const double step = total / static_cast<double>(count);
  const double start = unit(rng) * step;
  std::size_t tri = 0;
  for (std::size_t k = 0; k < count; ++k) {
    const double at = start + static_cast<double>(k) * step;
    while (tri + 1 < cumulative.size() && cumulative[tri] <= at) ++tri;
    // Uniform point in the triangle: reflect the unit square's upper half onto the lower.
    double r1 = unit(rng), r2 = unit(rng);
    if (r1 + r2 > 1.0) {
      r1 = 1.0 - r1;
      r2 = 1.0 - r2;
    }
    const Vec3d a = mesh.corner(tri, 0).cast<double>();
    const Vec3d p = a + r1 * (mesh.corner(tri, 1).cast<double>() - a) +
                    r2 * (mesh.corner(tri, 2).cast<double>() - a);
    out.push_back({p.cast<float>(), mesh.face_normals[tri], static_cast<std::uint32_t>(tri)});
  }
  return out;
}

namespace {

/// Directions uniform in solid angle inside a cone around +Z (a golden-angle spiral).
std::vector<Vec3f> cone_directions(int n, double half_angle_deg) {
  std::vector<Vec3f> dirs;
  dirs.reserve(n);
  const double cos_min = std::cos(deg2rad(half_angle_deg));
  const double golden = kPi * (3.0 - std::sqrt(5.0));
  for (int i = 0; i < n; ++i) {
    // Start near the axis: the most open directions are tried first.
    const double c = 1.0 - (1.0 - cos_min) * (i + 0.5) / n;
    const double s = std::sqrt(std::max(0.0, 1.0 - c * c));
    const double phi = golden * i;
    dirs.emplace_back(static_cast<float>(s * std::cos(phi)), static_cast<float>(s * std::sin(phi)),
                      static_cast<float>(c));
  }
  return dirs;
}

/// Distance along the ray to the box boundary, and whether it leaves through the bottom face.
float exit_distance(const Aabb& box, const Vec3f& o, const Vec3f& d, bool& through_bottom) {
  float best = std::numeric_limits<float>::infinity();
  through_bottom = false;
  for (int axis = 0; axis < 3; ++axis) {
    if (std::abs(d[axis]) < 1e-12f) continue;
    const float bound = static_cast<float>(d[axis] > 0.f ? box.max[axis] : box.min[axis]);
    const float t = std::max(0.f, (bound - o[axis]) / d[axis]);
    if (t < best) {
      best = t;
      through_bottom = axis == 2 && d[axis] < 0.f;
    }
  }
  return best;
}

/// The highest surface of the mesh per cell of its footprint: a point lies in open sky when it is
/// above its cell's height, or outside the footprint (and not below the scene).
class SkyMap {
 public:
  SkyMap(const sim::RayCaster& caster, double cell_m) {
    box_ = caster.mesh().bounds();
    const Vec3d size = box_.size();
    cell_ = cell_m > 0.0 ? cell_m : std::max(0.1, std::sqrt(size.x() * size.y() / 4e6));
    nx_ = static_cast<int>(std::ceil(size.x() / cell_)) + 1;
    ny_ = static_cast<int>(std::ceil(size.y() / cell_)) + 1;
    const float top = static_cast<float>(box_.max.z() + 1.0);
    std::vector<sim::Ray> rays(static_cast<std::size_t>(nx_) * ny_);
    for (int j = 0; j < ny_; ++j) {
      for (int i = 0; i < nx_; ++i) {
        auto& r = rays[static_cast<std::size_t>(j) * nx_ + i];
        r.origin = Vec3f(static_cast<float>(box_.min.x() + (i + 0.5) * cell_),
                         static_cast<float>(box_.min.y() + (j + 0.5) * cell_), top);
        r.direction = -Vec3f::UnitZ();
      }
    }
    std::vector<sim::Hit> hits(rays.size());
    caster.intersect(rays, hits, true);
    height_.resize(rays.size());
    for (std::size_t k = 0; k < rays.size(); ++k) {
      height_[k] =
          hits[k].hit() ? top - hits[k].distance_m : -std::numeric_limits<float>::infinity();
    }
  }
  double cell() const { return cell_; }
  bool open(const Vec3f& q) const {
    const int i = static_cast<int>(std::floor((q.x() - box_.min.x()) / cell_));
    const int j = static_cast<int>(std::floor((q.y() - box_.min.y()) / cell_));
    if (i < 0 || j < 0 || i >= nx_ || j >= ny_) return q.z() >= box_.min.z();
    return q.z() > height_[static_cast<std::size_t>(j) * nx_ + i] + 0.05f;
  }

 private:
  Aabb box_;
  double cell_ = 0.1;
  int nx_ = 0, ny_ = 0;
  std::vector<float> height_;
};

}  // namespace

std::vector<std::uint8_t> observable(const sim::RayCaster& caster,
                                     const std::vector<SurfaceSample>& samples,
                                     const ObservabilityParams& params, Progress* progress) {
  auto flags = observability(caster, samples, params, progress);
  for (auto& f : flags) f = f == 1 ? 1 : 0;
  return flags;
}

std::vector<std::uint8_t> observability(const sim::RayCaster& caster,
                                        const std::vector<SurfaceSample>& samples,
                                        const ObservabilityParams& params, Progress* progress) {
  std::vector<std::uint8_t> result(samples.size(), 0);
  Aabb box = caster.mesh().bounds();
  if (box.empty()) return result;
  // Geometry lying on the box's sides or top (a roof at the highest point, a slab's outer wall)
  // must still be hit before a ray counts as leaving: push those faces out. The bottom stays, so
  // a ray from the ground's underside leaves through it at once.
  const double margin = std::max(0.5, 0.01 * box.size().norm());
  box.min.x() -= margin;
  box.min.y() -= margin;
  box.max += Vec3d::Constant(margin);
  const std::vector<Vec3f> cone = cone_directions(params.rays_per_side, params.cone_half_angle_deg);
  std::optional<SkyMap> sky;
  if (params.open_sky_range_m > 0.0) sky.emplace(caster, params.open_sky_cell_m);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, samples.size(), 256), [&](const auto& r) {
    for (std::size_t i = r.begin(); i != r.end(); ++i) {
      const SurfaceSample& s = samples[i];
      const Vec3f n = s.normal.normalized();
      // A frame around the normal, spun by a per-sample angle so neighbours try other rays.
      Vec3f t1 = std::abs(n.z()) < 0.9f ? n.cross(Vec3f::UnitZ()) : n.cross(Vec3f::UnitX());
      t1.normalize();
      const Vec3f t2 = n.cross(t1);
      const std::uint64_t h = (i + 1) * 0x9E3779B97F4A7C15ull ^ params.seed;
      const float spin = static_cast<float>((h >> 11) * (1.0 / 9007199254740992.0) * 2.0 * kPi);
      const Vec3f u = std::cos(spin) * t1 + std::sin(spin) * t2;
      const Vec3f v = n.cross(u);
      auto direction = [&](std::size_t k, float side) -> Vec3f {
        return side * (cone[k].x() * u + cone[k].y() * v + cone[k].z() * n);
      };
      auto origin = [&](float side) -> Vec3f { return s.position + side * params.offset_m * n; };
      // Open sky on the ray within `reach` (with the open-sky range set).
      const float range = static_cast<float>(params.open_sky_range_m);
      auto open_within = [&](const Vec3f& o, const Vec3f& d, float reach) {
        const float step = static_cast<float>(sky->cell());
        for (float t = 0.5f * step; t < reach; t += step)
          if (sky->open(o + d * t)) return true;
        return false;
      };
      bool seen = false, near = false;
      for (std::size_t k = 0; k < cone.size() && !seen; ++k) {
        for (const float side : {1.f, -1.f}) {
          const Vec3f d = direction(k, side), o = origin(side);
          bool bottom = false;
          const float t_exit = exit_distance(box, o, d, bottom);
          if (bottom) continue;
          if (!caster.occluded(o, d, 0.f, t_exit)) {
            seen = true;
            // Nothing on this ray up to the box and nothing beyond it: clear for the whole range.
            near = sky && open_within(o, d, range);
            break;
          }
        }
      }
      if (seen && sky) {
        // The open air it is seen from must be near: a point of open sky on an unobstructed
        // ray of the cone, within the range.
        for (std::size_t k = 0; k < cone.size() && !near; ++k) {
          for (const float side : {1.f, -1.f}) {
            const Vec3f d = direction(k, side), o = origin(side);
            const sim::Hit hit = caster.intersect(o, d, 0.f, range);
            if (open_within(o, d, hit.hit() ? hit.distance_m : range)) {
              near = true;
              break;
            }
          }
        }
        result[i] = near ? 1 : 2;
        continue;
      }
      result[i] = seen ? 1 : 0;
    }
    if (progress) progress->advance(r.size());
  });
  return result;
}

std::vector<SurfaceSample> observable_samples(const sim::RayCaster& caster,
                                              const std::vector<SurfaceSample>& samples,
                                              const ObservabilityParams& params) {
  const auto flags = observable(caster, samples, params);
  std::vector<SurfaceSample> out;
  for (std::size_t i = 0; i < samples.size(); ++i) {
    if (flags[i]) out.push_back(samples[i]);
  }
  return out;
}

}  // namespace sweepmap::eval
