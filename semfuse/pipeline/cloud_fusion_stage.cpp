#include "semfuse/pipeline/cloud_fusion_stage.hpp"

namespace semfuse::pipeline {

CloudFusionStage::CloudFusionStage(StageContext& ctx, BoundedQueue<FusedJob>& out) : Stage(ctx, "cloud fusion"), out_(out) {
  for (const auto& cam : ctx.manifest.cameras) sync_of_.push_back(&sync_[cam.name]);
}

void CloudFusionStage::start() {
  runner_.start([this](ScanJob& in) { process(in); });
}

void CloudFusionStage::process(ScanJob& in) {
  FusedJob out{in.job, {}};
  ScanResult& r = out.result;
  r.scan = in.job.event.index;
  const std::size_t num_cameras = ctx_.manifest.cameras.size();
  r.frames.assign(num_cameras, kNoFrame);
  std::vector<std::shared_ptr<const CameraFrame>> held;
  std::vector<const CameraFrame*> frames;
  for (std::size_t c = 0; c < num_cameras; ++c) {
    // Consumer 0 of every frame buffer is cloud fusion.
    if (auto f = ctx_.buffers[c].latest(0, in.job.event.stamp_s, ctx_.config.max_frame_age_s, ctx_.framesToWaitFor(in.job, c),
                                        *sync_of_[c])) {
      r.frames[c] = f->index;
      frames.push_back(f.get());
      held.push_back(std::move(f));
    }
  }
  if (in.cloud.hasLogProbs()) r.lidar_labels = in.cloud.argmaxLabels();
  r.stats = ctx_.fusion.fuse(in.cloud, frames, ctx_.config.cloud, &r.in_camera);
  r.cloud = std::move(in.cloud);
  out_.push(std::move(out));
}

}  // namespace semfuse::pipeline
