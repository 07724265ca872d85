#include "info_command.hpp"

#include "commands.hpp"
#include <iostream>

#include "progress.hpp"
#include "semfuse/workflows/file_info.hpp"
#include "semfuse/workflows/view.hpp"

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

void addViewCommand(CLI::App& app, const GlobalOptions& global) {
  auto* cmd = app.add_subcommand("view", "Write a 3D view (an offline page) of a map (.sfmap), a PLY cloud, a run folder or a KITTI frame's output");
  auto path = std::make_shared<std::string>();
  auto out = std::make_shared<std::string>();
  auto o = std::make_shared<workflows::ViewOptions>();
  cmd->add_option("path", *path, "a .sfmap, a .ply, a run folder (semfuse run/demo) or a kitti-frame output folder")->required();
  cmd->add_option("--out", *out, "the page's folder (index.html and its data)")->required();
  cmd->add_option("--title", o->title, "the page's title (default: the path's name)");
  cmd->add_option("--max-scan-points", o->max_scan_points, "a cloud with more points is drawn every k-th point")->capture_default_str();
  cmd->callback([path, out, o, &global] {
    ConsoleFeedback feedback;
    const auto written = workflows::writeView(*path, *out, loadLabelSpace(global), *o, feedback);
    feedback.finish();
    std::cout << "open " << (std::filesystem::path(*out) / "index.html").string() << " (" << written.size() << " files)\n";
  });
}

}  // namespace semfuse::apps
