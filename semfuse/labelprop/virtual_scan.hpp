#pragma once
/// Virtual scans (paper Sec. 3.5, the Paris-CARLA-3D step): a labelled point cloud
/// aggregated from a (tilted) car-mounted LiDAR drive is seen by the target sensor from
/// positions along the drive raised to UAV height, projected with the target's Eq. (18)
/// (its beam table), the closest point per pixel, up to 50 m. Static points come from the
/// whole drive; points of dynamic classes only from the scans within +-k of the position's
/// own scan (default 2: whole persons without long motion trails, the paper's Fig. 7).

#include <cstdint>
#include <functional>
#include <filesystem>
#include <tsl/robin_set.h>
#include <vector>

#include "semfuse/core/hash.hpp"
#include "semfuse/core/label_space.hpp"
#include "semfuse/core/point_cloud.hpp"
#include "semfuse/geometry/se3.hpp"
#include "semfuse/geometry/spherical_projection.hpp"
#include "semfuse/io/sequence.hpp"

namespace semfuse::labelprop {

/// A labelled cloud in W, each point with the drive scan it came from.
struct AggregatedCloud {
  std::vector<Eigen::Vector3f> points_W;
  std::vector<core::ClassId> labels;
  std::vector<float> intensity;
  std::vector<std::uint32_t> scan;
  std::size_t size() const { return points_W.size(); }
};

/// Builds an AggregatedCloud scan by scan: static points thinned to the first one per cell
/// of `static_voxel_m` (a drive sees the same facade hundreds of times), points of dynamic
/// classes all kept with their scan (they are chosen by scan when rendering). Points without
/// a known label or non-finite are skipped.
class CloudAggregator {
 public:
  CloudAggregator(const core::LabelSpace& space, double static_voxel_m = 0.05);
  /// `cloud_W`: points already in W (de-skewed), with labels.
  void add(const core::PointCloud& cloud_W, std::uint32_t scan);
  const AggregatedCloud& cloud() const { return cloud_; }

 private:
  const core::LabelSpace& space_;
  double inv_voxel_;
  tsl::robin_set<std::uint64_t, core::MixHash> seen_;  ///< cells of the static points kept
  AggregatedCloud cloud_;
};

struct VirtualScanConfig {
  double max_range_m = 50.0;       ///< the paper's limit for virtual scans
  std::size_t dynamic_window = 2;  ///< k: dynamic points from scans within +-k
  void validate() const;
};

/// One virtual scan from T_W_L with the target projection: the points in the target's frame
/// L (positions, intensity, labels, ring = row, time offsets 0), one per pixel, the closest.
/// `scan` is the drive scan the position belongs to (for the dynamic window).
core::PointCloud renderVirtualScan(const AggregatedCloud& cloud, const core::LabelSpace& space, const geometry::SE3& T_W_L,
                                   std::uint32_t scan, const geometry::SphericalProjectionConfig& projection,
                                   const VirtualScanConfig& config);

struct VirtualScanSetup {
  double height_m = 12.0;      ///< the virtual sensor's height above the drive's sensor
  std::size_t every = 5;       ///< a virtual scan at every n-th drive scan
  double static_voxel_m = 0.05;
  VirtualScanConfig render;
  std::string sequence_id = "00";
};

struct VirtualScanStats {
  std::size_t drive_scans = 0, aggregated_points = 0, scans_written = 0, points_written = 0;
};

/// Aggregates every scan of `drive` (ground-truth labels, de-skewed along its trajectory),
/// then renders a virtual scan at every n-th drive scan's pose raised by height_m (level,
/// with the drive's heading) with `target`'s projection and mounting T_B_S, and writes them
/// in the SemanticKITTI layout below `out_dir`. progress(done, total, phase).
VirtualScanStats writeVirtualScans(const io::Sequence& drive, const io::LidarStream& target, const core::LabelSpace& space,
                                   const VirtualScanSetup& setup, const std::filesystem::path& out_dir,
                                   const std::function<void(std::size_t, std::size_t, const char*)>& progress = {});

}  // namespace semfuse::labelprop
