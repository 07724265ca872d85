// `semfuse preview`, `export-kitti` and `export-bag`: a sequence as pictures, as a
// SemanticKITTI dataset, as a ROS 2 bag.
#include <iostream>

#include "commands.hpp"
#include "info_command.hpp"
#include "progress.hpp"
#include "semfuse/io/kitti_export.hpp"
#include "semfuse/workflows/bag_io.hpp"
#include "semfuse/workflows/pictures.hpp"

namespace semfuse::apps {

void addPreviewCommand(CLI::App& app, const GlobalOptions& global) {
  auto* cmd = app.add_subcommand("preview", "Write pictures of one frame of a sequence: RGB, depth, thermal (AGC), labels, range image");
  auto seq_dir = std::make_shared<std::string>();
  auto out = std::make_shared<std::string>();
  auto frame = std::make_shared<std::size_t>(0);
  cmd->add_option("--sequence", *seq_dir, "sequence folder")->required();
  cmd->add_option("--frame", *frame, "frame index (of every camera and the LiDAR)")->capture_default_str();
  cmd->add_option("--out", *out, "folder for the PNG files")->required();
  cmd->callback([=, &global] {
    for (const auto& p : workflows::writePreview(io::Sequence::open(*seq_dir), *frame, *out, loadLabelSpace(global))) std::cout << p.string() << "\n";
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

void addExportBagCommand(CLI::App& app, const GlobalOptions&) {
  auto* cmd = app.add_subcommand("export-bag", "Write a sequence as a ROS 2 bag (MCAP, CDR) with its topic mapping, for run --bag");
  auto o = std::make_shared<workflows::ExportBagOptions>();
  auto compression = std::make_shared<std::string>("zstd");
  auto no_gt = std::make_shared<bool>(false);
  cmd->add_option("--sequence", o->sequence, "sequence folder")->required();
  cmd->add_option("--out", o->out, "the bag (.mcap); the topic mapping goes beside it as <stem>.topics.yaml")->required();
  cmd->add_option("--compression", *compression, "chunk compression: zstd, lz4 or none")->capture_default_str();
  cmd->add_option("--duration", o->duration_s, "seconds from the start (0: all)")->capture_default_str();
  cmd->add_flag("--no-ground-truth", *no_gt, "leave out the label images, boxes, point labels and the voxel map");
  cmd->callback([=] {
    workflows::ExportBagOptions e = *o;
    try {
      e.compression = io::mcap::parseCompression(*compression);
    } catch (const std::invalid_argument& ex) {
      throw CLI::ValidationError("--compression", ex.what());
    }
    e.ground_truth = !*no_gt;
    ConsoleFeedback feedback;
    const auto s = workflows::exportBag(e, feedback);
    feedback.finish();
    std::cout << "wrote " << s.messages << " messages, " << s.bytes / (1 << 20) << " MiB: " << s.bag.string() << "\ntopic mapping: " << s.topics.string()
              << "\n";
  });
}

}  // namespace semfuse::apps
