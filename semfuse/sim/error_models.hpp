#pragma once
/// Error models of image CNNs, fed from the simulator's ground truth. They stand in for
/// the paper's segmentation (DeepLabv3+ / MobileNetV3) and detectors (MobileDet, RGB and
/// thermal) and are replaceable by real models through the same outputs: a class-score image
/// (logits) and 2D detections. Every parameter is documented in docs/simulator.md.

#include <opencv2/core.hpp>
#include <string>
#include <utility>
#include <vector>

#include "semfuse/core/label_space.hpp"
#include "semfuse/core/point_cloud.hpp"
#include "semfuse/core/prob_image.hpp"
#include "semfuse/io/sequence.hpp"
#include "semfuse/perception/sequence_perception.hpp"

namespace semfuse::sim {

struct SegmentationErrorConfig {
  float sharpness = 3.2f;        ///< logit margin of the predicted class at close range
  float far_range_m = 45.0f;     ///< confidence halves at this depth
  /// Confusable pairs (from -> to) and the share of such surfaces that flip, in patches
  /// given by a smooth random field that drifts slowly from frame to frame.
  std::vector<std::pair<std::string, std::string>> confusions = {
      {"vegetation", "terrain"}, {"terrain", "vegetation"}, {"sidewalk", "road"},
      {"road", "sidewalk"},      {"barrier", "building"},   {"other-object", "building"},
      {"truck", "car"},          {"water", "terrain"},      {"traffic-sign", "pole"},
      {"bicycle", "person"}};
  float confusion_rate = 0.2f;
  float confusion_scale_px = 90.0f;  ///< size of the confused patches
  int min_person_height_px = 15;     ///< smaller persons (and cyclists) are missed
  int border_blur_px = 5;            ///< logits are blurred: borders and thin things suffer
  int blobs_per_frame = 2;           ///< random wrong blobs (hallucinations)
  float blob_radius_px = 30.0f;
  float jitter = 0.9f;               ///< per-frame low-frequency logit noise (temporal jitter)
  std::uint64_t seed = 7;
  void validate() const;
  /// The LiDAR network applied across domains (trained on a car's LiDAR, run on the UAV's
  /// OS0-128: the paper's starting point), on the range image: confident only near, ground
  /// classes and small objects confused in large patches, coarse borders. Pixel units are
  /// range-image pixels.
  static SegmentationErrorConfig lidar();
};

/// Turns a ground-truth label image into CNN-like logits (H x W x C, ScoreKind::kLogits).
class SegmentationErrorModel {
 public:
  SegmentationErrorModel(SegmentationErrorConfig config, const core::LabelSpace& space);
  /// label: 8UC1 ground truth; depth_m: 32FC1 or empty (then all pixels count as near);
  /// boxes: ground-truth boxes (for the small-person rule); frame: for the per-frame noise.
  core::ProbImage apply(const cv::Mat& label, const cv::Mat& depth_m,
                        const std::vector<core::Detection2D>& boxes, std::uint64_t frame) const;
  /// The same on a range scan's label and range images (H x W x C logits).
  core::ProbImage applyToScan(const io::RangeScan& scan, std::uint64_t frame) const;
  const SegmentationErrorConfig& config() const { return config_; }

 private:
  SegmentationErrorConfig config_;
  std::size_t num_classes_;
  std::vector<core::ClassId> confuse_to_;  ///< per class: its partner, or kUnknownClass
  core::ClassId person_, bicycle_;
};

struct DetectionErrorConfig {
  std::vector<std::string> classes = {"person", "bicycle", "car", "truck"};
  float height_50_px = 22.0f;      ///< box height detected with half the maximum recall
  float height_softness_px = 6.0f;
  float max_recall = 0.95f;
  float occlusion_exponent = 1.5f; ///< recall scales with visible_fraction^exponent
  float box_jitter = 0.06f;        ///< relative sigma of box edges
  float false_positives_per_frame = 0.3f;
  float class_confusion = 0.05f;   ///< car <-> truck, person <-> bicycle
  std::uint64_t seed = 11;
  void validate() const;
  /// The thermal person detector: persons stay detectable at a few pixels' height.
  static DetectionErrorConfig thermal();
};

/// Detections from ground-truth boxes: recall falls with pixel size and occlusion, boxes
/// jitter, scores follow the model's detection probability, and false positives appear.
class DetectionErrorModel {
 public:
  DetectionErrorModel(DetectionErrorConfig config, const core::LabelSpace& space);
  std::vector<core::Detection2D> apply(const std::vector<core::Detection2D>& ground_truth,
                                       int width, int height, std::uint64_t frame) const;
  /// The probability that a ground-truth box is detected.
  float detectionProbability(const core::Detection2D& gt) const;

 private:
  DetectionErrorConfig config_;
  std::vector<core::ClassId> classes_;
  const core::LabelSpace& space_;
};

/// The perception stand-ins, fed from a sequence's ground truth: the LiDAR network, the
/// image CNN and the RGB and thermal detectors. The real networks (perception::NetworkPerception)
/// replace them through the same interface.
struct SimulatedPerceptionConfig {
  SegmentationErrorConfig lidar = SegmentationErrorConfig::lidar();
  SegmentationErrorConfig image;
  DetectionErrorConfig rgb_detector;
  DetectionErrorConfig thermal_detector = DetectionErrorConfig::thermal();
};

class SimulatedPerception : public perception::SequencePerception {
 public:
  SimulatedPerception(SimulatedPerceptionConfig config, const core::LabelSpace& space);
  /// The scan read from the sequence, through lidar().
  core::PointCloud perceiveScan(const io::Sequence& sequence, const io::LidarStream& stream, std::size_t scan) const override;
  /// From the frame's ground truth: its label, depth and boxes (segment(), detect()).
  perception::CameraPercept perceiveFrame(const io::Sequence& sequence, const perception::CameraFrameInput& frame) const override;
  /// The scan's points in the sensor frame (io::rangeScanToCloud: ground-truth labels) with
  /// the LiDAR network's log-probabilities.
  core::PointCloud lidar(const io::RangeScan& scan, const io::LidarStream& stream, std::uint64_t frame) const;
  /// Class logits of an RGB frame from its ground-truth label and depth (32FC1 metres).
  core::ProbImage segment(const cv::Mat& label, const cv::Mat& depth_m, const std::vector<core::Detection2D>& boxes,
                          std::uint64_t frame) const;
  /// Detections of a frame of `stream`: the thermal detector for a thermal camera, else RGB.
  std::vector<core::Detection2D> detect(const io::CameraStream& stream, const std::vector<core::Detection2D>& boxes,
                                        std::uint64_t frame) const;

 private:
  SegmentationErrorModel lidar_, image_;
  DetectionErrorModel rgb_, thermal_;
};

}  // namespace semfuse::sim
