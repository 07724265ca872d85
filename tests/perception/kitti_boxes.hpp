#pragma once
// The share of the pixels inside a KITTI frame's ground-truth 2D car boxes that a
// segmentation labels car: the real-model tests' measure of a segmenter on the frame.
#include <filesystem>
#include <vector>

#include "semfuse/core/label_space.hpp"
#include "semfuse/io/kitti.hpp"

namespace semfuse::test {

inline double carBoxPixelShare(const std::vector<core::ClassId>& labels, int width, const std::filesystem::path& label_file,
                               core::ClassId car) {
  std::size_t box_px = 0, box_car = 0;
  for (const auto& o : io::readKittiObjects(label_file)) {
    if (o.type != "Car") continue;
    for (int v = static_cast<int>(o.box.y_min); v < static_cast<int>(o.box.y_max); ++v) {
      for (int u = static_cast<int>(o.box.x_min); u < static_cast<int>(o.box.x_max); ++u) {
        ++box_px;
        box_car += labels[static_cast<std::size_t>(v) * width + u] == car;
      }
    }
  }
  return box_px ? static_cast<double>(box_car) / box_px : 0.0;
}

}  // namespace semfuse::test
