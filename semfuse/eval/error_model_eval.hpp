#pragma once
/// Measures the simulator's camera error models against the ground truth of a sequence:
/// pixel-wise IoU of the segmentation model, recall and precision of the detectors.

#include <map>
#include <string>
#include <vector>

#include "semfuse/eval/confusion_matrix.hpp"
#include "semfuse/io/sequence.hpp"
#include "semfuse/sim/error_models.hpp"

namespace semfuse::eval {

struct DetectionScore {
  std::map<std::string, std::size_t> ground_truth, detected;  ///< per class name
  std::size_t detections = 0, true_positives = 0;
  double recall(const std::string& cls) const;
  double precision() const { return detections ? static_cast<double>(true_positives) / detections : 0.0; }
};

/// Greedy matching by score: a detection is a true positive when it overlaps a not yet
/// matched ground-truth box of the same class with IoU >= min_iou.
void scoreDetections(const std::vector<core::Detection2D>& detections,
                     const std::vector<core::Detection2D>& ground_truth, const core::LabelSpace& space,
                     DetectionScore& score, double min_iou = 0.5);

struct ErrorModelReport {
  ConfusionMatrix segmentation;  ///< pixel-wise, RGB cameras
  DetectionScore rgb_detection, thermal_detection;
  std::size_t frames = 0;
  explicit ErrorModelReport(std::size_t classes) : segmentation(classes) {}
};

/// Runs the error models on every `stride`-th frame of each camera of the sequence.
ErrorModelReport evaluateErrorModels(const io::Sequence& sequence, const core::LabelSpace& space,
                                     const sim::SegmentationErrorConfig& segmentation,
                                     const sim::DetectionErrorConfig& rgb_detection,
                                     const sim::DetectionErrorConfig& thermal_detection,
                                     std::size_t stride);

}  // namespace semfuse::eval
