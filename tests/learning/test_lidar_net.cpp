// The LiDAR network: SalsaNext's shapes, checkpoints and TorchScript, the
// Lovász-softmax loss, training (a step lowers the loss, resume reproduces an uninterrupted
// run), datasets and training configurations on bad input.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <random>

#include "semfuse/core/error.hpp"
#include "semfuse/core/log_prob.hpp"
#include "semfuse/io/kitti.hpp"
#include "semfuse/learning/calibration.hpp"
#include "semfuse/learning/train_config.hpp"
#include "semfuse/learning/trainer.hpp"
#include "semfuse/perception/lidar_segmenter.hpp"
#include "test_utils/test_utils.hpp"

namespace semfuse::learning {
namespace {

using perception::LidarModelConfig;
using perception::LidarSegmenter;
constexpr int kClasses = 4;  // ground, wall, object, pole

/// A 64 x 16 sensor (+-0.4 rad), small enough for training in a unit test.
LidarModelConfig smallModel(double width = 0.25) {
  LidarModelConfig c;
  c.net.width = width;
  c.net.classes = kClasses;
  c.net.dropout = 0.0;
  c.input.projection.width = 64;
  c.input.projection.height = 16;
  c.input.projection.fov_up_rad = 0.4;
  c.input.projection.fov_down_rad = 0.4;
  c.input.norm = {{5, 3}, {0, 4}, {0, 4}, {0, 1}, {40, 20}};
  c.class_names = {"ground", "wall", "object", "pole"};
  return c;
}

/// A sensor 1.5 m above a ground plane (class 0) inside a cylindrical wall of radius 8 m
/// (class 1), with two objects (class 2, bright) at random azimuths and a pole (class 3).
core::PointCloud syntheticScan(std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> az(-M_PI, M_PI);
  const double obj[2] = {az(rng), az(rng)}, pole = az(rng);
  const geometry::SphericalProjection proj(smallModel().input.networkProjection());
  core::PointCloud c;
  for (int v = 0; v < 16; ++v) {
    for (int u = 0; u < 64; ++u) {
      const Eigen::Vector3f d = proj.unproject(u, v, 1.0f).normalized();
      const double a = std::atan2(d.y(), d.x());
      auto near = [&](double centre, double half) { return std::abs(std::remainder(a - centre, 2 * M_PI)) < half; };
      float r;
      core::ClassId cls;
      float intensity;
      if (near(pole, 0.06)) {
        r = 3.0f, cls = 3, intensity = 30.0f;
      } else if ((near(obj[0], 0.25) || near(obj[1], 0.25)) && d.z() > -0.3f) {
        r = 4.0f, cls = 2, intensity = 90.0f;
      } else if (d.z() < -0.19f) {
        r = -1.5f / d.z(), cls = 0, intensity = 20.0f;
      } else {
        r = 8.0f / std::sqrt(d.x() * d.x() + d.y() * d.y()), cls = 1, intensity = 50.0f;
      }
      c.push_back(d * r, 0.0f, intensity, static_cast<std::uint16_t>(v));
      c.labels.push_back(cls);
    }
  }
  return c;
}

ScanDataset syntheticSet(std::size_t n, std::uint64_t seed0) {
  std::vector<LabelledScan> scans;
  for (std::size_t i = 0; i < n; ++i) scans.push_back({syntheticScan(seed0 + i), "synthetic " + std::to_string(i)});
  return ScanDataset(std::move(scans), kClasses);
}

TrainConfig smallTraining(const std::filesystem::path& out) {
  TrainConfig t;
  t.model = smallModel();
  t.epochs = 2;
  t.batch_size = 4;
  t.learning_rate = 1e-2;
  t.warmup_epochs = 0.5;
  t.threads = 1;
  t.out_dir = out;
  return t;
}

perception::RangeInput inputOf(const LidarSegmenter& seg, std::uint64_t seed) {
  return seg.pipeline().prepare(syntheticScan(seed));
}

TEST(SalsaNext, OutputShapeAndParameterCount) {
  const auto seg = LidarSegmenter::create(smallModel());
  const auto in = inputOf(seg, 1);
  EXPECT_EQ(seg.forward(in).size(), static_cast<std::size_t>(kClasses * 64 * 16));
  // The original SalsaNext (width 1, 5 channels, 20 classes) has 6.7 M parameters.
  LidarModelConfig full = smallModel(1.0);
  full.net.classes = 20;
  full.class_names.clear();
  const auto big = LidarSegmenter::create(full);
  EXPECT_NEAR(static_cast<double>(big.numParameters()), 6.71e6, 0.02e6);
  // Width 0.25 keeps the structure with a sixteenth of the parameters.
  EXPECT_NEAR(static_cast<double>(seg.numParameters()) / static_cast<double>(big.numParameters()), 1.0 / 16.0, 0.01);
}

TEST(SalsaNext, ChannelAndSizeMismatchesAreClearErrors) {
  const auto seg = LidarSegmenter::create(smallModel());
  auto in = inputOf(seg, 1);
  in.channels = 4;
  in.data.resize(4 * 64 * 16);
  SEMFUSE_EXPECT_THROW_WITH(seg.forward(in), "the model takes 5 x 16 x 64");
  LidarModelConfig bad = smallModel();
  bad.net.in_channels = 4;
  SEMFUSE_EXPECT_THROW_WITH(LidarSegmenter::create(bad), "the input has 5 channels, the network takes 4");
  bad = smallModel();
  bad.input.projection.width = 60;
  SEMFUSE_EXPECT_THROW_WITH(LidarSegmenter::create(bad), "multiple of 16");
  auto seg2 = LidarSegmenter::create(smallModel());
  perception::RangeInputConfig other = smallModel().input;
  other.channels.pop_back();
  other.norm.pop_back();
  SEMFUSE_EXPECT_THROW_WITH(seg2.setInput(other), "other input channels");
}

TEST(SalsaNext, SaveLoadAndTorchScriptGiveTheSameOutputs) {
  test::TempDir dir;
  const auto seg = LidarSegmenter::create(smallModel(), 7);
  const auto in = inputOf(seg, 3);
  const auto ref = seg.forward(in);
  seg.save(dir / "m.pt");
  const auto loaded = LidarSegmenter::load(dir / "m.pt");
  EXPECT_FALSE(loaded.isTorchScript());
  EXPECT_EQ(loaded.forward(in), ref);
  EXPECT_EQ(toJson(loaded.config()), toJson(seg.config()));

  // The rows' source is kept; a checkpoint without it (before it existed) reads as elevation.
  perception::LidarModelConfig by_ring = seg.config();
  by_ring.input.rows_from_rings = true;
  by_ring.input.intensity = perception::IntensityInput::kRowRank;
  EXPECT_TRUE(perception::lidarModelConfigFromJson(toJson(by_ring)).input.rows_from_rings);
  EXPECT_EQ(perception::lidarModelConfigFromJson(toJson(by_ring)).input.intensity, perception::IntensityInput::kRowRank);
  EXPECT_EQ(toJson(seg.config()).find("\"intensity\":"), std::string::npos);
  EXPECT_EQ(toJson(seg.config()).find("\"rows\""), std::string::npos);
  EXPECT_FALSE(perception::lidarModelConfigFromJson(toJson(seg.config())).input.rows_from_rings);

  seg.exportTorchScript(dir / "m.ts");
  const auto script = LidarSegmenter::load(dir / "m.ts");
  EXPECT_TRUE(script.isTorchScript());
  EXPECT_EQ(toJson(script.config()), toJson(seg.config()));
  EXPECT_EQ(script.numParameters(), seg.numParameters());
  const auto out = script.forward(in);
  ASSERT_EQ(out.size(), ref.size());
  double max_diff = 0;
  for (std::size_t i = 0; i < out.size(); ++i) max_diff = std::max(max_diff, static_cast<double>(std::abs(out[i] - ref[i])));
  EXPECT_LT(max_diff, 1e-4);
}

TEST(SalsaNext, TestTimeViewsAverageTheProbabilitiesOfTheMirroredScans) {
  const auto seg = LidarSegmenter::create(smallModel(), 7);
  const core::PointCloud scan = syntheticScan(3);
  // Each view by itself: the scan mirrored in y (bit 0) and in x (bit 1), as training flips it.
  std::vector<core::PointCloud> views;
  for (int v = 0; v < 4; ++v) {
    core::PointCloud c = scan;
    for (auto& p : c.positions) p.x() *= (v & 2) ? -1.0f : 1.0f, p.y() *= (v & 1) ? -1.0f : 1.0f;
    seg.segment(c);
    views.push_back(std::move(c));
  }
  for (const int n : {2, 4}) {
    core::PointCloud c = scan;
    std::vector<bool> with_pixel;
    const perception::LidarSegmentStats st = seg.segment(c, {}, n, &with_pixel);
    ASSERT_EQ(with_pixel.size(), c.size());
    const perception::RangeInput in = seg.pipeline().prepare(scan);
    std::size_t without = 0;
    for (std::size_t i = 0; i < c.size(); ++i) {
      EXPECT_EQ(with_pixel[i], in.image.point_pixel[i].u >= 0) << "point " << i;
      without += !with_pixel[i];
    }
    EXPECT_EQ(st.without_pixel, without);
    double max_diff = 0, max_change = 0;
    for (std::size_t i = 0; i < c.size(); ++i) {
      double sum = 0;
      for (std::size_t k = 0; k < static_cast<std::size_t>(kClasses); ++k) {
        double mean = 0;
        for (int v = 0; v < n; ++v) mean += std::exp(static_cast<double>(views[static_cast<std::size_t>(v)].logProbs(i)[k])) / n;
        const double got = std::exp(static_cast<double>(c.logProbs(i)[k]));
        max_diff = std::max(max_diff, std::abs(got - mean));
        max_change = std::max(max_change, std::abs(got - std::exp(static_cast<double>(views[0].logProbs(i)[k]))));
        sum += got;
      }
      ASSERT_NEAR(sum, 1.0, 1e-5) << "point " << i;
    }
    EXPECT_LT(max_diff, 1e-5) << n << " views";
    EXPECT_GT(max_change, 1e-3) << n << " views: the mirrored views must change something";
  }
  core::PointCloud c = scan;
  SEMFUSE_EXPECT_THROW_WITH(seg.segment(c, {}, 3), "views must be 1, 2 or 4, not 3");
}

TEST(SalsaNext, MalformedCheckpointsNameTheFile) {
  test::TempDir dir;
  SEMFUSE_EXPECT_THROW_WITH(LidarSegmenter::load(dir / "absent.pt"), "absent.pt: no such file");
  test::writeBytes(dir / "garbage.pt", "this is not a checkpoint");
  SEMFUSE_EXPECT_THROW_WITH(LidarSegmenter::load(dir / "garbage.pt"), "garbage.pt: not a readable LibTorch archive");
  const auto seg = LidarSegmenter::create(smallModel());
  seg.save(dir / "cut.pt");
  test::truncateFile(dir / "cut.pt", static_cast<std::size_t>(std::filesystem::file_size(dir / "cut.pt") / 2));
  SEMFUSE_EXPECT_THROW_WITH(LidarSegmenter::load(dir / "cut.pt"), "cut.pt");
}

TEST(SalsaNext, FineTuningStartCopiesTheWeightsOfTheChannelsBothNetworksHave) {
  test::TempDir dir;
  const auto five = LidarSegmenter::create(smallModel(), 7);
  five.save(dir / "five.pt");
  // Without intensity, and the other channels in another order (matched by name).
  using perception::LidarChannel;
  LidarModelConfig four = smallModel();
  four.net.in_channels = 4;
  four.input.channels = {LidarChannel::kZ, LidarChannel::kRange, LidarChannel::kX, LidarChannel::kY};
  four.input.norm = {{0, 1}, {5, 3}, {0, 4}, {0, 4}};
  const auto started = LidarSegmenter::createFrom(four, dir / "five.pt", 3);
  // An input whose normalised intensity is 0 gives the same scores without that channel.
  auto in5 = inputOf(five, 3);
  const std::size_t plane = 64 * 16;
  std::fill(in5.data.begin() + 4 * plane, in5.data.end(), 0.0f);
  perception::RangeInput in4 = in5;
  in4.channels = 4;
  in4.data.assign(4 * plane, 0.0f);
  const int order[4] = {3, 0, 1, 2};  // z, range, x, y in the five-channel input
  for (int k = 0; k < 4; ++k) std::copy_n(in5.data.begin() + order[k] * plane, plane, in4.data.begin() + k * plane);
  const auto a = five.forward(in5), b = started.forward(in4);
  ASSERT_EQ(a.size(), b.size());
  double max_diff = 0;
  for (std::size_t i = 0; i < a.size(); ++i) max_diff = std::max(max_diff, static_cast<double>(std::abs(a[i] - b[i])));
  EXPECT_LT(max_diff, 1e-4);
  // A network from scratch differs: the weights did come from the checkpoint.
  const auto scratch = LidarSegmenter::create(four, 3).forward(in4);
  double scratch_diff = 0;
  for (std::size_t i = 0; i < a.size(); ++i) scratch_diff = std::max(scratch_diff, static_cast<double>(std::abs(a[i] - scratch[i])));
  EXPECT_GT(scratch_diff, 1e-2);
  // Same channels: the checkpoint whole; other classes or width: a clear error.
  EXPECT_EQ(LidarSegmenter::createFrom(smallModel(), dir / "five.pt").forward(in5), a);
  LidarModelConfig wide = smallModel(0.5);
  SEMFUSE_EXPECT_THROW_WITH(LidarSegmenter::createFrom(wide, dir / "five.pt"), "five.pt: initial weights are of another network");
}

TEST(AdaBN, TheStatisticsComeFromTheTargetScansAloneAndTheWeightsStay) {
  test::TempDir dir;
  LidarModelConfig cfg = smallModel();
  cfg.net.dropout = 0.5;  // must be off during the passes, or a second adaptation would differ
  const auto source = LidarSegmenter::create(cfg, 7);
  source.save(dir / "source.pt");
  // The target domain: the same scenes 0.7 m lower and twice as bright, without labels.
  std::vector<LabelledScan> scans;
  for (std::uint64_t s = 0; s < 3; ++s) {
    core::PointCloud c = syntheticScan(20 + s);
    for (std::size_t i = 0; i < c.size(); ++i) {
      c.positions[i].z() -= 0.7f;
      c.intensity[i] *= 2.0f;
    }
    c.labels.clear();
    scans.push_back({std::move(c), "target " + std::to_string(s)});
  }
  const ScanDataset target(std::move(scans), kClasses);
  const BatchNormAdaptation a = adaptBatchNorm(dir / "source.pt", target, dir / "a.pt", nullptr, 1);
  EXPECT_EQ(a.scans, 3u);
  EXPECT_EQ(a.layers, 42u);  // 2 in each context block, 4 in each residual and up block
  // A new network's statistics are 0 and 1, which no layer's output has.
  EXPECT_GT(a.mean_shift, 0.05);
  // Adapted again on the same scans, nothing moves: the statistics are the scans', not the
  // start's, and the passes are deterministic (dropout off).
  const BatchNormAdaptation b = adaptBatchNorm(dir / "a.pt", target, dir / "b.pt", nullptr, 1);
  EXPECT_LT(b.mean_shift, 1e-5);
  EXPECT_NEAR(b.std_ratio, 1.0, 1e-5);
  const auto adapted = LidarSegmenter::load(dir / "a.pt");
  const auto in = adapted.pipeline().prepare(target[0].cloud);
  EXPECT_EQ(LidarSegmenter::load(dir / "b.pt").forward(in), adapted.forward(in));
  EXPECT_NE(source.forward(in), adapted.forward(in));
  EXPECT_EQ(toJson(adapted.config()), toJson(source.config()));
  EXPECT_EQ(adapted.numParameters(), source.numParameters());
  // Another input (adapted statistics) is used for the passes and kept in the checkpoint.
  perception::RangeInputConfig other = cfg.input;
  other.norm[3] = {-0.7f, 1.0f};
  adaptBatchNorm(dir / "source.pt", target, dir / "c.pt", &other, 1);
  EXPECT_FLOAT_EQ(LidarSegmenter::load(dir / "c.pt").config().input.norm[3].mean, -0.7f);

  SEMFUSE_EXPECT_THROW_WITH(adaptBatchNorm(dir / "source.pt", ScanDataset({}, kClasses), dir / "d.pt"), "no scans to adapt on");
  SEMFUSE_EXPECT_THROW_WITH(adaptBatchNorm(dir / "source.pt", ScanDataset({{syntheticScan(1), "x"}}, 3), dir / "d.pt"),
                            "has 4 classes, the scans' label space 3");
  SEMFUSE_EXPECT_THROW_WITH(adaptBatchNorm(dir / "absent.pt", target, dir / "d.pt"), "absent.pt: no such file");
  EXPECT_FALSE(std::filesystem::exists(dir / "d.pt"));
}

TEST(Temperature, SegmentSoftensTheDistributionAndCheckpointsKeepIt) {
  test::TempDir dir;
  auto seg = LidarSegmenter::create(smallModel(), 5);
  EXPECT_EQ(toJson(seg.config()).find("temperature"), std::string::npos);  // T = 1 is the old checkpoints' form
  const core::PointCloud scan = syntheticScan(8);
  core::PointCloud plain = scan, soft = scan;
  seg.segment(plain);
  seg.setTemperature(2.0);
  seg.segment(soft);
  // log softmax(z / 2) = log softmax(log softmax(z) / 2): the same ranking, flatter.
  double spread_plain = 0, spread_soft = 0;
  std::vector<float> expect(kClasses);
  for (std::size_t i = 0; i < scan.size(); ++i) {
    const float* a = plain.logProbs(i);
    const float* b = soft.logProbs(i);
    for (int c = 0; c < kClasses; ++c) expect[c] = a[c] / 2;
    core::normalizeLog(expect.data(), kClasses);
    for (int c = 0; c < kClasses; ++c) EXPECT_NEAR(b[c], expect[c], 1e-4) << i << " " << c;
    spread_plain += *std::max_element(a, a + kClasses) - *std::min_element(a, a + kClasses);
    spread_soft += *std::max_element(b, b + kClasses) - *std::min_element(b, b + kClasses);
  }
  EXPECT_EQ(plain.argmaxLabels(), soft.argmaxLabels());
  EXPECT_NEAR(spread_soft, spread_plain / 2, 1e-3 * spread_plain);
  seg.save(dir / "t.pt");
  seg.exportTorchScript(dir / "t.ts");
  EXPECT_DOUBLE_EQ(LidarSegmenter::load(dir / "t.pt").config().temperature, 2.0);
  EXPECT_DOUBLE_EQ(LidarSegmenter::load(dir / "t.ts").config().temperature, 2.0);
  SEMFUSE_EXPECT_THROW_WITH(seg.setTemperature(0.0), "temperature: must be finite and positive");
  SEMFUSE_EXPECT_THROW_WITH(seg.setTemperature(std::nan("")), "temperature: must be finite and positive");
  EXPECT_DOUBLE_EQ(seg.config().temperature, 2.0);  // a refused value changes nothing
}

TEST(Temperature, SamplesComeFromTheLabelledPointsTheNetworkSees) {
  const auto seg = LidarSegmenter::create(smallModel(), 5);
  const ScanDataset set = syntheticSet(3, 60);
  std::size_t labelled = 0;
  for (std::size_t s = 0; s < set.size(); ++s) {
    for (const auto l : set[s].cloud.labels) labelled += l != core::kUnknownClass;
  }
  const CalibrationSamples all = collectCalibrationSamples(seg, set);
  EXPECT_EQ(all.size(), labelled);  // the synthetic scans: one point a pixel, every one labelled
  EXPECT_EQ(all.log_probs.size(), labelled * kClasses);
  const CalibrationSamples few = collectCalibrationSamples(seg, set, 300);
  EXPECT_LE(few.size(), 300u);
  EXPECT_GE(few.size(), 240u);  // every stride-th of each scan's: near the cap, not far below
  const TemperatureFit fit = fitTemperature(all);
  EXPECT_LE(fit.after.nll, fit.before.nll);
  SEMFUSE_EXPECT_THROW_WITH(collectCalibrationSamples(seg, ScanDataset({}, kClasses)), "no scans");
  SEMFUSE_EXPECT_THROW_WITH(collectCalibrationSamples(seg, ScanDataset({{syntheticScan(1), "x"}}, 3)),
                            "the network has 4 classes, the scans' label space 3");
  core::PointCloud unlabelled = syntheticScan(2);
  std::fill(unlabelled.labels.begin(), unlabelled.labels.end(), core::kUnknownClass);
  SEMFUSE_EXPECT_THROW_WITH(collectCalibrationSamples(seg, ScanDataset({{unlabelled, "u"}}, kClasses)), "no labelled point");
}

TEST(Lovasz, ClosedFormCases) {
  // Perfect predictions cost nothing; uniform ones cost 0.5 per present class.
  EXPECT_NEAR(lovaszSoftmax({1, 0, 0, 1}, {0, 1}, 2), 0.0, 1e-7);
  EXPECT_NEAR(lovaszSoftmax({0.5f, 0.5f, 0.5f, 0.5f}, {0, 1}, 2), 0.5, 1e-6);
  // One class present, probability 0.2 on it at both points: errors 0.8, Jaccard loss 0.8.
  EXPECT_NEAR(lovaszSoftmax({0.2f, 0.8f, 0.2f, 0.8f}, {0, 0}, 2), 0.8, 1e-6);
  // Ignored labels (-1) do not count.
  EXPECT_NEAR(lovaszSoftmax({1, 0, 0.5f, 0.5f}, {0, -1}, 2), 0.0, 1e-7);
}

TEST(Training, AStepLowersTheLoss) {
  const ScanDataset set = syntheticSet(4, 10);
  TrainConfig t = smallTraining({});
  const StepLosses adam = trainStepProbe(t, set, 3);
  EXPECT_LT(adam.after, adam.before * 0.95) << "before " << adam.before << ", after " << adam.after;
  t.optimizer = "sgd";
  t.learning_rate = 0.05;
  const StepLosses sgd = trainStepProbe(t, set, 3);
  EXPECT_LT(sgd.after, sgd.before * 0.98) << "before " << sgd.before << ", after " << sgd.after;
  t.optimizer = "rmsprop";
  SEMFUSE_EXPECT_THROW_WITH(trainStepProbe(t, set, 1), "'rmsprop' is not adam or sgd");
}

TEST(Training, GradientAccumulationStepsOncePerAccumulatedBatch) {
  test::TempDir dir;
  const ScanDataset set = syntheticSet(10, 40);
  TrainConfig t = smallTraining(dir / "acc");
  t.batch_size = 2;
  t.accumulate = 2;  // 5 passes an epoch: steps after passes 2, 4 and the last one
  const TrainResult r = train(t, set, nullptr);
  ASSERT_EQ(r.epochs.size(), 2u);
  EXPECT_EQ(r.epochs[0].steps, 3);
  EXPECT_EQ(r.epochs[1].steps, 6);
  EXPECT_FALSE(r.epochs[0].val_miou);
  EXPECT_TRUE(std::filesystem::exists(dir / "acc" / "best.pt"));  // without validation: the last epoch
  t.batch_size = 16;
  t.accumulate = 8;
  SEMFUSE_EXPECT_THROW_WITH(train(t, set, nullptr), "at most 64");
}

TEST(Training, LearnsTheSyntheticSceneAndResumeReproducesTheRun) {
  test::TempDir dir;
  const ScanDataset train_set = syntheticSet(16, 100), val_set = syntheticSet(4, 500);
  TrainConfig t = smallTraining(dir / "a");
  t.epochs = 12;
  const TrainResult full = train(t, train_set, &val_set);
  ASSERT_EQ(full.epochs.size(), 12u);
  EXPECT_LT(full.epochs.back().loss, full.epochs.front().loss);
  ASSERT_TRUE(full.epochs.back().val_miou);
  EXPECT_GT(*full.epochs.back().val_miou, 0.5) << "ground, wall, object and pole are easy to tell apart";
  EXPECT_TRUE(std::filesystem::exists(dir / "a" / "best.pt"));
  std::ifstream log(dir / "a" / "train_log.csv");
  std::string header, line;
  std::getline(log, header);
  EXPECT_EQ(header, "epoch,steps,lr,loss,wce,lovasz,val_miou,val_accuracy,seconds");
  int rows = 0;
  while (std::getline(log, line)) ++rows;
  EXPECT_EQ(rows, 12);

  // The same run stopped after epoch 4 and resumed: the same weights, the same log.
  TrainConfig b = t;
  b.epochs = 6;
  b.model.net.dropout = 0.2;  // the resumed run must also draw the same dropout masks
  b.out_dir = dir / "b";
  b.stop_after_epoch = 4;
  TrainConfig c = b;
  c.out_dir = dir / "c";
  c.stop_after_epoch = 0;
  const TrainResult uninterrupted = train(c, train_set, &val_set);
  const TrainResult stopped = train(b, train_set, &val_set);
  ASSERT_EQ(stopped.epochs.size(), 4u);
  b.stop_after_epoch = 0;
  b.resume = dir / "b" / "last.pt";
  const TrainResult resumed = train(b, train_set, &val_set);
  ASSERT_EQ(resumed.epochs.size(), 6u);
  EXPECT_EQ(resumed.epochs.back().loss, uninterrupted.epochs.back().loss);
  const auto m1 = LidarSegmenter::load(dir / "b" / "last.pt"), m2 = LidarSegmenter::load(dir / "c" / "last.pt");
  const auto in = inputOf(m1, 77);
  EXPECT_EQ(m1.forward(in), m2.forward(in));
  // A resume under another configuration is refused.
  TrainConfig other = b;
  other.model.net.width = 0.5;
  SEMFUSE_EXPECT_THROW_WITH(train(other, train_set, &val_set), "another network or input configuration");
}

}  // namespace
}  // namespace semfuse::learning
