#pragma once
// Real prior maps for the analysis, cluster and sweep tests: a procedural scene flown by the
// simulated nadir recon (sparse + completed depth into the TSDF), and its ESDF. Only the recon's
// camera reads the mesh; the stages under test see the map alone.
#include <sweepmap/map/esdf.hpp>
#include <sweepmap/recon/run.hpp>
#include <sweepmap/scene/procedural.hpp>
#include <sweepmap/sim/raycaster.hpp>

#include <cmath>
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
  const recon::Area area = recon::area_from_bounds(box, 0.0);
  recon::ReconRunParams p;
  p.tsdf.voxel_size_m = voxel_m;
  // The lanes these tests were measured on: spaced on the whole image. Spaced for resolution
  // (the default since), the lanes come closer to the block's facades and the completed depth's
  // slanted edges there make parts of them look frontally seen (analysis false negatives; see
  // the issue-5 notes).
  p.grid.lanes_for_resolution = false;
  // And the completion's nearest fill across depth edges (the default until session 14). With the
  // foreground fill the recon carves less free space beside the bunker's raised block and the
  // bridge's deck, so fewer voxels under them border it: 28 accessible unobserved under the block
  // (30 asked) and 85 under the deck (100 asked), though all of both remain targets.
  p.sparse.edge_fill = recon::EdgeFill::Nearest;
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

/// Facade of block_scene() a voxel belongs to (0 +x, 1 −x, 2 +y, 3 −y), −1 for the rest: the
/// nearest face of the block (the roof counts as a face, labelled −1), when it is within 2.5 m,
/// away from the ground and the roof edge (z in [0.8, 7.4]) and 0.5 m from the vertical edges.
/// Nearest, not first match: a voxel 1 m behind the +y facade and 1.4 m behind the +x one (a
/// pocket the recon's completed depth carved into the block) belongs to the +y facade.
inline int facade_of(const Vec3d& q) {
  if (q.z() < 0.8 || q.z() > 7.4) return -1;
  struct Face {
    int label;
    Vec3d lo, hi;
  };
  static const Face faces[] = {{0, {10, -6, 0}, {10, 6, 8}},
                               {1, {-10, -6, 0}, {-10, 6, 8}},
                               {2, {-10, 6, 0}, {10, 6, 8}},
                               {3, {-10, -6, 0}, {10, -6, 8}},
                               {-1, {-10, -6, 8}, {10, 6, 8}}};
  double best = 2.5;
  int label = -1;
  for (const Face& f : faces) {
    const double d = (q - q.cwiseMax(f.lo).cwiseMin(f.hi)).norm();
    if (d < best) {
      best = d;
      label = f.label;
    }
  }
  const bool in_x = std::abs(q.x()) < 9.5, in_y = std::abs(q.y()) < 5.5;
  if ((label == 0 || label == 1) && !in_y) return -1;
  if ((label == 2 || label == 3) && !in_x) return -1;
  return label;
}

}  // namespace sweepmap::test
