#pragma once
/// Ouster LiDAR recordings: the sensor metadata JSON (firmware 2.x layout) and UDP lidar
/// packets in a pcap file (decoded with libpcap). Profiles LEGACY and RNG15_RFL8_NIR8 (low
/// data rate) are decoded. XYZ follows the Ouster sensor manual (firmware 2.x):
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
  double lidar_origin_to_beam_origin_mm = 0.0;
  Eigen::Matrix4d lidar_to_sensor = Eigen::Matrix4d::Identity();  ///< translation in mm
  int udp_port_lidar = 7502;

  /// Reads and checks the metadata; core::FileError names the field at fault.
  static OusterMetadata read(const std::filesystem::path& path);
  /// Bytes of one lidar UDP payload for this profile and size; throws for an unknown profile.
  std::size_t lidarPacketSize() const;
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
  std::vector<std::uint64_t> column_stamp_ns;  ///< per measurement id, 0 when not received
  std::vector<std::uint8_t> column_valid;      ///< per measurement id
  int columns_received = 0;
  bool complete() const { return columns_received == width; }
  std::size_t validReturns() const;
};

struct OusterPcapStats {
  std::size_t packets = 0;           ///< all packets in the file
  std::size_t lidar_packets = 0;     ///< UDP to the lidar port with the expected size
  std::size_t other_packets = 0;     ///< IMU, other ports, non-UDP
  std::size_t bad_size_packets = 0;  ///< to the lidar port but of another size (skipped)
  std::size_t fragments = 0;         ///< IPv4 fragments (skipped: reassemble with tshark first)
};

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
/// reflectivity.
core::PointCloud ousterToCloud(const OusterScan& scan, const OusterMetadata& meta);

}  // namespace semfuse::io
