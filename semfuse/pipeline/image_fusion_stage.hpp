#pragma once
/// Image fusion (paper Sec. 3.3, Eq. 6-7), one stage per RGB-D camera: the frame's
/// segmentation fused over time with the warped previous result, and the thermal camera's
/// latest detections within the maximum age.

#include <memory>
#include <vector>

#include "semfuse/fusion/image_fusion.hpp"
#include "semfuse/geometry/pinhole_camera.hpp"
#include "semfuse/pipeline/stage_context.hpp"

namespace semfuse::pipeline {

class ImageFusionStage : public Stage<ImageJob> {
 public:
  /// `thermal_consumer`: this stage's consumer index in the thermal camera's frame buffer;
  /// `probabilities`: whether a result carries its probabilities (may be empty: never).
  ImageFusionStage(StageContext& ctx, const core::LabelSpace& space, std::size_t camera, std::size_t thermal_consumer,
                   BoundedQueue<SinkItem>& out, std::function<bool(std::size_t, std::size_t)> probabilities);
  void start();
  /// Read after join(): the thermal frames found, and each image's latency, seconds.
  const FrameSyncStats& thermalSync() const { return thermal_sync_; }
  const std::vector<double>& latencies() const { return latency_s_; }

 private:
  void process(const ImageJob& in);
  std::size_t camera_, thermal_consumer_;
  BoundedQueue<SinkItem>& out_;
  std::function<bool(std::size_t, std::size_t)> probabilities_;
  fusion::ImageFusion fusion_;
  std::optional<geometry::PinholeCamera> thermal_camera_;
  double last_stamp_s_ = -std::numeric_limits<double>::infinity();
  FrameSyncStats thermal_sync_;
  std::vector<double> latency_s_;
};

}  // namespace semfuse::pipeline
