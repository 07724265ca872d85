#pragma once
/// The online pipeline's settings (docs/pipeline.md): the struct, its YAML form (read
/// strictly, written in full) and its checks. Every setting is named once, in the table of
/// keys in pipeline_config.cpp, which reading, writing and validation all walk.

#include <filesystem>
#include <map>
#include <string>

#include "semfuse/fusion/cloud_fusion.hpp"
#include "semfuse/fusion/image_fusion.hpp"
#include "semfuse/mapping/semantic_map.hpp"

namespace semfuse::pipeline {

enum class Playback {
  kRealTime,  ///< events released at their stamps (scaled by speed); late inputs dropped
  kFast,      ///< as fast as possible; nothing dropped, reproducible
};

/// Where a sensor's semantics come from: the simulator's error models of real networks
/// (sim::SimulatedPerception, fed by the sequence's ground truth) or real networks.
enum class Backend {
  kSim,      ///< "sim"
  kNetwork,  ///< "network": the LiDAR network, or the image networks of the model YAMLs
};

/// The names in configs and on the command line ("realtime", "fast"; "sim", "network");
/// parse* throw std::invalid_argument listing the choices.
const char* playbackName(Playback playback);
Playback parsePlayback(const std::string& name);
const char* backendName(Backend backend);
Backend parseBackend(const std::string& name);

struct PipelineConfig {
  Playback playback = Playback::kRealTime;
  double speed = 1.0;        ///< real-time playback speed factor
  double start_s = 0.0;      ///< from this far into the sequence
  double duration_s = 0.0;   ///< this long (0: to the end)
  std::string lidar;         ///< LiDAR stream name (empty: the first)
  Backend lidar_backend = Backend::kSim;
  std::string lidar_model;   ///< the network's checkpoint or TorchScript file
  std::string lidar_norm;    ///< adapted input statistics (semfuse lidar-stats YAML), optional
  std::string lidar_adapt = "z,intensity";  ///< channels whose statistics lidar_norm replaces
  int torch_threads = 1;     ///< LibTorch intra-op threads (the other stages need the rest)
  /// RangeNet++'s kNN back-projection (perception::KnnConfig): a point takes the vote of the
  /// pixels near it in range, not its pixel's scores alone (points hidden behind an occluder,
  /// and with a 2x subsampled input the half of the points that gave no pixel).
  bool lidar_knn = false;
  double lidar_rate_hz = 0.0;   ///< LiDAR segmentation rate (0: every scan)
  /// kSim: the simulator's camera error models; kNetwork: the real image networks below
  /// (model YAMLs, config/models/*.yaml) on the rendered images.
  Backend camera_backend = Backend::kSim;
  std::string camera_segmenter, camera_detector, thermal_detector;
  /// Camera perception rate (0: every frame) ... By default 5 Hz: on two cores the image
  /// models and the image fusion of two RGB-D cameras at 10 Hz take more than a core
  /// (docs/pipeline.md), and the paper notes 1-5 Hz segmentation frees CPU for other tasks.
  double camera_rate_hz = 5.0;
  std::map<std::string, double> camera_rates_hz;  ///< ... and per camera by name
  /// kNetwork: the segmenter's input scale per camera by name (ImageInputConfig::image_scale;
  /// absent: the model config's).
  std::map<std::string, double> camera_image_scales;
  /// The oldest camera frame a scan or image may use: a 5 Hz camera's frames are 0.2 s apart.
  double max_frame_age_s = 0.25;
  std::size_t queue_capacity = 2;  ///< per stage input
  int stage_threads = 1;     ///< TBB threads inside each stage (fusion parallelises over points/rows)
  /// Niceness of the camera threads (perception, image fusion) relative to the LiDAR path:
  /// when the cores are short, images are late or dropped before scans are.
  int camera_nice = 5;
  fusion::CloudFusionConfig cloud;
  bool image_fusion = true;
  fusion::ImageFusionConfig image;
  mapping::SemanticMapConfig map;
  PipelineConfig();
  /// Throws std::invalid_argument naming the field ("'playback.speed' must be positive").
  void validate() const;
  /// The processing rate of a camera (0: every frame).
  double cameraRate(const std::string& name) const;
};

/// A YAML pipeline config (docs/pipeline.md): keys not given keep their defaults; an unknown
/// key or a bad value is a core::FileError naming the file and the field.
PipelineConfig loadPipelineConfig(const std::filesystem::path& path);
/// The config as YAML, every field (the effective config of a run).
std::string pipelineConfigYaml(const PipelineConfig& config);

}  // namespace semfuse::pipeline
