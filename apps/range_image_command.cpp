// `semfuse range-image`: the LiDAR network's input for a real scan, as pictures. A KITTI
// .bin (HDL-64E, with its SemanticKITTI .label when given) or an Ouster pcap with its
// metadata JSON goes through the range-image pipeline (Eq. 18, optional 2x subsampling);
// writes the range image and, with labels, the class image as PNG, and where the scan's
// beams are known its beam table as measured (CSV).
#include <iostream>

#include "commands.hpp"
#include "info_command.hpp"
#include "semfuse/workflows/pictures.hpp"

namespace semfuse::apps {

void addRangeImageCommand(CLI::App& app, const GlobalOptions& global) {
  auto* cmd = app.add_subcommand("range-image", "Range image (and labels) of a real scan: KITTI .bin (+ .label) or Ouster .pcap + metadata");
  auto input = std::make_shared<std::string>();
  auto metadata = std::make_shared<std::string>();
  auto labels = std::make_shared<std::string>();
  auto out = std::make_shared<std::string>();
  auto subsample = std::make_shared<int>(1);
  cmd->add_option("--input", *input, "scan: .bin (KITTI) or .pcap (Ouster)")->required();
  cmd->add_option("--metadata", *metadata, "Ouster sensor metadata JSON (with .pcap)");
  cmd->add_option("--labels", *labels, "SemanticKITTI .label of the .bin");
  cmd->add_option("--subsample", *subsample, "1 or 2 in both directions")->capture_default_str();
  cmd->add_option("--out", *out, "folder for the PNG files")->required();
  cmd->callback([=, &global] {
    const core::LabelSpace space = loadLabelSpace(global);
    const std::filesystem::path in(*input);
    const workflows::ScanFile scan = workflows::loadScanFile(in, *metadata, *labels, space);
    const workflows::RangeImagePictures p = workflows::writeRangeImages(scan, *subsample, *out, in.stem().string(), space);
    std::cout << in.stem().string() << ": " << scan.cloud.size() << " points, " << p.width << "x" << p.height << " pixels, " << p.projected
              << " projected, " << p.occluded << " lost the z-buffer";
    if (p.beams) std::cout << "; " << p.beams << " beams measured";
    std::cout << "\n";
    for (const auto& f : p.written) std::cout << f.string() << "\n";
  });
}

}  // namespace semfuse::apps
