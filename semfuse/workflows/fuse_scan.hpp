#pragma once
/// One scan of a sequence through point-cloud fusion (Eq. 1-5) in all three modes, and the
/// fused semantic image (Eq. 6-7) of every RGB-D camera over the frames leading to it
/// (`semfuse fuse`): the outputs, and point-wise IoU against the ground truth.

#include <filesystem>
#include <string>
#include <vector>

#include "semfuse/eval/point_scores.hpp"
#include "semfuse/fusion/cloud_fusion.hpp"
#include "semfuse/workflows/feedback.hpp"
#include "semfuse/workflows/run_and_evaluate.hpp"

namespace semfuse::workflows {

struct FuseScanOptions {
  std::string sequence, out;
  std::size_t scan = 0;
  std::size_t history = 10;  ///< camera frames smoothed into the fused image before the target frame
  fusion::BoxClustering clustering = fusion::BoxClustering::kEuclidean;
  LidarModelChoice lidar;
};

struct FuseScanResult {
  explicit FuseScanResult(std::size_t classes) : lidar(classes), camera(classes), fused(classes) {}
  std::size_t points = 0, camera_frames = 0;
  /// Point-wise against the simulator's labels, all points and in the cameras' view (the
  /// fused run's mask serves all three: the view is geometric). Camera-only has no evidence
  /// outside it, so its all-points figure is not a measure.
  eval::PointScores lidar, camera, fused;
  fusion::CloudFusionStats stats;  ///< of the fused run
  std::vector<std::filesystem::path> written;  ///< the fused cloud (PLY), the fused images, fusion.json
};

FuseScanResult fuseScan(const FuseScanOptions& options, const core::LabelSpace& space, const Feedback& feedback = {});

}  // namespace semfuse::workflows
