#include <sweepmap/recon/run.hpp>

#include <chrono>

namespace sweepmap::recon {
namespace {
double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}
}  // namespace

ReconRun run_recon(const sim::RayCaster& world, const Area& area, int drones,
                   const ReconRunParams& params, Progress* progress) {
  ReconRun run{plan_recon(area, drones, params.grid), map::TsdfMap(params.tsdf), 0, 0, 0, 0};
  run.map.params().best_view_range_m = run.plan.range_m;
  if (params.follower_lag_s > 0.0) {
    // A lagging controller: photos are taken where the drone really is.
    const double spacing = run.plan.trigger_spacing_m;
    for (auto& d : run.plan.drones) {
      d.flight = sim::follow(d.flight, params.follower_lag_s);
      d.captures = sim::trigger_by_distance(d.flight, spacing);
    }
  }
  sim::RenderOptions render_options;
  render_options.max_range_m = static_cast<float>(params.tsdf.max_range_m);
  sim::DepthFrame frame;
  std::uint64_t frame_id = 0;
  for (const auto& drone : run.plan.drones) {
    for (const auto& capture : drone.captures) {
      auto t0 = std::chrono::steady_clock::now();
      sim::render(world, params.grid.camera, capture.pose, frame, render_options);
      run.render_s += seconds_since(t0);
      t0 = std::chrono::steady_clock::now();
      const sim::DepthFrame depth =
          prior_depth(frame, params.depth, params.sparse, params.seed * 1000003ull + frame_id++);
      run.depth_s += seconds_since(t0);
      t0 = std::chrono::steady_clock::now();
      run.map.integrate(depth);
      run.integrate_s += seconds_since(t0);
      ++run.frames;
      if (progress) progress->advance();
    }
  }
  return run;
}

}  // namespace sweepmap::recon
