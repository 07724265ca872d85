// The `semfuse` command: thin subcommands over the semfuse library.
#include <CLI/CLI.hpp>
#include <iostream>

#include "commands.hpp"
#include "semfuse/core/logging.hpp"

#ifndef SEMFUSE_VERSION
#define SEMFUSE_VERSION "unknown"
#endif

int main(int argc, char** argv) {
  using namespace semfuse;
  CLI::App app{"semfuse: real-time multi-modal semantic perception and label propagation"};
  app.set_version_flag("--version", std::string("semfuse ") + SEMFUSE_VERSION);
  app.require_subcommand(1);
  apps::GlobalOptions global;
  app.add_option("--log-level", global.log_level, "debug, info, warn, error or off")->capture_default_str();
  app.add_option("--labels", global.labels_path, "label space YAML (default: built-in semfuse15)");
  app.parse_complete_callback([&] { core::setLogLevel(core::parseLogLevel(global.log_level)); });
  apps::addInfoCommand(app, global);
  apps::addViewCommand(app, global);
  apps::addSimulateCommand(app, global);
  apps::addPreviewCommand(app, global);
  apps::addExportKittiCommand(app, global);
  apps::addFuseCommand(app, global);
  apps::addEvalCommand(app, global);
  apps::addLidarStatsCommand(app, global);
  apps::addRangeImageCommand(app, global);
  apps::addLidarNetCommands(app, global);
  apps::addRunCommands(app, global);
  apps::addExportBagCommand(app, global);
  apps::addLabelpropCommand(app, global);
  apps::addVirtualScansCommand(app, global);
  apps::addExperimentCommand(app, global);
  apps::addRealDataCommands(app, global);
  try {
    app.parse(argc, argv);
  } catch (const CLI::RuntimeError& e) {
    return e.get_exit_code();  // the command has already said what went wrong
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const std::exception& e) {
    std::cerr << "semfuse: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
