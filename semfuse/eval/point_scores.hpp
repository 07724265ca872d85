#pragma once
/// The one scoring of labelled scans that every evaluation of a flight uses (semfuse run,
/// semfuse eval, the label-propagation experiment): one way of labelling the points
/// (LiDAR-only, camera-only or fused) against the ground truth, point-wise against the
/// point labels and point-vs-map against the ground-truth voxel map (paper Sec. 4.2), over
/// all points and in the cameras' view.

#include <vector>

#include "semfuse/core/point_cloud.hpp"
#include "semfuse/eval/confusion_matrix.hpp"

namespace semfuse::eval {

struct PointScores {
  explicit PointScores(std::size_t classes)
      : point_all(classes), point_fov(classes), map_all(classes), map_fov(classes) {}
  ConfusionMatrix point_all, point_fov;  ///< against the point labels (when the scans have them)
  ConfusionMatrix map_all, map_fov;      ///< against the ground-truth voxel map (when there is one)
  bool has_point_truth = false, has_map_truth = false;

  /// One scan's labels: `truth` the scan's ground-truth point labels (empty: none),
  /// `map_truth` the ground-truth map's labels at its points (nullptr: no map; see
  /// GroundTruthMap::labelsAt), `in_camera` per point. Throws std::invalid_argument when the
  /// sizes differ.
  void add(const std::vector<core::ClassId>& truth, const std::vector<core::ClassId>* map_truth,
           const std::vector<core::ClassId>& predicted, const std::vector<bool>& in_camera);
};

}  // namespace semfuse::eval
