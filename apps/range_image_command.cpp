// `semfuse range-image`: the LiDAR network's input for a real scan, as pictures. A KITTI
// .bin (HDL-64E, with its SemanticKITTI .label when given) or an Ouster pcap with its
// metadata JSON goes through the range-image pipeline (Eq. 18, optional 2x subsampling);
// writes the range image and, with labels, the class image as PNG.
#include <iostream>
#include <opencv2/imgproc.hpp>

#include "commands.hpp"
#include "info_command.hpp"
#include "semfuse/eval/pictures.hpp"
#include "semfuse/io/image_io.hpp"
#include "semfuse/io/kitti.hpp"
#include "semfuse/io/ouster.hpp"
#include "semfuse/perception/range_image_input.hpp"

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
    ScanFile scan = loadScanFile(in, *metadata, *labels, space);
    core::PointCloud& cloud = scan.cloud;
    perception::RangeInputConfig cfg;
    if (scan.projection) {
      cfg.projection = *scan.projection;
    } else {
      cfg.projection.width = 2048;  // HDL-64E, as RangeNet++ projects SemanticKITTI
      cfg.projection.height = 64;
      cfg.projection.fov_up_rad = 3.0 * M_PI / 180;
      cfg.projection.fov_down_rad = 25.0 * M_PI / 180;
    }
    cfg.subsample = *subsample;
    const perception::RangeImagePipeline pipeline(cfg);
    const perception::RangeInput ri = pipeline.prepare(cloud);
    const std::filesystem::path dir(*out);
    const std::string stem = in.stem().string();
    // Wide, flat images: rows are stretched so that the picture is readable.
    const int scale = std::max(1, 256 / ri.height);
    auto save = [&](const std::string& name, const cv::Mat& img) {
      cv::Mat big;
      cv::resize(img, big, {}, 1, scale, cv::INTER_NEAREST);
      io::writeImage(dir / name, big);
      std::cout << (dir / name).string() << "\n";
    };
    std::cout << stem << ": " << cloud.size() << " points, " << ri.width << "x" << ri.height << " pixels, "
              << ri.image.num_projected << " projected, " << ri.image.num_occluded << " lost the z-buffer\n";
    save(stem + "_range.png", eval::colorizeRange(ri.image.range_m, ri.width, ri.height, 50.0));
    if (!cloud.labels.empty()) {
      cv::Mat lab(ri.height, ri.width, CV_8UC1, cv::Scalar(core::kUnknownClass));
      for (int v = 0; v < ri.height; ++v)
        for (int u = 0; u < ri.width; ++u) {
          const std::int32_t i = ri.image.index[static_cast<std::size_t>(v) * ri.width + u];
          if (i >= 0) lab.at<std::uint8_t>(v, u) = cloud.labels[static_cast<std::size_t>(i)];
        }
      save(stem + "_labels.png", eval::colorizeLabels(lab, space));
    }
  });
}

}  // namespace semfuse::apps
