#pragma once
/// Run and evaluate (`semfuse run`, `semfuse demo`, the experiment's evaluations): the online
/// pipeline over a recorded sequence with its outputs (fused clouds and images, the map),
/// their evaluation against the ground truth where the sequence has it, the timing table
/// (the paper's Table 2) and a report (report/index.html).

#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "semfuse/eval/map_eval.hpp"
#include "semfuse/eval/point_scores.hpp"
#include "semfuse/eval/report.hpp"
#include "semfuse/pipeline/pipeline_config.hpp"
#include "semfuse/pipeline/pipeline_report.hpp"
#include "semfuse/workflows/feedback.hpp"

namespace semfuse::workflows {

/// A LiDAR network and the input statistics it runs with on the sequence's sensor
/// (perception::loadLidarNetwork).
struct LidarModelChoice {
  std::string model;  ///< empty: none
  std::string norm;   ///< a `semfuse lidar-stats` YAML, optional
  std::string adapt = "z,intensity";
};

struct RunOptions {
  std::string sequence, config, out;  ///< config: a pipeline YAML (empty: the defaults)
  /// A ROS 2 bag (MCAP) instead of the sequence folder, with its topic mapping (empty: the
  /// <bag stem>.topics.yaml beside it, as export-bag writes).
  std::string bag, topics;
  std::string record;          ///< a bag to record the outputs into (empty: none)
  bool record_log_probs = false;  ///< the recorded clouds also carry every class's log-probability
  std::optional<pipeline::Playback> playback;  ///< overrides the config's
  double speed = 0;            ///< 0: the config's
  double duration_s = -1;      ///< < 0: the config's
  LidarModelChoice lidar;      ///< a model overrides the config's LiDAR backend
  std::size_t clouds_every = 10, images_every = 10;  ///< fused scans (PLY) and images written (0: none)
  bool image_probs = false;    ///< also the fused images' probabilities (.npz)
  std::vector<std::filesystem::path> inputs;  ///< pictures of the sensor inputs for the report (demo)
  std::string title = "semfuse run";
  std::string note;  ///< a paragraph for the report's head
  std::function<void(pipeline::PipelineConfig&)> adjust;  ///< last changes to the config (experiments)
};

/// What a run measured, by name.
struct RunEvaluation {
  explicit RunEvaluation(std::size_t classes) : lidar(classes), fused(classes), cnn(classes), fused_image(classes) {}
  eval::PointScores lidar;  ///< the LiDAR network's (or model's) labels before fusion
  eval::PointScores fused;  ///< the fused clouds
  /// Pixel-wise on every kPixelStride-th pixel of the RGB-D frames: the image CNN and the
  /// fused images.
  eval::ConfusionMatrix cnn, fused_image;
  bool has_pixel_truth = false;
  std::string cnn_name = "image CNN (simulated)";
  std::optional<eval::MapVsMap> map;  ///< the fused map against the ground-truth map
  std::size_t camera_frames_missing = 0;  ///< (scan, camera) pairs fused without that camera

  /// The report's rows (display names for tables, iou.csv and metrics.json), each group
  /// empty where the ground truth is missing.
  std::vector<eval::IouResult> pointWiseRows() const;
  std::vector<eval::IouResult> pointVsMapRows() const;
  std::vector<eval::IouResult> voxelWiseRows() const;
  std::vector<eval::IouResult> pixelWiseRows() const;
  std::vector<eval::IouResult> allRows() const;
};

struct RunSummary {
  RunEvaluation evaluation;
  pipeline::PipelineReport timing;
  std::string report_md;  ///< report/report.md
  std::vector<std::filesystem::path> written;
};

/// Every 4th pixel in u and v of the fused images is evaluated: 25,000 samples of an
/// 848x480 frame, plenty for IoU over a flight, at a sixteenth of the evaluation's CPU.
constexpr int kPixelStride = 4;

/// The pipeline config of a run: the config file (or the defaults) with the
/// options' overrides (playback, speed, duration, adjust, the LiDAR model), validated.
pipeline::PipelineConfig effectiveConfig(const RunOptions& options);
/// "real-time playback at 1.00x" or "as fast as possible".
std::string playbackWords(const pipeline::PipelineConfig& config);

/// The sequence a run reads: the bag through its topic mapping, or the sequence folder.
io::Sequence openRunInput(const RunOptions& options);

/// Runs the pipeline over the sequence and writes OUT/{clouds,images,map.sfmap,map.ply,
/// timing.csv,memory.csv,iou.csv,metrics.json,config.yaml,report/}. Says what runs once the
/// pipeline is set up; progress "pipeline" per scan.
RunSummary runAndEvaluate(const RunOptions& options, const core::LabelSpace& space, const Feedback& feedback = {});

}  // namespace semfuse::workflows
