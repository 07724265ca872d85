#pragma once
/// Subcommands of the `semfuse` command. Each adds itself to the CLI11 app and runs in its
/// callback; errors propagate as exceptions to main(), which prints them.

#include <CLI/CLI.hpp>
#include <string>

namespace semfuse::apps {

struct GlobalOptions {
  std::string log_level = "info";
  std::string labels_path;  ///< empty: built-in semfuse15
};

void addInfoCommand(CLI::App& app, const GlobalOptions& global);
void addSimulateCommand(CLI::App& app, const GlobalOptions& global);
void addPreviewCommand(CLI::App& app, const GlobalOptions& global);
void addExportKittiCommand(CLI::App& app, const GlobalOptions& global);
void addFuseCommand(CLI::App& app, const GlobalOptions& global);
void addEvalCommand(CLI::App& app, const GlobalOptions& global);
void addLidarStatsCommand(CLI::App& app, const GlobalOptions& global);
void addRangeImageCommand(CLI::App& app, const GlobalOptions& global);
/// train, eval-lidar, segment, export-torchscript
void addLidarNetCommands(CLI::App& app, const GlobalOptions& global);

}  // namespace semfuse::apps
