#pragma once
/// The semfuse sequence format (docs/formats.md): a folder with `sequence.yaml` (sensors,
/// intrinsics, extrinsics T_B_S, rates, stamps files), the base trajectory, LiDAR scans as
/// compact range images in .npz (numpy-readable), camera images as PNG, and ground truth.

#include <atomic>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "semfuse/core/point_cloud.hpp"
#include "semfuse/core/prob_image.hpp"
#include "semfuse/geometry/pinhole_camera.hpp"
#include "semfuse/geometry/se3.hpp"
#include "semfuse/geometry/spherical_projection.hpp"
#include "semfuse/geometry/trajectory.hpp"

namespace semfuse::io {

inline constexpr int kSequenceFormatVersion = 1;

/// One LiDAR scan as a range image, rows = beams (top first), columns = Eq. (18) columns.
struct RangeScan {
  int width = 0, height = 0;
  std::vector<float> range_m;              ///< H x W; 0 = no return
  std::vector<std::uint16_t> intensity;    ///< raw sensor units (see LidarStream)
  std::vector<core::ClassId> label;        ///< ground truth; kUnknownClass = none
  std::vector<std::uint32_t> instance;     ///< ground truth; 0 = none
  std::vector<double> column_time_s;       ///< absolute stamp of every column
  double stamp_s() const { return column_time_s.empty() ? 0.0 : column_time_s.front(); }
  std::size_t validReturns() const;
};

struct LidarStream {
  std::string name;          ///< folder under lidar/
  std::string model;         ///< e.g. os0-128, hdl-64e
  int width = 0, height = 0;
  double rate_hz = 10.0;
  std::vector<double> beam_elevations_rad;  ///< one per row, top first
  geometry::SE3 T_B_S;       ///< sensor in the base frame
  double range_unit_m = 0.004;     ///< stored range = round(range / unit), uint16
  double intensity_scale = 1.0;    ///< physical intensity = stored * scale
  std::vector<double> stamps_s;    ///< scan stamps (first column)
  geometry::SphericalProjectionConfig projection() const;
};

/// What a camera stream holds: colour and depth (and ground truth), or 16-bit thermal images.
enum class CameraKind { kRgbd, kThermal };
/// "rgbd" and "thermal", the manifest's spelling; parseCameraKind throws
/// std::invalid_argument listing the choices.
const char* cameraKindName(CameraKind kind);
CameraKind parseCameraKind(const std::string& name);

struct CameraStream {
  std::string name;          ///< folder under cameras/
  CameraKind kind = CameraKind::kRgbd;
  geometry::PinholeIntrinsics intrinsics;
  double rate_hz = 10.0;
  geometry::SE3 T_B_S;
  double depth_unit_m = 0.001;      ///< depth PNG: millimetres
  double thermal_unit_K = 0.01;     ///< thermal PNG: centikelvin
  /// RGB storage: 0 = lossless PNG; 1..100 = JPEG of that quality. Depth, thermal and
  /// ground truth are always lossless PNG.
  int rgb_jpeg_quality = 0;
  /// Whether the frames have ground truth (label and instance images, boxes): always in a
  /// simulated sequence, in a bag only where the topic mapping names a label topic.
  bool has_ground_truth = true;
  std::vector<double> stamps_s;
  /// The file of an image of frame `index` ("rgb", "depth", ...) relative to the sequence.
  std::string imagePath(const std::string& what, std::size_t index) const;
};

struct SequenceManifest {
  int format_version = kSequenceFormatVersion;
  std::string name;
  std::string label_space = "semfuse15";
  std::map<std::string, std::string> source;  ///< how it was made (world, seed, flight, ...)
  std::vector<LidarStream> lidars;
  std::vector<CameraStream> cameras;
  double gt_voxel_size_m = 0.25;

