#include "semfuse/pipeline/camera_stage.hpp"

namespace semfuse::pipeline {

namespace {
std::string stageName(const io::CameraStream& c) {
  return (c.kind == io::CameraKind::kRgbd ? "RGB-D perception " : "thermal detection ") + c.name;
}
}  // namespace

CameraStage::CameraStage(StageContext& ctx, std::size_t camera, BoundedQueue<ImageJob>* image_out)
    : Stage(ctx, stageName(ctx.manifest.cameras.at(camera)), ctx.config.camera_nice), camera_(camera), image_out_(image_out) {}

void CameraStage::start() {
  runner_.start([this](const Job& job) { process(job); });
}

void CameraStage::process(const Job& job) {
  std::shared_ptr<const CameraFrame> frame;
  try {
    frame = std::make_shared<const CameraFrame>(ctx_.fusion.loadFrame(camera_, job.event.index));
  } catch (...) {
    ctx_.buffers[camera_].add(nullptr);  // counted as perceived: a scan waiting for it goes on
    throw;
  }
  ctx_.buffers[camera_].add(frame);
  if (image_out_) image_out_->push(ImageJob{job, frame});
}

}  // namespace semfuse::pipeline
