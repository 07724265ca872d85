// `semfuse fuse`: one scan of a sequence through point-cloud fusion (Eq. 1-5) in all three
// modes, and the fused semantic image (Eq. 6-7) of every RGB-D camera over the frames
// leading to it; writes the outputs and prints point-wise IoU against the ground truth.
#include <iomanip>
#include <iostream>

#include "commands.hpp"
#include "semfuse/workflows/text.hpp"
#include "info_command.hpp"
#include "progress.hpp"
#include "semfuse/workflows/fuse_scan.hpp"

namespace semfuse::apps {
namespace {

struct FuseCli {
  workflows::FuseScanOptions run;
  std::string clustering = "euclidean";
};

void run(FuseCli& cli, const core::LabelSpace& space) {
  cli.run.clustering = fusion::parseBoxClustering(cli.clustering);
  ConsoleFeedback feedback;
  const workflows::FuseScanResult r = workflows::fuseScan(cli.run, space, feedback);
  std::cout << "scan " << cli.run.scan << ": " << r.points << " points, " << r.camera_frames << " camera frames\n\n"
            << "| mode | point-wise mIoU, all points | point-wise mIoU, camera FoV |\n|---|---|---|\n" << std::fixed << std::setprecision(1);
  for (const auto& [name, scores] : {std::pair{"lidar-only", &r.lidar}, std::pair{"camera-only", &r.camera}, std::pair{"fused", &r.fused}}) {
    const bool camera_only = scores == &r.camera;  // no evidence outside the FoV
    std::cout << "| " << name << " | " << (camera_only ? std::string("n/a") : workflows::fixed(100 * scores->point_all.meanIou()) + " %")
              << " | " << 100 * scores->point_fov.meanIou() << " % |\n";
  }
  std::cout << std::defaultfloat << "\n" << eval::iouTableMarkdown({{"fused, all points", "point-wise", r.fused.point_all}}, space) << "\n";
  for (const auto& p : r.written) std::cout << p.string() << "\n";
}

}  // namespace

void addFuseCommand(CLI::App& app, const GlobalOptions& global) {
  auto* cmd = app.add_subcommand("fuse", "Fuse one scan of a sequence with its camera frames (paper Sec. 3.3) and write the semantic cloud and images");
  auto cli = std::make_shared<FuseCli>();
  workflows::FuseScanOptions* o = &cli->run;
  cmd->add_option("--sequence", o->sequence, "sequence folder")->required();
  cmd->add_option("--scan", o->scan, "LiDAR scan index")->capture_default_str();
  cmd->add_option("--out", o->out, "output folder")->required();
  cmd->add_option("--clustering", cli->clustering, "box clustering before detection fusion: euclidean (Eq. 5), depth-band, none")
      ->capture_default_str();
  cmd->add_option("--history", o->history, "camera frames smoothed into the fused image before the target frame")->capture_default_str();
  addLidarModelOptions(cmd, o->lidar);
  cmd->callback([cli, &global] { run(*cli, loadLabelSpace(global)); });
}

}  // namespace semfuse::apps
