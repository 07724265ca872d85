// The LiDAR network (paper Sec. 3.2, Table 1): SalsaNext's forward pass at batch 1 for the
// full width and the lighter variants, at 512x64 (the OS0-128 scan subsampled 2x) and
// 1024x128, on 1 and 2 LibTorch threads; the module alone on an NCHW against a channels-last
// batch (what LidarSegmenter::Impl::run chooses, and why); and one whole scan through the
// segmenter (projection, network, back-projection to every point).
//   bench_lidar --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
// SEMFUSE_DEFAULT_MALLOC=1 keeps glibc's malloc defaults, for the comparison.
#include <benchmark/benchmark.h>

#include <random>

#include "semfuse/perception/lidar_segmenter.hpp"
#include "semfuse/perception/salsanext.hpp"

namespace {

using namespace semfuse;

perception::LidarModelConfig modelConfig(double width, int columns, int rows) {
  perception::LidarModelConfig c;
  c.net.width = width;
  c.input.projection.width = columns;
  c.input.projection.height = rows;
  return c;
}

perception::RangeInput randomInput(const perception::LidarSegmenter& seg) {
  perception::RangeInput in;
  in.width = seg.pipeline().width();
  in.height = seg.pipeline().height();
  in.channels = seg.config().net.in_channels;
  in.data.resize(static_cast<std::size_t>(in.channels) * in.width * in.height);
  std::mt19937 rng(1);
  std::normal_distribution<float> n(0.0f, 1.0f);
  for (float& v : in.data) v = n(rng);
  return in;
}

// Args: width x 100, columns, rows, threads.
void BM_Forward(benchmark::State& state) {
  const double width = static_cast<double>(state.range(0)) / 100.0;
  perception::configureTorchRuntime(static_cast<int>(state.range(3)));
  const auto seg = perception::LidarSegmenter::create(
      modelConfig(width, static_cast<int>(state.range(1)), static_cast<int>(state.range(2))));
  const auto input = randomInput(seg);
  for (int i = 0; i < 2; ++i) benchmark::DoNotOptimize(seg.forward(input));  // warm-up
  for (auto _ : state) benchmark::DoNotOptimize(seg.forward(input));
  state.counters["params_M"] = static_cast<double>(seg.numParameters()) / 1e6;
}
BENCHMARK(BM_Forward)
    ->ArgNames({"width%", "cols", "rows", "threads"})
    ->ArgsProduct({{100, 50, 25}, {512}, {64}, {1, 2}})
    ->Args({100, 1024, 128, 2})
    ->Args({50, 1024, 128, 2})
    ->Args({25, 1024, 128, 2})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// The module's forward pass on a 1 x 5 x 64 x 512 batch in NCHW (layout 0) or channels-last
// (1) memory, 2 threads. Args: width x 100, layout.
void BM_ForwardLayout(benchmark::State& state) {
  perception::configureTorchRuntime(2);
  perception::SalsaNextConfig c;
  c.width = static_cast<double>(state.range(0)) / 100.0;
  c.in_channels = 5;
  torch::manual_seed(1);
  perception::SalsaNext net(c);
  net->eval();
  c10::InferenceMode guard;
  torch::Tensor x = torch::randn({1, 5, 64, 512});
  if (state.range(1)) x = x.contiguous(at::MemoryFormat::ChannelsLast);
  for (int i = 0; i < 2; ++i) benchmark::DoNotOptimize(net->forward(x));  // warm-up
  for (auto _ : state) benchmark::DoNotOptimize(net->forward(x));
}
BENCHMARK(BM_ForwardLayout)
    ->ArgNames({"width%", "nhwc"})
    ->ArgsProduct({{50, 25}, {0, 1}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// A whole OS0-128-like scan: 1024 x 128 points of a sphere of varying radius, subsampled
// to the network's 512 x 64, back-projected to all 131k points, with and without kNN.
void BM_SegmentScan(benchmark::State& state) {
  const double width = static_cast<double>(state.range(0)) / 100.0;
  perception::configureTorchRuntime(2);
  auto cfg = modelConfig(width, 1024, 128);
  cfg.input.subsample = 2;
  const auto seg = perception::LidarSegmenter::create(cfg);
  core::PointCloud cloud;
  for (int v = 0; v < 128; ++v) {
    for (int u = 0; u < 1024; ++u) {
      const double az = M_PI * (1.0 - 2.0 * (u + 0.5) / 1024), el = M_PI / 4 * (1.0 - 2.0 * (v + 0.5) / 128);
      const double r = 5.0 + 10.0 * std::abs(std::sin(3 * az) * std::cos(2 * el));
      cloud.push_back(Eigen::Vector3f(static_cast<float>(r * std::cos(el) * std::cos(az)),
                                      static_cast<float>(r * std::cos(el) * std::sin(az)), static_cast<float>(r * std::sin(el))),
                      0.0f, 50.0f, static_cast<std::uint16_t>(v));
    }
  }
  perception::KnnConfig knn;
  knn.enabled = state.range(1) != 0;
  for (auto _ : state) {
    core::PointCloud c = cloud;
    benchmark::DoNotOptimize(seg.segment(c, knn));
  }
}
BENCHMARK(BM_SegmentScan)->ArgNames({"width%", "knn"})->ArgsProduct({{100, 25}, {0, 1}})->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
