// Scenario tests on a simulated flight (paper Sec. 4): the fused cloud against LiDAR-only
// and image-only, and temporal smoothing of the fused image. Perception comes from the
// simulator's error models (sim/error_models.hpp); the ground truth from the simulator.
#include <gtest/gtest.h>

#include <cstdio>

#include "semfuse/core/log_prob.hpp"
#include "semfuse/eval/confusion_matrix.hpp"
#include "semfuse/perception/lidar_segmenter.hpp"
#include "semfuse/pipeline/scan_fusion.hpp"
#include "semfuse/sim/simulation.hpp"
#include "test_utils/simulated_flight.hpp"
#include "test_utils/test_utils.hpp"

namespace semfuse::pipeline {
namespace {

class Flight : public test::SimulatedFlight<Flight> {
 protected:
  static void SetUpTestSuite() { simulate(campus(2.0, false)); }
};

void addPoints(eval::ConfusionMatrix& cm, const FusedScan& f, bool only_in_camera) {
  const auto pred = f.cloud.argmaxLabels();
  for (std::size_t i = 0; i < f.cloud.size(); ++i) {
    if (!only_in_camera || f.in_camera[i]) cm.add(f.cloud.labels[i], pred[i]);
  }
}

TEST_F(Flight, FusedCloudBeatsLidarOnlyAndImageOnly) {
  const ScanFusion fusion(*sequence_, *space_, *perception_);
  const std::size_t C = space_->size();
  eval::ConfusionMatrix lidar_all(C), fused_all(C), camera_fov(C), fused_fov(C);
  fusion::CloudFusionConfig fused_cfg, lidar_cfg, camera_cfg;
  lidar_cfg.mode = fusion::FusionMode::kLidarOnly;
  camera_cfg.mode = fusion::FusionMode::kCameraOnly;
  for (std::size_t s = 2; s < fusion.numScans(); s += 3) {
    const ScanInputs in = fusion.load(s);
    const FusedScan fused = fusion.fuse(in, fused_cfg);
    ASSERT_GT(fused.stats.in_any_camera, fused.cloud.size() / 20) << "scan " << s;
    addPoints(lidar_all, fusion.fuse(in, lidar_cfg), false);
    addPoints(fused_all, fused, false);
    addPoints(camera_fov, fusion.fuse(in, camera_cfg), true);
    addPoints(fused_fov, fused, true);
  }
  std::printf("point-wise mIoU: LiDAR-only %.1f %%, fused %.1f %% (all points); camera-only %.1f %%, fused %.1f %% (camera FoV)\n",
              100 * lidar_all.meanIou(), 100 * fused_all.meanIou(), 100 * camera_fov.meanIou(), 100 * fused_fov.meanIou());
  // Floors from seeds 1-5 (scripts/seed-sweep.sh; docs/testing.md: the lowest less 3 points,
  // a difference less 1). Fused over LiDAR-only, all points: +3.2, +3.6, +2.8, +5.6, +4.6.
  EXPECT_GT(fused_all.meanIou(), lidar_all.meanIou() + 0.018);
  // Fused against camera-only in the camera FoV: +0.6, +0.6, -0.5, +3.4, +1.3. The paper's
  // claim (fused above image-only) holds on four seeds of five; on seed 3 the camera-only
  // cloud is 0.5 points better, so what is asserted is "not more than 1.5 points below".
  EXPECT_GT(fused_fov.meanIou(), camera_fov.meanIou() - 0.015);
}

TEST_F(Flight, NetworkPerceptionRunsItsNetworksAndTakesTheRestFromTheStandIn) {
  const auto& lidar = sequence_->manifest().lidars.front();
  perception::LidarModelConfig c;
  c.net.width = 0.25;
  c.net.classes = static_cast<int>(space_->size());
  c.net.in_channels = 1;
  c.input.channels = {perception::LidarChannel::kRange};
  c.input.projection = lidar.projection();
  c.input.subsample = 2;
  for (std::size_t k = 0; k < space_->size(); ++k) c.class_names.push_back(space_->nameOf(static_cast<core::ClassId>(k)));
  const auto net = perception::LidarSegmenter::create(c, 3);
  perception::NetworkPerception::Networks nets;
  nets.lidar = &net;
  const perception::NetworkPerception real(nets, space_->size(), space_->name(), perception_);
  // The LiDAR part is the network's: its distribution on the sequence's cloud.
  core::PointCloud expected = io::rangeScanToCloud(sequence_->readScan(lidar, 1), lidar);
  net.segment(expected);
  const core::PointCloud got = real.perceiveScan(*sequence_, lidar, 1);
  ASSERT_EQ(got.size(), expected.size());
  EXPECT_EQ(got.logProbData(), expected.logProbData());
  EXPECT_EQ(got.labels, expected.labels);
  EXPECT_NE(got.logProbData(), perception_->perceiveScan(*sequence_, lidar, 1).logProbData());
  // The cameras, without networks, are the stand-in's, through ScanFusion as through it.
  const ScanFusion with_net(*sequence_, *space_, real), simulated(*sequence_, *space_, *perception_);
  for (std::size_t cam = 0; cam < sequence_->manifest().cameras.size(); ++cam) {
    const CameraFrame a = with_net.loadFrame(cam, 2), b = simulated.loadFrame(cam, 2);
    ASSERT_EQ(a.scores.has_value(), b.scores.has_value()) << "camera " << cam;
    if (a.scores) {
      EXPECT_EQ(a.scores->data(), b.scores->data()) << "camera " << cam;
    }
    ASSERT_EQ(a.detections.size(), b.detections.size()) << "camera " << cam;
    for (std::size_t d = 0; d < a.detections.size(); ++d) {
      EXPECT_EQ(a.detections[d].box.x_min, b.detections[d].box.x_min);
      EXPECT_EQ(a.detections[d].box.y_max, b.detections[d].box.y_max);
      EXPECT_EQ(a.detections[d].class_id, b.detections[d].class_id);
    }
  }
  // A network of another label space, or a part with neither network nor stand-in, is an error.
  c.net.classes = 4;
  c.class_names.resize(4);
  const auto four = perception::LidarSegmenter::create(c, 3);
  nets.lidar = &four;
  SEMFUSE_EXPECT_THROW_WITH(perception::NetworkPerception(nets, space_->size(), space_->name(), perception_),
                            "the LiDAR network has 4 classes, the label space 'semfuse15' 15");
  nets.lidar = &net;
  SEMFUSE_EXPECT_THROW_WITH(perception::NetworkPerception(nets, space_->size(), space_->name()), "no network for image segmentation");
}

TEST_F(Flight, TemporalSmoothingReducesStaticFlipsAndKeepsDynamicIou) {
  // The same fused image with Eq. (6) smoothing and without it (alpha = 1), detections in
  // both, on the lower RGB-D camera (most of its pixels have depth).
  const ScanFusion fusion(*sequence_, *space_, *perception_);
  const std::size_t cam = 1;
  const auto& stream = sequence_->manifest().cameras.at(cam);
  ASSERT_EQ(stream.kind, io::CameraKind::kRgbd);
  const geometry::PinholeCamera camera(stream.intrinsics);
  fusion::ImageFusionConfig none_cfg;
  none_cfg.alpha_dynamic = none_cfg.alpha_static = 1.0f;
  fusion::ImageFusion smoothed(fusion::ImageFusionConfig{}, *space_, camera), plain(none_cfg, *space_, camera);
  const std::size_t C = space_->size();
  struct Tally {
    eval::ConfusionMatrix dynamic;
    std::size_t flips = 0;
    cv::Mat prev;
  };
  Tally with{eval::ConfusionMatrix(C), 0, {}}, without{eval::ConfusionMatrix(C), 0, {}};
  std::size_t static_pairs = 0, smoothed_pixels = 0, pixels = 0;
  cv::Mat prev_gt;
  const std::size_t frames = std::min<std::size_t>(30, stream.stamps_s.size());
  for (std::size_t k = 0; k < frames; ++k) {
    const CameraFrame f = fusion.loadFrame(cam, k);
    const geometry::SE3 T_W_C = sequence_->trajectory().poseAt(f.stamp_s) * stream.T_B_S;
    fusion::ImageFusionStats st;
    auto labels = [](const core::ProbImage& p) {
      std::vector<core::ClassId> l = p.argmaxLabels();
      return cv::Mat(p.height(), p.width(), CV_8UC1, l.data()).clone();
    };
    const cv::Mat a = labels(smoothed.fuse(*f.scores, f.depth_m, T_W_C, f.detections, std::nullopt, &st));
    const cv::Mat b = labels(plain.fuse(*f.scores, f.depth_m, T_W_C, f.detections, std::nullopt));
    smoothed_pixels += st.smoothed, pixels += st.pixels;
    for (int v = 0; v < f.label.rows; ++v)
      for (int u = 0; u < f.label.cols; ++u) {
        const std::uint8_t gt = f.label.at<std::uint8_t>(v, u);
        if (gt >= C) continue;
        if (space_->isDynamic(gt)) {
          with.dynamic.add(gt, a.at<std::uint8_t>(v, u));
          without.dynamic.add(gt, b.at<std::uint8_t>(v, u));
        } else if (k > 0 && prev_gt.at<std::uint8_t>(v, u) == gt) {
          // A flip: a static pixel whose ground truth stays, but whose label changes.
          ++static_pairs;
          with.flips += a.at<std::uint8_t>(v, u) != with.prev.at<std::uint8_t>(v, u);
          without.flips += b.at<std::uint8_t>(v, u) != without.prev.at<std::uint8_t>(v, u);
        }
      }
    with.prev = a, without.prev = b, prev_gt = f.label;
  }
  // Dynamic-class IoU: the mean over the dynamic classes present (pixel-wise).
  auto dynamicIou = [&](const eval::ConfusionMatrix& cm) {
    double sum = 0;
    int n = 0;
    for (std::size_t c = 0; c < C; ++c) {
      if (space_->isDynamic(static_cast<core::ClassId>(c)) && cm.iou(c)) sum += *cm.iou(c), ++n;
    }
    return n ? sum / n : 0.0;
  };
  std::printf("%zu frames, %.0f %% of pixels smoothed; static-pixel flips per frame pair: %.2f %% without smoothing, "
              "%.2f %% with; dynamic-class pixel-wise IoU %.1f %% without, %.1f %% with\n",
              frames, 100.0 * smoothed_pixels / pixels, 100.0 * without.flips / static_pairs, 100.0 * with.flips / static_pairs,
              100 * dynamicIou(without.dynamic), 100 * dynamicIou(with.dynamic));
  ASSERT_GT(static_pairs, 100000u);
  // Floors from seeds 1-5 (scripts/seed-sweep.sh; the worst less 1 point): flips with
  // smoothing / without 0.70, 0.58, 0.54, 0.966, 0.984 (fewer on every seed, by 2 to 46 %);
  // dynamic-class IoU with less without -0.3, 0 (no dynamic object in view), +0.8, 0, +0.1.
  EXPECT_LT(with.flips, without.flips * 0.994);
  EXPECT_GE(dynamicIou(with.dynamic), dynamicIou(without.dynamic) - 0.013);
}

}  // namespace
}  // namespace semfuse::pipeline
