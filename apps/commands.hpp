#pragma once
/// Subcommands of the `semfuse` command. Each adds itself to the CLI11 app, parses its
/// options, calls one function of semfuse/workflows and prints the result; errors
/// propagate as exceptions to main(), which prints them.

#include <CLI/CLI.hpp>
#include <string>

#include "semfuse/workflows/run_and_evaluate.hpp"

namespace semfuse::apps {

struct GlobalOptions {
  std::string log_level = "info";
  std::string labels_path;  ///< empty: built-in semfuse15
};

void addInfoCommand(CLI::App& app, const GlobalOptions& global);
/// `semfuse view PATH --out DIR`: the 3D viewer page (workflows/view.hpp).
void addViewCommand(CLI::App& app, const GlobalOptions& global);
void addSimulateCommand(CLI::App& app, const GlobalOptions& global);
void addPreviewCommand(CLI::App& app, const GlobalOptions& global);
void addExportKittiCommand(CLI::App& app, const GlobalOptions& global);
void addExportBagCommand(CLI::App& app, const GlobalOptions& global);
void addFuseCommand(CLI::App& app, const GlobalOptions& global);
void addEvalCommand(CLI::App& app, const GlobalOptions& global);
void addLidarStatsCommand(CLI::App& app, const GlobalOptions& global);
void addRangeImageCommand(CLI::App& app, const GlobalOptions& global);
/// train, eval-lidar, segment, export-torchscript
void addLidarNetCommands(CLI::App& app, const GlobalOptions& global);
/// run, demo
void addRunCommands(CLI::App& app, const GlobalOptions& global);
void addLabelpropCommand(CLI::App& app, const GlobalOptions& global);
void addVirtualScansCommand(CLI::App& app, const GlobalOptions& global);
/// `semfuse experiment labelprop`: the paper's Table 5 ablation with Tables 4 and 6.
void addExperimentCommand(CLI::App& app, const GlobalOptions& global);
/// `semfuse kitti-frame`, `semfuse thermal-detect`: real networks on real data.
void addRealDataCommands(CLI::App& app, const GlobalOptions& global);

/// --lidar-model, --lidar-norm, --adapt of the commands that fuse (fuse, eval, run, labelprop).
void addLidarModelOptions(CLI::App* cmd, workflows::LidarModelChoice& o);

}  // namespace semfuse::apps
