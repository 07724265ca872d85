#pragma once
/// Subcommands of the `semfuse` command. Each adds itself to the CLI11 app and runs in its
/// callback; errors propagate as exceptions to main(), which prints them.

#include <CLI/CLI.hpp>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "semfuse/core/label_space.hpp"
#include "semfuse/eval/map_eval.hpp"
#include "semfuse/eval/report.hpp"
#include "semfuse/learning/train_config.hpp"
#include "semfuse/pipeline/runtime.hpp"
#include "semfuse/perception/lidar_segmenter.hpp"
#include "semfuse/pipeline/scan_fusion.hpp"
#include "semfuse/workflows/lidar_network.hpp"
#include "semfuse/workflows/run_and_evaluate.hpp"
#include "semfuse/workflows/simulate.hpp"

namespace semfuse::apps {

struct GlobalOptions {
  std::string log_level = "info";
  std::string labels_path;  ///< empty: built-in semfuse15
};

void addInfoCommand(CLI::App& app, const GlobalOptions& global);
void addSimulateCommand(CLI::App& app, const GlobalOptions& global);
void addRunCommands(CLI::App& app, const GlobalOptions& global);
void addLabelpropCommand(CLI::App& app, const GlobalOptions& global);
void addVirtualScansCommand(CLI::App& app, const GlobalOptions& global);
/// `semfuse experiment labelprop`: the paper's Table 5 ablation with Tables 4 and 6.
void addExperimentCommand(CLI::App& app, const GlobalOptions& global);
/// `semfuse kitti-frame`, `semfuse thermal-detect`: real networks on real data.
void addRealDataCommands(CLI::App& app, const GlobalOptions& global);

/// `semfuse simulate`'s settings and the simulation itself (also run by `semfuse demo`).
using SimulateOptions = workflows::SimulateOptions;
void runSimulate(const SimulateOptions& o, const GlobalOptions& global);
/// `semfuse preview`: pictures of one frame of every sensor into `dir`; returns the files.
std::vector<std::filesystem::path> writePreview(const io::Sequence& seq, std::size_t frame, const std::filesystem::path& dir,
                                                const core::LabelSpace& space);
void addPreviewCommand(CLI::App& app, const GlobalOptions& global);
void addExportKittiCommand(CLI::App& app, const GlobalOptions& global);
void addFuseCommand(CLI::App& app, const GlobalOptions& global);
void addEvalCommand(CLI::App& app, const GlobalOptions& global);
void addLidarStatsCommand(CLI::App& app, const GlobalOptions& global);
void addRangeImageCommand(CLI::App& app, const GlobalOptions& global);
using workflows::ScanFile;
using workflows::loadScanFile;

/// train, eval-lidar, segment, export-torchscript
void addLidarNetCommands(CLI::App& app, const GlobalOptions& global);

/// --lidar-model, --lidar-norm, --adapt of the commands that fuse (fuse, eval).
using LidarModelOptions = workflows::LidarModelChoice;

/// The committed LiDAR networks, relative to the repository: trained on the source domain
/// (docs/lidar.md), and adapted to the OS0-128 by label propagation (docs/labelprop.md).
constexpr const char* kSourceModel = "models/lidar/source_hdl64/best.pt";
constexpr const char* kAdaptedModel = "models/lidar/labelprop_os0/last.ts";

/// `semfuse run`'s settings (also run by `semfuse demo`).
struct RunOptions {
  workflows::RunOptions run;
  std::string playback;  ///< "" (the config's), realtime or fast
};
/// Runs the pipeline over a sequence and writes its outputs, evaluation and report.
workflows::RunSummary runPipeline(const RunOptions& options, const core::LabelSpace& space);
void addLidarModelOptions(CLI::App* cmd, LidarModelOptions& o);
/// Loads the model into `net` for the fusion's LiDAR and makes the fusion use it (nothing
/// without --lidar-model); says on stdout which LiDAR distribution is used.
void attachLidarModel(pipeline::ScanFusion& fusion, std::optional<perception::LidarSegmenter>& net, const LidarModelOptions& o);

}  // namespace semfuse::apps
