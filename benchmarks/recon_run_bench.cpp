// The whole recon (render + sparse depth + completion + integration) of the bundled city scene
// and of a generated 400 m × 400 m city: wall time, frames per second, peak memory.
// Usage: recon_run_bench [--big-only|--small-only] [--stop-and-go]
// (--stop-and-go: the grid turns in place at every corner instead of flying rounded turns)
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

bool stop_and_go = false;

void run(const char* name, const scene::TriangleMesh& mesh, double voxel_m, int drones) {
  const auto stats = scene::compute_stats(mesh);
  const recon::Area area =
      recon::area_from_bounds(stats.bounds_local, stats.ground_height_m - mesh.origin_m.z());
  recon::ReconRunParams p;
  p.tsdf.voxel_size_m = voxel_m;
  if (stop_and_go) p.grid.max_turn_radius_m = 0.0;
  const sim::RayCaster world(mesh);
  const auto t0 = std::chrono::steady_clock::now();
  const recon::ReconRun r = recon::run_recon(world, area, drones, p);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf(
      "%-22s %7.0f m  voxel %.1f m  %5zu frames  wall %7.2f s  %6.1f frames/s  "
      "(render %.2f s, depth %.2f s, integrate %.2f s)  blocks %zu  peak RSS %.0f MB  "
      "recon time %.1f s (turn radius %.2f m)\n",
      name, stats.bounds_local.size().head<2>().maxCoeff(), voxel_m, r.frames, wall,
      r.frames / wall, r.render_s, r.depth_s, r.integrate_s, r.map.layer().num_blocks(),
      peak_rss_mb(), r.plan.recon_time_s, r.plan.turn_radius_m);
}

}  // namespace

int main(int argc, char** argv) {
  bool big_only = false, small_only = false;
  for (int i = 1; i < argc; ++i) {
    big_only = big_only || std::strcmp(argv[i], "--big-only") == 0;
    small_only = small_only || std::strcmp(argv[i], "--small-only") == 0;
    stop_and_go = stop_and_go || std::strcmp(argv[i], "--stop-and-go") == 0;
  }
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
