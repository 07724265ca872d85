// ESPNetv2: the EESP unit against hand arithmetic on a state dict made here, the loader's
// name and shape checks, determinism, the fast NHWC path against LibTorch's own operators on
// the real weights, and the real network on the real KITTI frame (skipped without ../shared).
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstring>
#include <thread>
#include <opencv2/imgcodecs.hpp>

#include "semfuse/core/error.hpp"
#include "semfuse/core/simd.hpp"
#include "semfuse/perception/espnetv2.hpp"
#include "semfuse/perception/lidar_segmenter.hpp"
#include "kitti_boxes.hpp"
#include "test_utils/test_utils.hpp"

namespace semfuse::perception {
namespace {

namespace fs = std::filesystem;

void put(io::StateDict& sd, const std::string& name, const std::vector<std::int64_t>& shape, const std::vector<float>& v) {
  io::StoredTensor t;
  t.name = name;
  t.shape = shape;
  t.bytes.resize(v.size() * 4);
  std::memcpy(t.bytes.data(), v.data(), t.bytes.size());
  sd.tensors.push_back(std::move(t));
}

/// A batch normalisation that is the identity (var = 1 - eps, so that 1 / sqrt(var + eps) = 1).
void identityBn(io::StateDict& sd, const std::string& p, int c) {
  put(sd, p + ".weight", {c}, std::vector<float>(c, 1.0f));
  put(sd, p + ".bias", {c}, std::vector<float>(c, 0.0f));
  put(sd, p + ".running_mean", {c}, std::vector<float>(c, 0.0f));
  put(sd, p + ".running_var", {c}, std::vector<float>(c, 1.0f - 1e-5f));
  io::StoredTensor n;
  n.name = p + ".num_batches_tracked";
  n.dtype = io::TorchDType::kInt64;
  n.bytes.resize(8);
  sd.tensors.push_back(n);
}

/// One EESP unit of 16 channels (K = 4 branches of n = 4): the reduction passes channel 4j
/// to branch input j, branch k multiplies by k + 1 (its kernel's centre tap), the merge is
/// the identity, the BRs are identities, the last PReLU has slope 0.25.
io::StateDict handUnit() {
  io::StateDict sd;
  const std::string p = "u";
  std::vector<float> proj(4 * 4, 0.0f);
  for (int j = 0; j < 4; ++j) proj[j * 4 + 0] = 1.0f;  // group j's first input: channel 4j
  put(sd, p + ".proj_1x1.conv.weight", {4, 4, 1, 1}, proj);
  identityBn(sd, p + ".proj_1x1.bn", 4);
  put(sd, p + ".proj_1x1.act.weight", {4}, std::vector<float>(4, 1.0f));
  for (int k = 0; k < 4; ++k) {
    std::vector<float> w(4 * 9, 0.0f);
    for (int c = 0; c < 4; ++c) w[c * 9 + 4] = static_cast<float>(k + 1);
    put(sd, p + ".spp_dw." + std::to_string(k) + ".conv.weight", {4, 1, 3, 3}, w);
  }
  std::vector<float> exp(16 * 4, 0.0f);
  for (int o = 0; o < 16; ++o) exp[o * 4 + o % 4] = 1.0f;  // identity within each group of 4
  put(sd, p + ".conv_1x1_exp.conv.weight", {16, 4, 1, 1}, exp);
  identityBn(sd, p + ".conv_1x1_exp.bn", 16);
  identityBn(sd, p + ".br_after_cat.bn", 16);
  put(sd, p + ".br_after_cat.act.weight", {16}, std::vector<float>(16, 1.0f));
  put(sd, p + ".module_act.weight", {16}, std::vector<float>(16, 0.25f));
  sd.file = "hand.pth";
  return sd;
}

TEST(EspNetV2, EespUnitIsHierarchicalFeatureFusionPlusTheResidualByHand) {
  const int h = 5, w = 7;
  std::vector<float> x(16 * h * w);
  for (std::size_t i = 0; i < x.size(); ++i) x[i] = std::sin(0.37f * static_cast<float>(i));
  const std::vector<float> y = runEespUnit(handUnit(), "u", 16, 9, x, h, w);
  ASSERT_EQ(y.size(), x.size());
  // Branch k gives (k + 1) r; HFF sums them up: 1 r, 3 r, 6 r, 10 r. Output channel 4k + j
  // is PReLU_0.25(c_k x[4j] + x[4k + j]).
  const float c[4] = {1, 3, 6, 10};
  for (int k = 0; k < 4; ++k) {
    for (int j = 0; j < 4; ++j) {
      for (int p = 0; p < h * w; ++p) {
        const float v = c[k] * x[(4 * j) * h * w + p] + x[(4 * k + j) * h * w + p];
        const float want = v > 0 ? v : 0.25f * v;
        ASSERT_NEAR(y[(4 * k + j) * h * w + p], want, 1e-5f) << "channel " << 4 * k + j << " pixel " << p;
      }
    }
  }
}

TEST(EspNetV2, AMissingExtraOrMisshapenTensorIsAnErrorNamingIt) {
  const io::StateDict good = handUnit();
  const std::vector<float> x(16 * 4 * 4, 0.5f);
  io::StateDict missing = good;
  missing.tensors.erase(missing.tensors.begin() + 3);
  SEMFUSE_EXPECT_THROW_WITH(runEespUnit(missing, "u", 16, 9, x, 4, 4), "hand.pth: tensor 'u.proj_1x1.bn.running_mean' missing");
  io::StateDict shape = good;
  shape.tensors[0].shape = {4, 4, 1, 2};
  SEMFUSE_EXPECT_THROW_WITH(runEespUnit(shape, "u", 16, 9, x, 4, 4), "tensor 'u.proj_1x1.conv.weight' is 4x4x1x2");
  io::StateDict integer = good;
  integer.tensors[0].dtype = io::TorchDType::kInt64;
  integer.tensors[0].bytes.resize(integer.tensors[0].bytes.size() * 2);
  SEMFUSE_EXPECT_THROW_WITH(runEespUnit(integer, "u", 16, 9, x, 4, 4), "tensor 'u.proj_1x1.conv.weight' is int64, not floating point");
}

std::optional<fs::path> weights(const std::string& s) {
  const auto data = test::sharedDataDir();
  if (!data) return std::nullopt;
  const fs::path f = data->parent_path() / "models" / "espnetv2_cityscapes" / ("espnetv2_s_" + s + "_city_1024x512.pth");
  return fs::is_regular_file(f) ? std::optional<fs::path>(f) : std::nullopt;
}

TEST(EspNetV2, LoadsEveryTensorOfEachWidthByNameAndRefusesAnotherWidth) {
  for (const char* s : {"0.5", "1.0", "1.5", "2.0"}) {
    const auto f = weights(s);
    if (!f) SEMFUSE_SKIP_WITHOUT_SHARED("../shared/models/espnetv2_cityscapes");
    const io::StateDict sd = io::readLegacyTorchStateDict(*f);
    const EspNetV2 net(sd, std::stod(s), 20);
    EXPECT_EQ(net.tensorsLoaded(), 526) << s;
    EXPECT_EQ(espNetV2WidthOf(sd), std::optional<double>(std::stod(s))) << s;
  }
  const io::StateDict half = io::readLegacyTorchStateDict(*weights("0.5"));
  SEMFUSE_EXPECT_THROW_WITH(EspNetV2(half, 1.0, 20), "tensor 'base_net.level1.conv.weight' is 16x3x3x3, ESPNetv2 at width s = 1 expects 32x3x3x3");
  SEMFUSE_EXPECT_THROW_WITH(EspNetV2(half, 0.5, 19), "tensor 'bu_dec_l1.projection_layer.cbr.0.weight' is 10x128x1x1");
  io::StateDict extra = half;
  extra.tensors.push_back(extra.tensors.front());
  extra.tensors.back().name = "classifier.weight";
  SEMFUSE_EXPECT_THROW_WITH(EspNetV2(extra, 0.5, 20), "tensor 'classifier.weight' is not part of ESPNetv2");
  EXPECT_THROW(espNetV2Channels(0.7), std::invalid_argument);
  EXPECT_EQ(espNetV2WidthOf(handUnit()), std::nullopt);
}

TEST(EspNetV2, IsDeterministicAndItsFastPathIsLibTorchsOwnOperators) {
  const auto f = weights("0.5");
  if (!f) SEMFUSE_SKIP_WITHOUT_SHARED("../shared/models/espnetv2_cityscapes");
  const io::StateDict sd = io::readLegacyTorchStateDict(*f);
  const EspNetV2 fast(sd, 0.5, 20);
  EspNetV2Options torch_conv;
  torch_conv.xnnpack = false;  // the fast path's convolutions by LibTorch's conv2d instead
  const EspNetV2 fast_torch_conv(sd, 0.5, 20, torch_conv);
  EspNetV2Options ref_options;
  ref_options.reference_ops = true;
  const EspNetV2 ref(sd, 0.5, 20, ref_options);
  const int h = 96, w = 160;  // not square, so that width and height cannot be swapped unnoticed
  std::vector<float> x(3 * h * w);
  for (std::size_t i = 0; i < x.size(); ++i) x[i] = 2.0f * std::sin(0.013f * static_cast<float>(i)) * std::cos(0.0007f * static_cast<float>(i));
  const std::vector<float> r = ref.forward(x.data(), h, w);
  const core::SimdLevel initial = core::simdLevel();
  // Both kernel levels (the SSE2 baseline and, where the CPU has it, AVX2) and both
  // convolution paths against the reference.
  for (const core::SimdLevel level : {core::SimdLevel::kBaseline, core::bestSimdLevel()}) {
    core::setSimdLevel(level);
    for (const EspNetV2* net : {&fast, &fast_torch_conv}) {
      const std::string what = std::string(core::simdLevelName(level)) + (net == &fast ? ", XNNPACK" : ", LibTorch's conv2d");
      const std::vector<float> a = net->forward(x.data(), h, w), b = net->forward(x.data(), h, w);
      ASSERT_EQ(a.size(), static_cast<std::size_t>(20 * (h / 2) * (w / 2)));
      EXPECT_EQ(a, b) << what;  // bit for bit
      float max_diff = 0, max_abs = 0;
      for (std::size_t i = 0; i < a.size(); ++i) {
        max_diff = std::max(max_diff, std::abs(a[i] - r[i]));
        max_abs = std::max(max_abs, std::abs(r[i]));
      }
      EXPECT_GT(max_abs, 1.0f);
      EXPECT_LT(max_diff, 1e-3f * max_abs) << what;
    }
  }
  core::setSimdLevel(initial);
  SEMFUSE_EXPECT_THROW_WITH(fast.forward(x.data(), 90, 160), "not a multiple of 16");
}

// Two cameras' networks run at once while another thread changes LibTorch's thread count (the
// LiDAR stage and every forward set it): each call's XNNPACK convolutions run on its own
// thread, never on the process's pthreadpool being re-created under them (ASan in CI), and
// every output is the one of a call alone, bit for bit.
TEST(EspNetV2, ConcurrentCallsWhileTheThreadCountChangesGiveTheOutputOfOneCall) {
  const auto f = weights("0.5");
  if (!f) SEMFUSE_SKIP_WITHOUT_SHARED("../shared/models/espnetv2_cityscapes");
  const io::StateDict sd = io::readLegacyTorchStateDict(*f);
  EspNetV2Options one_thread;
  one_thread.threads = 1;
  const EspNetV2 a(sd, 0.5, 20, one_thread), b(sd, 0.5, 20, one_thread);
  const int h = 64, w = 96;
  std::vector<float> x(3 * h * w);
  for (std::size_t i = 0; i < x.size(); ++i) x[i] = std::sin(0.021f * static_cast<float>(i));
  const std::vector<float> alone = a.forward(x.data(), h, w);
  std::atomic<bool> done{false};
  std::thread changer([&] {
    for (int n = 0; !done; n = 1 - n) configureTorchRuntime(1 + n);
  });
  std::vector<float> out_a[6], out_b[6];
  std::thread ta([&] {
    for (auto& o : out_a) o = a.forward(x.data(), h, w);
  });
  std::thread tb([&] {
    for (auto& o : out_b) o = b.forward(x.data(), h, w);
  });
  ta.join();
  tb.join();
  done = true;
  changer.join();
  configureTorchRuntime(1);
  for (int i = 0; i < 6; ++i) {
    EXPECT_EQ(out_a[i], alone) << i;
    EXPECT_EQ(out_b[i], alone) << i;
  }
}

TEST(EspNetV2, SegmentsTheRealKittiFrameAtItsOwnAspect) {
  const auto f = weights("1.0");
  const auto data = test::sharedDataDir();
  if (!f || !data) SEMFUSE_SKIP_WITHOUT_SHARED("../shared");
  const auto space = core::LabelSpace::semfuse15();
  ImageModelConfig c = loadImageModelConfig(fs::path(SEMFUSE_CONFIG_DIR) / "models" / "espnetv2_s1.0.yaml");
  c.model = *f;
  const ImageSegmenter seg(c, space);
  const cv::Mat img = cv::imread((*data / "kitti_object_000008" / "image_2" / "000008.png").string());
  EXPECT_EQ(networkInputSize(img.cols, img.rows, c.input), cv::Size(1248, 384));  // 1242 x 375 padded, not stretched
  const core::ProbImage p = seg.segment(img);
  ASSERT_EQ(p.width(), img.cols);
  ASSERT_EQ(p.height(), img.rows);
  const auto labels = p.argmaxLabels();
  // Measured 0.80 (the 2D boxes hold background too); ENet's stretched frame gave 0.6-0.7.
  EXPECT_GT(test::carBoxPixelShare(labels, img.cols, *data / "kitti_object_000008" / "label_2" / "000008.txt", space.id("car")), 0.72);
  const auto at = [&](int u, int v) { return labels[static_cast<std::size_t>(v) * img.cols + u]; };
  EXPECT_EQ(at(760, img.rows - 30), space.id("road"));
  EXPECT_EQ(at(450, 40), space.id("building"));  // the house ENet called car
  EXPECT_EQ(at(100, 60), space.id("vegetation"));
  EXPECT_EQ(at(800, 20), space.id("sky"));
}

}  // namespace
}  // namespace semfuse::perception
