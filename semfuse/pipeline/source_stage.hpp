#pragma once
/// The playback: sensor events released to the perception stages at their stamps (kRealTime,
/// scaled by the speed) or as the queues take them (kFast), at the configured processing
/// rates. Runs on the caller's thread.

#include <vector>

#include "semfuse/pipeline/stage_context.hpp"

namespace semfuse::pipeline {

class SourceStage {
 public:
  /// `lidar`: the LiDAR stream the run uses; `cameras`: one perception stage per camera.
  SourceStage(StageContext& ctx, std::size_t lidar, Stage<Job>& lidar_stage, std::vector<Stage<Job>*> cameras);
  /// Releases the source's events until it ends or the run is aborted. A failing source
  /// stops the run (RunControl).
  void play(SensorSource& source);
  StageMetrics& metrics() { return metrics_; }
  std::size_t outOfOrder() const { return out_of_order_; }
  std::size_t unknownStream() const { return unknown_stream_; }
  /// Sensor time from the first event released to the last.
  double dataSeconds() const { return data0_ ? data_end_ - *data0_ : 0.0; }

 private:
  /// Whether the event is to be released: its stream is run, its stamp in order, and the
  /// stream's processing rate wants it.
  bool admit(const SensorEvent& ev);
  StageContext& ctx_;
  std::size_t lidar_;
  Stage<Job>& lidar_stage_;
  std::vector<Stage<Job>*> cameras_;
  StageMetrics metrics_{"source (playback)"};
  std::vector<std::size_t> camera_released_;
  std::vector<double> last_taken_;  ///< per camera, then the LiDAR: the last stamp released
  double last_stamp_ = -std::numeric_limits<double>::infinity();
  std::optional<double> data0_;
  double data_end_ = 0;
  std::size_t out_of_order_ = 0, unknown_stream_ = 0, events_read_ = 0;
};

}  // namespace semfuse::pipeline
