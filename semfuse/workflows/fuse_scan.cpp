#include "semfuse/workflows/fuse_scan.hpp"

#include <nlohmann/json.hpp>

#include "semfuse/eval/pictures.hpp"
#include "semfuse/fusion/image_fusion.hpp"
#include "semfuse/io/file_util.hpp"
#include "semfuse/io/ply.hpp"
#include "semfuse/pipeline/scan_fusion.hpp"
#include "semfuse/workflows/lidar_network.hpp"

namespace semfuse::workflows {

namespace fs = std::filesystem;

namespace {

/// The fused image of every RGB-D camera: smoothing over the `history` frames before the
/// one nearest the scan, thermal detections through the RGB-D depth.
void fuseImages(const pipeline::ScanFusion& sf, const pipeline::ScanInputs& in, const FuseScanOptions& o, const core::LabelSpace& space,
                nlohmann::json& metrics, std::vector<fs::path>& written) {
  const io::Sequence& seq = sf.sequence();
  const auto& cams = seq.manifest().cameras;
  std::optional<std::size_t> thermal;
  for (std::size_t c = 0; c < cams.size(); ++c) {
    if (cams[c].kind == io::CameraKind::kThermal) thermal = c;
  }
  for (const pipeline::CameraFrame& target : in.frames) {
    const auto& stream = cams[target.camera];
    if (stream.kind != io::CameraKind::kRgbd) continue;
    fusion::ImageFusion image(fusion::ImageFusionConfig{}, space, geometry::PinholeCamera(stream.intrinsics));
    const geometry::PinholeCamera thermal_camera(thermal ? cams[*thermal].intrinsics : stream.intrinsics);
    fusion::ImageFusionStats st;
    const core::ProbImage* result = nullptr;
    for (std::size_t k = target.index - std::min(target.index, o.history); k <= target.index; ++k) {
      const pipeline::CameraFrame f = sf.loadFrame(target.camera, k);
      std::optional<fusion::ThermalView> tv;
      if (thermal) {
        if (const auto tk = sf.nearestFrame(*thermal, f.stamp_s)) {
          tv = fusion::ThermalView{&thermal_camera, stream.T_B_S.inverse() * cams[*thermal].T_B_S, sf.loadFrame(*thermal, *tk).detections};
        }
      }
      result = &image.fuse(*f.scores, f.depth_m, seq.trajectory().poseAt(f.stamp_s) * stream.T_B_S, f.detections, tv, &st);
    }
    char stem[32];
    std::snprintf(stem, sizeof stem, "_%06zu_fused", target.index);
    for (const auto& p : eval::writeSemanticImage(o.out / fs::path(stream.name + stem), *result, space, seq.readCameraImage(stream, "rgb", target.index))) {
      written.push_back(p);
    }
    metrics["images"][stream.name] = {{"frame", target.index}, {"smoothed_share", static_cast<double>(st.smoothed) / st.pixels},
                                      {"rgb_detection_pixels", st.rgb_detection_pixels},
                                      {"thermal_detection_pixels", st.thermal_detection_pixels}};
  }
}

}  // namespace

FuseScanResult fuseScan(const FuseScanOptions& o, const core::LabelSpace& space, const Feedback& feedback) {
  const io::Sequence seq = io::Sequence::open(o.sequence);
  const OfflinePerception perception(seq, space, o.lidar, feedback);
  const pipeline::ScanFusion sf(seq, space, perception.get());
  if (o.scan >= sf.numScans()) {
    throw std::out_of_range("--scan " + std::to_string(o.scan) + ": the sequence has " + std::to_string(sf.numScans()) + " scans");
  }
  const fs::path out(o.out);
  fs::create_directories(out);
  const pipeline::ScanInputs in = sf.load(o.scan);
  FuseScanResult r(space.size());
  r.points = in.cloud.size(), r.camera_frames = in.frames.size();
  nlohmann::json metrics = {{"sequence", o.sequence}, {"scan", o.scan}, {"points", in.cloud.size()},
                            {"iou_kind", "point-wise IoU against the simulator's ground-truth point labels"}};
  fusion::CloudFusionConfig cfg;
  cfg.clustering = o.clustering;
  const pipeline::FusedScanModes f = sf.fuseAllModes(in, cfg);
  const std::vector<bool>& fov = f.fused.in_camera;
  for (const auto& [name, scan, scores] : {std::tuple{"fused", &f.fused, &r.fused}, std::tuple{"lidar-only", &f.lidar_only, &r.lidar},
                                           std::tuple{"camera-only", &f.camera_only, &r.camera}}) {
    scores->add(in.cloud.labels, nullptr, scan->cloud.argmaxLabels(), fov);
    metrics["modes"][name] = {{"miou_camera_fov", scores->point_fov.meanIou()}};
    if (scores != &r.camera) metrics["modes"][name]["miou_all_points"] = scores->point_all.meanIou();
  }
  const pipeline::FusedScan* fused = &f.fused;
  const auto& fs = r.stats = fused->stats;
  metrics["fusion_stats"] = {{"in_any_camera", fs.in_any_camera}, {"detection_updates", fs.detection_updates},
                             {"detection_resets", fs.detection_resets}, {"outside_trajectory", fs.outside_trajectory},
                             {"cameras_outside_trajectory", fs.cameras_outside_trajectory}, {"non_finite", fs.non_finite},
                             {"unknown_class_detections", fs.unknown_class_detections}};
  char stem[32];
  std::snprintf(stem, sizeof stem, "scan_%06zu_fused.ply", o.scan);
  r.written.push_back(out / stem);
  io::writePly(r.written.back(), fused->cloud, &space, {true, true});
  fuseImages(sf, in, o, space, metrics, r.written);
  r.written.push_back(out / "fusion.json");
  io::atomicWriteText(r.written.back(), metrics.dump(2) + "\n");
  return r;
}

}  // namespace semfuse::workflows
