#include "semfuse/pipeline/image_fusion_stage.hpp"

#include "semfuse/core/error.hpp"

namespace semfuse::pipeline {

namespace {
/// A fused image whose previous frame is older than this starts afresh (Eq. 6 needs a
/// recent correspondence; after a long gap moving objects have moved on).
constexpr double kImageFusionGapS = 0.5;
}  // namespace

ImageFusionStage::ImageFusionStage(StageContext& ctx, const core::LabelSpace& space, std::size_t camera, std::size_t thermal_consumer,
                                   BoundedQueue<SinkItem>& out, std::function<bool(std::size_t, std::size_t)> probabilities)
    : Stage(ctx, "image fusion " + ctx.manifest.cameras.at(camera).name, ctx.config.camera_nice),
      camera_(camera),
      thermal_consumer_(thermal_consumer),
      out_(out),
      probabilities_(std::move(probabilities)),
      fusion_(ctx.config.image, space, geometry::PinholeCamera(ctx.manifest.cameras[camera].intrinsics)) {
  if (ctx.thermal) thermal_camera_.emplace(ctx.manifest.cameras[*ctx.thermal].intrinsics);
}

void ImageFusionStage::start() {
  runner_.start([this](const ImageJob& in) { process(in); });
}

void ImageFusionStage::process(const ImageJob& in) {
  const CameraFrame& f = *in.frame;
  const io::CameraStream& stream = ctx_.manifest.cameras[camera_];
  const auto T_W_B = ctx_.sequence.trajectory().tryPoseAt(f.stamp_s);
  if (!T_W_B) throw core::FileError(ctx_.sequence.dir(), stream.name + " frame " + std::to_string(f.index) + ": stamp outside the trajectory");
  if (f.stamp_s - last_stamp_s_ > kImageFusionGapS) fusion_.reset();
  last_stamp_s_ = f.stamp_s;
  ImageResult r;
  r.frame = in.frame;
  std::optional<fusion::ThermalView> tv;
  std::shared_ptr<const CameraFrame> thermal_frame;
  if (ctx_.thermal) {
    thermal_frame = ctx_.buffers[*ctx_.thermal].latest(thermal_consumer_, f.stamp_s, ctx_.config.max_frame_age_s,
                                                      ctx_.framesToWaitFor(in.job, *ctx_.thermal), thermal_sync_);
  }
  if (thermal_frame) {
    tv = fusion::ThermalView{&*thermal_camera_, stream.T_B_S.inverse() * ctx_.manifest.cameras[*ctx_.thermal].T_B_S,
                             thermal_frame->detections};
    r.thermal_frame = thermal_frame->index;
  }
  const core::ProbImage& fused = fusion_.fuse(*f.scores, f.depth_m, *T_W_B * stream.T_B_S, f.detections, tv, &r.stats);
  const std::vector<core::ClassId> labels = fused.argmaxLabels();
  cv::Mat(fused.height(), fused.width(), CV_8UC1, const_cast<core::ClassId*>(labels.data())).copyTo(r.labels);
  if (probabilities_ && probabilities_(camera_, f.index)) r.fused = fused;
  r.latency_s = seconds(Clock::now() - in.job.released);
  latency_s_.push_back(r.latency_s);
  out_.push(std::move(r));
}

}  // namespace semfuse::pipeline
