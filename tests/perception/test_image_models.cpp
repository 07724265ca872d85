// The image networks' pre- and post-processing on hand-made tensors, the model configs, the
// TorchScript backend, and the real models on real images where ../shared is present.
#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "semfuse/core/log_prob.hpp"
#include "semfuse/core/simd.hpp"
#include "semfuse/io/file_util.hpp"
#include "semfuse/io/kitti.hpp"
#include "semfuse/perception/image_models.hpp"
#include "semfuse/perception/lidar_segmenter.hpp"
#include "semfuse/perception/nhwc_kernels.hpp"
#include "semfuse/perception/thermal_agc.hpp"
#include "kitti_boxes.hpp"
#include "test_utils/test_utils.hpp"

namespace semfuse::perception {
namespace {

namespace fs = std::filesystem;

cv::Mat tensor(std::vector<int> sizes, const std::vector<float>& values) {
  cv::Mat m(static_cast<int>(sizes.size()), sizes.data(), CV_32F);
  EXPECT_EQ(m.total(), values.size());
  std::copy(values.begin(), values.end(), m.ptr<float>());
  return m;
}

TEST(ImageModels, FastestDetDecoderOnAHandMadeHead) {
  // 1 x (5 + 2) x 2 x 2: one confident cell at (x 1, y 0), one weak at (0, 1).
  const int plane = 4;
  std::vector<float> v(7 * plane, 0.0f);
  auto set = [&](int ch, int x, int y, float value) { v[ch * plane + y * 2 + x] = value; };
  set(0, 1, 0, 0.9f);   // objectness
  set(6, 1, 0, 0.8f);   // class 1
  set(5, 1, 0, 0.2f);
  set(1, 1, 0, std::atanh(0.5f));  // x offset +0.5 cell
  set(3, 1, 0, 0.0f);   // width: sigmoid(0) = half the input
  set(4, 1, 0, std::log(0.25f / 0.75f));  // height: a quarter
  set(0, 0, 1, 0.1f);
  set(5, 0, 1, 0.9f);
  const auto dets = decodeFastestDet(tensor({1, 7, 2, 2}, v), 100, 200, 0.5f);
  ASSERT_EQ(dets.size(), 1u);  // 0.1^0.6 * 0.9^0.4 = 0.24 < 0.5
  EXPECT_EQ(dets[0].class_id, 1);
  EXPECT_NEAR(dets[0].score, std::pow(0.9f, 0.6f) * std::pow(0.8f, 0.4f), 1e-5);
  // cx = (1 + 0.5) / 2 * 100 = 75, cy = (0 + 0) / 2 * 200 = 0; w 50, h 50.
  EXPECT_NEAR(dets[0].box.x_min, 50.0f, 1e-3);
  EXPECT_NEAR(dets[0].box.x_max, 100.0f, 1e-3);
  EXPECT_NEAR(dets[0].box.y_min, -25.0f, 1e-3);
  EXPECT_NEAR(dets[0].box.y_max, 25.0f, 1e-3);
  SEMFUSE_EXPECT_THROW_WITH(decodeFastestDet(tensor({1, 4, 1, 1}, {0, 0, 0, 0}), 10, 10, 0.5f), "1 x (5 + classes)");
}

TEST(ImageModels, YoloDecoderAndNonMaximumSuppression) {
  // Rows: cx, cy, w, h (relative), objectness, 2 class scores.
  const cv::Mat rows = tensor({3, 7}, {0.5f, 0.5f, 0.2f, 0.4f, 0.9f, 0.1f, 0.85f,    //
                                       0.52f, 0.5f, 0.2f, 0.4f, 0.8f, 0.05f, 0.7f,   // overlaps the first
                                       0.1f, 0.1f, 0.1f, 0.1f, 0.2f, 0.2f, 0.1f});   // below the threshold
  const auto dets = decodeYolo({rows}, 320, 320, 0.3f);
  ASSERT_EQ(dets.size(), 2u);
  EXPECT_EQ(dets[0].class_id, 1);
  EXPECT_NEAR(dets[0].box.x_min, 320 * 0.4f, 1e-3);
  EXPECT_NEAR(dets[0].box.y_max, 320 * 0.7f, 1e-3);
  const auto kept = nonMaximumSuppression(dets, 0.45f);
  ASSERT_EQ(kept.size(), 1u);
  EXPECT_FLOAT_EQ(kept[0].score, 0.85f);
  // Another class in the same place survives; a distant box of the same class too.
  std::vector<RawDetection> mixed = dets;
  mixed.push_back({dets[1].box, 0, 0.6f});
  mixed.push_back({{0, 0, 10, 10}, 1, 0.5f});
  const auto kept2 = nonMaximumSuppression(mixed, 0.45f);
  ASSERT_EQ(kept2.size(), 3u);
  EXPECT_FLOAT_EQ(kept2[0].score, 0.85f);
  EXPECT_FLOAT_EQ(kept2[1].score, 0.6f);
  EXPECT_FLOAT_EQ(kept2[2].score, 0.5f);
}

TEST(ImageModels, ScoresMapIntoTheLabelSpaceWithTheLetterboxUndone) {
  // Three network classes: 0 -> class 0, 1 -> class 2, 2 -> no counterpart.
  const core::LabelMapping mapping("test", {{0, "a", 0}, {1, "b", 2}, {2, "c", core::kUnknownClass}});
  // A 4 x 4 network input holding an 8 x 4 image letterboxed: rows 1-2 are the image.
  ImageInputConfig in;
  in.width = 4;
  in.height = 4;
  in.resize = ResizeMode::kLetterbox;
  const InputTransform t = inputTransform(8, 4, in);
  EXPECT_DOUBLE_EQ(t.scale_x, 0.5);
  EXPECT_DOUBLE_EQ(t.offset_y, 1.0);
  EXPECT_DOUBLE_EQ(t.toImageX(2.0), 4.0);
  // Scores: everywhere class 0 and 1 equal, class 2 strong; pad rows (0, 3) favour class 1.
  std::vector<float> v(3 * 16, 0.0f);
  for (int i = 0; i < 16; ++i) {
    const int row = i / 4;
    const bool pad = row == 0 || row == 3;
    v[i] = pad ? -10.0f : 1.0f;
    v[16 + i] = pad ? 5.0f : 1.0f;
    v[32 + i] = 3.0f;
  }
  const core::ProbImage p = scoresToLabelSpace(tensor({1, 3, 4, 4}, v), mapping, 3, 8, 4, in);
  ASSERT_EQ(p.width(), 8);
  ASSERT_EQ(p.height(), 4);
  EXPECT_EQ(p.kind(), core::ScoreKind::kProbabilities);
  // Class 2's mass dropped out, the rest renormalised: 0.5 / 0 / 0.5, padding never leaks in.
  for (int y = 0; y < 4; ++y) {
    for (int x = 0; x < 8; ++x) {
      EXPECT_NEAR(p.at(x, y)[0], 0.5f, 1e-5) << x << "," << y;
      EXPECT_NEAR(p.at(x, y)[1], 0.0f, 1e-6);
      EXPECT_NEAR(p.at(x, y)[2], 0.5f, 1e-5);
    }
  }
  // A pixel whose mass all drops out is uniform.
  const core::LabelMapping none("none", {{0, "a", core::kUnknownClass}});
  const core::ProbImage u = scoresToLabelSpace(tensor({1, 1, 1, 1}, {2.0f}), none, 4, 2, 2, ImageInputConfig{1, 1});
  EXPECT_NEAR(u.at(1, 1)[3], 0.25f, 1e-6);
  const core::LabelMapping short_map("short", {{0, "a", 0}});
  SEMFUSE_EXPECT_THROW_WITH(scoresToLabelSpace(tensor({1, 3, 4, 4}, v), short_map, 3, 8, 4, in), "mapping 'short' lacks class 1");
}

TEST(ImageModels, SoftmaxRowIsTheSoftMaxMappedIntoTheLabelSpaceAtEveryKernelLevel) {
  // 20 network classes into 5 or 15 (every fourth dropped), scores spanning 0 to -120 below
  // the maximum (e^x underflows there and is clamped), against the soft-max in double
  // precision; a row whose width is not a multiple of the eight pixels stored at a time, and
  // the 16 floats of room after it untouched beyond the row's first pixel of the next.
  const int K = 20, w = 37;
  for (const int classes : {5, 15}) {
    std::vector<int> target(K);
    for (int k = 0; k < K; ++k) target[k] = k % 4 == 3 ? -1 : k % classes;
    std::vector<float> scores(static_cast<std::size_t>(K) * w);
    for (int k = 0; k < K; ++k) {
      for (int x = 0; x < w; ++x) scores[k * w + x] = 12.0f * std::sin(0.7f * k + 0.31f * x) - (x % 5 == 0 ? 6.0f * k : 0.0f);
    }
    std::vector<const float*> planes(K);
    for (int k = 0; k < K; ++k) planes[k] = scores.data() + k * w;
    const core::SimdLevel initial = core::simdLevel();
    for (const core::SimdLevel level : test::simdLevels()) {
      core::setSimdLevel(level);
      std::vector<float> scratch((classes + 2) * w), out(static_cast<std::size_t>(classes) * w + 16, -7.0f);
      nhwc::softmaxRow(planes.data(), target.data(), K, classes, w, scratch.data(), out.data());
      for (int x = 0; x < w; ++x) {
        double mx = -1e30, kept = 0;
        std::vector<double> want(classes, 0.0);
        for (int k = 0; k < K; ++k) mx = std::max<double>(mx, scores[k * w + x]);
        for (int k = 0; k < K; ++k) {
          if (target[k] < 0) continue;
          const double e = std::exp(std::max(scores[k * w + x] - mx, -80.0));
          want[target[k]] += e;
          kept += e;
        }
        for (int c = 0; c < classes; ++c) {
          EXPECT_NEAR(out[x * classes + c], want[c] / kept, 2e-6 * (want[c] / kept) + 1e-30)
              << core::simdLevelName(level) << " classes " << classes << " x " << x << " c " << c;
        }
      }
      EXPECT_EQ(out.back(), -7.0f);
    }
    core::setSimdLevel(initial);
  }
}

TEST(ImageModels, ScoresAreResizedToTheImageAsCvResizeDoes) {
  // A scale-mode input (an image of 30 x 20 scaled by 0.5, padded to 16 x 16, scores at
  // half that): the soft-max of every score pixel inside the image's part, resized to the
  // image bilinearly, must equal OpenCV's INTER_LINEAR resize of the same probabilities.
  const core::LabelMapping mapping("three", {{0, "a", 0}, {1, "b", 1}, {2, "c", 2}});
  ImageInputConfig in;
  in.resize = ResizeMode::kScale;
  in.image_scale = 0.5;
  in.stride = 16;
  const int K = 3, h = 8, w = 8, iw = 30, ih = 20;
  std::vector<float> v(K * h * w);
  for (std::size_t i = 0; i < v.size(); ++i) v[i] = 3.0f * std::sin(0.37f * static_cast<float>(i));
  const core::ProbImage p = scoresToLabelSpace(tensor({1, K, h, w}, v), mapping, 3, iw, ih, in);
  // The image covers 15 x 10 network pixels: 7.5 x 5 score pixels, rounded to 8 x 5.
  cv::Mat prob(5, 8, CV_32FC3);
  for (int y = 0; y < 5; ++y) {
    for (int x = 0; x < 8; ++x) {
      float e[3], sum = 0;
      for (int k = 0; k < K; ++k) sum += e[k] = std::exp(v[(k * h + y) * w + x]);
      for (int k = 0; k < K; ++k) prob.at<cv::Vec3f>(y, x)[k] = e[k] / sum;
    }
  }
  cv::Mat want;
  cv::resize(prob, want, cv::Size(iw, ih), 0, 0, cv::INTER_LINEAR);
  for (int y = 0; y < ih; ++y) {
    for (int x = 0; x < iw; ++x) {
      for (int k = 0; k < K; ++k) EXPECT_NEAR(p.at(x, y)[k], want.at<cv::Vec3f>(y, x)[k], 1e-5) << x << "," << y << "," << k;
    }
  }
}

TEST(ImageModels, InputBlobScalesNormalisesAndOrdersChannels) {
  cv::Mat bgr(2, 4, CV_8UC3, cv::Scalar(10, 20, 30));  // B 10, G 20, R 30
  ImageInputConfig in;
  in.width = 2;
  in.height = 2;
  in.scale = 0.1;
  in.mean = {1.0, 2.0, 3.0};
  in.std = {2.0, 2.0, 2.0};
  const cv::Mat blob = makeInputBlob(bgr, in);
  ASSERT_EQ(blob.dims, 4);
  EXPECT_EQ(blob.size[1], 3);
  // RGB order: (30 * 0.1 - 1) / 2 = 1, (2 - 2) / 2 = 0, (1 - 3) / 2 = -1.
  const float* b = blob.ptr<float>();
  EXPECT_NEAR(b[0], 1.0f, 1e-5);
  EXPECT_NEAR(b[4], 0.0f, 1e-5);
  EXPECT_NEAR(b[8], -1.0f, 1e-5);
  SEMFUSE_EXPECT_THROW_WITH(makeInputBlob(cv::Mat(2, 2, CV_32FC3), in), "8-bit BGR or grey");
}

TEST(ImageModels, ScaleModeKeepsTheAspectPadsToTheStrideAndCropsTheScoresBack) {
  ImageInputConfig in;
  in.resize = ResizeMode::kScale;
  in.stride = 16;
  in.image_scale = 1.0;
  EXPECT_EQ(networkInputSize(1242, 375, in), cv::Size(1248, 384));
  in.image_scale = 0.75;
  EXPECT_EQ(networkInputSize(848, 480, in), cv::Size(640, 368));  // 636 x 360 rounded up to 16
  // The border is repeated into the padding: the last column's colour in the padded columns.
  cv::Mat bgr(20, 30, CV_8UC3, cv::Scalar(0, 0, 0));
  bgr.col(29).setTo(cv::Scalar(0, 0, 200));
  in.image_scale = 1.0;
  in.scale = 1.0;
  in.rgb = true;
  const cv::Mat blob = makeInputBlob(bgr, in);
  ASSERT_EQ(blob.size[2], 32);
  ASSERT_EQ(blob.size[3], 32);
  const float* r = blob.ptr<float>();  // the R plane
  EXPECT_FLOAT_EQ(r[5 * 32 + 29], 200.0f);
  EXPECT_FLOAT_EQ(r[5 * 32 + 31], 200.0f);
  EXPECT_FLOAT_EQ(r[25 * 32 + 10], 0.0f);  // below the image: its last row repeated
  // Scores at half the padded input: the image's part goes back to the image, the padding does not.
  const auto space = core::LabelSpace::semfuse15();
  const int sizes[4] = {1, 20, 16, 16};
  cv::Mat scores(4, sizes, CV_32F, cv::Scalar(0));
  float* s = scores.ptr<float>();
  for (int v = 0; v < 16; ++v) {
    for (int u = 0; u < 16; ++u) s[(u < 15 ? 0 : 13) * 256 + v * 16 + u] = 20.0f;  // road, car in the padded column
  }
  const core::ProbImage p = scoresToLabelSpace(scores, space.mapping("cityscapes_trainid"), space.size(), 30, 20, in);
  ASSERT_EQ(p.width(), 30);
  for (int u : {0, 15, 29}) EXPECT_GT(p.at(u, 10)[space.id("road")], 0.99f) << u;
}

TEST(ImageModels, DetectionTilesCoverTheImageWithSquaresOfItsShortSide) {
  DetectionTiling t;
  EXPECT_EQ(detectionTiles(1242, 375, t), (std::vector<cv::Rect>{{0, 0, 1242, 375}}));  // off: the whole image
  t.enabled = true;
  const auto tiles = detectionTiles(1242, 375, t);
  ASSERT_EQ(tiles.size(), 6u);  // the whole image and 5 squares: (1242 - 375) / (375 * 0.75) = 3.08, so 4 steps
  EXPECT_EQ(tiles[0], cv::Rect(0, 0, 1242, 375));
  EXPECT_EQ(tiles[1], cv::Rect(0, 0, 375, 375));
  EXPECT_EQ(tiles.back(), cv::Rect(867, 0, 375, 375));
  for (std::size_t i = 2; i < tiles.size(); ++i) EXPECT_GE(tiles[i - 1].br().x - tiles[i].x, 0.25 * 375 - 1) << i;  // the overlap
  t.full_image = false;
  EXPECT_EQ(detectionTiles(300, 300, t), (std::vector<cv::Rect>{{0, 0, 300, 300}}));
  EXPECT_EQ(detectionTiles(200, 500, t).back(), cv::Rect(0, 300, 200, 200));  // portrait: along y
  t.overlap = 0.95;
  EXPECT_THROW(t.validate(), std::invalid_argument);
}

TEST(ImageModels, SuppressionAcrossTilesDropsTheCutOffPartOfAnObject) {
  // The whole car in one tile, its left half cut at the edge of the next: IoU 0.5, but the
  // half lies entirely inside the whole.
  const std::vector<RawDetection> d = {{{100, 50, 200, 100}, 2, 0.9f}, {{100, 50, 150, 100}, 2, 0.6f}, {{100, 50, 150, 100}, 0, 0.6f}};
  EXPECT_EQ(nonMaximumSuppression(d, 0.45f).size(), 2u);  // IoU 0.5 > 0.45: the half goes by IoU alone here
  EXPECT_EQ(nonMaximumSuppression(d, 0.6f).size(), 3u);
  const auto kept = nonMaximumSuppression(d, 0.6f, 0.7f);
  ASSERT_EQ(kept.size(), 2u);  // the half car goes; the person (class 0) in the same place stays
  EXPECT_EQ(kept[1].class_id, 0);
}

TEST(ImageModels, ConfigsParseAndBadOnesNameTheKey) {
  for (const char* name : {"enet_cityscapes", "fastestdet", "fastestdet_tiled", "yolo_fastest_body", "espnetv2_s0.5", "espnetv2_s1.0",
                           "espnetv2_s1.5", "espnetv2_s2.0"}) {
    const auto c = loadImageModelConfig(fs::path(SEMFUSE_CONFIG_DIR) / "models" / (std::string(name) + ".yaml"));
    EXPECT_GT(c.classes, 0) << name;
    EXPECT_TRUE(core::LabelSpace::semfuse15().hasMapping(c.labels)) << name;
  }
  const auto yolo = loadImageModelConfig(fs::path(SEMFUSE_CONFIG_DIR) / "models" / "yolo_fastest_body.yaml");
  EXPECT_EQ(yolo.format, ModelFormat::kDarknet);
  EXPECT_EQ(yolo.decoder, DetectionDecoder::kYolo);
  test::TempDir dir;
  io::atomicWriteText(dir / "bad.yaml", "task: detection\nmodel: m.onnx\nlabels: coco\nclasses: 80\ninput: {widht: 3, height: 3}\n");
  SEMFUSE_EXPECT_THROW_WITH(loadImageModelConfig(dir / "bad.yaml"), "bad.yaml: 'input.widht': not a setting here");
  io::atomicWriteText(dir / "ext.yaml", "model: m.bin\nlabels: coco\nclasses: 80\ninput: {width: 3, height: 3}\n");
  SEMFUSE_EXPECT_THROW_WITH(loadImageModelConfig(dir / "ext.yaml"), "cannot tell the model format");
  EXPECT_TRUE(loadImageModelConfig(fs::path(SEMFUSE_CONFIG_DIR) / "models" / "fastestdet_tiled.yaml").tiling.enabled);
  const auto esp = loadImageModelConfig(fs::path(SEMFUSE_CONFIG_DIR) / "models" / "espnetv2_s2.0.yaml");
  EXPECT_EQ(esp.format, ModelFormat::kEspNetV2);
  EXPECT_EQ(esp.width, 2.0);
  EXPECT_EQ(esp.input.resize, ResizeMode::kScale);
  io::atomicWriteText(dir / "esp.yaml", "model: m.pth\nwidth: 0.7\nlabels: cityscapes_trainid\nclasses: 20\ninput: {resize: scale, stride: 16}\n");
  SEMFUSE_EXPECT_THROW_WITH(loadImageModelConfig(dir / "esp.yaml"), "width s = 0.7");
  io::atomicWriteText(dir / "stride.yaml", "model: m.pth\nlabels: cityscapes_trainid\nclasses: 20\ninput: {resize: scale, stride: 8}\n");
  SEMFUSE_EXPECT_THROW_WITH(loadImageModelConfig(dir / "stride.yaml"), "multiples of 16");
  io::atomicWriteText(dir / "tiles.yaml", "model: m.onnx\nlabels: coco\nclasses: 80\ninput: {width: 3, height: 3}\ntiling: {overlapp: 1}\n");
  SEMFUSE_EXPECT_THROW_WITH(loadImageModelConfig(dir / "tiles.yaml"), "'tiling.overlapp': not a setting here");
  io::atomicWriteText(dir / "missing.yaml", "model: " + (dir / "absent.onnx").string() + "\nlabels: coco\nclasses: 80\ninput: {width: 3, height: 3}\n");
  const auto missing = loadImageModelConfig(dir / "missing.yaml");
  SEMFUSE_EXPECT_THROW_WITH(InferenceBackend::open(missing), "absent.onnx: no such model file");
  test::writeBytes(dir / "garbage.onnx", "not a model");
  ImageModelConfig garbage = missing;
  garbage.model = dir / "garbage.onnx";
  SEMFUSE_EXPECT_THROW_WITH(InferenceBackend::open(garbage), "garbage.onnx: not a readable onnx model");
}

TEST(ImageModels, LabelMappingTables) {
  const auto space = core::LabelSpace::semfuse15();
  const auto& coco = space.mapping("coco");
  EXPECT_EQ(coco.entries().size(), 80u);
  EXPECT_EQ(coco.map(0), space.id("person"));
  EXPECT_EQ(coco.map(2), space.id("car"));
  EXPECT_EQ(coco.map(5), space.id("truck"));  // bus
  EXPECT_EQ(coco.map(16), core::kUnknownClass);  // dog
  const auto& city = space.mapping("cityscapes");
  EXPECT_EQ(city.entries().size(), 20u);
  EXPECT_EQ(city.map(13), space.id("person"));  // rider
  EXPECT_EQ(city.map(0), core::kUnknownClass);
  EXPECT_EQ(space.mapping("body").map(0), space.id("person"));
}

TEST(ImageModels, TorchScriptBackendRunsAnExportedNetwork) {
  // A SalsaNext over three channels is a fully convolutional image network as any other.
  LidarModelConfig c;
  c.net.width = 0.25;
  c.net.classes = 4;
  c.net.in_channels = 3;
  c.input.channels = {LidarChannel::kX, LidarChannel::kY, LidarChannel::kZ};
  c.input.projection.width = 32;
  c.input.projection.height = 16;
  c.class_names = {"a", "b", "c", "d"};
  const auto seg = LidarSegmenter::create(c, 5);
  test::TempDir dir;
  seg.exportTorchScript(dir / "net.ts");
  auto backend = openTorchScriptBackend(dir / "net.ts");
  EXPECT_NE(backend->describe().find("TorchScript"), std::string::npos);
  RangeInput in;
  in.width = 32;
  in.height = 16;
  in.channels = 3;
  in.data.resize(3 * 32 * 16);
  for (std::size_t i = 0; i < in.data.size(); ++i) in.data[i] = std::sin(0.37f * static_cast<float>(i));
  const cv::Mat blob = tensor({1, 3, 16, 32}, in.data);
  const auto outs = backend->forward(blob);
  ASSERT_EQ(outs.size(), 1u);
  ASSERT_EQ(outs[0].dims, 4);
  EXPECT_EQ(outs[0].size[1], 4);
  const auto ref = seg.forward(in);
  ASSERT_EQ(outs[0].total(), ref.size());
  for (std::size_t i = 0; i < ref.size(); i += 97) EXPECT_NEAR(outs[0].ptr<float>()[i], ref[i], 1e-4);
  SEMFUSE_EXPECT_THROW_WITH(openTorchScriptBackend(dir / "absent.ts"), "absent.ts: no such model file");

  // Through the segmenter: an output that does not match the config is a clear error.
  const auto space = core::LabelSpace::semfuse15();
  ImageModelConfig mc;
  mc.model = dir / "net.ts";
  mc.format = ModelFormat::kTorchScript;
  mc.input.width = 32;
  mc.input.height = 16;
  mc.labels = "cityscapes";
  mc.classes = 20;
  const ImageSegmenter wrong(mc, space);
  const cv::Mat img(40, 80, CV_8UC3, cv::Scalar(50, 100, 150));
  SEMFUSE_EXPECT_THROW_WITH(wrong.segment(img), "net.ts: the output is 1x4x16x32, not 1 x 20 x h x w class scores");
  mc.classes = 4;
  const ImageSegmenter right(mc, space);
  const core::ProbImage p = right.segment(img);
  EXPECT_EQ(p.width(), 80);
  EXPECT_EQ(p.channels(), static_cast<int>(space.size()));
  mc.task = ImageModelConfig::Task::kDetection;
  mc.decoder = DetectionDecoder::kFastestDet;
  const ObjectDetector det(mc, space);
  SEMFUSE_EXPECT_THROW_WITH(det.detect(img), "FastestDet output is not 1 x 9 x h x w");
}

// ---------------------------------------------------------------- the real models

ImageModelConfig sharedModel(const std::string& yaml, const fs::path& shared) {
  ImageModelConfig c = loadImageModelConfig(fs::path(SEMFUSE_CONFIG_DIR) / "models" / yaml);
  // The configs name the models relative to the repository; the tests run elsewhere.
  const auto rebase = [&](const fs::path& p) { return p.empty() ? p : shared / "models" / p.parent_path().filename() / p.filename(); };
  c.model = rebase(c.model);
  c.weights = rebase(c.weights);
  return c;
}

TEST(RealImageModels, EnetSegmentsTheKittiFrame) {
  SEMFUSE_REQUIRE_SHARED_DATA(data);
  const fs::path shared = data.parent_path();
  const auto space = core::LabelSpace::semfuse15();
  const ImageSegmenter seg(sharedModel("enet_cityscapes.yaml", shared), space);
  const cv::Mat img = cv::imread((data / "kitti_object_000008" / "image_2" / "000008.png").string());
  const core::ProbImage p = seg.segment(img);
  ASSERT_EQ(p.width(), img.cols);
  ASSERT_EQ(p.height(), img.rows);
  const auto labels = p.argmaxLabels();
  // Inside the ground-truth 2D boxes of the six cars most pixels are car; the road in front.
  EXPECT_GT(test::carBoxPixelShare(labels, img.cols, data / "kitti_object_000008" / "label_2" / "000008.txt", space.id("car")), 0.6);
  EXPECT_EQ(labels[static_cast<std::size_t>(img.rows - 30) * img.cols + 760], space.id("road"));
  float sum = 0;
  for (std::size_t c = 0; c < space.size(); ++c) sum += p.at(100, 100)[c];
  EXPECT_NEAR(sum, 1.0f, 1e-4);
}

TEST(RealImageModels, FastestDetFindsTheKittiCars) {
  SEMFUSE_REQUIRE_SHARED_DATA(data);
  const auto space = core::LabelSpace::semfuse15();
  const ObjectDetector det(sharedModel("fastestdet.yaml", data.parent_path()), space);
  const cv::Mat img = cv::imread((data / "kitti_object_000008" / "image_2" / "000008.png").string());
  const auto dets = det.detect(img);
  std::size_t matched = 0, cars = 0;
  for (const auto& o : io::readKittiObjects(data / "kitti_object_000008" / "label_2" / "000008.txt")) {
    if (o.type != "Car") continue;
    ++cars;
    for (const auto& d : dets) {
      if (d.class_id == space.id("car") && d.box.iou(o.box) >= 0.5f) {
        ++matched;
        break;
      }
    }
  }
  EXPECT_EQ(cars, 6u);
  EXPECT_GE(matched, 5u) << dets.size() << " detections";
  for (const auto& d : dets) {
    EXPECT_GE(d.box.x_min, 0.0f);
    EXPECT_LE(d.box.x_max, static_cast<float>(img.cols));
  }
}

TEST(RealImageModels, YoloFastestFindsPeopleInAThermalImage) {
  SEMFUSE_REQUIRE_SHARED_DATA(data);
  const auto space = core::LabelSpace::semfuse15();
  const ObjectDetector det(sharedModel("yolo_fastest_body.yaml", data.parent_path()), space);
  const cv::Mat grey = cv::imread((data / "thermal_flir_jpeg" / "people_lab.jpg").string(), cv::IMREAD_GRAYSCALE);
  cv::Mat raw16;
  grey.convertTo(raw16, CV_16U, 257.0);
  const auto dets = det.detect(thermalAgc(raw16));
  ASSERT_GE(dets.size(), 1u);
  for (const auto& d : dets) EXPECT_EQ(d.class_id, space.id("person"));
}

TEST(ImageModels, TrainingMatchedScaleIsTheCityscapesFocalLengthOverTheCameras) {
  // Cityscapes' 2262.5 px halved with its frames: 1131 px. KITTI's colour camera (P2, 721.5 px)
  // must be enlarged 1.57x; the UAV's RGB-D cameras (447 px) 2.53x; a long lens shrunk.
  EXPECT_NEAR(trainingMatchedImageScale(721.5377), 1.5675, 1e-4);
  EXPECT_NEAR(trainingMatchedImageScale(447.0), 2.5302, 1e-4);
  EXPECT_NEAR(trainingMatchedImageScale(2262.0), 0.5, 1e-3);
  EXPECT_EQ(trainingMatchedImageScale(10.0), 8.0);  // the segmenter's limit
  SEMFUSE_EXPECT_THROW_WITH(trainingMatchedImageScale(0.0), "focal length");
  SEMFUSE_EXPECT_THROW_WITH(trainingMatchedImageScale(std::nan("")), "focal length");
}

}  // namespace
}  // namespace semfuse::perception
