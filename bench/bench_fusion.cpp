// Point-cloud fusion (paper Sec. 3.3) of a simulated 1024x128 OS0-128 scan with two RGB
// cameras (848x480, 15-class logits from the error model), the thermal camera and 10
// detections. The paper spends about 25 ms of CPU per scan for this (Table 2).
//   bench_fusion --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>
#include <tbb/global_control.h>

#include "semfuse/core/log_prob.hpp"
#include "semfuse/core/simd.hpp"
#include "semfuse/fusion/cloud_fusion.hpp"
#include "semfuse/fusion/image_fusion.hpp"
#include "semfuse/io/sequence.hpp"
#include "semfuse/sim/error_models.hpp"
#include "campus_scene.hpp"

namespace {

using namespace semfuse;

struct Fixture : bench::CampusScene {
  core::PointCloud cloud;
  std::vector<geometry::PinholeCamera> cameras;
  std::vector<core::ProbImage> logits;
  std::vector<fusion::CameraObservation> observations;
  cv::Mat depth_m;            // the first RGB camera's depth, metres
  geometry::SE3 T_W_C;        // and its pose

  Fixture() {
    const double t = 6.0;
    const io::RangeScan scan = sim::LidarSimulator(rig.lidar).scan(caster, flight, rig.T_B_L, t, 1);
    cloud = io::rangeScanToCloud(scan, rig.lidar.stream(rig.T_B_L));
    cloud.initLogProbs(space.size());  // stands in for the LiDAR network's output
    const sim::SegmentationErrorModel seg({}, space);
    for (const auto& c : rig.cameras) cameras.emplace_back(c.model.intrinsics);
    for (std::size_t c = 0; c < rig.cameras.size(); ++c) {
      const auto& mc = rig.cameras[c];
      sim::CameraRenderer r(mc.model, mc.T_B_C, space.id("sky"), {space.id("person"), space.id("car")});
      const auto frame = r.render(caster, flight, t + mc.phase_s, 1);
      fusion::CameraObservation obs{&cameras[c], mc.T_B_C, t + mc.phase_s, nullptr, {}};
      if (mc.model.kind == sim::CameraModel::Kind::kRgbd) logits.push_back(seg.apply(frame.label, cv::Mat(), frame.boxes, 0));
      if (c == 0) {
        frame.depth.convertTo(depth_m, CV_32F, 0.001);
        T_W_C = flight.poseAt(t + mc.phase_s) * mc.T_B_C;
      }
      observations.push_back(obs);
    }
    observations[0].scores = &logits[0];
    observations[1].scores = &logits[1];
    for (int k = 0; k < 10; ++k) {  // ten detections spread over the three images
      core::Detection2D d;
      d.box = {40.0f * k, 100.0f, 40.0f * k + 60, 220.0f};
      d.class_id = space.id("person");
      d.score = 0.8f;
      observations[static_cast<std::size_t>(k) % 3].detections.push_back(d);
    }
  }
};

Fixture& fixture() {
  static Fixture f;
  return f;
}

/// The kernels' SIMD level from a benchmark argument (0 baseline, 1 AVX2), or false (and the
/// benchmark skipped) where the CPU lacks it.
bool useSimdLevel(benchmark::State& state, std::int64_t arg) {
  const core::SimdLevel level = arg ? core::SimdLevel::kAvx2 : core::SimdLevel::kBaseline;
  if (level > core::bestSimdLevel()) {
    state.SkipWithError("this CPU lacks AVX2");
    return false;
  }
  core::setSimdLevel(level);
  return true;
}

void BM_CloudFusion(benchmark::State& state) {
  Fixture& f = fixture();
  if (!useSimdLevel(state, state.range(2))) return;
  fusion::CloudFusionConfig cfg;
  cfg.clustering = static_cast<fusion::BoxClustering>(state.range(0));
  const tbb::global_control threads(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(state.range(1)));
  std::size_t in_camera = 0;
  for (auto _ : state) {
    state.PauseTiming();
    core::PointCloud cloud = f.cloud;
    state.ResumeTiming();
    in_camera = fusion::fuseCloud(cloud, f.space.size(), f.flight, f.rig.T_B_L, f.observations, cfg).in_any_camera;
    benchmark::DoNotOptimize(cloud.logProbData().data());
  }
  state.counters["points"] = static_cast<double>(f.cloud.size());
  state.counters["in_camera"] = static_cast<double>(in_camera);
}
// Args: clustering, threads, SIMD level (0 baseline, 1 AVX2).
constexpr int kEuclidean = static_cast<int>(fusion::BoxClustering::kEuclidean), kNone = static_cast<int>(fusion::BoxClustering::kNone);
BENCHMARK(BM_CloudFusion)->ArgNames({"clustering", "threads", "avx2"})
    ->Args({kEuclidean, 1, 1})->Args({kNone, 1, 1})->Args({kEuclidean, 2, 1})->Args({kEuclidean, 1, 0})->Args({kEuclidean, 2, 0})
    ->Unit(benchmark::kMillisecond)->UseRealTime();

// The same without score images: projection, pose cache and detections only (what the
// score lookup and Bayes update cost is the difference).
void BM_CloudFusionGeometryOnly(benchmark::State& state) {
  Fixture& f = fixture();
  core::setSimdLevel(core::bestSimdLevel());
  const tbb::global_control threads(tbb::global_control::max_allowed_parallelism, 1);
  auto observations = f.observations;
  for (auto& o : observations) o.scores = nullptr;
  for (auto _ : state) {
    state.PauseTiming();
    core::PointCloud cloud = f.cloud;
    state.ResumeTiming();
    benchmark::DoNotOptimize(fusion::fuseCloud(cloud, f.space.size(), f.flight, f.rig.T_B_L, observations, {}).in_any_camera);
  }
}
BENCHMARK(BM_CloudFusionGeometryOnly)->Unit(benchmark::kMillisecond)->UseRealTime();

// The fused semantic image at 848x480, 15 classes: soft-max, warping of the previous fused
// image by depth and pose, Eq. (6) smoothing, RGB and thermal detections (Eq. 7).
void BM_ImageFusion(benchmark::State& state) {
  Fixture& f = fixture();
  if (!useSimdLevel(state, state.range(1))) return;
  const tbb::global_control threads(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(state.range(0)));
  const auto& rgb = f.rig.cameras[0];
  const auto& th = f.rig.cameras[2];
  fusion::ImageFusion image(fusion::ImageFusionConfig{}, f.space, f.cameras[0]);
  const fusion::ThermalView thermal{&f.cameras[2], rgb.T_B_C.inverse() * th.T_B_C, f.observations[2].detections};
  fusion::ImageFusionStats st;
  for (int k = 0; k < 2; ++k) {  // a previous frame, and both of the fusion's buffers allocated
    image.fuse(f.logits[0], f.depth_m, f.T_W_C, f.observations[0].detections, thermal, &st);
  }
  for (auto _ : state) {
    const auto& out = image.fuse(f.logits[0], f.depth_m, f.T_W_C, f.observations[0].detections, thermal, &st);
    benchmark::DoNotOptimize(out.data().data());
  }
  state.counters["smoothed_share"] = static_cast<double>(st.smoothed) / st.pixels;
}
// Args: threads, SIMD level (0 baseline, 1 AVX2).
BENCHMARK(BM_ImageFusion)->ArgNames({"threads", "avx2"})->Args({1, 1})->Args({2, 1})->Args({1, 0})->Args({2, 0})
    ->Unit(benchmark::kMillisecond)->UseRealTime();

// Its parts, one thread, best SIMD level: the soft-max alone (no depth: no smoothing, no thermal, no
// detections), and with the warp and smoothing (no detections).
void BM_ImageFusionParts(benchmark::State& state) {
  Fixture& f = fixture();
  core::setSimdLevel(core::bestSimdLevel());
  const tbb::global_control threads(tbb::global_control::max_allowed_parallelism, 1);
  fusion::ImageFusion image(fusion::ImageFusionConfig{}, f.space, f.cameras[0]);
  const cv::Mat depth = state.range(0) ? f.depth_m : cv::Mat();
  for (int k = 0; k < 2; ++k) image.fuse(f.logits[0], depth, f.T_W_C, {}, std::nullopt);  // as above
  for (auto _ : state) benchmark::DoNotOptimize(image.fuse(f.logits[0], depth, f.T_W_C, {}, std::nullopt).data().data());
}
BENCHMARK(BM_ImageFusionParts)->ArgName("smoothing")->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
