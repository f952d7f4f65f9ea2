#include <sweepmap/eval/prior_quality.hpp>
#include <sweepmap/map/mesh.hpp>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include <cmath>

namespace sweepmap::eval {

PriorQuality prior_quality(const map::TsdfMap& prior, const sim::RayCaster& ground_truth,
                           const std::vector<SurfaceSample>& samples, double tolerance_m) {
  PriorQuality q;
  q.samples = samples.size();
  const map::SurfaceMesh surface = map::extract_mesh(prior);
  q.prior_vertices = surface.vertices.size();
  if (surface.triangles.empty()) return q;

  // Recall: distance from each sample to the prior's surface mesh (its own BVH).
  scene::TriangleMesh prior_mesh;
  prior_mesh.vertices = surface.vertices;
  prior_mesh.triangles = surface.triangles;
  prior_mesh.compute_face_normals();
  const sim::RayCaster prior_caster(prior_mesh);
  const float tol = static_cast<float>(tolerance_m);
  const std::size_t within = tbb::parallel_reduce(
      tbb::blocked_range<std::size_t>(0, samples.size()), std::size_t{0},
      [&](const auto& r, std::size_t acc) {
        for (std::size_t i = r.begin(); i != r.end(); ++i) {
          acc += prior_caster.closest_point(samples[i].position, tol).distance_m <= tol;
        }
        return acc;
      },
      std::plus<>());
  q.surface_recall = samples.empty() ? 0.0 : static_cast<double>(within) / samples.size();

  // RMSE: every prior vertex to the ground truth.
  const double sum_sq = tbb::parallel_reduce(
      tbb::blocked_range<std::size_t>(0, surface.vertices.size()), 0.0,
      [&](const auto& r, double acc) {
        for (std::size_t i = r.begin(); i != r.end(); ++i) {
          const float d = ground_truth.closest_point(surface.vertices[i]).distance_m;
          if (std::isfinite(d)) acc += static_cast<double>(d) * d;
        }
        return acc;
      },
      std::plus<>());
  q.rmse_m = std::sqrt(sum_sq / surface.vertices.size());
  return q;
}

}  // namespace sweepmap::eval
