#pragma once
/// The online system (paper Sec. 3, Table 2): sensor streams at their own rates go through
/// pipelined stages on worker threads, connected by bounded queues.
///
///   source ──► camera perception (one thread per camera) ──► frame buffers ─┐
///          │                                   └──► image fusion (one per RGB-D camera) ──► sink
///          └─► LiDAR perception ──► cloud fusion (latest frames within the age) ──► mapping ──► sink
///
/// Each scan is fused with every camera's latest perceived frame that is not newer than the
/// end of the sweep and not older than the maximum age (frame_sync.hpp); each fused image
/// uses the thermal camera's latest frame likewise. A camera that has no frame in time is
/// left out and counted (LiDAR-only fusion goes on for that scan).
///
/// Real-time playback releases every sensor event at its stamp (scaled by the speed); a
/// stage that falls behind loses its oldest queued input (drop-oldest, counted). As fast as
/// possible releases events as soon as the queues have room: nothing is dropped, each scan
/// waits for the camera frames released before it, and the outputs are reproducible.

#include <chrono>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "semfuse/fusion/cloud_fusion.hpp"
#include "semfuse/fusion/image_fusion.hpp"
#include "semfuse/mapping/semantic_map.hpp"
#include "semfuse/pipeline/frame_sync.hpp"
#include "semfuse/pipeline/scan_fusion.hpp"

namespace semfuse::pipeline {

/// One sensor message: a complete LiDAR scan or a camera frame, released at stamp_s.
struct SensorEvent {
  enum class Kind { kLidar, kCamera };
  Kind kind = Kind::kLidar;
  std::size_t stream = 0;  ///< index into the manifest's lidars or cameras
  std::size_t index = 0;   ///< frame index in its stream
  double stamp_s = 0.0;    ///< when the data is complete (a scan: the end of its sweep)
};

/// A stream of sensor events in non-decreasing stamp order. A live driver implements it
/// (blocking in next() until a message arrives); SequenceSource replays a recording.
class SensorSource {
 public:
  virtual ~SensorSource() = default;
  /// The next event, or std::nullopt at the end of the stream.
  virtual std::optional<SensorEvent> next() = 0;
};

/// The events of a recorded sequence: the given LiDAR's scans and every camera's frames
/// with a stamp in [begin_s, end_s), merged by stamp.
class SequenceSource : public SensorSource {
 public:
  SequenceSource(const io::SequenceManifest& manifest, std::size_t lidar, double begin_s, double end_s);
  std::optional<SensorEvent> next() override;
  std::size_t size() const { return events_.size(); }

