#include "semfuse/io/ouster.hpp"

#include <pcap/pcap.h>

#include <cmath>
#include <cstring>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>

#include "semfuse/core/error.hpp"
#include "semfuse/core/logging.hpp"
#include "semfuse/io/file_util.hpp"

namespace semfuse::io {

using core::FileError;
using nlohmann::json;

namespace {

constexpr std::size_t kHeaderBytes = 32;      // non-legacy packet header
constexpr std::size_t kFooterBytes = 32;      // non-legacy packet footer
constexpr std::size_t kColHeaderBytes = 12;   // timestamp u64, measurement id u16, status u16
constexpr std::size_t kLegacyColHeader = 16;  // timestamp, measurement id, frame id, encoder
constexpr std::size_t kLegacyPixelBytes = 12;

bool isLegacy(const OusterMetadata& m) { return m.udp_profile_lidar == "LEGACY"; }

template <typename T>
T le(const std::uint8_t* p) {
  T v;
  std::memcpy(&v, p, sizeof(T));
  return v;
}

template <typename T>
T required(const json& j, const char* key, const std::filesystem::path& path) {
  if (!j.contains(key)) throw FileError(path, std::string("field '") + key + "' missing");
  try {
    return j.at(key).get<T>();
  } catch (const json::exception& e) {
    throw FileError(path, std::string("field '") + key + "': " + e.what());
  }
}

}  // namespace

OusterMetadata OusterMetadata::read(const std::filesystem::path& path) {
  json j;
  try {
    j = json::parse(readTextFile(path));
  } catch (const json::parse_error& e) {
    throw FileError(path, std::string("invalid JSON: ") + e.what());
  }
  OusterMetadata m;
  m.prod_line = j.value("prod_line", "");
  m.firmware = j.value("image_rev", j.value("build_rev", ""));
  m.lidar_mode = required<std::string>(j, "lidar_mode", path);
  m.beam_altitude_deg = required<std::vector<double>>(j, "beam_altitude_angles", path);
  m.beam_azimuth_deg = required<std::vector<double>>(j, "beam_azimuth_angles", path);
  m.lidar_origin_to_beam_origin_mm = required<double>(j, "lidar_origin_to_beam_origin_mm", path);
  m.udp_port_lidar = j.value("udp_port_lidar", 7502);
  const auto l2s = required<std::vector<double>>(j, "lidar_to_sensor_transform", path);
  if (l2s.size() != 16) throw FileError(path, "field 'lidar_to_sensor_transform': needs 16 values");
  for (int k = 0; k < 16; ++k) m.lidar_to_sensor(k / 4, k % 4) = l2s[k];
  const json df = j.contains("data_format") ? j["data_format"] : json::object();
  const int w_mode = std::stoi(m.lidar_mode.substr(0, m.lidar_mode.find('x')));
  m.columns_per_frame = df.value("columns_per_frame", w_mode);
  m.columns_per_packet = df.value("columns_per_packet", 16);
  m.pixels_per_column = df.value("pixels_per_column", static_cast<int>(m.beam_altitude_deg.size()));
  m.udp_profile_lidar = df.value("udp_profile_lidar", "LEGACY");
  m.pixel_shift_by_row = df.value("pixel_shift_by_row", std::vector<int>(m.pixels_per_column, 0));
  const auto window = df.value("column_window", std::vector<int>{0, m.columns_per_frame - 1});
  if (window.size() != 2) throw FileError(path, "field 'data_format.column_window': needs 2 values");
  m.column_window_first = window[0];
  m.column_window_last = window[1];
  const auto h = static_cast<std::size_t>(m.pixels_per_column);
  if (m.beam_altitude_deg.size() != h || m.beam_azimuth_deg.size() != h ||
      m.pixel_shift_by_row.size() != h) {
    throw FileError(path, "beam_altitude_angles, beam_azimuth_angles and pixel_shift_by_row "
                          "must have pixels_per_column (" + std::to_string(h) + ") entries");
  }
  if (m.columns_per_frame <= 0 || m.columns_per_packet <= 0) {
    throw FileError(path, "field 'data_format': columns_per_frame and columns_per_packet must be positive");
  }
  try {
    (void)m.lidarPacketSize();
  } catch (const std::invalid_argument& e) {
    throw FileError(path, std::string("field 'data_format.udp_profile_lidar': ") + e.what());
  }
  return m;
}

std::size_t OusterMetadata::lidarPacketSize() const {
  const auto h = static_cast<std::size_t>(pixels_per_column);
  const auto c = static_cast<std::size_t>(columns_per_packet);
  if (isLegacy(*this)) return c * (kLegacyColHeader + h * kLegacyPixelBytes + 4);
  if (udp_profile_lidar == "RNG15_RFL8_NIR8") {
    return kHeaderBytes + c * (kColHeaderBytes + 4 * h) + kFooterBytes;
  }
  throw std::invalid_argument("profile '" + udp_profile_lidar +
                              "' not decoded (LEGACY, RNG15_RFL8_NIR8 are)");
}

double OusterMetadata::frameRateHz() const {
  return std::stod(lidar_mode.substr(lidar_mode.find('x') + 1));
}

geometry::SphericalProjectionConfig OusterMetadata::projectionConfig() const {
  geometry::SphericalProjectionConfig c;
  c.width = columns_per_frame;
  c.height = pixels_per_column;
  for (double a : beam_altitude_deg) c.beam_elevations_rad.push_back(a * M_PI / 180.0);
  c.fov_up_rad = c.beam_elevations_rad.front();
  c.fov_down_rad = -c.beam_elevations_rad.back();
  return c;
}

std::size_t OusterScan::validReturns() const {
  std::size_t n = 0;
  for (auto r : range_mm) n += r > 0;
  return n;
}

namespace {

OusterScan emptyScan(int frame_id, const OusterMetadata& m) {
  OusterScan s;
  s.frame_id = frame_id;
  s.width = m.columns_per_frame;
  s.height = m.pixels_per_column;
  const std::size_t n = static_cast<std::size_t>(s.width) * s.height;
  s.range_mm.assign(n, 0);
  s.reflectivity.assign(n, 0);
  s.nir.assign(n, 0);
  s.column_stamp_ns.assign(s.width, 0);
  s.column_valid.assign(s.width, 0);
  return s;
}

/// Decodes one lidar payload into `scans` (a new scan starts when the frame id changes).
void decodePacket(const std::uint8_t* p, const OusterMetadata& m, std::vector<OusterScan>& scans) {
  const bool legacy = isLegacy(m);
  const int h = m.pixels_per_column;
  const std::size_t col_bytes =
      legacy ? kLegacyColHeader + h * kLegacyPixelBytes + 4 : kColHeaderBytes + 4 * h;
  const std::uint8_t* cols = legacy ? p : p + kHeaderBytes;
  for (int c = 0; c < m.columns_per_packet; ++c) {
    const std::uint8_t* col = cols + c * col_bytes;
    const auto stamp = le<std::uint64_t>(col);
    const auto mid = le<std::uint16_t>(col + 8);
    const int frame = legacy ? le<std::uint16_t>(col + 10) : le<std::uint16_t>(p + 2);
    const bool valid = legacy ? le<std::uint32_t>(col + col_bytes - 4) == 0xffffffffu
                              : (le<std::uint16_t>(col + 10) & 1u) != 0;
    if (mid >= m.columns_per_frame) continue;  // corrupt measurement id
    if (scans.empty() || scans.back().frame_id != frame) scans.push_back(emptyScan(frame, m));
    OusterScan& s = scans.back();
    if (!valid || s.column_valid[mid]) continue;
    s.column_valid[mid] = 1;
    s.column_stamp_ns[mid] = stamp;
    ++s.columns_received;
    const std::uint8_t* px = col + (legacy ? kLegacyColHeader : kColHeaderBytes);
    for (int r = 0; r < h; ++r) {
      const std::size_t k = static_cast<std::size_t>(r) * s.width + mid;
      if (legacy) {
        const std::uint8_t* q = px + r * kLegacyPixelBytes;
        s.range_mm[k] = le<std::uint32_t>(q) & 0x000fffffu;
        s.reflectivity[k] = le<std::uint16_t>(q + 4);
        s.nir[k] = le<std::uint16_t>(q + 8);
      } else {
        // RNG15_RFL8_NIR8: 15-bit range in 8 mm units, reflectivity u8, NIR u8 in 16ths.
        const std::uint8_t* q = px + 4 * r;
        s.range_mm[k] = (le<std::uint16_t>(q) & 0x7fffu) * 8u;
        s.reflectivity[k] = q[2];
        s.nir[k] = static_cast<std::uint16_t>(q[3] << 4);
      }
    }
  }
}

/// The UDP payload of an Ethernet (optionally VLAN-tagged) IPv4 frame, or nullptr.
const std::uint8_t* udpPayload(const std::uint8_t* f, std::size_t len, std::uint16_t* dst_port,
                               std::size_t* payload_len, bool* fragment) {
  *fragment = false;
  std::size_t off = 12;
  if (len < 14) return nullptr;
  std::uint16_t ethertype = static_cast<std::uint16_t>((f[off] << 8) | f[off + 1]);
  off += 2;
  if (ethertype == 0x8100 && len >= 18) {  // 802.1Q
    ethertype = static_cast<std::uint16_t>((f[off + 2] << 8) | f[off + 3]);
    off += 4;
  }
  if (ethertype != 0x0800 || len < off + 20) return nullptr;
  const std::uint8_t* ip = f + off;
  const std::size_t ihl = (ip[0] & 0x0fu) * 4u;
  const unsigned frag = ((ip[6] & 0x3fu) << 8) | ip[7];  // MF flag and offset
  if (frag != 0) {
    *fragment = true;
    return nullptr;
  }
  if (ip[9] != 17 || len < off + ihl + 8) return nullptr;
  const std::uint8_t* udp = ip + ihl;
  *dst_port = static_cast<std::uint16_t>((udp[2] << 8) | udp[3]);
  *payload_len = len - off - ihl - 8;
  return udp + 8;
}

}  // namespace

std::vector<OusterScan> readOusterPcap(const std::filesystem::path& path,
                                       const OusterMetadata& meta, OusterPcapStats* stats_out) {
  char err[PCAP_ERRBUF_SIZE] = {0};
  std::unique_ptr<pcap_t, void (*)(pcap_t*)> pcap(pcap_open_offline(path.c_str(), err), pcap_close);
  if (!pcap) throw FileError(path, std::string("cannot open pcap: ") + err);
  if (pcap_datalink(pcap.get()) != DLT_EN10MB) {
    throw FileError(path, "pcap link type " + std::to_string(pcap_datalink(pcap.get())) +
                              " not supported (Ethernet captures are)");
  }
  const std::size_t expected = meta.lidarPacketSize();
  OusterPcapStats stats;
  std::vector<OusterScan> scans;
  pcap_pkthdr* hdr = nullptr;
  const u_char* data = nullptr;
  int rc;
  while ((rc = pcap_next_ex(pcap.get(), &hdr, &data)) == 1) {
    ++stats.packets;
    std::uint16_t port = 0;
    std::size_t len = 0;
    bool fragment = false;
    const std::uint8_t* payload = udpPayload(data, hdr->caplen, &port, &len, &fragment);
    if (fragment) {
      ++stats.fragments;
    } else if (!payload || port != meta.udp_port_lidar) {
      ++stats.other_packets;
    } else if (len != expected) {
      ++stats.bad_size_packets;
    } else {
      ++stats.lidar_packets;
      decodePacket(payload, meta, scans);
    }
  }
  if (rc == PCAP_ERROR) {
    throw FileError(path, "after packet " + std::to_string(stats.packets) + ": " +
                              pcap_geterr(pcap.get()));
  }
  if (stats.bad_size_packets > 0 || stats.fragments > 0) {
    core::logWarn(path.string() + ": skipped " + std::to_string(stats.bad_size_packets) +
                  " lidar packets of a size other than " + std::to_string(expected) +
                  " bytes and " + std::to_string(stats.fragments) + " IP fragments");
  }
  if (stats_out) *stats_out = stats;
  return scans;
}

template <typename T>
std::vector<T> destagger(const std::vector<T>& image, const OusterMetadata& meta) {
  const int w = meta.columns_per_frame, h = meta.pixels_per_column;
  if (image.size() != static_cast<std::size_t>(w) * h) {
    throw std::invalid_argument("destagger: image of " + std::to_string(image.size()) +
                                " pixels for a " + std::to_string(w) + "x" + std::to_string(h) +
                                " sensor");
  }
  std::vector<T> out(image.size());
  for (int r = 0; r < h; ++r) {
    for (int c = 0; c < w; ++c) {
      const int d = ((c + meta.pixel_shift_by_row[r]) % w + w) % w;
      out[static_cast<std::size_t>(r) * w + d] = image[static_cast<std::size_t>(r) * w + c];
    }
  }
  return out;
}
template std::vector<std::uint32_t> destagger(const std::vector<std::uint32_t>&, const OusterMetadata&);
template std::vector<std::uint16_t> destagger(const std::vector<std::uint16_t>&, const OusterMetadata&);
template std::vector<float> destagger(const std::vector<float>&, const OusterMetadata&);

core::PointCloud ousterToCloud(const OusterScan& scan, const OusterMetadata& meta) {
  core::PointCloud cloud;
  std::uint64_t t0 = 0;
  for (int c = 0; c < scan.width; ++c) {
    if (scan.column_valid[c] && (t0 == 0 || scan.column_stamp_ns[c] < t0)) t0 = scan.column_stamp_ns[c];
  }
  cloud.stamp_s = static_cast<double>(t0) * 1e-9;
  cloud.reserve(scan.validReturns());
  const double n = meta.lidar_origin_to_beam_origin_mm;
  const Eigen::Matrix3d R = meta.lidar_to_sensor.topLeftCorner<3, 3>();
  const Eigen::Vector3d t = meta.lidar_to_sensor.topRightCorner<3, 1>();
  for (int c = 0; c < scan.width; ++c) {
    if (!scan.column_valid[c]) continue;
    const double theta_e = 2.0 * M_PI * (1.0 - static_cast<double>(c) / scan.width);
    const float dt = static_cast<float>(static_cast<double>(scan.column_stamp_ns[c] - t0) * 1e-9);
    for (int r = 0; r < scan.height; ++r) {
      const std::size_t k = static_cast<std::size_t>(r) * scan.width + c;
      if (scan.range_mm[k] == 0) continue;
      const double rr = scan.range_mm[k] - n;
      const double theta_a = -2.0 * M_PI * meta.beam_azimuth_deg[r] / 360.0;
      const double phi = 2.0 * M_PI * meta.beam_altitude_deg[r] / 360.0;
      const Eigen::Vector3d p_lidar_mm(rr * std::cos(theta_e + theta_a) * std::cos(phi) + n * std::cos(theta_e),
                                       rr * std::sin(theta_e + theta_a) * std::cos(phi) + n * std::sin(theta_e),
                                       rr * std::sin(phi));
      const Eigen::Vector3d p_sensor_m = (R * p_lidar_mm + t) * 1e-3;
      cloud.push_back(p_sensor_m.cast<float>(), dt, scan.reflectivity[k], static_cast<std::uint16_t>(r));
    }
  }
  return cloud;
}

}  // namespace semfuse::io
