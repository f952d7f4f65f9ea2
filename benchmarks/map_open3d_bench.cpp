// TSDF integration side by side with Open3D's ScalableTSDFVolume (Debian libopen3d-dev, an
// optional benchmark-only dependency): the same 752×480 depth frames of the bunker scene, the
// same voxel size (0.2 m) and truncation (3·v_s = 0.6 m), a fresh volume per iteration.
// Target (issue 3): ≥ 2× faster than Open3D at equal settings: both at 1 thread, and both at 2.
//
//   build/bin/map_open3d_bench
//
// Threads: Open3D 0.16 sizes its OpenMP teams by the number of cores unless OMP_NUM_THREADS is
// set, ignoring omp_set_num_threads(); main() sets the variable so the benchmark's thread count
// holds (without it "1 thread" ran on every core, spinning in OpenMP barriers). CPU time of the
// whole process is the fairer figure on a shared machine; wall time is printed beside it.
// Built as a stub that says it was skipped when Open3D is not installed.
//
// What each side does per frame: Open3D touches the 16³ volume units around the back-projected
// points of every 4th pixel (its default depth_sampling_stride) and updates every voxel of the
// touched units projectively (distance and weight; no colour). Ours, at its defaults, also
// carves the free space along the rays, keeps the observation directions and the best-view
// layer; "surface only" turns free-space carving off, the closest to what Open3D does. The
// summary after the table gives ms per frame and the ratios.
#include "bench_common.hpp"

#include <sweepmap/map/tsdf.hpp>
#include <sweepmap/scene/procedural.hpp>
#include <sweepmap/sim/camera.hpp>

#include <benchmark/benchmark.h>

#ifdef SWEEPMAP_HAVE_OPEN3D
#include <open3d/camera/PinholeCameraIntrinsic.h>
#include <open3d/geometry/Image.h>
#include <open3d/geometry/RGBDImage.h>
#include <open3d/pipelines/integration/ScalableTSDFVolume.h>
#ifdef SWEEPMAP_HAVE_OPENMP
#include <omp.h>
#endif
#endif

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <limits>
#include <map>
#include <string>
#include <vector>

