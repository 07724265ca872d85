#include "semfuse/workflows/pictures.hpp"

#include <opencv2/imgproc.hpp>

#include <cmath>
#include <iomanip>
#include <sstream>

#include "semfuse/eval/pictures.hpp"
#include "semfuse/io/file_util.hpp"
#include "semfuse/io/image_io.hpp"
#include "semfuse/io/kitti.hpp"
#include "semfuse/perception/range_image_input.hpp"
#include "semfuse/perception/thermal_agc.hpp"

namespace semfuse::workflows {

namespace fs = std::filesystem;

std::vector<fs::path> writePreview(const io::Sequence& seq, std::size_t frame, const fs::path& dir, const core::LabelSpace& space) {
  std::vector<fs::path> written;
  auto save = [&](const std::string& name, const cv::Mat& img) {
    io::writeImage(dir / name, img);
    written.push_back(dir / name);
  };
  for (const auto& cam : seq.manifest().cameras) {
    if (frame >= cam.stamps_s.size()) throw std::out_of_range("camera " + cam.name + " has " + std::to_string(cam.stamps_s.size()) + " frames");
    const cv::Mat labels = eval::colorizeLabels(seq.readCameraImage(cam, "label", frame), space);
    save(cam.name + "_labels.png", labels);
    if (cam.kind == io::CameraKind::kThermal) {
      save(cam.name + "_agc.png", perception::thermalAgc(seq.readCameraImage(cam, "thermal", frame)));
    } else {
      const cv::Mat rgb = seq.readCameraImage(cam, "rgb", frame);
      save(cam.name + "_rgb.png", rgb);
      save(cam.name + "_depth.png", eval::colorizeDepth(seq.readCameraImage(cam, "depth", frame), cam.depth_unit_m, 20.0));
      save(cam.name + "_overlay.png", eval::overlay(rgb, labels));
    }
  }
  for (const auto& lidar : seq.manifest().lidars) {
    if (frame >= lidar.stamps_s.size()) throw std::out_of_range("LiDAR " + lidar.name + " has " + std::to_string(lidar.stamps_s.size()) + " scans");
    const io::RangeScan scan = seq.readScan(lidar, frame);
    // Range images are wide and flat: stretch rows so the picture is readable.
    const int scale = std::max(1, 256 / scan.height);
    cv::Mat labels, ranges;
    cv::resize(eval::rangeScanLabels(scan, space), labels, {}, 1, scale, cv::INTER_NEAREST);
    cv::resize(eval::rangeScanRanges(scan, 50.0), ranges, {}, 1, scale, cv::INTER_NEAREST);
    save(lidar.name + "_range_labels.png", labels);
    save(lidar.name + "_range.png", ranges);
  }
  return written;
}

RangeImagePictures writeRangeImages(const ScanFile& scan, int subsample, const fs::path& out, const std::string& stem,
                                    const core::LabelSpace& space) {
  const core::PointCloud& cloud = scan.cloud;
  perception::RangeInputConfig cfg;
  if (scan.projection) {
    cfg.projection = *scan.projection;
  } else {
    cfg.projection.width = 2048;  // HDL-64E, as RangeNet++ projects SemanticKITTI
    cfg.projection.height = 64;
    cfg.projection.fov_up_rad = 3.0 * M_PI / 180;
    cfg.projection.fov_down_rad = 25.0 * M_PI / 180;
  }
  cfg.subsample = subsample;
  const perception::RangeImagePipeline pipeline(cfg);
  const perception::RangeInput ri = pipeline.prepare(cloud);
  const fs::path dir(out);
  RangeImagePictures r{ri.width, ri.height, ri.image.num_projected, ri.image.num_occluded, 0, {}};
  // Wide, flat images: rows are stretched so that the picture is readable.
  const int scale = std::max(1, 256 / ri.height);
  auto save = [&](const std::string& name, const cv::Mat& img) {
    cv::Mat big;
    cv::resize(img, big, {}, 1, scale, cv::INTER_NEAREST);
    io::writeImage(dir / name, big);
    r.written.push_back(dir / name);
  };
  save(stem + "_range.png", eval::colorizeRange(ri.image.range_m, ri.width, ri.height, 50.0));
  if (!cloud.labels.empty()) {
    cv::Mat lab(ri.height, ri.width, CV_8UC1, cv::Scalar(core::kUnknownClass));
    for (int v = 0; v < ri.height; ++v) {
      for (int u = 0; u < ri.width; ++u) {
        const std::int32_t i = ri.image.index[static_cast<std::size_t>(v) * ri.width + u];
        if (i >= 0) lab.at<std::uint8_t>(v, u) = cloud.labels[static_cast<std::size_t>(i)];
      }
    }
    save(stem + "_labels.png", eval::colorizeLabels(lab, space));
  }
  // The beam table as measured: what a simulated sensor's beam_elevations_deg can be set to.
  const std::vector<io::BeamElevation> beams = io::beamElevations(cloud);
  if (!beams.empty()) {
    std::ostringstream csv;
    csv << "beam,points,median_deg,p10_deg,p90_deg\n" << std::fixed << std::setprecision(4);
    constexpr double kDeg = 180.0 / M_PI;
    for (std::size_t b = 0; b < beams.size(); ++b) {
      csv << b << "," << beams[b].points << "," << beams[b].median_rad * kDeg << "," << beams[b].p10_rad * kDeg << ","
          << beams[b].p90_rad * kDeg << "\n";
    }
    io::atomicWriteText(dir / (stem + "_beams.csv"), csv.str());
    r.written.push_back(dir / (stem + "_beams.csv"));
    r.beams = beams.size();
  }
  return r;
}

}  // namespace semfuse::workflows