 private:
  std::vector<SensorEvent> events_;
  std::size_t next_ = 0;
};

enum class Playback {
  kRealTime,  ///< events released at their stamps (scaled by speed); late inputs dropped
  kFast,      ///< as fast as possible; nothing dropped, reproducible
};

struct PipelineConfig {
  Playback playback = Playback::kRealTime;
  double speed = 1.0;        ///< real-time playback speed factor
  double start_s = 0.0;      ///< from this far into the sequence
  double duration_s = 0.0;   ///< this long (0: to the end)
  std::string lidar;         ///< LiDAR stream name (empty: the first)
  std::string lidar_backend = "sim";  ///< "sim" (the simulator's LiDAR model) or "network"
  std::string lidar_model;   ///< the network's checkpoint or TorchScript file
  std::string lidar_norm;    ///< adapted input statistics (semfuse lidar-stats YAML), optional
  std::string lidar_adapt = "z,intensity";  ///< channels whose statistics lidar_norm replaces
  int torch_threads = 1;     ///< LibTorch intra-op threads (the other stages need the rest)
  double lidar_rate_hz = 0.0;   ///< LiDAR segmentation rate (0: every scan)
  /// "sim": the simulator's camera error models; "networks": the real image networks below
  /// (model YAMLs, config/models/*.yaml) on the rendered images.
  std::string camera_backend = "sim";
  std::string camera_segmenter, camera_detector, thermal_detector;
  /// Camera perception rate (0: every frame) ... By default 5 Hz: on two cores the image
  /// models and the image fusion of two RGB-D cameras at 10 Hz take more than a core
  /// (docs/pipeline.md), and the paper notes 1-5 Hz segmentation frees CPU for other tasks.
  double camera_rate_hz = 5.0;
  std::map<std::string, double> camera_rates_hz;  ///< ... and per camera by name
  /// networks: the segmenter's input scale per camera by name (ImageInputConfig::image_scale;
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
  /// Throws std::invalid_argument naming the field.
  void validate() const;
  /// The processing rate of a camera (0: every frame).
  double cameraRate(const std::string& name) const;
};

/// A YAML pipeline config (docs/pipeline.md): keys not given keep their defaults; an unknown
/// key or a bad value is a core::FileError naming the file and the field.
PipelineConfig loadPipelineConfig(const std::filesystem::path& path);
/// The config as YAML, every field (the effective config of a run).
std::string pipelineConfigYaml(const PipelineConfig& config);

/// A fused scan as the sink sees it.
struct ScanResult {
  std::size_t scan = 0;
  core::PointCloud cloud;  ///< points de-skewed into W, fused log-probabilities, ground-truth labels
  std::vector<bool> in_camera;
  std::vector<core::ClassId> lidar_labels;  ///< argmax of the LiDAR distribution before fusion
  std::vector<std::size_t> frames;  ///< per camera: the frame fused, or SIZE_MAX for none
  fusion::CloudFusionStats stats;
  double latency_s = 0.0;  ///< from the scan's release to the end of mapping
};

/// A fused semantic image as the sink sees it.
struct ImageResult {
  std::shared_ptr<const CameraFrame> frame;  ///< the camera frame and its perception
  cv::Mat labels;                            ///< 8UC1: argmax of the fused distribution
  std::optional<core::ProbImage> fused;      ///< the probabilities (Eq. 6-7), when the sink asks
  std::optional<std::size_t> thermal_frame;
  fusion::ImageFusionStats stats;
  double latency_s = 0.0;  ///< from the frame's release to the end of image fusion
};

/// Callbacks on the sink thread (outputs and evaluation; timed as the "output" stage, not
/// part of the system's load). Either may be empty.
struct PipelineSinks {
  std::function<void(const ScanResult&)> scan;
  std::function<void(const ImageResult&)> image;
  /// Whether the image of (camera, frame) should carry its probabilities (24 MiB at 848x480
  /// with 15 classes: copied only where wanted). Empty: never.
  std::function<bool(std::size_t camera, std::size_t frame)> image_probabilities;
};

/// The figures of one stage.
struct StageReport {
  std::string name;
  std::size_t received = 0;   ///< inputs offered to the stage
  std::size_t processed = 0;
  std::size_t dropped = 0;    ///< lost to drop-oldest
  std::size_t rate_skipped = 0;  ///< left out by the configured processing rate
  std::size_t failed = 0;     ///< inputs that could not be read (logged), skipped
  std::size_t max_queue = 0;
  double median_ms = 0, p95_ms = 0, max_ms = 0;  ///< processing time per input
  double cpu_s = 0;          ///< CPU time of the stage's thread
  double cpu_load = 0;       ///< cpu_s / wall time (1 = one core)
  double output_hz = 0;      ///< outputs per second, from the first output to the last
};

struct MemorySample {
  double wall_s = 0;
  double rss_mb = 0;
  std::size_t map_voxels = 0;
};

struct PipelineReport {
  double wall_s = 0;         ///< run time
  double data_s = 0;         ///< sensor time covered
  double cpu_s = 0;          ///< process CPU time (all threads, LibTorch's and TBB's included)
  double cpu_load = 0;       ///< cpu_s / wall_s
  double peak_rss_mb = 0;
  std::size_t scans_out = 0, images_out = 0;
  std::size_t events_out_of_order = 0;  ///< older than the event before them: skipped (logged)
  std::size_t events_unknown_stream = 0;  ///< of a stream the runtime does not run: skipped
  double cloud_hz = 0;       ///< fused, mapped scans per second (first to last output)
  double image_hz = 0;       ///< fused images per second per RGB-D camera (likewise)
  double scan_latency_median_ms = 0, scan_latency_p95_ms = 0;
  double image_latency_median_ms = 0, image_latency_p95_ms = 0;
  std::vector<StageReport> stages;
  std::map<std::string, FrameSyncStats> scan_sync;   ///< per camera: frames found for scans
  std::map<std::string, FrameSyncStats> image_sync;  ///< thermal frames found for images
  std::vector<MemorySample> memory;  ///< one sample per mapped scan
  /// The paper's Table 2, one row per stage and a total (Markdown).
  std::string table() const;
  std::string stagesCsv() const;
  std::string memoryCsv() const;
  std::string json() const;
};

class Runtime {
 public:
  /// `network`: the LiDAR network for the "network" backend (not owned), else nullptr.
  /// Throws std::invalid_argument for a config that does not fit the sequence (no such
  /// LiDAR, "network" without a network).
  Runtime(const io::Sequence& sequence, const core::LabelSpace& space, PipelineConfig config,
          const perception::LidarSegmenter* network = nullptr);
  ~Runtime();
  /// Runs the source to its end through every stage; returns when all outputs are out.
  /// `progress` (may be empty) is called from the mapping thread after each scan with the
  /// scans done and the source's data time reached.
  PipelineReport run(SensorSource& source, const PipelineSinks& sinks,
                     const std::function<void(std::size_t scans, double data_s)>& progress = {});
  /// The source that replays the configured window of the sequence.
  SequenceSource sequenceSource() const;
  /// The semantic map after run().
  const mapping::SemanticMap& map() const;
  const ScanFusion& scanFusion() const;

 private:
  struct State;
  std::unique_ptr<State> state_;
};

/// Resident and peak memory of this process, MiB.
double residentMemoryMb();
double peakResidentMemoryMb();

}  // namespace semfuse::pipeline
