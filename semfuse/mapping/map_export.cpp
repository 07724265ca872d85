#include "semfuse/mapping/map_export.hpp"

#include <cmath>
#include <stdexcept>

#include "semfuse/io/columns.hpp"
#include "semfuse/io/kitti.hpp"
#include "semfuse/io/ply.hpp"

namespace semfuse::mapping {

void writeMapPly(const std::filesystem::path& path, const SemanticMap& map, const core::LabelSpace& space,
                 const MapExportOptions& options) {
  const std::size_t n = map.size(), C = map.numClasses();
  if (C != space.size()) {
    throw std::invalid_argument("writeMapPly: the map has " + std::to_string(C) + " classes, the label space " + std::to_string(space.size()));
  }
  using io::ScalarType;
  std::vector<io::Column> cols = {{"x", ScalarType::kFloat32, {}},          {"y", ScalarType::kFloat32, {}},
                                  {"z", ScalarType::kFloat32, {}},          {"label", ScalarType::kUInt8, {}},
                                  {"red", ScalarType::kUInt8, {}},          {"green", ScalarType::kUInt8, {}},
                                  {"blue", ScalarType::kUInt8, {}},         {"confidence", ScalarType::kFloat32, {}},
                                  {"entropy", ScalarType::kFloat32, {}},    {"count", ScalarType::kUInt32, {}}};
  const std::size_t first_prob = cols.size();
  if (options.probabilities) {
    for (std::size_t c = 0; c < C; ++c) cols.push_back({"prob_" + std::to_string(c), ScalarType::kFloat32, {}});
  }
  for (auto& c : cols) c.values.resize(n);
  std::vector<float> lp(C);
  for (std::size_t i = 0; i < n; ++i) {
    const Voxel v = map.voxel(i, options.horizon);
    const auto colour = space.colorOf(v.label);
    const double row[] = {v.mean.x(), v.mean.y(), v.mean.z(), static_cast<double>(v.label),
                          static_cast<double>(colour[0]), static_cast<double>(colour[1]), static_cast<double>(colour[2]),
                          v.confidence, v.entropy, static_cast<double>(v.count)};
    for (std::size_t k = 0; k < first_prob; ++k) cols[k].values[i] = row[k];
    if (options.probabilities) {
      map.logProbs(i, lp.data(), options.horizon);
      for (std::size_t c = 0; c < C; ++c) cols[first_prob + c].values[i] = std::exp(lp[c]);
    }
  }
  io::writePlyColumns(path, n, cols, {"semfuse semantic map, voxel " + std::to_string(map.config().voxel_size_m) + " m"});
}

void writeMapKitti(const std::filesystem::path& bin, const std::filesystem::path& label, const SemanticMap& map,
                   Horizon horizon) {
  core::PointCloud cloud;
  std::vector<io::KittiLabel> labels;
  cloud.reserve(map.size());
  for (std::size_t i = 0; i < map.size(); ++i) {
    const Voxel v = map.voxel(i, horizon);
    cloud.push_back(v.mean, 0.0f, v.confidence, 0);
    labels.push_back({static_cast<std::uint16_t>(v.label + 1), 0});
  }
  io::writeKittiBin(bin, cloud);
  io::writeKittiLabels(label, labels);
}

}  // namespace semfuse::mapping
