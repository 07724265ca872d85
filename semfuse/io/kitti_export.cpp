#include "semfuse/io/kitti_export.hpp"

#include <cstdio>
#include <sstream>
#include <stdexcept>

#include "semfuse/io/file_util.hpp"
#include "semfuse/io/kitti.hpp"

namespace semfuse::io {

KittiSequenceWriter::KittiSequenceWriter(const std::filesystem::path& out_dir, const std::string& sequence_id,
                                         const core::LabelSpace& space)
    : out_dir_(out_dir), dir_(out_dir / "sequences" / sequence_id), space_(space) {}

void KittiSequenceWriter::writeScan(std::size_t index, const core::PointCloud& cloud, const std::vector<core::ClassId>& classes,
                                    const geometry::SE3& T_W_L, double stamp_s, const std::vector<std::uint16_t>& instances) {
  if (classes.size() != cloud.size() || (!instances.empty() && instances.size() != cloud.size())) {
    throw std::invalid_argument("KittiSequenceWriter: one label per point needed (scan " + std::to_string(index) + ")");
  }
  std::vector<KittiLabel> labels(cloud.size());
  for (std::size_t k = 0; k < cloud.size(); ++k) {
    labels[k].semantic = classes[k] < space_.size() ? static_cast<std::uint16_t>(classes[k] + 1) : 0;
    if (!instances.empty()) labels[k].instance = instances[k];
  }
  char name[32];
  std::snprintf(name, sizeof(name), "%06zu", index);
  writeKittiBin(dir_ / "velodyne" / (std::string(name) + ".bin"), cloud);
  writeKittiLabels(dir_ / "labels" / (std::string(name) + ".label"), labels);
  poses_.push_back(T_W_L);
  stamps_.push_back(stamp_s);
}

void KittiSequenceWriter::finish() {
  writeKittiPoses(dir_ / "poses.txt", poses_);
  writeKittiTimes(dir_ / "times.txt", stamps_);
  KittiCalib calib;
  calib.set("Tr", {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0});
  calib.write(dir_ / "calib.txt");
  std::ostringstream ls;
  ls << "# semfuse label space of the exported labels: semantic id = class index + 1, 0 = unlabelled\n"
     << "name: " << space_.name() << "\nid_offset: 1\nlabels:\n  0: unlabelled\n";
  for (std::size_t c = 0; c < space_.size(); ++c) ls << "  " << c + 1 << ": " << space_.nameOf(static_cast<core::ClassId>(c)) << "\n";
  atomicWriteText(out_dir_ / (space_.name() + ".yaml"), ls.str());
}

KittiExportStats exportSemanticKitti(const Sequence& seq, const std::string& lidar_name, const core::LabelSpace& space,
                                     const std::filesystem::path& out_dir, const std::string& sequence_id,
                                     const std::function<void(std::size_t, std::size_t)>& progress) {
  const LidarStream& lidar = seq.manifest().lidar(lidar_name);
  KittiSequenceWriter writer(out_dir, sequence_id, space);
  KittiExportStats stats;
  for (std::size_t i = 0; i < lidar.stamps_s.size(); ++i) {
    const RangeScan scan = seq.readScan(lidar, i);
    const core::PointCloud cloud = rangeScanToCloud(scan, lidar);
    std::vector<std::uint16_t> instances;
    instances.reserve(cloud.size());
    for (std::size_t p = 0; p < scan.range_m.size(); ++p) {
      if (scan.range_m[p] > 0) instances.push_back(static_cast<std::uint16_t>(scan.instance[p] & 0xffffu));
    }
    writer.writeScan(i, cloud, cloud.labels, seq.trajectory().poseAt(scan.stamp_s()) * lidar.T_B_S, lidar.stamps_s[i], instances);
    stats.points += cloud.size();
    ++stats.scans;
    if (progress) progress(i + 1, lidar.stamps_s.size());
  }
  writer.finish();
  return stats;
}

}  // namespace semfuse::io
