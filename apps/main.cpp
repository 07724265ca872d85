// The `semfuse` command: thin subcommands over the semfuse library.
#include <CLI/CLI.hpp>
#include <iostream>

#include "info_command.hpp"
#include "semfuse/core/error.hpp"
#include "semfuse/core/label_space.hpp"
#include "semfuse/core/logging.hpp"

#ifndef SEMFUSE_VERSION
#define SEMFUSE_VERSION "unknown"
#endif

int main(int argc, char** argv) {
  using namespace semfuse;
  CLI::App app{"semfuse: real-time multi-modal semantic perception and label propagation"};
  app.set_version_flag("--version", std::string("semfuse ") + SEMFUSE_VERSION);
  app.require_subcommand(1);
  std::string log_level = "info";
  std::string labels_path;
  app.add_option("--log-level", log_level, "debug, info, warn, error or off")->capture_default_str();
  app.add_option("--labels", labels_path, "label space YAML (default: built-in semfuse15)");

  auto* info = app.add_subcommand("info", "Summarise files: clouds, labels, images, calibration, Ouster pcaps");
  std::vector<std::string> info_files;
  std::string ouster_metadata;
  info->add_option("files", info_files, "files or folders")->required();
  info->add_option("--metadata", ouster_metadata, "Ouster metadata JSON for .pcap files");

  CLI11_PARSE(app, argc, argv);
  try {
    core::setLogLevel(core::parseLogLevel(log_level));
    const core::LabelSpace space =
        labels_path.empty() ? core::LabelSpace::semfuse15() : core::LabelSpace::fromYaml(labels_path);
    if (info->parsed()) {
      apps::InfoOptions options;
      if (!ouster_metadata.empty()) options.ouster_metadata = ouster_metadata;
      int failures = 0;
      for (const auto& f : info_files) {
        try {
          apps::printInfo(f, space, options, std::cout);
        } catch (const std::exception& e) {
          std::cerr << "semfuse info: " << e.what() << "\n";
          ++failures;
        }
      }
      return failures == 0 ? 0 : 1;
    }
  } catch (const std::exception& e) {
    std::cerr << "semfuse: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
