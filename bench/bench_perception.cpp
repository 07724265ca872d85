// The real image networks (paper Sec. 3.2) on 2 OpenCV threads, with pre-processing (resize,
// normalisation, blob), the network, and post-processing (soft-max and label mapping
// resized to the image / decoding and NMS) timed apart: ESPNetv2 at every width on one
// LibTorch thread at 512x288, 848x480 and the KITTI frame's own 1242x375, ENet at 1024x512 and
// 848x480 on the KITTI frame, FastestDet at 352x352, Yolo-Fastest at 320x320 on a thermal
// image (AGC).
// Needs ../shared (models and data); each benchmark says so and skips without it.
//   bench_perception --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>

#include <filesystem>
#include <map>
#include <opencv2/imgproc.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "semfuse/core/simd.hpp"
#include "semfuse/io/torch_pickle.hpp"
#include "semfuse/perception/espnetv2.hpp"
#include "semfuse/perception/image_models.hpp"
#include "semfuse/perception/lidar_segmenter.hpp"
#include "semfuse/perception/thermal_agc.hpp"

namespace {

using namespace semfuse;
namespace fs = std::filesystem;

const fs::path kShared = SEMFUSE_SHARED_DIR;

enum Phase { kPre, kNet, kPost };

struct Case {
  perception::ImageModelConfig config;
  cv::Mat image;
};

/// The model of a config YAML with its file under ../shared/models; std::nullopt without it.
std::optional<Case> load(const std::string& yaml, const fs::path& image, int width, int height, bool thermal,
                         cv::Size resize_image = {}) {
  perception::ImageModelConfig c = perception::loadImageModelConfig(fs::path(SEMFUSE_CONFIG_DIR) / "models" / yaml);
  const auto rebase = [](const fs::path& p) { return p.empty() ? p : kShared / "models" / p.parent_path().filename() / p.filename(); };
  c.model = rebase(c.model);
  c.weights = rebase(c.weights);
  if (width > 0) {
    c.input.width = width;
    c.input.height = height;
  }
  if (!fs::exists(c.model) || !fs::exists(image)) return std::nullopt;
  cv::Mat img = cv::imread(image.string(), thermal ? cv::IMREAD_GRAYSCALE : cv::IMREAD_COLOR);
  if (!resize_image.empty()) cv::resize(img, img, resize_image, 0, 0, cv::INTER_AREA);
  if (thermal) {
    cv::Mat raw16;
    img.convertTo(raw16, CV_16U, 257.0);
    img = perception::thermalAgc(raw16);
  }
  return Case{c, img};
}

/// Args: phase, input width, height. `threads`: OpenCV's and LibTorch's.
void runPhase(benchmark::State& state, const std::optional<Case>& k, int threads = 2) {
  if (!k) {
    state.SkipWithError("../shared models or data absent");
    return;
  }
  cv::setNumThreads(threads);
  perception::configureTorchRuntime(threads);
  const auto space = core::LabelSpace::semfuse15();
  auto backend = perception::InferenceBackend::open(k->config);
  const cv::Mat blob = perception::makeInputBlob(k->image, k->config.input);
  const std::vector<cv::Mat> outs = backend->forward(blob);
  const auto& mapping = space.mapping(k->config.labels);
  const auto phase = static_cast<Phase>(state.range(0));
  for (auto _ : state) {
    if (phase == kPre) {
      benchmark::DoNotOptimize(perception::makeInputBlob(k->image, k->config.input));
    } else if (phase == kNet) {
      benchmark::DoNotOptimize(backend->forward(blob));
    } else if (k->config.task == perception::ImageModelConfig::Task::kSegmentation) {
      benchmark::DoNotOptimize(perception::scoresToLabelSpace(outs[0], mapping, space.size(), k->image.cols, k->image.rows, k->config.input));
    } else {
      const int W = k->config.input.width, H = k->config.input.height;
      auto raw = k->config.decoder == perception::DetectionDecoder::kFastestDet
                     ? perception::decodeFastestDet(outs[0], W, H, k->config.score_threshold)
                     : perception::decodeYolo(outs, W, H, k->config.score_threshold);
      benchmark::DoNotOptimize(perception::nonMaximumSuppression(std::move(raw), k->config.nms_threshold));
    }
  }
  state.SetLabel(phase == kPre ? "pre-processing" : phase == kNet ? "network" : "post-processing");
}

const fs::path kKitti = kShared / "data" / "kitti_object_000008" / "image_2" / "000008.png";
const fs::path kThermal = kShared / "data" / "thermal_flir_jpeg" / "people_lab.jpg";

void BM_Enet(benchmark::State& state) {
  static const auto k1024 = load("enet_cityscapes.yaml", kKitti, 1024, 512, false);
  static const auto k848 = load("enet_cityscapes.yaml", kKitti, 848, 480, false);
  runPhase(state, state.range(1) == 1024 ? k1024 : k848);
}
BENCHMARK(BM_Enet)->ArgsProduct({{kPre, kNet, kPost}, {1024, 848}})->Unit(benchmark::kMillisecond)->UseRealTime();

/// ESPNetv2 on one thread, each width, at a camera's 848x480 (the KITTI frame resized: the
/// time does not depend on the content) and at KITTI's own 1242x375, both at image scale 1.
/// Args: phase, width index (s = 0.5, 1.0, 1.5, 2.0), image width (848 or 1242).
void BM_EspNetV2(benchmark::State& state) {
  static const char* kYaml[4] = {"espnetv2_s0.5.yaml", "espnetv2_s1.0.yaml", "espnetv2_s1.5.yaml", "espnetv2_s2.0.yaml"};
  static std::map<std::pair<int, int>, std::optional<Case>> cases;
  const auto key = std::make_pair(static_cast<int>(state.range(1)), static_cast<int>(state.range(2)));
  if (!cases.count(key)) {
    // 848: the RGB-D cameras' frames; 512: the pipeline's input at scale 0.6 of theirs
    // (config/pipeline/real-image-models.yaml); 1242: the KITTI frame itself.
    const cv::Size size = key.second == 848 ? cv::Size(848, 480) : key.second == 512 ? cv::Size(512, 288) : cv::Size();
    cases[key] = load(kYaml[key.first], kKitti, 0, 0, false, size);
  }
  runPhase(state, cases[key], 1);
}
BENCHMARK(BM_EspNetV2)->ArgsProduct({{kPre, kNet, kPost}, {0, 1, 2, 3}, {512, 848, 1242}})->Unit(benchmark::kMillisecond)->UseRealTime();

/// The ESPNetv2 network alone at 848x480 on one thread at the kernels' AVX2 or AVX-512 level
/// (the 1x1s' 8- or 16-lane tiles), for the A/B of docs/perception.md. Args: width index
/// (s = 0.5, 1.0, 1.5, 2.0), SIMD level (1 AVX2, 2 AVX-512; skipped where the CPU lacks it).
void BM_EspNetV2SimdLevels(benchmark::State& state) {
  static const char* kWidth[4] = {"0.5", "1.0", "1.5", "2.0"};
  const std::string s = kWidth[state.range(0)];
  const fs::path file = kShared / "models" / "espnetv2_cityscapes" / ("espnetv2_s_" + s + "_city_1024x512.pth");
  if (!fs::exists(file)) {
    state.SkipWithError("../shared models absent");
    return;
  }
  const core::SimdLevel level = state.range(1) == 2 ? core::SimdLevel::kAvx512 : core::SimdLevel::kAvx2;
  if (level > core::bestSimdLevel()) {
    state.SkipWithError("this CPU lacks the SIMD level");
    return;
  }
  perception::configureTorchRuntime(1);
  const perception::EspNetV2 net(io::readLegacyTorchStateDict(file), std::stod(s), 20);
  constexpr int h = 480, w = 848;
  static_assert(h % perception::kEspNetV2Stride == 0 && w % perception::kEspNetV2Stride == 0);
  std::vector<float> x(3 * h * w), out(static_cast<std::size_t>(20 * (h / 2) * (w / 2)));
  for (std::size_t i = 0; i < x.size(); ++i) x[i] = static_cast<float>(i % 255) / 127.0f - 1.0f;
  const core::SimdLevel before = core::simdLevel();
  core::setSimdLevel(level);
  for (auto _ : state) net.forward(x.data(), h, w, out.data());
  core::setSimdLevel(before);
  state.SetLabel(core::simdLevelName(level));
}
BENCHMARK(BM_EspNetV2SimdLevels)->ArgsProduct({{0, 1, 2, 3}, {2, 1}})->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_FastestDet(benchmark::State& state) {
  static const auto k = load("fastestdet.yaml", kKitti, 352, 352, false);
  runPhase(state, k);
}
BENCHMARK(BM_FastestDet)->DenseRange(kPre, kPost)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_YoloFastestThermal(benchmark::State& state) {
  static const auto k = load("yolo_fastest_body.yaml", kThermal, 320, 320, true);
  runPhase(state, k);
}
BENCHMARK(BM_YoloFastestThermal)->DenseRange(kPre, kPost)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
