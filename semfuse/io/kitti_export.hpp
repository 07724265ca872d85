#pragma once
/// Export of a sequence's LiDAR scans in the SemanticKITTI layout, for training sets and for
/// tools of that ecosystem:
///   OUT/sequences/NN/velodyne/NNNNNN.bin   float32 x, y, z, intensity in the sensor frame
///   OUT/sequences/NN/labels/NNNNNN.label   uint32: semantic = class id + 1 (0 = unlabelled),
///                                          instance (lower 16 bits of the id) in the upper 16
///   OUT/sequences/NN/poses.txt             T_W_L at each scan's stamp (3x4 rows)
///   OUT/sequences/NN/times.txt             scan stamps
///   OUT/sequences/NN/calib.txt             Tr = identity (poses are the LiDAR's own)
///   OUT/semfuse15.yaml                     the label space, with the id offset stated
/// The semantic ids are semfuse15's own (plus one), not raw SemanticKITTI ids: semfuse15 has
/// classes SemanticKITTI lacks (water, sky).

#include <filesystem>
#include <functional>
#include <string>

#include "semfuse/core/label_space.hpp"
#include "semfuse/io/sequence.hpp"

namespace semfuse::io {

/// Writes one sequence of the layout above, scan by scan; finish() writes poses, times,
/// calib and the label space. Every file is written atomically.
class KittiSequenceWriter {
 public:
  KittiSequenceWriter(const std::filesystem::path& out_dir, const std::string& sequence_id, const core::LabelSpace& space);
  /// Scan `index` (the file name) with one class per point (core::kUnknownClass: 0,
  /// unlabelled), instances optional, and the LiDAR's pose T_W_L at the scan's stamp.
  void writeScan(std::size_t index, const core::PointCloud& cloud_L, const std::vector<core::ClassId>& labels,
                 const geometry::SE3& T_W_L, double stamp_s, const std::vector<std::uint16_t>& instances = {});
  void finish();
  const std::filesystem::path& dir() const { return dir_; }

 private:
  std::filesystem::path out_dir_, dir_;
  const core::LabelSpace& space_;
  std::vector<geometry::SE3> poses_;
  std::vector<double> stamps_;
};

struct KittiExportStats {
  std::size_t scans = 0, points = 0;
};

KittiExportStats exportSemanticKitti(const Sequence& sequence, const std::string& lidar_name,
                                     const core::LabelSpace& space, const std::filesystem::path& out_dir,
                                     const std::string& sequence_id = "00",
                                     const std::function<void(std::size_t, std::size_t)>& progress = {});

}  // namespace semfuse::io
