// Simulator throughput on the procedural campus: rays/s for the OS0-128 pattern (a full
// rolling scan, ground truth and noise included) and the 848x480 camera pattern (shading,
// depth, ground truth and boxes included), on 1 and 2 threads. Quote medians:
//   bench_sim --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>
#include <tbb/global_control.h>

#include "campus_scene.hpp"

namespace {

using namespace semfuse;

using Scene = bench::CampusScene;

/// Ten fixed instants along the default flight: every run measures the same views.
const std::vector<double> kTimes = {1.0, 3.7, 6.4, 9.1, 11.8, 14.5, 17.2, 19.9, 22.6, 25.3};

Scene& scene(bool lidar_realism = false) {
  static Scene plain(false), realism(true);
  return lidar_realism ? realism : plain;
}

/// Args: columns, threads, and 1 for the world and sensor with lidar_realism.
void BM_LidarScan(benchmark::State& state) {
  tbb::global_control threads(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(state.range(1)));
  const bool realism = state.range(2) != 0;
  Scene& s = scene(realism);
  const sim::SensorRig rig = sim::SensorRig::uav(static_cast<int>(state.range(0)));
  const sim::LidarSimulator lidar(realism ? rig.lidar.withRealism() : rig.lidar);
  for (auto _ : state) {
    for (double t : kTimes) {
      auto scan = lidar.scan(s.caster, s.flight, rig.T_B_L, t, 1);
      benchmark::DoNotOptimize(scan.range_m.data());
    }
  }
  state.counters["ms/scan"] = benchmark::Counter(static_cast<double>(state.iterations()) * kTimes.size() / 1000.0,
                                                 benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  state.counters["rays/s"] = benchmark::Counter(static_cast<double>(state.iterations()) * kTimes.size() * rig.lidar.columns * 128,
                                                benchmark::Counter::kIsRate);
}
BENCHMARK(BM_LidarScan)->Args({1024, 1, 0})->Args({1024, 2, 0})->Args({2048, 2, 0})->Args({1024, 2, 1})->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_CameraFrame(benchmark::State& state) {
  tbb::global_control threads(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(state.range(0)));
  Scene& s = scene();
  const sim::SensorRig rig = sim::SensorRig::uav();
  const sim::CameraRenderer renderer(rig.cameras[0].model, rig.cameras[0].T_B_C, s.space.id("sky"),
                                     {s.space.id("person"), s.space.id("car")});
  for (auto _ : state) {
    for (double t : kTimes) {
      auto frame = renderer.render(s.caster, s.flight, t, 1);
      benchmark::DoNotOptimize(frame.rgb.data);
    }
  }
  state.counters["ms/frame"] = benchmark::Counter(static_cast<double>(state.iterations()) * kTimes.size() / 1000.0,
                                                  benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  state.counters["rays/s"] = benchmark::Counter(static_cast<double>(state.iterations()) * kTimes.size() * 848 * 480,
                                                benchmark::Counter::kIsRate);
}
BENCHMARK(BM_CameraFrame)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

// Bare Embree throughput on the camera pattern: intersection only, no shading.
void BM_CameraRaysOnly(benchmark::State& state) {
  tbb::global_control threads(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(state.range(0)));
  Scene& s = scene();
  const sim::SensorRig rig = sim::SensorRig::uav();
  const geometry::PinholeCamera cam(rig.cameras[0].model.intrinsics);
  const geometry::SE3 T_W_C = s.flight.poseAt(5.0) * rig.cameras[0].T_B_C;
  std::vector<sim::Ray> rays;
  for (int v = 0; v < 480; ++v)
    for (int u = 0; u < 848; ++u) {
      rays.push_back({T_W_C.translation().cast<float>(), (T_W_C.rotationMatrix() * cam.unproject({u, v}).normalized()).cast<float>()});
    }
  std::vector<sim::RayHit> hits(rays.size());
  for (auto _ : state) {
    s.caster.intersect(rays.data(), hits.data(), rays.size());
    benchmark::DoNotOptimize(hits.data());
  }
  state.counters["rays/s"] = benchmark::Counter(static_cast<double>(state.iterations()) * rays.size(), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_CameraRaysOnly)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

// Moving every dynamic object (instance transforms and the top-level BVH commit): the cost
// of one time quantum.
void BM_SetTime(benchmark::State& state) {
  Scene& s = scene();
  double t = 1.0;
  for (auto _ : state) {
    s.caster.setTime(t);
    t += 0.003;
  }
}
BENCHMARK(BM_SetTime)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
