#pragma once
/// What the stages of one run share: the sequence, the config and the perception behind
/// them, the run's control, the camera frame buffers, and the items that travel between
/// stages.

#include <limits>
#include <memory>
#include <optional>
#include <variant>
#include <vector>

#include "semfuse/pipeline/frame_buffer.hpp"
#include "semfuse/pipeline/outputs.hpp"
#include "semfuse/pipeline/pipeline_config.hpp"
#include "semfuse/pipeline/sensor_source.hpp"
#include "semfuse/pipeline/stage_runner.hpp"

namespace semfuse::pipeline {

constexpr std::size_t kNoFrame = std::numeric_limits<std::size_t>::max();

/// An event on its way: released at `released`, with how many events of every camera had
/// been released before it (a scan in kFast playback waits for those to be perceived).
struct Job {
  SensorEvent event;
  std::vector<std::size_t> camera_released;
  Clock::time_point released;
};

struct ScanJob {
  Job job;
  core::PointCloud cloud;
};

struct FusedJob {
  Job job;
  ScanResult result;
};

struct ImageJob {
  Job job;
  std::shared_ptr<const CameraFrame> frame;
};

using SinkItem = std::variant<ScanResult, ImageResult>;

struct StageContext {
  StageContext(const PipelineConfig& config, const ScanFusion& fusion);
  const PipelineConfig& config;
  const ScanFusion& fusion;  ///< loading, perception and cloud fusion of the sequence
  const io::Sequence& sequence;
  const io::SequenceManifest& manifest;
  bool fast;           ///< kFast playback: queues block, scans wait for released frames
  QueuePolicy policy;  ///< of every stage's input queue
  std::optional<std::size_t> thermal;  ///< the thermal camera, the first if several
  std::vector<FrameBuffer> buffers;    ///< per camera
  RunControl control;
  Clock::time_point wall0;  ///< the start of the playback (set before the first release)
  /// Wait for the frames released before `job` (kFast), or not at all (kRealTime).
  std::optional<std::size_t> framesToWaitFor(const Job& job, std::size_t camera) const {
    return fast ? std::optional<std::size_t>(job.camera_released[camera]) : std::nullopt;
  }
};

/// The common part of the stage classes: the runner with its input queue, named for the
/// report.
template <typename In>
class Stage {
 public:
  BoundedQueue<In>& input() { return runner_.queue(); }
  StageMetrics& metrics() { return runner_.metrics(); }
  void close() { runner_.close(); }
  void join() { runner_.join(); }

 protected:
  Stage(StageContext& ctx, const std::string& name, int nice = 0)
      : Stage(ctx, name, ctx.config.queue_capacity, ctx.policy, nice) {}
  Stage(StageContext& ctx, const std::string& name, std::size_t capacity, QueuePolicy policy, int nice = 0)
      : ctx_(ctx), runner_(name, ctx.control, capacity, policy, ctx.config.stage_threads, nice) {}
  StageContext& ctx_;
  StageRunner<In> runner_;
};

}  // namespace semfuse::pipeline
