#include "semfuse/perception/sequence_perception.hpp"

#include <stdexcept>

#include "semfuse/perception/image_models.hpp"
#include "semfuse/perception/lidar_segmenter.hpp"
#include "semfuse/perception/thermal_agc.hpp"

namespace semfuse::perception {

NetworkPerception::NetworkPerception(Networks networks, std::size_t classes, const std::string& space_name,
                                     const SequencePerception* fallback)
    : nets_(std::move(networks)), fallback_(fallback) {
  if (nets_.lidar && static_cast<std::size_t>(nets_.lidar->config().net.classes) != classes) {
    throw std::invalid_argument("the LiDAR network has " + std::to_string(nets_.lidar->config().net.classes) +
                                " classes, the label space '" + space_name + "' " + std::to_string(classes));
  }
  if (!fallback_) {
    for (const auto& [part, net] : {std::pair<const char*, const void*>{"the LiDAR", nets_.lidar}, {"image segmentation", nets_.segmenter},
                                    {"RGB detection", nets_.rgb_detector}, {"thermal detection", nets_.thermal_detector}}) {
      if (!net) throw std::invalid_argument(std::string("perception: no network for ") + part + " and no stand-in for it");
    }
  }
}

core::PointCloud NetworkPerception::perceiveScan(const io::Sequence& sequence, const io::LidarStream& stream, std::size_t scan) const {
  if (!nets_.lidar) return fallback_->perceiveScan(sequence, stream, scan);
  core::PointCloud cloud = io::rangeScanToCloud(sequence.readScan(stream, scan), stream);
  nets_.lidar->segment(cloud, nets_.lidar_knn);
  return cloud;
}

CameraPercept NetworkPerception::perceiveFrame(const io::Sequence& sequence, const CameraFrameInput& frame) const {
  const bool rgbd = frame.stream.kind == io::CameraKind::kRgbd;
  const ObjectDetector* detector = rgbd ? nets_.rgb_detector : nets_.thermal_detector;
  const ImageSegmenter* segmenter = rgbd ? nets_.segmenter : nullptr;
  // The stand-in gives the parts without a network (the simulator's are cheap next to a CNN).
  CameraPercept p = (!detector || (rgbd && !segmenter)) ? fallback_->perceiveFrame(sequence, frame) : CameraPercept{};
  if (!detector && !segmenter) return p;
  // What the networks see: RGB, or the thermal image after AGC.
  const cv::Mat image = rgbd ? sequence.readCameraImage(frame.stream, "rgb", frame.index)
                             : thermalAgc(sequence.readCameraImage(frame.stream, "thermal", frame.index));
  if (detector) p.detections = detector->detect(image);
  if (segmenter) {
    const auto scale = nets_.image_scales.find(frame.stream.name);
    p.scores = segmenter->segment(image, nullptr, scale == nets_.image_scales.end() ? std::nullopt : std::optional<double>(scale->second));
  }
  return p;
}

}  // namespace semfuse::perception
