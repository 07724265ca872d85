// `semfuse fuse`: one scan of a sequence through point-cloud fusion (Eq. 1-5) in all three
// modes, and the fused semantic image (Eq. 6-7) of every RGB-D camera over the frames
// leading to it; writes the outputs and prints point-wise IoU against the ground truth.
#include <iomanip>
#include <iostream>
#include <sstream>
#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "info_command.hpp"
#include "semfuse/eval/confusion_matrix.hpp"
#include "semfuse/eval/pictures.hpp"
#include "semfuse/eval/report.hpp"
#include "semfuse/io/file_util.hpp"
#include "semfuse/io/ply.hpp"
#include "semfuse/pipeline/scan_fusion.hpp"

namespace semfuse::apps {
namespace {

struct FuseOptions {
  std::string sequence, out, clustering = "euclidean";
  std::size_t scan = 0, history = 10;
  LidarModelOptions lidar;
};

void run(const FuseOptions& o, const core::LabelSpace& space) {
  const io::Sequence seq = io::Sequence::open(o.sequence);
  pipeline::ScanFusion sf(seq, space);
  std::optional<perception::LidarSegmenter> net;
  attachLidarModel(sf, net, o.lidar);
  if (o.scan >= sf.numScans()) {
    throw std::out_of_range("--scan " + std::to_string(o.scan) + ": the sequence has " + std::to_string(sf.numScans()) + " scans");
  }
  const std::filesystem::path out(o.out);
  std::filesystem::create_directories(out);
  const pipeline::ScanInputs in = sf.load(o.scan);
  const std::size_t C = space.size();
  nlohmann::json metrics = {{"sequence", o.sequence}, {"scan", o.scan}, {"points", in.cloud.size()},
                            {"iou_kind", "point-wise IoU against the simulator's ground-truth point labels"}};
  std::cout << "scan " << o.scan << ": " << in.cloud.size() << " points, " << in.frames.size() << " camera frames\n\n"
            << "| mode | point-wise mIoU, all points | point-wise mIoU, camera FoV |\n|---|---|---|\n";
  const std::pair<const char*, fusion::FusionMode> modes[] = {
      {"lidar-only", fusion::FusionMode::kLidarOnly}, {"camera-only", fusion::FusionMode::kCameraOnly}, {"fused", fusion::FusionMode::kFused}};
  std::vector<pipeline::FusedScan> results;
  for (const auto& mode : modes) {
    fusion::CloudFusionConfig cfg;
    cfg.mode = mode.second;
    cfg.clustering = fusion::parseBoxClustering(o.clustering);
    results.push_back(sf.fuse(in, cfg));
  }
  pipeline::FusedScan& fused = results.back();
  // The camera FoV is geometric: the fused run's mask serves all three modes. Camera-only
  // has no evidence outside it (uniform), so "all points" is not its measure.
  eval::ConfusionMatrix fused_all(C);
  for (std::size_t m = 0; m < results.size(); ++m) {
    eval::ConfusionMatrix all(C), fov(C);
    const auto pred = results[m].cloud.argmaxLabels();
    for (std::size_t i = 0; i < in.cloud.size(); ++i) {
      all.add(in.cloud.labels[i], pred[i]);
      if (fused.in_camera[i]) fov.add(in.cloud.labels[i], pred[i]);
    }
    const bool camera_only = modes[m].second == fusion::FusionMode::kCameraOnly;
    std::ostringstream all_text;
    all_text << std::fixed << std::setprecision(1) << 100 * all.meanIou() << " %";
    std::cout << "| " << modes[m].first << " | " << (camera_only ? "n/a" : all_text.str()) << " | " << std::fixed
              << std::setprecision(1) << 100 * fov.meanIou() << " % |\n";
    metrics["modes"][modes[m].first] = {{"miou_camera_fov", fov.meanIou()}};
    if (!camera_only) metrics["modes"][modes[m].first]["miou_all_points"] = all.meanIou();
    fused_all = all;
  }
  const auto& fs = fused.stats;
  metrics["fusion_stats"] = {{"in_any_camera", fs.in_any_camera}, {"detection_updates", fs.detection_updates},
                             {"detection_resets", fs.detection_resets}, {"outside_trajectory", fs.outside_trajectory},
                             {"cameras_outside_trajectory", fs.cameras_outside_trajectory}, {"non_finite", fs.non_finite},
                             {"unknown_class_detections", fs.unknown_class_detections}};
  std::cout << "\n" << eval::iouTableMarkdown({{"fused, all points", "point-wise", fused_all}}, space);
  std::vector<std::filesystem::path> written;
  char stem[32];
  std::snprintf(stem, sizeof stem, "scan_%06zu_fused.ply", o.scan);
  written.push_back(out / stem);
  io::writePly(written.back(), fused.cloud, &space, {true, true});
  // The fused image of every RGB-D camera: smoothing over the `history` frames before the
  // one nearest the scan, thermal detections through the RGB-D depth.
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
    std::snprintf(stem, sizeof stem, "_%06zu_fused", target.index);
    for (const auto& p : eval::writeSemanticImage(out / (stream.name + stem), *result, space, seq.readCameraImage(stream, "rgb", target.index))) {
      written.push_back(p);
    }
    metrics["images"][stream.name] = {{"frame", target.index}, {"smoothed_share", static_cast<double>(st.smoothed) / st.pixels},
                                      {"rgb_detection_pixels", st.rgb_detection_pixels},
                                      {"thermal_detection_pixels", st.thermal_detection_pixels}};
  }
  written.push_back(out / "fusion.json");
  io::atomicWriteText(written.back(), metrics.dump(2) + "\n");
  std::cout << "\n";
  for (const auto& p : written) std::cout << p.string() << "\n";
}

}  // namespace

void addFuseCommand(CLI::App& app, const GlobalOptions& global) {
  auto* cmd = app.add_subcommand("fuse", "Fuse one scan of a sequence with its camera frames (paper Sec. 3.3) and write the semantic cloud and images");
  auto o = std::make_shared<FuseOptions>();
  cmd->add_option("--sequence", o->sequence, "sequence folder")->required();
  cmd->add_option("--scan", o->scan, "LiDAR scan index")->capture_default_str();
  cmd->add_option("--out", o->out, "output folder")->required();
  cmd->add_option("--clustering", o->clustering, "box clustering before detection fusion: euclidean (Eq. 5), depth-band, none")
      ->capture_default_str();
  cmd->add_option("--history", o->history, "camera frames smoothed into the fused image before the target frame")->capture_default_str();
  addLidarModelOptions(cmd, o->lidar);
  cmd->callback([o, &global] { run(*o, loadLabelSpace(global)); });
}

}  // namespace semfuse::apps
