#pragma once
/// What the online pipeline hands its sink: fused scans and fused semantic images.

#include <functional>
#include <memory>
#include <optional>
#include <vector>

#include "semfuse/fusion/cloud_fusion.hpp"
#include "semfuse/fusion/image_fusion.hpp"
#include "semfuse/pipeline/scan_fusion.hpp"

namespace semfuse::pipeline {

/// A fused scan as the sink sees it.
struct ScanResult {
  std::size_t scan = 0;
  core::PointCloud cloud;  ///< points de-skewed into W, fused log-probabilities, ground-truth labels
  std::vector<bool> in_camera;
  std::vector<core::ClassId> lidar_labels;  ///< argmax of the LiDAR distribution before fusion
  std::vector<std::size_t> frames;  ///< per camera: the frame fused, or SIZE_MAX for none
  fusion::CloudFusionStats stats;
  double latency_s = 0.0;  ///< from the scan's release to the end of mapping
};

/// A fused semantic image as the sink sees it.
struct ImageResult {
  std::shared_ptr<const CameraFrame> frame;  ///< the camera frame and its perception
  cv::Mat labels;                            ///< 8UC1: argmax of the fused distribution
  std::optional<core::ProbImage> fused;      ///< the probabilities (Eq. 6-7), when the sink asks
  std::optional<std::size_t> thermal_frame;
  fusion::ImageFusionStats stats;
  double latency_s = 0.0;  ///< from the frame's release to the end of image fusion
};

/// Callbacks on the sink thread (outputs and evaluation; timed as the "output" stage, not
/// part of the system's load). Either may be empty.
struct PipelineSinks {
  std::function<void(const ScanResult&)> scan;
  std::function<void(const ImageResult&)> image;
  /// Whether the image of (camera, frame) should carry its probabilities (24 MiB at 848x480
  /// with 15 classes: copied only where wanted). Empty: never.
  std::function<bool(std::size_t camera, std::size_t frame)> image_probabilities;
};

}  // namespace semfuse::pipeline
