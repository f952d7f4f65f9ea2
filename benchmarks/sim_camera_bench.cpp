// Depth-camera throughput on the bundled city scene, against a plain single-threaded loop of
// single rays (rtcIntersect1) over the very same rays, and against bare batched packets.
// Prints rays per second for each and the ratio camera / plain (target ≥ 8 on 2 cores).
#include <sweepmap/scene/load.hpp>
#include <sweepmap/sim/camera.hpp>

#include <benchmark/benchmark.h>

#include <cstdio>
#include <cstdlib>
#include <map>
#include <string>

namespace {

using namespace sweepmap;

/// The scene: the bundled city, or SWEEPMAP_BENCH_SCENE (e.g. a shared benchmark mesh).
std::string scene_path() {
  const char* env = std::getenv("SWEEPMAP_BENCH_SCENE");
  return env ? env : std::string(SWEEPMAP_DATA_DIR) + "/scenes/city.obj";
}

struct Fixture {
  scene::LoadedScene scene = scene::load_scene(scene_path());
  sim::RayCaster caster{scene.mesh};
  sim::CameraIntrinsics camera;
  std::vector<sim::CameraPose> poses;
  std::vector<std::vector<sim::Ray>> rays;  // per pose, the camera's rays

  Fixture() {
    // A small recon-like pattern: nadir frames at 40 m, and oblique views of the facades.
    for (int i = 0; i < 8; ++i) {
      sim::CameraPose p;
      // Spread over the scene's middle at the recon altitude (5 m above its top).
      const Aabb box = scene.mesh.bounds();
      const Vec3d c = box.center(), e = box.size();
      p.position_m = Vec3d(c.x() + e.x() * (i - 3.5) / 10.0, c.y() + (i % 2 ? 0.15 : -0.15) * e.y(),
                           box.max.z() + 5.0);
      p.body_yaw_deg = 45.0 * i;
      p.gimbal_pitch_deg = i < 4 ? -90.0 : -35.0;
      poses.push_back(p);
      std::vector<sim::Ray> r;
      r.reserve(camera.pixels());
      const Eigen::Matrix3f rot = p.rotation().cast<float>();
      for (int v = 0; v < camera.height_px; ++v) {
        for (int u = 0; u < camera.width_px; ++u) {
          sim::Ray ray;
          ray.origin = p.position_m.cast<float>();
          ray.direction = rot * sim::pixel_ray_camera(camera, u, v).cast<float>();
          r.push_back(ray);
        }
      }
      rays.push_back(std::move(r));
    }
  }
};

Fixture& fixture() {
  static Fixture f;
  return f;
}

void BM_CameraRender(benchmark::State& state) {
  auto& f = fixture();
  sim::DepthFrame frame;
  std::size_t i = 0;
  for (auto _ : state) {
    sim::render(f.caster, f.camera, f.poses[i++ % f.poses.size()], frame);
    benchmark::DoNotOptimize(frame.depth_m.data());
  }
  state.counters["rays_per_s"] = benchmark::Counter(
      static_cast<double>(state.iterations()) * f.camera.pixels(), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_CameraRender)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(1.0);

void BM_BatchedPackets(benchmark::State& state) {
  auto& f = fixture();
  std::vector<sim::Hit> hits(f.camera.pixels());
  std::size_t i = 0;
  for (auto _ : state) {
    f.caster.intersect(f.rays[i++ % f.rays.size()], hits, /*coherent=*/true);
    benchmark::DoNotOptimize(hits.data());
  }
  state.counters["rays_per_s"] = benchmark::Counter(
      static_cast<double>(state.iterations()) * f.camera.pixels(), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_BatchedPackets)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(1.0);

void BM_PlainSingleRayLoop(benchmark::State& state) {
  auto& f = fixture();
  std::vector<sim::Hit> hits(f.camera.pixels());
  std::size_t i = 0;
  for (auto _ : state) {
    const auto& rays = f.rays[i++ % f.rays.size()];
    for (std::size_t r = 0; r < rays.size(); ++r) hits[r] = f.caster.intersect1_plain(rays[r]);
    benchmark::DoNotOptimize(hits.data());
  }
  state.counters["rays_per_s"] = benchmark::Counter(
      static_cast<double>(state.iterations()) * f.camera.pixels(), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_PlainSingleRayLoop)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(1.0);

/// Console output as usual, plus the rays/s of each run kept for the ratio.
class RatioReporter : public benchmark::ConsoleReporter {
 public:
  std::map<std::string, double> rate;
  void ReportRuns(const std::vector<Run>& runs) override {
    for (const auto& run : runs) {
      const auto it = run.counters.find("rays_per_s");
      if (it != run.counters.end()) rate[run.benchmark_name()] = it->second.value;
    }
    ConsoleReporter::ReportRuns(runs);
  }
};

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  RatioReporter reporter;
  benchmark::RunSpecifiedBenchmarks(&reporter);
  const auto get = [&](const char* name) {
    for (const auto& [k, v] : reporter.rate) {
      if (k.rfind(name, 0) == 0) return v;
    }
    return 0.0;
  };
  const double cam = get("BM_CameraRender"), plain = get("BM_PlainSingleRayLoop"),
               packets = get("BM_BatchedPackets");
  if (cam > 0 && plain > 0) {
    std::printf("\nscene %s (%zu triangles)\n", scene_path().c_str(),
                fixture().scene.mesh.num_triangles());
    std::printf("camera %.1f Mrays/s, bare packets %.1f Mrays/s, plain single-ray %.1f Mrays/s\n",
                cam * 1e-6, packets * 1e-6, plain * 1e-6);
    std::printf("ratio camera / plain single-ray loop: %.2fx (target >= 8x on 2 cores)\n",
                cam / plain);
    std::printf("camera / bare packets: %.2f (1.0 = the camera costs nothing beyond Embree)\n",
                packets > 0 ? cam / packets : 0.0);
  }
  benchmark::Shutdown();
  return 0;
}
