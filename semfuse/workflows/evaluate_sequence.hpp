#pragma once
/// Evaluate a sequence (`semfuse eval`): its scans through perception and fusion in the three
/// modes (LiDAR-only, camera-only, fused), integrated into semantic voxel maps, and measured
/// against the simulator's ground truth: point-wise, point-vs-map (paper Sec. 4.2) and
/// voxel-wise, over all points and in the camera FoV.

#include <optional>
#include <string>
#include <vector>

#include "semfuse/eval/map_eval.hpp"
#include "semfuse/eval/point_scores.hpp"
#include "semfuse/eval/report.hpp"
#include "semfuse/workflows/feedback.hpp"
#include "semfuse/workflows/run_and_evaluate.hpp"

namespace semfuse::workflows {

struct SequenceEvalOptions {
  std::string sequence, out;
  std::size_t first = 0, last = 0, step = 1;  ///< scans [first, last) every step-th; last = 0: to the end
  double voxel_m = 0.25;
  std::size_t horizon = 0;  ///< the maps' horizon in scans (0: infinite)
  LidarModelChoice lidar;   ///< a LiDAR network instead of the simulator's LiDAR model
};

struct SequenceEvaluation {
  explicit SequenceEvaluation(std::size_t classes) : lidar(classes), camera(classes), fused(classes) {}
  eval::PointScores lidar, camera, fused;  ///< the three fusion modes
  std::optional<eval::MapVsMap> fused_map, camera_map;  ///< against the ground-truth map, when there is one
  std::size_t scans = 0, points_outside_trajectory = 0;
  /// The report's rows (camera-only has no evidence outside the FoV: no all-points rows).
  std::vector<eval::IouResult> pointWiseRows() const;
  std::vector<eval::IouResult> pointVsMapRows() const;
  std::vector<eval::IouResult> voxelWiseRows() const;
  std::string report_md;  ///< OUT/report.md (also iou.csv, metrics.json, the charts and the map)
  std::vector<std::filesystem::path> written;
};

/// Evaluates and writes OUT; progress "evaluating" per scan.
SequenceEvaluation evaluateSequence(const SequenceEvalOptions& options, const core::LabelSpace& space, const Feedback& feedback = {});

}  // namespace semfuse::workflows
