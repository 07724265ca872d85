#include "info_command.hpp"

#include "commands.hpp"
#include <iostream>

#include "semfuse/workflows/file_info.hpp"

namespace semfuse::apps {

core::LabelSpace loadLabelSpace(const GlobalOptions& global) {
  return global.labels_path.empty() ? core::LabelSpace::semfuse15() : core::LabelSpace::fromYaml(global.labels_path);
}

void addInfoCommand(CLI::App& app, const GlobalOptions& global) {
  auto* cmd = app.add_subcommand("info", "Summarise files: clouds, labels, images, calibration, Ouster pcaps, sequences");
  auto files = std::make_shared<std::vector<std::string>>();
  auto metadata = std::make_shared<std::string>();
  cmd->add_option("files", *files, "files or folders")->required();
  cmd->add_option("--metadata", *metadata, "Ouster metadata JSON for .pcap files");
  cmd->callback([files, metadata, &global] {
    const core::LabelSpace space = loadLabelSpace(global);
    workflows::InfoOptions options;
    if (!metadata->empty()) options.ouster_metadata = *metadata;
    int failures = 0;
    for (const auto& f : *files) {
      try {
        workflows::printInfo(f, space, options, std::cout);
      } catch (const std::exception& e) {
        std::cerr << "semfuse info: " << e.what() << "\n";
        ++failures;
      }
    }
    if (failures) throw CLI::RuntimeError(1);
  });
}

}  // namespace semfuse::apps
