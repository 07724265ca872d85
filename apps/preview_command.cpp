// `semfuse preview`: pictures of one frame of a sequence (what docs/ shows).
#include <iostream>

#include "commands.hpp"
#include "info_command.hpp"
#include "progress.hpp"
#include "semfuse/io/kitti_export.hpp"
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

}  // namespace semfuse::apps
