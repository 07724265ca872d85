// The fusion's settings: names, parsing and validation, apart from the kernels (which need
// GCC's vector extensions), so that a config reader can be built without them (the fuzz
// target of the pipeline config).
#include <stdexcept>
#include <string>

#include "semfuse/fusion/cloud_fusion.hpp"
#include "semfuse/fusion/image_fusion.hpp"

namespace semfuse::fusion {

const char* fusionModeName(FusionMode mode) {
  switch (mode) {
    case FusionMode::kFused: return "fused";
    case FusionMode::kCameraOnly: return "camera-only";
    case FusionMode::kLidarOnly: return "lidar-only";
  }
  return "?";
}

FusionMode parseFusionMode(const std::string& name) {
  for (const FusionMode m : {FusionMode::kFused, FusionMode::kCameraOnly, FusionMode::kLidarOnly}) {
    if (name == fusionModeName(m)) return m;
  }
  throw std::invalid_argument("fusion mode '" + name + "' is not one of fused, camera-only, lidar-only");
}

const char* boxClusteringName(BoxClustering clustering) {
  switch (clustering) {
    case BoxClustering::kEuclidean: return "euclidean";
    case BoxClustering::kDepthBand: return "depth-band";
    case BoxClustering::kNone: return "none";
  }
  return "?";
}

BoxClustering parseBoxClustering(const std::string& name) {
  for (const BoxClustering c : {BoxClustering::kEuclidean, BoxClustering::kDepthBand, BoxClustering::kNone}) {
    if (name == boxClusteringName(c)) return c;
  }
  throw std::invalid_argument("box clustering '" + name + "' is not one of euclidean, depth-band, none");
}

void CloudFusionConfig::validate() const {
  if (!(min_depth_m > 0)) throw std::invalid_argument("CloudFusionConfig.min_depth_m: must be positive");
  if (!(seed_quantile >= 0 && seed_quantile <= 1)) throw std::invalid_argument("CloudFusionConfig.seed_quantile: must be in [0, 1]");
  if (!(tolerance_scale > 0)) throw std::invalid_argument("CloudFusionConfig.tolerance_scale: must be positive");
  if (!(lidar_line_spacing_rad > 0)) throw std::invalid_argument("CloudFusionConfig.lidar_line_spacing_rad: must be positive");
  if (!(depth_band_m > 0)) throw std::invalid_argument("CloudFusionConfig.depth_band_m: must be positive");
}

void ImageFusionConfig::validate() const {
  auto in01 = [](float a) { return a >= 0.0f && a <= 1.0f; };
  if (!in01(alpha_dynamic) || !in01(alpha_static)) throw std::invalid_argument("ImageFusionConfig.alpha_dynamic/alpha_static: must be in [0, 1]");
  if (!(max_relative_depth_error > 0)) throw std::invalid_argument("ImageFusionConfig.max_relative_depth_error: must be positive");
}

}  // namespace semfuse::fusion
