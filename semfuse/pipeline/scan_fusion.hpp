#pragma once
/// One LiDAR scan of a recorded sequence, fused with the camera frames around it: the
/// offline path from a sequence to a semantic point cloud (the online pipeline, runtime.hpp,
/// schedules the same steps by rate). The semantics come from the injected perception: the
/// real networks (perception::NetworkPerception) or the simulator's error models, fed by the
/// sequence's ground truth (sim::SimulatedPerception).

#include <optional>
#include <string>
#include <vector>

#include "semfuse/core/label_space.hpp"
#include "semfuse/core/point_cloud.hpp"
#include "semfuse/core/prob_image.hpp"
#include "semfuse/fusion/cloud_fusion.hpp"
#include "semfuse/fusion/image_fusion.hpp"
#include "semfuse/io/sequence.hpp"
#include "semfuse/perception/sequence_perception.hpp"

namespace semfuse::pipeline {

/// What fusion needs of one camera frame, owned.
struct CameraFrame {
  std::size_t camera = 0;  ///< index into the manifest's cameras
  std::size_t index = 0;   ///< frame index
  double stamp_s = 0.0;
  std::optional<core::ProbImage> scores;  ///< RGB-D: the image CNN's logits
  std::vector<core::Detection2D> detections;
  cv::Mat depth_m;  ///< 32FC1 metres, 0 = invalid (RGB-D only)
  cv::Mat label;    ///< ground truth, 8UC1 (RGB-D only)
};

/// The inputs of one scan's fusion: the LiDAR network's cloud and the camera frames.
struct ScanInputs {
  std::size_t scan = 0;
  core::PointCloud cloud;  ///< sensor frame, ground-truth labels, LiDAR log-probabilities
  std::vector<CameraFrame> frames;
};

struct FusedScan {
  core::PointCloud cloud;       ///< with fused log-probabilities
  std::vector<bool> in_camera;  ///< per point: seen by at least one camera
  fusion::CloudFusionStats stats;
};

/// One scan fused in each of the three modes, for comparing them. The cameras' view is
/// geometric: the fused run's `in_camera` is every mode's.
struct FusedScanModes {
  FusedScan lidar_only, camera_only, fused;
};

class ScanFusion {
 public:
  /// `perception` (not owned) gives every scan's and frame's semantics; `lidar`: the LiDAR
  /// stream's name (empty: the first). Throws std::invalid_argument for a sequence without
  /// LiDAR or a name it does not have.
  ScanFusion(const io::Sequence& sequence, const core::LabelSpace& space, const perception::SequencePerception& perception,
             const std::string& lidar = "");
  /// The LiDAR stream `name` of the sequence (empty: the first), as the constructor picks it.
  static const io::LidarStream& pickLidar(const io::Sequence& sequence, const std::string& name);
  const io::LidarStream& lidar() const { return *lidar_; }
  const io::Sequence& sequence() const { return sequence_; }
  std::size_t numScans() const { return lidar_->stamps_s.size(); }

  /// Frame of `camera` nearest to stamp t, or std::nullopt when the camera has no frames.
  std::optional<std::size_t> nearestFrame(std::size_t camera, double t) const;
  /// Loads one camera frame and runs perception on it.
  CameraFrame loadFrame(std::size_t camera, std::size_t index) const;
  /// The scan as a cloud in the LiDAR frame with its LiDAR distribution and ground-truth
  /// labels.
  core::PointCloud loadCloud(std::size_t scan) const;
  /// Loads the scan and, for every camera, the frame nearest to the middle of the sweep.
  ScanInputs load(std::size_t scan) const;
  /// Fuses a copy of the inputs' cloud in the configured mode.
  FusedScan fuse(const ScanInputs& inputs, const fusion::CloudFusionConfig& config) const;
  /// Fuses copies of the inputs' cloud in the three modes, with `config`'s other settings.
  FusedScanModes fuseAllModes(const ScanInputs& inputs, fusion::CloudFusionConfig config) const;
  /// Fuses `cloud` in place with the given frames (not owned); `in_camera` as fuseCloud's.
  fusion::CloudFusionStats fuse(core::PointCloud& cloud, const std::vector<const CameraFrame*>& frames,
                                const fusion::CloudFusionConfig& config, std::vector<bool>* in_camera) const;

 private:
  const io::Sequence& sequence_;
  const core::LabelSpace& space_;
  const perception::SequencePerception& perception_;
  const io::LidarStream* lidar_ = nullptr;
  std::vector<geometry::PinholeCamera> cameras_;
};

}  // namespace semfuse::pipeline
