#pragma once
/// ROS 2 bags (MCAP, CDR) as semfuse sequences: a topic mapping (a YAML file, see
/// docs/robot.md) says which topics are the LiDARs, the cameras, the trajectory and the
/// ground truth; openBag() indexes the bag in one pass (headers, camera infos, transforms,
/// poses) and returns a Sequence whose scans and images are read from the bag on demand, so
/// every command that takes a sequence (the online pipeline above all) takes a bag.
///
///   LiDAR:   sensor_msgs/PointCloud2, organized (Ouster: height = beams) or with a `ring`
///            field (Velodyne, Hesai); per-point time from `t` (uint32 ns, Ouster), `time`
///            (float32 s, Velodyne) or `timestamp` (float64 s, absolute); without one the
///            column times come from the ring order (a warning). An optional `label` field
///            is per-point ground truth.
///   Cameras: sensor_msgs/Image or CompressedImage (jpeg, png) with sensor_msgs/CameraInfo;
///            depth as 16UC1 (mm) or 32FC1 (m); thermal as mono16/16UC1.
///   Frames:  tf2_msgs/TFMessage on /tf_static for every sensor's frame in the base frame.
///   Motion:  nav_msgs/Odometry, geometry_msgs/PoseStamped, or /tf from a world frame.
///
/// Errors are core::FileError naming the bag or the mapping and the topic (and message).

#include <filesystem>
#include <string>
#include <vector>

#include "semfuse/io/ros_msgs.hpp"
#include "semfuse/io/sequence.hpp"

namespace semfuse::io {

struct BagTopics {
  std::string label_space = "semfuse15";
  std::string base_frame = "base_link";
  std::string tf_static = "/tf_static";
  /// The trajectory of base_frame: exactly one of these.
  std::string odometry;   ///< nav_msgs/Odometry topic
  std::string pose;       ///< geometry_msgs/PoseStamped topic
  std::string tf_world;   ///< the world frame of /tf's transforms to base_frame
  std::string tf = "/tf";
  std::string gt_voxels;  ///< optional: PointCloud2 of ground-truth voxel centres with `label`
  double gt_voxel_size_m = 0.25;

  struct Lidar {
    std::string name;    ///< the stream's name in the sequence
    std::string topic;
    std::string model = "lidar";
    std::string frame;   ///< the sensor frame; empty: the messages' header.frame_id
    double rate_hz = 10.0;
    int width = 1024;    ///< range-image columns
    double intensity_scale = 1.0;  ///< physical intensity = stored * scale (stored: uint16)
    std::vector<double> beam_elevations_deg;  ///< empty: estimated from the first scans
  };
  struct Camera {
    std::string name;
    CameraKind kind = CameraKind::kRgbd;
    std::string image, depth, info, label, boxes;  ///< topics; depth for RGB-D; label, boxes optional
    std::string frame;
    double rate_hz = 0;  ///< 0: measured from the stamps
    double depth_unit_m = 0.001, thermal_unit_K = 0.01;
  };
  std::vector<Lidar> lidars;
  std::vector<Camera> cameras;
};

/// Reads a topic mapping; unknown keys and missing required ones are errors naming them.
BagTopics readBagTopics(const std::filesystem::path& path);
/// Writes one (atomically), as export-bag does beside its bag.
void writeBagTopics(const std::filesystem::path& path, const BagTopics& topics);

/// The bag as a sequence (see above). Messages that cannot be used (a camera frame without
/// its depth, an out-of-order pose) are skipped, counted and logged.
/// `check_crcs`: the MCAP chunks' CRCs (on by default; off is a third faster on stored chunks).
Sequence openBag(const std::filesystem::path& bag, const BagTopics& topics, bool check_crcs = true);

/// A PointCloud2 as a range image of the stream's geometry (Eq. (18) columns, the rows of
/// its rings or organized rows through `ring_to_row`); std::runtime_error naming the field
/// for a cloud that cannot be read. `warn_no_time` is set when the cloud has no time field.
RangeScan cloudToRangeScan(const ros::PointCloud2& cloud, const LidarStream& stream, const std::vector<int>& ring_to_row,
                           bool* warn_no_time = nullptr);

}  // namespace semfuse::io