namespace {

using namespace sweepmap;

constexpr double kVoxel = 0.2;
constexpr double kTruncationVoxels = 3.0;

struct Timing {
  double ms_per_frame = 0.0, cpu_ms_per_frame = 0.0;
};
std::map<std::string, Timing> g_results;

void record(benchmark::State& state, const std::string& name, double wall, double cpu,
            std::size_t frames_done) {
  Timing t;
  t.ms_per_frame = 1e3 * wall / static_cast<double>(frames_done);
  t.cpu_ms_per_frame = 1e3 * cpu / static_cast<double>(frames_done);
  g_results[name] = t;
  state.counters["ms_per_frame"] = t.ms_per_frame;
  state.counters["cpu_ms_per_frame"] = t.cpu_ms_per_frame;
  state.SetLabel(name);
}

std::string threads_name(std::int64_t threads) {
  return std::to_string(threads) + (threads == 1 ? " thread" : " threads");
}
/// "fresh": a new map per iteration (allocation included); "warm": the map already holds the
/// frames once (no allocation), the steady-state cost of integrating over a known area.
const char* mode_name(std::int64_t warm) {
  return warm ? "warm" : "fresh";
}

/// Ours: arguments threads, carve free space (1) or surface band only (0), warm map (1).
void BM_Sweepmap(benchmark::State& state) {
  const auto& f = bench::bunker_frames();
  map::TsdfParams params;
  params.voxel_size_m = kVoxel;
  params.truncation_voxels = kTruncationVoxels;
  params.max_threads = static_cast<int>(state.range(0));
  params.carve_free_space = state.range(1) != 0;
  double wall = 0.0, cpu = 0.0;
  std::size_t done = 0, updated = 0;
  const bool warm = state.range(2) != 0;
  map::TsdfMap warm_map(params);
  if (warm) {
    for (const auto& frame : f) warm_map.integrate(frame);
  }
  for (auto _ : state) {
    map::TsdfMap fresh_map(warm ? map::TsdfParams{} : params);
    map::TsdfMap& map = warm ? warm_map : fresh_map;
    const auto t0 = std::chrono::steady_clock::now();
    const double c0 = bench::cpu_now();
    for (const auto& frame : f) updated += map.integrate(frame).voxels_updated;
    cpu += bench::cpu_now() - c0;
    wall += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    done += f.size();
    benchmark::DoNotOptimize(map.layer().num_blocks());
  }
  state.counters["voxels_per_frame"] = static_cast<double>(updated) / static_cast<double>(done);
  record(state,
         std::string("sweepmap, ") + (state.range(1) ? "carving" : "surface only") + ", " +
             mode_name(state.range(2)) + ", " + threads_name(state.range(0)),
         wall, cpu, done);
}
BENCHMARK(BM_Sweepmap)
    ->ArgsProduct({{1, 2}, {1, 0}, {0, 1}})
    ->ArgNames({"threads", "carve", "warm"})
    ->Unit(benchmark::kMillisecond)
    ->MinTime(1.0);

#ifdef SWEEPMAP_HAVE_OPEN3D
namespace o3d = open3d;

/// The frames as Open3D RGBD images (float depth in metres, 0 = none; a dummy colour image, as
/// Open3D's RGBDImage wants one) and world → camera extrinsics. Open3D's pixel centres sit at
/// integer coordinates, ours at +0.5: the principal point is shifted by half a pixel.
struct Open3dFrames {
  std::vector<o3d::geometry::RGBDImage> images;
  std::vector<Eigen::Matrix4d> extrinsics;
  o3d::camera::PinholeCameraIntrinsic intrinsic;
  Open3dFrames() {
    const auto& f = bench::bunker_frames();
    const sim::CameraIntrinsics& k = f.front().intrinsics;
    intrinsic = o3d::camera::PinholeCameraIntrinsic(k.width_px, k.height_px, k.fx(), k.fy(),
                                                    k.cx() - 0.5, k.cy() - 0.5);
    const double max_range = map::TsdfParams{}.max_range_m;
    for (const auto& frame : f) {
      o3d::geometry::RGBDImage rgbd;
      rgbd.depth_.Prepare(k.width_px, k.height_px, 1, 4);
      rgbd.color_.Prepare(k.width_px, k.height_px, 3, 1);
      auto* d = rgbd.depth_.PointerAs<float>();
      for (std::size_t i = 0; i < frame.depth_m.size(); ++i) {
        const float z = frame.depth_m[i];
        d[i] = std::isfinite(z) && z <= max_range ? z : 0.f;
      }
      images.push_back(std::move(rgbd));
      Eigen::Matrix4d world_from_camera = Eigen::Matrix4d::Identity();
      world_from_camera.topLeftCorner<3, 3>() = frame.pose.rotation();
      world_from_camera.topRightCorner<3, 1>() = frame.pose.position_m;
      extrinsics.push_back(world_from_camera.inverse());
    }
  }
};

/// Arguments: OpenMP threads (Open3D's UniformTSDFVolume loops are OpenMP-parallel), warm (1).
void BM_Open3dScalableTsdf(benchmark::State& state) {
  static const Open3dFrames o;
  const int threads = static_cast<int>(state.range(0));
#ifdef SWEEPMAP_HAVE_OPENMP
  omp_set_num_threads(threads);
#endif
  double wall = 0.0, cpu = 0.0;
  std::size_t done = 0, units = 0;
  namespace integration = o3d::pipelines::integration;
  const bool warm = state.range(1) != 0;
  integration::ScalableTSDFVolume warm_volume(kVoxel, kTruncationVoxels * kVoxel,
                                              integration::TSDFVolumeColorType::NoColor);
  if (warm) {
    for (std::size_t i = 0; i < o.images.size(); ++i)
      warm_volume.Integrate(o.images[i], o.intrinsic, o.extrinsics[i]);
  }
  for (auto _ : state) {
    integration::ScalableTSDFVolume fresh_volume(kVoxel, kTruncationVoxels * kVoxel,
                                                 integration::TSDFVolumeColorType::NoColor);
    integration::ScalableTSDFVolume& volume = warm ? warm_volume : fresh_volume;
    const auto t0 = std::chrono::steady_clock::now();
    const double c0 = bench::cpu_now();
    for (std::size_t i = 0; i < o.images.size(); ++i)
      volume.Integrate(o.images[i], o.intrinsic, o.extrinsics[i]);
    cpu += bench::cpu_now() - c0;
    wall += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    done += o.images.size();
    units = volume.volume_units_.size();
    benchmark::DoNotOptimize(units);
  }
  // Voxels Open3D updates per frame are all voxels of the touched units: report the units.
  state.counters["volume_units_16^3"] = static_cast<double>(units);
  record(state,
         std::string("Open3D ScalableTSDFVolume, ") + mode_name(state.range(1)) + ", " +
             threads_name(threads),
         wall, cpu, done);
}
BENCHMARK(BM_Open3dScalableTsdf)
    ->ArgsProduct({{1, 2}, {0, 1}})
    ->ArgNames({"omp_threads", "warm"})
    ->Unit(benchmark::kMillisecond)
    ->MinTime(1.0);
#endif

}  // namespace

int main(int argc, char** argv) {
#ifndef SWEEPMAP_HAVE_OPEN3D
  std::printf("skipped: Open3D (libopen3d-dev) not installed\n");
  return 0;
#endif
  // Open3D honours omp_set_num_threads() only when OMP_NUM_THREADS is set (see the top).
  setenv("OMP_NUM_THREADS", "2", 0);
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  if (g_results.empty()) return 0;
  std::printf(
      "\n%zu frames 752x480, voxel %.2f m, truncation %.2f m, same thread count on both sides\n",
      bench::bunker_frames().size(), kVoxel, kVoxel * kTruncationVoxels);
  std::printf("%-48s %10s %13s %16s %16s\n", "integrator", "ms/frame", "cpu ms/frame",
              "Open3D/this wall", "Open3D/this CPU");
  for (const char* mode : {"fresh", "warm"}) {
    for (const char* threads : {"1 thread", "2 threads"}) {
      const std::string tail = std::string(mode) + ", " + threads;
      const auto o3d = g_results.find("Open3D ScalableTSDFVolume, " + tail);
      for (const auto& [name, t] : g_results) {
        if (name.size() < tail.size() ||
            name.compare(name.size() - tail.size(), std::string::npos, tail) != 0) {
          continue;
        }
        if (o3d == g_results.end()) {
          std::printf("%-48s %10.2f %13.2f\n", name.c_str(), t.ms_per_frame, t.cpu_ms_per_frame);
        } else {
          std::printf("%-48s %10.2f %13.2f %15.2fx %15.2fx\n", name.c_str(), t.ms_per_frame,
                      t.cpu_ms_per_frame, o3d->second.ms_per_frame / t.ms_per_frame,
                      o3d->second.cpu_ms_per_frame / t.cpu_ms_per_frame);
        }
      }
    }
  }
  return 0;
}
