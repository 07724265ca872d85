#pragma once
/// One LiDAR scan of a recorded sequence, fused with the camera frames around it: the
/// offline path from a sequence to a semantic point cloud (the online pipeline, runtime.hpp,
/// schedules the same steps by rate). Camera perception comes from the simulator's error
/// models, fed by the sequence's ground truth, or from the real image networks
/// (setImageNetworks); the LiDAR distribution from the simulated LiDAR model or a trained
/// LiDAR network (setLidarNetwork).

#include <optional>
#include <string>
#include <vector>

#include "semfuse/core/label_space.hpp"
#include "semfuse/core/point_cloud.hpp"
#include "semfuse/core/prob_image.hpp"
#include "semfuse/fusion/cloud_fusion.hpp"
#include "semfuse/fusion/image_fusion.hpp"
#include "semfuse/io/sequence.hpp"
#include "semfuse/perception/lidar_segmenter.hpp"
#include "semfuse/perception/image_models.hpp"
#include "semfuse/sim/error_models.hpp"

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
  /// `lidar`: the LiDAR stream's name (empty: the first). Throws std::invalid_argument for
  /// a sequence without LiDAR or a name it does not have.
  ScanFusion(const io::Sequence& sequence, const core::LabelSpace& space, sim::SimulatedPerceptionConfig perception = {},
             const std::string& lidar = "");
  const io::LidarStream& lidar() const { return *lidar_; }
  const io::Sequence& sequence() const { return sequence_; }
  /// Takes the LiDAR distribution from `network` (not owned; nullptr: the simulated model).
  /// Its input should be set for this sequence's sensor (LidarSegmenter::setInput). Throws
  /// std::invalid_argument when its classes are not the label space's.
  void setLidarNetwork(const perception::LidarSegmenter* network);
  /// Real image networks instead of the simulator's error models (not owned; nullptr keeps
  /// the error model of that part): segmentation and detection of the RGB images, and a
  /// detector for the thermal images after AGC (16-bit raw to 8 bit, Sec. 3.2).
  struct ImageNetworks {
    const perception::ImageSegmenter* segmenter = nullptr;
    const perception::ObjectDetector* rgb_detector = nullptr;
    const perception::ObjectDetector* thermal_detector = nullptr;
    /// Per camera (index into the manifest's cameras), the segmenter's input scale; absent:
    /// the model config's.
    std::map<std::size_t, double> image_scales;
  };
  void setImageNetworks(const ImageNetworks& networks) { image_nets_ = networks; }
  std::size_t numScans() const { return lidar_->stamps_s.size(); }

  /// Frame of `camera` nearest to stamp t, or std::nullopt when the camera has no frames.
  std::optional<std::size_t> nearestFrame(std::size_t camera, double t) const;
  /// Loads one camera frame and runs perception on it.
  CameraFrame loadFrame(std::size_t camera, std::size_t index) const;
  /// The scan as a cloud in the LiDAR frame with its LiDAR distribution (network or
  /// simulated model) and ground-truth labels.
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
  sim::SimulatedPerception perception_;
  const io::LidarStream* lidar_ = nullptr;
  const perception::LidarSegmenter* network_ = nullptr;
  ImageNetworks image_nets_;
  std::vector<geometry::PinholeCamera> cameras_;
};

}  // namespace semfuse::pipeline
