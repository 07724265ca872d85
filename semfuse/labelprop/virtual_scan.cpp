#include "semfuse/labelprop/virtual_scan.hpp"

#include <cmath>
#include <stdexcept>

#include "semfuse/geometry/pose_cache.hpp"
#include "semfuse/io/kitti_export.hpp"

namespace semfuse::labelprop {

CloudAggregator::CloudAggregator(const core::LabelSpace& space, double static_voxel_m) : space_(space) {
  if (!(static_voxel_m > 0)) throw std::invalid_argument("CloudAggregator: static_voxel_m must be positive");
  inv_voxel_ = 1.0 / static_voxel_m;
}

void CloudAggregator::add(const core::PointCloud& cloud, std::uint32_t scan) {
  if (cloud.labels.size() != cloud.size()) throw std::invalid_argument("CloudAggregator: the cloud needs one label per point");
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const Eigen::Vector3f& p = cloud.positions[i];
    const core::ClassId l = cloud.labels[i];
    if (!p.allFinite() || l >= space_.size()) continue;
    if (!space_.isDynamic(l)) {
      const Eigen::Vector3i cell = (p.cast<double>() * inv_voxel_).array().floor().cast<int>();
      if (!core::packableCell(cell) || !seen_.insert(core::packCell(cell)).second) continue;  // one point per cell
    }
    cloud_.points_W.push_back(p);
    cloud_.labels.push_back(l);
    cloud_.intensity.push_back(cloud.intensity.empty() ? 0.0f : cloud.intensity[i]);
    cloud_.scan.push_back(scan);
  }
}

void VirtualScanConfig::validate() const {
  if (!(max_range_m > 0)) throw std::invalid_argument("VirtualScanConfig.max_range_m: must be positive");
}

core::PointCloud renderVirtualScan(const AggregatedCloud& agg, const core::LabelSpace& space, const geometry::SE3& T_W_L,
                                   std::uint32_t scan, const geometry::SphericalProjectionConfig& projection,
                                   const VirtualScanConfig& cfg) {
  cfg.validate();
  geometry::SphericalProjectionConfig pc = projection;
  pc.max_range_m = std::min(pc.max_range_m, cfg.max_range_m);
  const geometry::SphericalProjection proj(pc);
  const Eigen::Matrix3f R_L_W = T_W_L.rotation().toRotationMatrix().transpose().cast<float>();
  const Eigen::Vector3f c = T_W_L.translation().cast<float>();
  const float r2 = static_cast<float>(pc.max_range_m * pc.max_range_m);
  // The candidates: in range, and dynamic ones only from the scans around this one.
  std::vector<Eigen::Vector3f> points_L;
  std::vector<std::uint32_t> source;
  for (std::size_t i = 0; i < agg.size(); ++i) {
    const Eigen::Vector3f d = agg.points_W[i] - c;
    if (d.squaredNorm() > r2) continue;
    if (space.isDynamic(agg.labels[i])) {
      const std::uint32_t s = agg.scan[i];
      if ((s > scan ? s - scan : scan - s) > cfg.dynamic_window) continue;
    }
    points_L.push_back(R_L_W * d);
    source.push_back(static_cast<std::uint32_t>(i));
  }
  const geometry::RangeImage image = proj.project(points_L);  // Eq. (18), the closest point per pixel
  core::PointCloud out;
  out.reserve(image.num_projected);
  for (int v = 0; v < image.height; ++v) {
    for (int u = 0; u < image.width; ++u) {
      const std::int32_t k = image.index[static_cast<std::size_t>(v) * image.width + u];
      if (k < 0) continue;
      const std::uint32_t i = source[static_cast<std::size_t>(k)];
      out.push_back(points_L[static_cast<std::size_t>(k)], 0.0f, agg.intensity[i], static_cast<std::uint16_t>(v));
      out.labels.push_back(agg.labels[i]);
    }
  }
  return out;
}

VirtualScanStats writeVirtualScans(const io::Sequence& drive, const io::LidarStream& target, const core::LabelSpace& space,
                                   const VirtualScanSetup& setup, const std::filesystem::path& out_dir,
                                   const std::function<void(std::size_t, std::size_t, const char*)>& progress) {
  setup.render.validate();
  if (setup.every == 0) throw std::invalid_argument("virtual scans: every must be positive");
  if (drive.manifest().lidars.empty()) throw std::invalid_argument(drive.dir().string() + ": the drive has no LiDAR");
  const io::LidarStream& lidar = drive.manifest().lidars.front();
  const std::size_t n = lidar.stamps_s.size();
  VirtualScanStats st;
  CloudAggregator agg(space, setup.static_voxel_m);
  for (std::size_t s = 0; s < n; ++s) {
    core::PointCloud cloud = io::rangeScanToCloud(drive.readScan(lidar, s), lidar);
    geometry::deskewToWorld(cloud, drive.trajectory(), lidar.T_B_S);
    agg.add(cloud, static_cast<std::uint32_t>(s));
    ++st.drive_scans;
    if (progress) progress(s + 1, n, "aggregating");
  }
  st.aggregated_points = agg.cloud().size();
  io::KittiSequenceWriter writer(out_dir, setup.sequence_id, space);
  const geometry::SphericalProjectionConfig projection = target.projection();
  std::size_t index = 0;
  for (std::size_t s = 0; s < n; s += setup.every) {
    // The drive's sensor position raised to UAV height, level, with the drive's heading.
    const geometry::SE3 T_W_Ld = drive.trajectory().poseAt(lidar.stamps_s[s]) * lidar.T_B_S;
    const Eigen::Matrix3d R = T_W_Ld.rotation().toRotationMatrix();
    const double yaw = std::atan2(R(1, 0), R(0, 0));
    const geometry::SE3 T_W_B = geometry::SE3::fromYawPitchRoll(yaw, 0, 0, T_W_Ld.translation() + Eigen::Vector3d(0, 0, setup.height_m));
    const geometry::SE3 T_W_L = T_W_B * target.T_B_S;
    const core::PointCloud scan = renderVirtualScan(agg.cloud(), space, T_W_L, static_cast<std::uint32_t>(s), projection, setup.render);
    writer.writeScan(index++, scan, scan.labels, T_W_L, lidar.stamps_s[s]);
    st.points_written += scan.size();
    ++st.scans_written;
    if (progress) progress(s + 1, n, "rendering");
  }
  writer.finish();
  return st;
}

}  // namespace semfuse::labelprop
