#pragma once
/// Label propagation over a recorded flight (paper Sec. 3.5): the camera semantics of every
/// scan, aggregated in a semantic map over the whole flight, become pseudo-labels for the
/// flight's LiDAR scans where the map is confident, with the ground reset; written as a
/// SemanticKITTI-layout dataset that `semfuse train` reads. Variants for the ablation of the
/// paper's Table 5: pseudo-labels from the camera-only map (the paper's choice), from the
/// fused map (camera and LiDAR network), or from each scan's own camera overlay.

#include <filesystem>
#include <functional>
#include <string>

#include "semfuse/eval/confusion_matrix.hpp"
#include "semfuse/labelprop/pseudo_labels.hpp"
#include "semfuse/pipeline/scan_fusion.hpp"
#include "semfuse/workflows/feedback.hpp"
#include "semfuse/workflows/run_and_evaluate.hpp"

namespace semfuse::workflows {

enum class PseudoLabelSource {
  kCameraMap,   ///< camera-only fusion of every scan, aggregated in a map (the paper's choice)
  kFusedMap,    ///< fused (camera and LiDAR) scans aggregated in a map
  kSingleScan,  ///< each scan's camera-only fusion alone, no aggregation
};
/// "camera-map", "fused-map", "single-scan"; the parser throws std::invalid_argument listing them.
const char* pseudoLabelSourceName(PseudoLabelSource source);
PseudoLabelSource parsePseudoLabelSource(const std::string& name);

struct LabelPropagationConfig {
  PseudoLabelSource source = PseudoLabelSource::kCameraMap;
  double min_confidence = 0.8;  ///< the paper's 80 %
  bool ground_reset = true;
  labelprop::GroundResetConfig ground;
  double voxel_m = 0.25;        ///< the map's voxel size
  std::size_t every = 1;        ///< pseudo-label every n-th scan (the map uses every scan)
  std::string sequence_id = "00";
  void validate() const;
};

struct LabelPropagationStats {
  std::size_t scans_mapped = 0, scans_written = 0;
  labelprop::PseudoLabelStats labels;
  labelprop::GroundResetStats ground;
  std::size_t map_voxels = 0;
  /// Pseudo-labels against the simulator's ground-truth point labels, over the labelled
  /// points only (prediction unknown is not counted): how right the labels are.
  eval::ConfusionMatrix quality;
  /// Share of the points with ground truth that got a pseudo-label.
  std::size_t gt_points = 0, gt_points_labelled = 0;
  double coverage() const { return gt_points ? static_cast<double>(gt_points_labelled) / gt_points : 0.0; }
  explicit LabelPropagationStats(std::size_t classes) : quality(classes) {}
};

/// Runs label propagation over every scan of `fusion`'s sequence (its LiDAR network, if set,
/// gives the LiDAR term of kFusedMap; the other sources ignore it) and writes
/// OUT/sequences/ID/{velodyne,labels,poses.txt,times.txt,calib.txt} and OUT/<space>.yaml.
/// `progress(done, total, phase)` after each scan of each pass.
LabelPropagationStats propagateLabels(const pipeline::ScanFusion& fusion, const core::LabelSpace& space, const LabelPropagationConfig& config,
                                      const std::filesystem::path& out_dir,
                                      const std::function<void(std::size_t, std::size_t, const char*)>& progress = {});

/// `semfuse labelprop`: label propagation over a recorded flight, with its report.
struct FlightLabelPropagation {
  std::string sequence, out;
  LabelPropagationConfig config;
  LidarModelChoice lidar;  ///< the LiDAR term of kFusedMap (required there, unused otherwise)
};
struct FlightLabelPropagationResult {
  LabelPropagationStats stats;
  std::string report_md;  ///< OUT/labelprop.md (also labelprop.json)
};
/// Runs propagateLabels over the flight and writes OUT/labelprop.{md,json} beside the
/// dataset. std::invalid_argument for kFusedMap without a LiDAR network.
FlightLabelPropagationResult propagateFlightLabels(const FlightLabelPropagation& job, const core::LabelSpace& space,
                                                   const Feedback& feedback = {});

}  // namespace semfuse::workflows
