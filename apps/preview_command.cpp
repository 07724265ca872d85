// `semfuse preview`: pictures of one frame of a sequence (what docs/ shows).
#include <iostream>
#include <opencv2/imgproc.hpp>

#include "commands.hpp"
#include "info_command.hpp"
#include "semfuse/eval/pictures.hpp"
#include "progress.hpp"
#include "semfuse/io/image_io.hpp"
#include "semfuse/io/kitti_export.hpp"
#include "semfuse/perception/thermal_agc.hpp"

namespace semfuse::apps {

std::vector<std::filesystem::path> writePreview(const io::Sequence& seq, std::size_t frame, const std::filesystem::path& dir,
                                                const core::LabelSpace& space) {
  std::vector<std::filesystem::path> written;
  auto save = [&](const std::string& name, const cv::Mat& img) {
    io::writeImage(dir / name, img);
    written.push_back(dir / name);
  };
  for (const auto& cam : seq.manifest().cameras) {
    if (frame >= cam.stamps_s.size()) throw std::out_of_range("camera " + cam.name + " has " + std::to_string(cam.stamps_s.size()) + " frames");
    const cv::Mat labels = eval::colorizeLabels(seq.readCameraImage(cam, "label", frame), space);
    save(cam.name + "_labels.png", labels);
    if (cam.kind == io::CameraKind::kThermal) {
      save(cam.name + "_agc.png", perception::thermalAgc(seq.readCameraImage(cam, "thermal", frame)));
    } else {
      const cv::Mat rgb = seq.readCameraImage(cam, "rgb", frame);
      save(cam.name + "_rgb.png", rgb);
      save(cam.name + "_depth.png", eval::colorizeDepth(seq.readCameraImage(cam, "depth", frame), cam.depth_unit_m, 20.0));
      save(cam.name + "_overlay.png", eval::overlay(rgb, labels));
    }
  }
  for (const auto& lidar : seq.manifest().lidars) {
    if (frame >= lidar.stamps_s.size()) throw std::out_of_range("LiDAR " + lidar.name + " has " + std::to_string(lidar.stamps_s.size()) + " scans");
    const io::RangeScan scan = seq.readScan(lidar, frame);
    // Range images are wide and flat: stretch rows so the picture is readable.
    const int scale = std::max(1, 256 / scan.height);
    cv::Mat labels, ranges;
    cv::resize(eval::rangeScanLabels(scan, space), labels, {}, 1, scale, cv::INTER_NEAREST);
    cv::resize(eval::rangeScanRanges(scan, 50.0), ranges, {}, 1, scale, cv::INTER_NEAREST);
    save(lidar.name + "_range_labels.png", labels);
    save(lidar.name + "_range.png", ranges);
  }
  return written;
}

void addPreviewCommand(CLI::App& app, const GlobalOptions& global) {
  auto* cmd = app.add_subcommand("preview", "Write pictures of one frame of a sequence: RGB, depth, thermal (AGC), labels, range image");
  auto seq_dir = std::make_shared<std::string>();
  auto out = std::make_shared<std::string>();
  auto frame = std::make_shared<std::size_t>(0);
  cmd->add_option("--sequence", *seq_dir, "sequence folder")->required();
  cmd->add_option("--frame", *frame, "frame index (of every camera and the LiDAR)")->capture_default_str();
  cmd->add_option("--out", *out, "folder for the PNG files")->required();
  cmd->callback([=, &global] {
    for (const auto& p : writePreview(io::Sequence::open(*seq_dir), *frame, *out, loadLabelSpace(global))) std::cout << p.string() << "\n";
  });
}

void addExportKittiCommand(CLI::App& app, const GlobalOptions& global) {
  auto* cmd = app.add_subcommand("export-kitti", "Write a sequence's LiDAR scans in SemanticKITTI layout");
  auto seq_dir = std::make_shared<std::string>();
  auto out = std::make_shared<std::string>();
  auto lidar = std::make_shared<std::string>();
  auto id = std::make_shared<std::string>("00");
  cmd->add_option("--sequence", *seq_dir, "sequence folder")->required();
  cmd->add_option("--out", *out, "dataset folder (sequences/NN/... is written below it)")->required();
  cmd->add_option("--lidar", *lidar, "LiDAR stream (default: the first)");
  cmd->add_option("--id", *id, "sequence number in the dataset")->capture_default_str();
  cmd->callback([=, &global] {
    const core::LabelSpace space = loadLabelSpace(global);
    const io::Sequence seq = io::Sequence::open(*seq_dir);
    if (seq.manifest().lidars.empty()) throw std::invalid_argument(*seq_dir + ": the sequence has no LiDAR");
    const std::string name = lidar->empty() ? seq.manifest().lidars.front().name : *lidar;
    ProgressBar bar("exporting", seq.manifest().lidar(name).stamps_s.size());
    const auto st = io::exportSemanticKitti(seq, name, space, *out, *id, [&](std::size_t d, std::size_t) { bar.update(d); });
    bar.finish();
    std::cout << "exported " << st.scans << " scans, " << st.points << " points to " << (std::filesystem::path(*out) / "sequences" / *id).string() << "\n";
  });
}

}  // namespace semfuse::apps
