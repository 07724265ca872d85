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

#include <functional>
#include <memory>
#include <optional>

#include "semfuse/mapping/semantic_map.hpp"
#include "semfuse/pipeline/outputs.hpp"
#include "semfuse/pipeline/pipeline_config.hpp"
#include "semfuse/pipeline/pipeline_report.hpp"
#include "semfuse/pipeline/scan_fusion.hpp"
#include "semfuse/pipeline/sensor_source.hpp"

namespace semfuse::pipeline {

class Runtime {
 public:
  /// Loads every model the config names: the LiDAR network (lidar.model, set to this
  /// sequence's LiDAR, with lidar.norm's statistics) and the image networks. `simulated`
  /// (not owned) is the perception the config's "sim" backends stand for: the simulator's
  /// error models (sim::SimulatedPerception); it may be null when both backends are
  /// "network". `network`, if given, is used instead of loading lidar.model (not owned; its
  /// input already set). Throws std::invalid_argument for a config that does not fit the
  /// sequence (no such LiDAR or camera) or a "sim" backend without `simulated`,
  /// core::FileError for a model that cannot be read.
  Runtime(const io::Sequence& sequence, const core::LabelSpace& space, PipelineConfig config,
          const perception::SequencePerception* simulated, const perception::LidarSegmenter* network = nullptr);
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
  const PipelineConfig& config() const;
  /// The LiDAR network (kNetwork backend), else nullptr.
  const perception::LidarSegmenter* lidarNetwork() const;

 private:
  struct State;
  std::unique_ptr<State> state_;
};

}  // namespace semfuse::pipeline
