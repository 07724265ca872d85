#pragma once
/// Ouster LiDAR recordings: the sensor metadata JSON (the flat layout of firmware 2.0-2.3,
/// and the nested one of 2.4 and 3.x: sensor_info, config_params, lidar_data_format,
/// beam_intrinsics, lidar_intrinsics) and UDP lidar packets in a pcap file (decoded with
/// libpcap). Profiles: LEGACY, RNG19_RFL8_SIG16_NIR16 (single return, the firmware
/// default), RNG19_RFL8_SIG16_NIR16_DUAL and FUSA_RNG15_RFL8_NIR8_DUAL (the second return
/// kept as a second image), RNG15_RFL8_NIR8 (low data rate). XYZ follows the Ouster sensor
/// manual:
///   r' = r - n,  theta_e = 2 pi (1 - m / W),  theta_a = -2 pi beam_azimuth / 360,
///   phi = 2 pi beam_altitude / 360,
///   x = r' cos(theta_e + theta_a) cos(phi) + n cos(theta_e)
///   y = r' sin(theta_e + theta_a) cos(phi) + n sin(theta_e)
///   z = r' sin(phi)
/// with n = lidar_origin_to_beam_origin and m the measurement id (column), then
/// lidar_to_sensor_transform into the sensor frame.

#include <Eigen/Core>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "semfuse/core/point_cloud.hpp"
#include "semfuse/geometry/spherical_projection.hpp"

namespace semfuse::io {

struct OusterMetadata {
  std::string prod_line;          ///< e.g. OS-0-128
  std::string firmware;           ///< image_rev / build_rev
  std::string lidar_mode;         ///< e.g. 1024x10
  std::string udp_profile_lidar;  ///< LEGACY, RNG15_RFL8_NIR8, ...
  int columns_per_frame = 0, columns_per_packet = 0, pixels_per_column = 0;
  int column_window_first = 0, column_window_last = 0;
  std::vector<double> beam_altitude_deg, beam_azimuth_deg;  ///< per beam, top beam first
  std::vector<int> pixel_shift_by_row;                      ///< destaggering offsets
  /// From the metadata; older files have none: the product line's design value (OS-0
  /// 27.67, OS-1 15.806, OS-2 13.762, else the first generation's 12.163 mm).
  double lidar_origin_to_beam_origin_mm = 0.0;
  Eigen::Matrix4d lidar_to_sensor = Eigen::Matrix4d::Identity();  ///< translation in mm
  int udp_port_lidar = 7502;

  /// Reads and checks the metadata; core::FileError names the field at fault.
  static OusterMetadata read(const std::filesystem::path& path);
  /// Bytes of one lidar UDP payload for this profile and size; throws for an unknown profile.
  std::size_t lidarPacketSize() const;
  /// Whether the profile carries a second return.
  bool dualReturn() const;
  /// Columns in the column window (first to last, wrapping past the last column): what a
  /// complete frame has.
  int windowColumns() const;
  /// Scan rate in Hz from the lidar mode (10 for 1024x10).
  double frameRateHz() const;
  /// A projection config with this sensor's beam elevation table.
  geometry::SphericalProjectionConfig projectionConfig() const;
};

/// One frame (360-degree scan) decoded from packets. Images are H x W row-major, indexed by
/// beam (row) and measurement id (column): staggered, as the sensor measures them.
struct OusterScan {
  int frame_id = 0;
  int width = 0, height = 0;
  std::vector<std::uint32_t> range_mm;      ///< 0 = no return
  std::vector<std::uint16_t> reflectivity;  ///< calibrated reflectivity
  std::vector<std::uint16_t> nir;           ///< near-infrared ambient
  /// The second (weaker or farther) return of a dual-return profile; empty otherwise.
  std::vector<std::uint32_t> range2_mm;
  std::vector<std::uint16_t> reflectivity2;
  std::vector<std::uint64_t> column_stamp_ns;  ///< per measurement id, 0 when not received
  std::vector<std::uint8_t> column_valid;      ///< per measurement id
  int columns_received = 0;
  int columns_expected = 0;  ///< the metadata's column window
  bool complete() const { return columns_received == columns_expected; }
  std::size_t validReturns() const;
};

struct OusterPcapStats {
  std::size_t packets = 0;           ///< all packets in the file
  std::size_t lidar_packets = 0;     ///< UDP to the lidar port with the expected size
  std::size_t other_packets = 0;     ///< IMU, other ports, non-UDP
  std::size_t bad_size_packets = 0;  ///< to the lidar port but of another size (skipped)
  std::size_t fragments = 0;         ///< IPv4 fragments (skipped: reassemble with tshark first)
  std::size_t out_of_window = 0;     ///< columns outside the metadata's column window (skipped)
};

/// Decodes one lidar UDP payload into `scans`: a new scan starts when the frame id changes
/// (the path of a live source too). A payload of another size than the profile's is
/// counted in `stats` and skipped (returns false); columns outside the column window are
/// counted and skipped.
bool decodeOusterLidarPacket(const std::uint8_t* payload, std::size_t size, const OusterMetadata& meta,
                             std::vector<OusterScan>& scans, OusterPcapStats* stats = nullptr);

/// Decodes every frame of the pcap, in order. Bad packets are skipped and counted.
std::vector<OusterScan> readOusterPcap(const std::filesystem::path& path,
                                       const OusterMetadata& meta,
                                       OusterPcapStats* stats = nullptr);

/// Destaggers an H x W image: column c of row r moves to (c + pixel_shift_by_row[r]) mod W,
/// so that every column looks in one direction.
template <typename T>
std::vector<T> destagger(const std::vector<T>& image, const OusterMetadata& meta);

/// Points in the sensor frame (metres) for every return (range > 0) of valid columns; ring
/// = beam, time offsets from the column stamps (stamp_s = first valid column), intensity =
/// reflectivity. `second_return`: the dual-return profiles' second point set (throws
/// std::invalid_argument for a scan without one).
core::PointCloud ousterToCloud(const OusterScan& scan, const OusterMetadata& meta, bool second_return = false);

}  // namespace semfuse::io
