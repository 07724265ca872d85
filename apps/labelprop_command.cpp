// `semfuse labelprop`: pseudo-labels for a flight's LiDAR scans from its camera semantics
// (paper Sec. 3.5), written as a SemanticKITTI-layout dataset for `semfuse train`, with
// their quality against the simulator's ground truth.
#include <functional>
#include <iostream>

#include "commands.hpp"
#include "info_command.hpp"
#include "progress.hpp"
#include "semfuse/labelprop/virtual_scan.hpp"
#include "semfuse/workflows/label_propagation.hpp"

namespace semfuse::apps {

void addLabelpropCommand(CLI::App& app, const GlobalOptions& global) {
  auto* cmd = app.add_subcommand("labelprop", "Pseudo-labels for a flight's LiDAR scans from its camera semantics (paper Sec. 3.5), as a SemanticKITTI-layout dataset");
  struct Opts {
    std::string sequence, out, source = "camera-map";
    workflows::LabelPropagationConfig cfg;
    bool no_ground_reset = false;
    workflows::LidarModelChoice lidar;
  };
  auto o = std::make_shared<Opts>();
  cmd->add_option("--sequence", o->sequence, "flight (sequence folder)")->required();
  cmd->add_option("--out", o->out, "dataset folder (sequences/ID/... below it)")->required();
  cmd->add_option("--source", o->source, "camera-map (the paper's), fused-map (needs --lidar-model) or single-scan")->capture_default_str();
  cmd->add_option("--min-confidence", o->cfg.min_confidence, "a voxel's (or point's) confidence needed for a label")->capture_default_str();
  cmd->add_flag("--no-ground-reset", o->no_ground_reset, "keep non-ground labels on the ground plane");
  cmd->add_option("--every", o->cfg.every, "pseudo-label every n-th scan (the map uses all)")->capture_default_str();
  cmd->add_option("--voxel", o->cfg.voxel_m, "map voxel size, metres")->capture_default_str();
  cmd->add_option("--id", o->cfg.sequence_id, "sequence number in the dataset")->capture_default_str();
  addLidarModelOptions(cmd, o->lidar);
  cmd->callback([o, &global] {
    o->cfg.source = workflows::parsePseudoLabelSource(o->source);
    o->cfg.ground_reset = !o->no_ground_reset;
    ConsoleFeedback feedback;
    const auto r = workflows::propagateFlightLabels({o->sequence, o->out, o->cfg, o->lidar}, loadLabelSpace(global), feedback);
    feedback.finish();
    std::cout << r.report_md << "\n" << (std::filesystem::path(o->out) / "sequences" / o->cfg.sequence_id).string() << "\n";
  });
}

void addVirtualScansCommand(CLI::App& app, const GlobalOptions& global) {
  auto* cmd = app.add_subcommand("virtual-scans", "Virtual scans of the target LiDAR from a labelled drive raised to UAV height (paper Sec. 3.5, the Paris-CARLA-3D step)");
  struct Opts {
    std::string drive, target, out;
    labelprop::VirtualScanSetup setup;
  };
  auto o = std::make_shared<Opts>();
  cmd->add_option("--drive", o->drive, "the car drive (sequence folder, ground-truth labels; ideally a tilted LiDAR: simulate --drive --lidar-tilt)")->required();
  cmd->add_option("--target", o->target, "a sequence of the target sensor (its first LiDAR's beam table and mounting)")->required();
  cmd->add_option("--out", o->out, "dataset folder (sequences/ID/... below it)")->required();
  cmd->add_option("--height", o->setup.height_m, "the virtual sensor's height above the drive's sensor, metres")->capture_default_str();
  cmd->add_option("--every", o->setup.every, "a virtual scan at every n-th drive scan")->capture_default_str();
  cmd->add_option("--window", o->setup.render.dynamic_window, "dynamic classes from the drive scans within +-k")->capture_default_str();
  cmd->add_option("--max-range", o->setup.render.max_range_m, "metres")->capture_default_str();
  cmd->add_option("--voxel", o->setup.static_voxel_m, "static points thinned to one per cell of this size, metres")->capture_default_str();
  cmd->add_option("--id", o->setup.sequence_id, "sequence number in the dataset")->capture_default_str();
  cmd->callback([o, &global] {
    const core::LabelSpace space = loadLabelSpace(global);
    const io::Sequence drive = io::Sequence::open(o->drive);
    const io::Sequence target = io::Sequence::open(o->target);
    if (target.manifest().lidars.empty()) throw std::invalid_argument(o->target + ": the target sequence has no LiDAR");
    const io::LidarStream& lidar = target.manifest().lidars.front();
    PhasedProgress progress;
    const auto st = labelprop::writeVirtualScans(drive, lidar, space, o->setup, o->out, std::ref(progress));
    progress.finish();
    std::cout << "aggregated " << st.aggregated_points << " points from " << st.drive_scans << " drive scans; wrote " << st.scans_written
              << " virtual " << lidar.model << " scans (" << (st.scans_written ? st.points_written / st.scans_written : 0)
              << " points each on average, " << o->setup.height_m << " m up) to "
              << (std::filesystem::path(o->out) / "sequences" / o->setup.sequence_id).string() << "\n";
  });
}

}  // namespace semfuse::apps
