#pragma once
/// Pictures of the inputs: one frame of every sensor of a sequence (`semfuse preview`, the
/// demo's report), and the range image of a real scan (`semfuse range-image`).

#include <filesystem>
#include <string>
#include <vector>

#include "semfuse/core/label_space.hpp"
#include "semfuse/io/sequence.hpp"
#include "semfuse/workflows/lidar_network.hpp"

namespace semfuse::workflows {

/// RGB, depth, thermal (AGC), labels and the range images of frame `frame` into `dir`;
/// returns the files. std::out_of_range when a sensor has fewer frames.
std::vector<std::filesystem::path> writePreview(const io::Sequence& sequence, std::size_t frame, const std::filesystem::path& dir,
                                                const core::LabelSpace& space);

struct RangeImagePictures {
  int width = 0, height = 0;
  std::size_t projected = 0, occluded = 0;  ///< points with a pixel, and those that lost the z-buffer
  std::size_t beams = 0;  ///< beams measured (the scan's rings known), 0 where not
  /// OUT/STEM_range.png, STEM_labels.png with labels, and with the rings known
  /// STEM_beams.csv: each beam's points and elevation (median, 10th and 90th percentile).
  std::vector<std::filesystem::path> written;
};
/// The scan through the LiDAR network's range-image projection (Eq. 18; the file's sensor
/// projection, or the HDL-64E's as RangeNet++ projects SemanticKITTI), as pictures.
RangeImagePictures writeRangeImages(const ScanFile& scan, int subsample, const std::filesystem::path& out, const std::string& stem,
                                    const core::LabelSpace& space);

}  // namespace semfuse::workflows
