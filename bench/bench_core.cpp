// Micro-benchmarks of the per-point math every later stage runs (quote medians:
//   bench_core --benchmark_repetitions=5 --benchmark_report_aggregates_only=true).
#include <benchmark/benchmark.h>

#include <random>

#include "semfuse/core/log_prob.hpp"
#include "semfuse/geometry/spherical_projection.hpp"

namespace {

constexpr std::size_t kC = 15;

std::vector<float> randomLogDistributions(std::size_t n) {
  std::mt19937 rng(1);
  std::normal_distribution<float> g(0, 3);
  std::vector<float> v(n * kC);
  for (auto& x : v) x = g(rng);
  for (std::size_t i = 0; i < n; ++i) semfuse::core::logSoftmax(&v[i * kC], &v[i * kC], kC);
  return v;
}

// One Bayes update (Eq. 13, 14, 17) per point of a 131,072-point OS0-128 scan.
void BM_BayesUpdateScan(benchmark::State& state) {
  const std::size_t n = 131072;
  std::vector<float> prior = randomLogDistributions(n);
  const std::vector<float> obs = randomLogDistributions(n);
  for (auto _ : state) {
    for (std::size_t i = 0; i < n; ++i) {
      semfuse::core::bayesUpdateLog(&prior[i * kC], &obs[i * kC], kC);
    }
    benchmark::DoNotOptimize(prior.data());
  }
  state.SetItemsProcessed(state.iterations() * n);
}
BENCHMARK(BM_BayesUpdateScan)->Unit(benchmark::kMillisecond);

// Spherical projection (Eq. 18) with z-buffer of a full 1024x128 scan.
void BM_SphericalProjectScan(benchmark::State& state) {
  const int w = static_cast<int>(state.range(0)), h = static_cast<int>(state.range(1));
  semfuse::geometry::SphericalProjectionConfig cfg;
  cfg.width = w;
  cfg.height = h;
  const semfuse::geometry::SphericalProjection proj(cfg);
  const semfuse::geometry::SphericalProjection sensor;  // 1024 x 128 OS0 pattern
  std::mt19937 rng(2);
  std::uniform_real_distribution<float> range(1, 60);
  std::vector<Eigen::Vector3f> pts;
  for (int v = 0; v < 128; ++v)
    for (int u = 0; u < 1024; ++u) pts.push_back(sensor.unproject(u, v, range(rng)));
  for (auto _ : state) {
    auto img = proj.project(pts);
    benchmark::DoNotOptimize(img.index.data());
  }
  state.SetItemsProcessed(state.iterations() * pts.size());
}
BENCHMARK(BM_SphericalProjectScan)->Args({1024, 128})->Args({512, 64})->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
