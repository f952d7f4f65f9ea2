// The whole recon (render + sparse depth + completion + integration) of the bundled city scene
// and of a generated 400 m × 400 m city: wall time, frames per second, peak memory.
// Usage: recon_run_bench [--big-only|--small-only]
#include <sweepmap/recon/run.hpp>
#include <sweepmap/scene/load.hpp>
#include <sweepmap/scene/procedural.hpp>
#include <sweepmap/scene/stats.hpp>

#include <sys/resource.h>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <string>

namespace {

using namespace sweepmap;

double peak_rss_mb() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_maxrss / 1024.0;  // kilobytes on Linux
}

void run(const char* name, const scene::TriangleMesh& mesh, double voxel_m, int drones) {
  const auto stats = scene::compute_stats(mesh);
  const recon::Area area =
      recon::area_from_bounds(stats.bounds_local, stats.ground_height_m - mesh.origin_m.z());
  recon::ReconRunParams p;
  p.tsdf.voxel_size_m = voxel_m;
  const sim::RayCaster world(mesh);
  const auto t0 = std::chrono::steady_clock::now();
  const recon::ReconRun r = recon::run_recon(world, area, drones, p);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf(
      "%-22s %7.0f m  voxel %.1f m  %5zu frames  wall %7.2f s  %6.1f frames/s  "
      "(render %.2f s, depth %.2f s, integrate %.2f s)  blocks %zu  peak RSS %.0f MB\n",
      name, stats.bounds_local.size().head<2>().maxCoeff(), voxel_m, r.frames, wall,
      r.frames / wall, r.render_s, r.depth_s, r.integrate_s, r.map.layer().num_blocks(),
      peak_rss_mb());
}

}  // namespace

int main(int argc, char** argv) {
  const bool big_only = argc > 1 && std::strcmp(argv[1], "--big-only") == 0;
  const bool small_only = argc > 1 && std::strcmp(argv[1], "--small-only") == 0;
  if (!big_only) {
    const auto city = scene::load_scene(std::string(SWEEPMAP_DATA_DIR) + "/scenes/city.obj");
    run("bundled city", city.mesh, 0.5, 4);
  }
  if (!small_only) {
    scene::CityParams cp;
    cp.rows = cp.cols = 14;  // 14 × 26 m − 10 + 2 × 15 ≈ 384 m + margins
    cp.lot_m = 16.0;
    cp.street_m = 10.0;
    cp.max_height_m = 40.0;
    cp.margin_m = 18.0;
    run("generated 400 m city", scene::make_box_city(cp), 0.7, 4);
  }
  return 0;
}
