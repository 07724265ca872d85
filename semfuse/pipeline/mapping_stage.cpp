#include "semfuse/pipeline/mapping_stage.hpp"

#include "semfuse/geometry/pose_cache.hpp"

namespace semfuse::pipeline {

MappingStage::MappingStage(StageContext& ctx, mapping::SemanticMap& map, BoundedQueue<SinkItem>& out,
                           std::function<void(std::size_t, double)> progress)
    : Stage(ctx, "mapping"), map_(map), out_(out), progress_(std::move(progress)) {}

void MappingStage::start() {
  runner_.start([this](FusedJob& in) { process(in); });
}

void MappingStage::process(FusedJob& in) {
  ScanResult& r = in.result;
  const geometry::Trajectory& T_W_B = ctx_.sequence.trajectory();
  const geometry::SE3& T_B_L = ctx_.fusion.lidar().T_B_S;
  geometry::deskewToWorld(r.cloud, T_W_B, T_B_L);
  std::optional<Eigen::Vector3d> centre;
  if (const auto T = T_W_B.tryPoseAt(r.cloud.stamp_s)) centre = (*T * T_B_L).translation();
  if (ctx_.config.cloud.mode == fusion::FusionMode::kCameraOnly) {
    core::PointCloud seen = r.cloud;  // the sink gets every point; the map only those with evidence
    fusion::dropPointsOutsideCameras(seen, r.in_camera);
    map_.integrate(seen, geometry::SE3(), centre);
  } else {
    map_.integrate(r.cloud, geometry::SE3(), centre);
  }
  r.latency_s = seconds(Clock::now() - in.job.released);
  latency_s_.push_back(r.latency_s);
  memory_.push_back({seconds(Clock::now() - ctx_.wall0), residentMemoryMb(), map_.size()});
  if (progress_) progress_(latency_s_.size(), in.job.event.stamp_s);
  out_.push(std::move(r));
}

}  // namespace semfuse::pipeline