  const LidarStream& lidar(const std::string& name) const;
  const CameraStream& camera(const std::string& name) const;
};

/// Writes sequences; every file is written atomically.
class SequenceWriter {
 public:
  explicit SequenceWriter(std::filesystem::path dir);
  const std::filesystem::path& dir() const { return dir_; }
  void writeTrajectory(const geometry::Trajectory& T_W_B);
  void writeScan(const LidarStream& stream, std::size_t index, const RangeScan& scan);
  /// Camera images: any of rgb (8UC3 BGR), depth (16UC1), thermal (16UC1), label (8UC1),
  /// instance (16UC1) may be empty and is then not written.
  void writeCameraFrame(const CameraStream& stream, std::size_t index, const cv::Mat& rgb,
                        const cv::Mat& depth, const cv::Mat& thermal, const cv::Mat& label,
                        const cv::Mat& instance, const std::vector<core::Detection2D>& boxes);
  /// The static ground-truth voxel map: voxel indices (i, j, k) and their class.
  void writeGroundTruthVoxels(const std::vector<Eigen::Vector3i>& voxels,
                              const std::vector<core::ClassId>& labels);
  void writeManifest(const SequenceManifest& manifest);

 private:
  std::filesystem::path dir_;
};

/// Where a sequence's scans, images and ground truth come from when they are not files in
/// its folder: a bag (bag_sequence.hpp). Reads may come from several threads at once.
class SequenceStore {
 public:
  virtual ~SequenceStore() = default;
  virtual RangeScan readScan(const LidarStream& stream, std::size_t index) const = 0;
  virtual cv::Mat readCameraImage(const CameraStream& stream, const std::string& what, std::size_t index) const = 0;
  virtual std::vector<core::Detection2D> readBoxes(const CameraStream& stream, std::size_t index) const = 0;
  virtual bool hasGroundTruthVoxels() const = 0;
  virtual void readGroundTruthVoxels(std::vector<Eigen::Vector3i>& voxels, std::vector<core::ClassId>& labels) const = 0;
};

/// Reads sequences; errors name the file and the field.
class Sequence {
 public:
  static Sequence open(const std::filesystem::path& dir);
  /// A sequence whose data come from `store`; `source` names it in messages (a bag's path).
  static Sequence fromStore(std::filesystem::path source, SequenceManifest manifest, geometry::Trajectory trajectory,
                            std::shared_ptr<const SequenceStore> store);
  const SequenceManifest& manifest() const { return manifest_; }
  const std::filesystem::path& dir() const { return dir_; }
  const geometry::Trajectory& trajectory() const { return trajectory_; }

  /// A scan from a store is checked: a range that is not finite or is negative (a driver's
  /// NaN, a fault) becomes no return, logged and counted (nonFiniteRanges()).
  RangeScan readScan(const LidarStream& stream, std::size_t index) const;
  /// Ranges turned into no return by readScan so far, over every copy of this sequence.
  std::uint64_t nonFiniteRanges() const { return non_finite_->load(); }
  /// An image of a camera frame: "rgb", "depth", "thermal", "label" or "instance".
  cv::Mat readCameraImage(const CameraStream& stream, const std::string& what,
                          std::size_t index) const;
  std::vector<core::Detection2D> readBoxes(const CameraStream& stream, std::size_t index) const;
  /// Whether there is a ground-truth voxel map (gt/voxels.npz, or the bag's voxel topic).
  bool hasGroundTruthVoxels() const;
  void readGroundTruthVoxels(std::vector<Eigen::Vector3i>& voxels,
                             std::vector<core::ClassId>& labels) const;

 private:
  std::filesystem::path dir_;
  SequenceManifest manifest_;
  geometry::Trajectory trajectory_;
  std::shared_ptr<const SequenceStore> store_;  ///< null: the files in dir_
  std::shared_ptr<std::atomic<std::uint64_t>> non_finite_ = std::make_shared<std::atomic<std::uint64_t>>(0);
};

/// Points of a range scan in the sensor frame: p = r (cos el cos az, cos el sin az, sin el)
/// with az the Eq. (18) column-centre azimuth and el the beam elevation; ring = row, time
/// offsets from the column stamps, intensity scaled, labels = ground truth.
core::PointCloud rangeScanToCloud(const RangeScan& scan, const LidarStream& stream);

/// Reads / writes a trajectory in the TUM format: "t x y z qx qy qz qw" per line.
geometry::Trajectory readTumTrajectory(const std::filesystem::path& path);
void writeTumTrajectory(const std::filesystem::path& path, const geometry::Trajectory& traj);

}  // namespace semfuse::io
