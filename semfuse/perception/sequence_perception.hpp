#pragma once
/// Where a recorded sequence's semantics come from: per LiDAR scan, the cloud with its class
/// log-probabilities (paper Sec. 3.1); per camera frame, the image's class scores and the 2D
/// detections (Sec. 3.2). The real networks (NetworkPerception) and the simulator's error
/// models (sim::SimulatedPerception, fed by the sequence's ground truth) both implement it,
/// so the offline fusion and the online pipeline run either without knowing which.

#include <map>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "semfuse/core/point_cloud.hpp"
#include "semfuse/core/prob_image.hpp"
#include "semfuse/io/sequence.hpp"
#include "semfuse/perception/range_image_input.hpp"

namespace semfuse::perception {

class ImageSegmenter;
class ObjectDetector;
class LidarSegmenter;

/// What perception makes of one camera frame.
struct CameraPercept {
  std::optional<core::ProbImage> scores;      ///< RGB-D: class scores (logits or probabilities); thermal: none
  std::vector<core::Detection2D> detections;  ///< in image pixels, classes in the label space
};

/// One camera frame to perceive. `depth_m` and `label` are what the caller has read for fusion
/// and evaluation (RGB-D: 32FC1 metres and the 8UC1 ground truth; thermal: empty), so that a
/// backend does not read them twice.
struct CameraFrameInput {
  const io::CameraStream& stream;
  std::size_t index = 0;
  const cv::Mat& depth_m;
  const cv::Mat& label;
};

class SequencePerception {
 public:
  virtual ~SequencePerception() = default;
  /// Scan `scan` of `stream` as a cloud in the sensor frame (io::rangeScanToCloud: ground-truth
  /// labels where recorded) with its LiDAR class log-probabilities.
  virtual core::PointCloud perceiveScan(const io::Sequence& sequence, const io::LidarStream& stream, std::size_t scan) const = 0;
  virtual CameraPercept perceiveFrame(const io::Sequence& sequence, const CameraFrameInput& frame) const = 0;
};

/// The real networks (not owned). A part without a network is taken from `fallback`:
/// e.g. a trained LiDAR network with the simulator's image error models.
class NetworkPerception : public SequencePerception {
 public:
  struct Networks {
    const LidarSegmenter* lidar = nullptr;  ///< its input set to the sequence's sensor (LidarSegmenter::setInput)
    KnnConfig lidar_knn;                    ///< its back-projection to the points
    const ImageSegmenter* segmenter = nullptr;
    const ObjectDetector* rgb_detector = nullptr;
    /// Run on the thermal images after AGC (16-bit raw to 8 bit, Sec. 3.2).
    const ObjectDetector* thermal_detector = nullptr;
    /// Per camera name, the segmenter's input scale; absent: the model config's.
    std::map<std::string, double> image_scales;
  };
  /// Throws std::invalid_argument when the LiDAR network's classes are not the label space's
  /// (`classes` of them, named `space_name`) or a part has neither a network nor a fallback.
  NetworkPerception(Networks networks, std::size_t classes, const std::string& space_name,
                    const SequencePerception* fallback = nullptr);
  core::PointCloud perceiveScan(const io::Sequence& sequence, const io::LidarStream& stream, std::size_t scan) const override;
  CameraPercept perceiveFrame(const io::Sequence& sequence, const CameraFrameInput& frame) const override;

 private:
  Networks nets_;
  const SequencePerception* fallback_;
};

}  // namespace semfuse::perception
