// `semfuse eval`: a sequence's scans through perception and fusion (LiDAR-only,
// camera-only, fused), integrated into the semantic voxel map, and measured against the
// simulator's ground truth: point-wise, point-vs-map (paper Sec. 4.2) and voxel-wise, over
// all points and in the camera FoV. Writes report.md, iou.csv, metrics.json, bar charts,
// and the map (map.sfmap, map.ply).
#include <iostream>

#include "commands.hpp"
#include "info_command.hpp"
#include "progress.hpp"
#include "semfuse/workflows/evaluate_sequence.hpp"

namespace semfuse::apps {

void addEvalCommand(CLI::App& app, const GlobalOptions& global) {
  auto* cmd = app.add_subcommand("eval", "Measure LiDAR-only, camera-only and fused segmentation and the semantic map of a sequence against its ground truth (paper Sec. 4.2)");
  auto o = std::make_shared<workflows::SequenceEvalOptions>();
  cmd->add_option("--sequence", o->sequence, "sequence folder")->required();
  cmd->add_option("--out", o->out, "output folder")->required();
  cmd->add_option("--first", o->first, "first scan")->capture_default_str();
  cmd->add_option("--last", o->last, "one past the last scan (0: to the end)")->capture_default_str();
  cmd->add_option("--step", o->step, "every step-th scan")->capture_default_str();
  cmd->add_option("--voxel", o->voxel_m, "map voxel size, metres")->capture_default_str();
  cmd->add_option("--horizon", o->horizon, "map time horizon in scans (0: infinite)")->capture_default_str();
  addLidarModelOptions(cmd, o->lidar);
  cmd->callback([o, &global] {
    ConsoleFeedback feedback;
    const workflows::SequenceEvaluation e = workflows::evaluateSequence(*o, loadLabelSpace(global), feedback);
    feedback.finish();
    std::cout << e.report_md << "\n";
    for (const auto& p : e.written) std::cout << p.string() << "\n";
  });
}

}  // namespace semfuse::apps
