#pragma once
// Real prior maps for the analysis, cluster and sweep tests: a procedural scene flown by the
// simulated nadir recon (sparse + completed depth into the TSDF), and its ESDF. Only the recon's
// camera reads the mesh; the stages under test see the map alone.
#include <sweepmap/map/esdf.hpp>
#include <sweepmap/recon/run.hpp>
#include <sweepmap/scene/procedural.hpp>
#include <sweepmap/sim/raycaster.hpp>

#include <memory>

namespace sweepmap::test {

struct Prior {
  std::unique_ptr<map::TsdfMap> tsdf;
  std::unique_ptr<map::Esdf> esdf;
  double range_m = 22.4;
};

/// Flies the recon over the mesh's bounding box (ground at z = 0) with `drones` drones.
inline Prior recon_prior(const scene::TriangleMesh& mesh, double voxel_m, int drones = 1) {
  const sim::RayCaster world(mesh);
  Aabb box;
  for (const auto& v : mesh.vertices) box.extend(v.cast<double>());
  recon::Area area;
  area.min_xy = box.min.head<2>();
  area.max_xy = box.max.head<2>();
  area.ground_z_m = 0.0;
  area.top_z_m = box.max.z();
  recon::ReconRunParams p;
  p.tsdf.voxel_size_m = voxel_m;
  recon::ReconRun run = recon::run_recon(world, area, drones, p);
  Prior prior;
  prior.range_m = run.plan.range_m;
  prior.tsdf = std::make_unique<map::TsdfMap>(std::move(run.map));
  prior.esdf = std::make_unique<map::Esdf>(*prior.tsdf);
  return prior;
}

/// A block 20 × 12 × 8 m (facades at x = ±10, y = ±6) on a 60 m ground square.
inline scene::TriangleMesh block_scene() {
  scene::TriangleMesh m;
  scene::add_ground(m, {-30, -30, 0}, {30, 30, 0});
  scene::add_box(m, {-10, -6, 0}, {10, 6, 8});
  return m;
}

}  // namespace sweepmap::test
