#pragma once
/// KITTI and SemanticKITTI file formats:
/// - velodyne/NNNNNN.bin: float32 x, y, z, reflectance (remission) per point, little endian
/// - labels/NNNNNN.label: uint32 per point, semantic id in the lower 16 bits, instance id in
///   the upper 16 bits
/// - poses.txt: one 3x4 row-major [R|t] per line (camera-0 poses in the odometry layout)
/// - times.txt: one stamp in seconds per line
/// - calib.txt / calib/NNNNNN.txt: "KEY: values" lines (odometry: P0..P3, Tr; object:
///   P0..P3, R0_rect, Tr_velo_to_cam, Tr_imu_to_velo)
/// - label_2/NNNNNN.txt: object boxes "type trunc occl alpha x1 y1 x2 y2 h w l x y z ry
///   [score]" in the rectified camera frame, location at the bottom centre of the box.

#include <Eigen/Core>
#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "semfuse/core/point_cloud.hpp"
#include "semfuse/core/prob_image.hpp"
#include "semfuse/geometry/se3.hpp"

namespace semfuse::io {

/// KITTI's LiDAR, a Velodyne HDL-64E.
constexpr int kKittiBeams = 64;

/// Reads a velodyne .bin into positions and intensity. The format stores neither time (zero)
/// nor beams: the rings are recovered from the point order when it is the sensor's
/// (recoverRingsFromOrder with kKittiBeams), else left 0. A size not a multiple of 16 bytes
/// or a non-finite coordinate throws core::FileError naming the byte offset.
core::PointCloud readKittiBin(const std::filesystem::path& path);

/// The beam of every point of a scan stored beam after beam, each in firing order (KITTI's
/// files: every laser's sweep in turn, the azimuth advancing monotonically within it; whole
/// turns or a crop to the camera's view). A new beam starts where the azimuth falls back
/// against the sweep by more than 20 degrees (a crop) or completes a turn (whole turns
/// counted from the scan's first point). Kept only when consistent: `beams` beams, their median elevations falling
/// from the first beam to the last. Returns whether cloud.ring was set (else it is left).
bool recoverRingsFromOrder(core::PointCloud& cloud, int beams);

/// Elevation of one beam's points: a sensor's beam table, measured.
struct BeamElevation {
  std::size_t points = 0;
  double median_rad = 0, p10_rad = 0, p90_rad = 0;  ///< median, 10th and 90th percentile
};
/// Per beam, 0 to the largest ring, of a cloud whose rings are set (a beam without points
/// has points = 0). On a real HDL-64E one laser's elevations spread over about 0.5 degrees:
/// its mounting offsets and the car's tilt (docs/lidar.md).
std::vector<BeamElevation> beamElevations(const core::PointCloud& cloud);
void writeKittiBin(const std::filesystem::path& path, const core::PointCloud& cloud);

/// One SemanticKITTI label entry.
struct KittiLabel {
  std::uint16_t semantic = 0;
  std::uint16_t instance = 0;
  static KittiLabel fromRaw(std::uint32_t raw) {
    return {static_cast<std::uint16_t>(raw & 0xffffu), static_cast<std::uint16_t>(raw >> 16)};
  }
  std::uint32_t raw() const { return (static_cast<std::uint32_t>(instance) << 16) | semantic; }
};
/// Reads a .label file. With expected_count, a different entry count throws (labels that
/// do not belong to the scan). A size not a multiple of 4 throws.
std::vector<KittiLabel> readKittiLabels(const std::filesystem::path& path,
                                        std::optional<std::size_t> expected_count = {});
void writeKittiLabels(const std::filesystem::path& path, const std::vector<KittiLabel>& labels);

/// poses.txt: one pose a line; errors name the line.
std::vector<geometry::SE3> readKittiPoses(const std::filesystem::path& path);
void writeKittiPoses(const std::filesystem::path& path, const std::vector<geometry::SE3>& poses);
/// times.txt: stamps in seconds; they must increase (error naming the line otherwise).
std::vector<double> readKittiTimes(const std::filesystem::path& path);
void writeKittiTimes(const std::filesystem::path& path, const std::vector<double>& stamps_s);

/// A KITTI calibration file: named rows of numbers, in file order.
class KittiCalib {
 public:
  static KittiCalib read(const std::filesystem::path& path);
  void write(const std::filesystem::path& path) const;

  bool has(const std::string& key) const { return values_.count(key) > 0; }
  const std::vector<double>& values(const std::string& key) const;
  /// A 3x4 matrix (P0..P3, Tr, Tr_velo_to_cam, ...); throws naming the key if absent or
  /// not of 12 values.
  Eigen::Matrix<double, 3, 4> matrix3x4(const std::string& key) const;
  /// A 3x3 matrix (R0_rect).
  Eigen::Matrix3d matrix3x3(const std::string& key) const;
  void set(const std::string& key, std::vector<double> values);
  const std::vector<std::string>& keys() const { return order_; }
  /// The velodyne-to-rectified-camera transform: Tr_velo_to_cam (object layout) or Tr
  /// (odometry layout), premultiplied by R0_rect where present.
  Eigen::Matrix4d veloToRectCam() const;

 private:
  std::string source_;
  std::map<std::string, std::vector<double>> values_;
  std::vector<std::string> order_;
};

/// One object of a KITTI label_2 file.
struct KittiObject {
  std::string type;  ///< Car, Van, Truck, Pedestrian, Person_sitting, Cyclist, Tram, Misc, DontCare
  double truncated = 0, alpha = 0;
  int occluded = 0;
  core::Box2D box;                     ///< left, top, right, bottom in image pixels
  Eigen::Vector3d dimensions_hwl{0, 0, 0};  ///< height, width, length in metres
  Eigen::Vector3d location{0, 0, 0};   ///< bottom centre in the rectified camera frame
  double rotation_y = 0;               ///< yaw about the camera y axis
  std::optional<double> score;         ///< detections only
  /// True when point p_rect (rectified camera frame) lies inside the 3D box.
  bool contains(const Eigen::Vector3d& p_rect) const;
};
std::vector<KittiObject> readKittiObjects(const std::filesystem::path& path);
void writeKittiObjects(const std::filesystem::path& path, const std::vector<KittiObject>& objects);

}  // namespace semfuse::io
