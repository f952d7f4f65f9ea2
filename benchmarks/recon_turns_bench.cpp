// Recon grid with rounded turns against stop-and-go: recon time (the longest drone), balance of
// the split (spread = (longest − shortest) / longest), photos and planning wall time, K = 1..6,
// for the bundled city and a generated 400 m × 400 m city. Planning only: nothing is rendered.
// Usage: recon_turns_bench [--small-only]
#include <sweepmap/recon/grid.hpp>
#include <sweepmap/scene/load.hpp>
#include <sweepmap/scene/procedural.hpp>
#include <sweepmap/scene/stats.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <string>

namespace {

using namespace sweepmap;

void run(const char* name, const scene::TriangleMesh& mesh) {
  const auto stats = scene::compute_stats(mesh);
  const recon::Area area =
      recon::area_from_bounds(stats.bounds_local, stats.ground_height_m - mesh.origin_m.z());
  recon::ReconParams smooth, stop;
  stop.max_turn_radius_m = 0.0;
  std::printf("%s (%.0f m × %.0f m)\n", name, area.max_xy.x() - area.min_xy.x(),
              area.max_xy.y() - area.min_xy.y());
  std::printf(
      "  K | stop-and-go: time_s spread photos plan_s | rounded: time_s spread photos "
      "plan_s radius_m | time ratio\n");
  for (int k = 1; k <= 6; ++k) {
    double time[2], spread[2], plan_s[2], radius = 0.0;
    std::size_t photos[2];
    for (int mode = 0; mode < 2; ++mode) {
      const auto t0 = std::chrono::steady_clock::now();
      const recon::ReconPlan plan = recon::plan_recon(area, k, mode ? smooth : stop);
      plan_s[mode] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      double lo = 1e18, hi = 0.0;
      photos[mode] = 0;
      for (const auto& d : plan.drones) {
        lo = std::min(lo, d.time_s);
        hi = std::max(hi, d.time_s);
        photos[mode] += d.captures.size();
      }
      time[mode] = plan.recon_time_s;
      spread[mode] = hi > 0 ? (hi - lo) / hi : 0.0;
      if (mode) radius = plan.turn_radius_m;
    }
    std::printf("  %d | %8.1f %5.1f %% %5zu %6.2f | %8.1f %5.1f %% %5zu %6.2f %5.2f | %.3f\n", k,
                time[0], 100 * spread[0], photos[0], plan_s[0], time[1], 100 * spread[1], photos[1],
                plan_s[1], radius, time[1] / time[0]);
  }
}

}  // namespace

int main(int argc, char** argv) {
  const bool small_only = argc > 1 && std::strcmp(argv[1], "--small-only") == 0;
  const auto city = scene::load_scene(std::string(SWEEPMAP_DATA_DIR) + "/scenes/city.obj");
  run("bundled city", city.mesh);
  if (!small_only) {
    scene::CityParams cp;  // as recon_run_bench
    cp.rows = cp.cols = 14;
    cp.lot_m = 16.0;
    cp.street_m = 10.0;
    cp.max_height_m = 40.0;
    cp.margin_m = 18.0;
    run("generated 400 m city", scene::make_box_city(cp));
  }
  return 0;
}
