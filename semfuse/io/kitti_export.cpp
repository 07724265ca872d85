#include "semfuse/io/kitti_export.hpp"

#include <cstdio>
#include <sstream>

#include "semfuse/io/file_util.hpp"
#include "semfuse/io/kitti.hpp"

namespace semfuse::io {

KittiExportStats exportSemanticKitti(const Sequence& seq, const std::string& lidar_name, const core::LabelSpace& space,
                                     const std::filesystem::path& out_dir, const std::string& sequence_id,
                                     const std::function<void(std::size_t, std::size_t)>& progress) {
  const LidarStream& lidar = seq.manifest().lidar(lidar_name);
  const std::filesystem::path dir = out_dir / "sequences" / sequence_id;
  KittiExportStats stats;
  std::vector<geometry::SE3> poses;
  for (std::size_t i = 0; i < lidar.stamps_s.size(); ++i) {
    const RangeScan scan = seq.readScan(lidar, i);
    const core::PointCloud cloud = rangeScanToCloud(scan, lidar);
    std::vector<KittiLabel> labels(cloud.size());
    std::size_t k = 0;
    for (std::size_t p = 0; p < scan.range_m.size(); ++p) {
      if (!(scan.range_m[p] > 0)) continue;
      const core::ClassId c = scan.label[p];
      labels[k].semantic = c < space.size() ? static_cast<std::uint16_t>(c + 1) : 0;
      labels[k].instance = static_cast<std::uint16_t>(scan.instance[p] & 0xffffu);
      ++k;
    }
    char name[32];
    std::snprintf(name, sizeof(name), "%06zu", i);
    writeKittiBin(dir / "velodyne" / (std::string(name) + ".bin"), cloud);
    writeKittiLabels(dir / "labels" / (std::string(name) + ".label"), labels);
    poses.push_back(seq.trajectory().poseAt(scan.stamp_s()) * lidar.T_B_S);
    stats.points += cloud.size();
    ++stats.scans;
    if (progress) progress(i + 1, lidar.stamps_s.size());
  }
  writeKittiPoses(dir / "poses.txt", poses);
  writeKittiTimes(dir / "times.txt", lidar.stamps_s);
  KittiCalib calib;
  calib.set("Tr", {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0});
  calib.write(dir / "calib.txt");
  std::ostringstream ls;
  ls << "# semfuse label space of the exported labels: semantic id = class index + 1, 0 = unlabelled\n"
     << "name: " << space.name() << "\nid_offset: 1\nlabels:\n  0: unlabelled\n";
  for (std::size_t c = 0; c < space.size(); ++c) ls << "  " << c + 1 << ": " << space.nameOf(static_cast<core::ClassId>(c)) << "\n";
  atomicWriteText(out_dir / (space.name() + ".yaml"), ls.str());
  return stats;
}

}  // namespace semfuse::io
