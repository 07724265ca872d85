#include "semfuse/pipeline/scan_fusion.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace semfuse::pipeline {

const io::LidarStream& ScanFusion::pickLidar(const io::Sequence& sequence, const std::string& name) {
  const auto& m = sequence.manifest();
  if (m.lidars.empty()) throw std::invalid_argument(sequence.dir().string() + ": the sequence has no LiDAR stream");
  return name.empty() ? m.lidars.front() : m.lidar(name);
}

ScanFusion::ScanFusion(const io::Sequence& sequence, const core::LabelSpace& space, const perception::SequencePerception& perception,
                       const std::string& lidar)
    : sequence_(sequence), space_(space), perception_(perception), lidar_(&pickLidar(sequence, lidar)) {
  for (const auto& c : sequence.manifest().cameras) cameras_.emplace_back(c.intrinsics);
}

std::optional<std::size_t> ScanFusion::nearestFrame(std::size_t camera, double t) const {
  const auto& stamps = sequence_.manifest().cameras.at(camera).stamps_s;
  if (stamps.empty()) return std::nullopt;
  const auto it = std::lower_bound(stamps.begin(), stamps.end(), t);
  std::size_t k = static_cast<std::size_t>(it - stamps.begin());
  if (k == stamps.size() || (k > 0 && t - stamps[k - 1] < stamps[k] - t)) --k;
  return k;
}

CameraFrame ScanFusion::loadFrame(std::size_t camera, std::size_t index) const {
  const auto& stream = sequence_.manifest().cameras.at(camera);
  CameraFrame f;
  f.camera = camera;
  f.index = index;
  f.stamp_s = stream.stamps_s.at(index);
  if (stream.kind == io::CameraKind::kRgbd) {
    sequence_.readCameraImage(stream, "depth", index).convertTo(f.depth_m, CV_32F, stream.depth_unit_m);
    if (stream.has_ground_truth) f.label = sequence_.readCameraImage(stream, "label", index);
  }
  perception::CameraPercept p = perception_.perceiveFrame(sequence_, {stream, index, f.depth_m, f.label});
  f.scores = std::move(p.scores);
  f.detections = std::move(p.detections);
  return f;
}

core::PointCloud ScanFusion::loadCloud(std::size_t scan) const { return perception_.perceiveScan(sequence_, *lidar_, scan); }

ScanInputs ScanFusion::load(std::size_t scan) const {
  ScanInputs in;
  in.scan = scan;
  in.cloud = loadCloud(scan);
  // The middle of the sweep: the first column's stamp plus half a revolution's offset.
  double last = 0.0;
  for (const float dt : in.cloud.time_offset_s) last = std::max(last, static_cast<double>(dt));
  const double middle = in.cloud.stamp_s + 0.5 * last;
  for (std::size_t c = 0; c < cameras_.size(); ++c) {
    if (const auto k = nearestFrame(c, middle)) in.frames.push_back(loadFrame(c, *k));
  }
  return in;
}

fusion::CloudFusionStats ScanFusion::fuse(core::PointCloud& cloud, const std::vector<const CameraFrame*>& frames,
                                          const fusion::CloudFusionConfig& config, std::vector<bool>* in_camera) const {
  const auto& m = sequence_.manifest();
  std::vector<fusion::CameraObservation> obs;
  for (const CameraFrame* f : frames) {
    obs.push_back({&cameras_[f->camera], m.cameras[f->camera].T_B_S, f->stamp_s, f->scores ? &*f->scores : nullptr, f->detections});
  }
  return fusion::fuseCloud(cloud, space_.size(), sequence_.trajectory(), lidar_->T_B_S, obs, config, in_camera);
}

FusedScan ScanFusion::fuse(const ScanInputs& in, const fusion::CloudFusionConfig& config) const {
  std::vector<const CameraFrame*> frames;
  for (const CameraFrame& f : in.frames) frames.push_back(&f);
  FusedScan out;
  out.cloud = in.cloud;
  out.stats = fuse(out.cloud, frames, config, &out.in_camera);
  return out;
}

FusedScanModes ScanFusion::fuseAllModes(const ScanInputs& in, fusion::CloudFusionConfig config) const {
  FusedScanModes m;
  config.mode = fusion::FusionMode::kFused;
  m.fused = fuse(in, config);
  config.mode = fusion::FusionMode::kCameraOnly;
  m.camera_only = fuse(in, config);
  config.mode = fusion::FusionMode::kLidarOnly;
  m.lidar_only = fuse(in, config);
  return m;
}

}  // namespace semfuse::pipeline
