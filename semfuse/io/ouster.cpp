#include "semfuse/io/ouster.hpp"

#include <limits>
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

/// The per-beam channel data of a non-legacy profile (Ouster's sensor data manual).
struct ProfileLayout {
  const char* name;
  std::size_t pixel_bytes;
  bool dual;
  bool fusa;  ///< the functional-safety header: a 32-bit frame id at bytes 4-7
};
constexpr ProfileLayout kProfiles[] = {
    {"RNG19_RFL8_SIG16_NIR16", 12, false, false},
    {"RNG19_RFL8_SIG16_NIR16_DUAL", 16, true, false},
    {"RNG15_RFL8_NIR8", 4, false, false},
    {"FUSA_RNG15_RFL8_NIR8_DUAL", 8, true, true},
};

const ProfileLayout* layoutOf(const std::string& profile) {
  for (const auto& l : kProfiles) {
    if (profile == l.name) return &l;
  }
  return nullptr;
}

template <typename T>
T le(const std::uint8_t* p) {
  T v;
  std::memcpy(&v, p, sizeof(T));
  return v;
}

/// The node at a dotted path ("beam_intrinsics.beam_altitude_angles"), or nullptr.
const json* find(const json& j, const std::string& dotted) {
  const json* node = &j;
  std::size_t from = 0;
  while (true) {
    const std::size_t dot = dotted.find('.', from);
    const std::string key = dotted.substr(from, dot == std::string::npos ? std::string::npos : dot - from);
    if (!node->is_object() || !node->contains(key)) return nullptr;
    node = &(*node)[key];
    if (dot == std::string::npos) return node;
    from = dot + 1;
  }
}

template <typename T>
struct IsVector : std::false_type {};
template <typename U>
struct IsVector<std::vector<U>> : std::true_type {};

/// A JSON value as T. An integer field must hold a whole number within T's range (a
/// conversion of 1e103 to int is undefined behaviour, which the fuzzer found); a floating
/// one a finite number.
template <typename T>
T convert(const json& v, const std::string& key, const std::filesystem::path& path) {
  if constexpr (IsVector<T>::value) {
    if (!v.is_array()) throw FileError(path, "field '" + key + "': not a list");
    T out;
    for (std::size_t i = 0; i < v.size(); ++i) out.push_back(convert<typename T::value_type>(v[i], key + "[" + std::to_string(i) + "]", path));
    return out;
  } else if constexpr (std::is_arithmetic_v<T> && !std::is_same_v<T, bool>) {
    if (!v.is_number()) throw FileError(path, "field '" + key + "': not a number");
    const double d = v.get<double>();
    if (!std::isfinite(d)) throw FileError(path, "field '" + key + "': not finite");
    if constexpr (std::is_integral_v<T>) {
      if (d != std::floor(d) || d < static_cast<double>(std::numeric_limits<T>::lowest()) || d > static_cast<double>(std::numeric_limits<T>::max())) {
        throw FileError(path, "field '" + key + "': " + v.dump() + " is not a whole number in range");
      }
      if (v.is_number_integer()) return v.get<T>();
    }
    return static_cast<T>(d);
  } else {
    try {
      return v.get<T>();
    } catch (const json::exception& e) {
      throw FileError(path, "field '" + key + "': " + e.what());
    }
  }
}

template <typename T>
T required(const json& j, const std::string& key, const std::filesystem::path& path) {
  const json* node = find(j, key);
  if (!node) throw FileError(path, "field '" + key + "' missing");
  return convert<T>(*node, key, path);
}

template <typename T>
T optional(const json& j, const std::string& key, T fallback, const std::filesystem::path& path) {
  return find(j, key) ? required<T>(j, key, path) : fallback;
}

/// Design values of the beam-origin offset, for metadata that predates the field.
double defaultBeamOriginMm(const std::string& prod_line) {
  if (prod_line.rfind("OS-0-", 0) == 0) return 27.67;
  if (prod_line.rfind("OS-1-", 0) == 0) return 15.806;
  if (prod_line.rfind("OS-2-", 0) == 0) return 13.762;
  return 12.163;
}

}  // namespace

OusterMetadata OusterMetadata::read(const std::filesystem::path& path) {
  json j;
  try {
    j = json::parse(readTextFile(path));
  } catch (const json::parse_error& e) {
    throw FileError(path, std::string("invalid JSON: ") + e.what());
  }
  if (!j.is_object()) throw FileError(path, "the metadata is not a JSON object");
  // Firmware 2.4 and later nest the fields; 2.0-2.3 keep them at the top.
  const bool nested = j.contains("sensor_info") || j.contains("lidar_data_format") || j.contains("config_params");
  const std::string info = nested ? "sensor_info." : "", config = nested ? "config_params." : "",
                    format = nested ? "lidar_data_format." : "data_format.", beams = nested ? "beam_intrinsics." : "",
                    lidar = nested ? "lidar_intrinsics." : "";
  OusterMetadata m;
  m.prod_line = optional<std::string>(j, info + "prod_line", "", path);
  m.firmware = optional<std::string>(j, info + "image_rev", optional<std::string>(j, info + "build_rev", "", path), path);
  m.lidar_mode = required<std::string>(j, config + "lidar_mode", path);
  m.beam_altitude_deg = required<std::vector<double>>(j, beams + "beam_altitude_angles", path);
  m.beam_azimuth_deg = required<std::vector<double>>(j, beams + "beam_azimuth_angles", path);
  if (find(j, beams + "lidar_origin_to_beam_origin_mm")) {
    m.lidar_origin_to_beam_origin_mm = required<double>(j, beams + "lidar_origin_to_beam_origin_mm", path);
  } else {
    m.lidar_origin_to_beam_origin_mm = defaultBeamOriginMm(m.prod_line);
    core::logInfo(path.string() + ": no lidar_origin_to_beam_origin_mm, the design value of '" + m.prod_line + "' (" +
                  std::to_string(m.lidar_origin_to_beam_origin_mm) + " mm) is used");
  }
  m.udp_port_lidar = optional<int>(j, config + "udp_port_lidar", 7502, path);
  const auto l2s = required<std::vector<double>>(j, lidar + "lidar_to_sensor_transform", path);
  if (l2s.size() != 16) throw FileError(path, "field '" + lidar + "lidar_to_sensor_transform': needs 16 values");
  for (int k = 0; k < 16; ++k) m.lidar_to_sensor(k / 4, k % 4) = l2s[k];
  const auto x = m.lidar_mode.find('x');
  int w_mode = 0;
  try {
    w_mode = std::stoi(m.lidar_mode.substr(0, x));
    if (x == std::string::npos) throw std::invalid_argument("no 'x'");
  } catch (const std::exception&) {
    throw FileError(path, "field '" + config + "lidar_mode': '" + m.lidar_mode + "' is not COLUMNSxRATE (e.g. 1024x10)");
  }
  m.columns_per_frame = optional<int>(j, format + "columns_per_frame", w_mode, path);
  m.columns_per_packet = optional<int>(j, format + "columns_per_packet", 16, path);
  m.pixels_per_column = optional<int>(j, format + "pixels_per_column", static_cast<int>(m.beam_altitude_deg.size()), path);
  m.udp_profile_lidar = optional<std::string>(j, format + "udp_profile_lidar", "LEGACY", path);
  m.pixel_shift_by_row = optional<std::vector<int>>(j, format + "pixel_shift_by_row", std::vector<int>(m.pixels_per_column, 0), path);
  const auto window = optional<std::vector<int>>(j, format + "column_window", std::vector<int>{0, m.columns_per_frame - 1}, path);
  if (window.size() != 2) throw FileError(path, "field '" + format + "column_window': needs 2 values");
  m.column_window_first = window[0];
  m.column_window_last = window[1];
  const auto h = static_cast<std::size_t>(m.pixels_per_column);
  if (m.beam_altitude_deg.size() != h || m.beam_azimuth_deg.size() != h ||
      m.pixel_shift_by_row.size() != h) {
    throw FileError(path, "beam_altitude_angles, beam_azimuth_angles and pixel_shift_by_row "
                          "must have pixels_per_column (" + std::to_string(h) + ") entries");
  }
  if (m.columns_per_frame <= 0 || m.columns_per_packet <= 0) {
    throw FileError(path, "field '" + format + "': columns_per_frame and columns_per_packet must be positive");
  }
  for (const int c : window) {
    if (c < 0 || c >= m.columns_per_frame) {
      throw FileError(path, "field '" + format + "column_window': " + std::to_string(c) + " is not a column of " +
                                std::to_string(m.columns_per_frame));
    }
  }
  try {
    (void)m.lidarPacketSize();
  } catch (const std::invalid_argument& e) {
    throw FileError(path, "field '" + format + "udp_profile_lidar': " + e.what());
  }
  return m;
}

std::size_t OusterMetadata::lidarPacketSize() const {
  const auto h = static_cast<std::size_t>(pixels_per_column);
  const auto c = static_cast<std::size_t>(columns_per_packet);
  if (isLegacy(*this)) return c * (kLegacyColHeader + h * kLegacyPixelBytes + 4);
  if (const ProfileLayout* l = layoutOf(udp_profile_lidar)) return kHeaderBytes + c * (kColHeaderBytes + l->pixel_bytes * h) + kFooterBytes;
  std::string known = "LEGACY";
  for (const auto& l : kProfiles) known += std::string(", ") + l.name;
  throw std::invalid_argument("profile '" + udp_profile_lidar + "' not decoded (" + known + " are)");
}

bool OusterMetadata::dualReturn() const {
  const ProfileLayout* l = layoutOf(udp_profile_lidar);
  return l && l->dual;
}

int OusterMetadata::windowColumns() const {
  return (column_window_last - column_window_first + columns_per_frame) % columns_per_frame + 1;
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
  s.columns_expected = m.windowColumns();
  const std::size_t n = static_cast<std::size_t>(s.width) * s.height;
  s.range_mm.assign(n, 0);
  s.reflectivity.assign(n, 0);
  s.nir.assign(n, 0);
  if (m.dualReturn()) {
    s.range2_mm.assign(n, 0);
    s.reflectivity2.assign(n, 0);
  }
  s.column_stamp_ns.assign(s.width, 0);
  s.column_valid.assign(s.width, 0);
  return s;
}

bool inWindow(int column, const OusterMetadata& m) {
  const int first = m.column_window_first, last = m.column_window_last;
  return first <= last ? column >= first && column <= last : column >= first || column <= last;  // a window may wrap
}

/// One beam's channel data into pixel k of the scan (bit layouts from the sensor manual:
/// ranges in mm, the 15-bit ones in 8 mm units; NIR u8 in 16ths of the u16 scale).
void decodePixel(const std::uint8_t* q, const std::string& profile, OusterScan& s, std::size_t k) {
  if (profile == "RNG19_RFL8_SIG16_NIR16") {
    s.range_mm[k] = le<std::uint32_t>(q) & 0x7ffffu;
    s.reflectivity[k] = q[4];
    s.nir[k] = le<std::uint16_t>(q + 8);
  } else if (profile == "RNG19_RFL8_SIG16_NIR16_DUAL") {
    s.range_mm[k] = le<std::uint32_t>(q) & 0x7ffffu;
    s.reflectivity[k] = q[3];
    s.range2_mm[k] = le<std::uint32_t>(q + 4) & 0x7ffffu;
    s.reflectivity2[k] = q[7];
    s.nir[k] = le<std::uint16_t>(q + 12);
  } else if (profile == "FUSA_RNG15_RFL8_NIR8_DUAL") {
    s.range_mm[k] = (le<std::uint16_t>(q) & 0x7fffu) * 8u;
    s.reflectivity[k] = q[2];
    s.nir[k] = static_cast<std::uint16_t>(q[3] << 4);
    s.range2_mm[k] = (le<std::uint16_t>(q + 4) & 0x7fffu) * 8u;
    s.reflectivity2[k] = q[6];
  } else {  // RNG15_RFL8_NIR8
    s.range_mm[k] = (le<std::uint16_t>(q) & 0x7fffu) * 8u;
    s.reflectivity[k] = q[2];
    s.nir[k] = static_cast<std::uint16_t>(q[3] << 4);
  }
}

void decodePacket(const std::uint8_t* p, const OusterMetadata& m, std::vector<OusterScan>& scans, OusterPcapStats& stats) {
  const bool legacy = isLegacy(m);
  const ProfileLayout* layout = legacy ? nullptr : layoutOf(m.udp_profile_lidar);
  const int h = m.pixels_per_column;
  const std::size_t pixel_bytes = legacy ? kLegacyPixelBytes : layout->pixel_bytes;
  const std::size_t col_bytes = legacy ? kLegacyColHeader + h * kLegacyPixelBytes + 4 : kColHeaderBytes + pixel_bytes * h;
  const std::uint8_t* cols = legacy ? p : p + kHeaderBytes;
  for (int c = 0; c < m.columns_per_packet; ++c) {
    const std::uint8_t* col = cols + c * col_bytes;
    const auto stamp = le<std::uint64_t>(col);
    const auto mid = le<std::uint16_t>(col + 8);
    // The frame id only tells frames apart: the functional-safety header's 32 bits wrap into an int.
    const int frame = legacy ? le<std::uint16_t>(col + 10)
                             : layout->fusa ? static_cast<int>(le<std::uint32_t>(p + 4)) : le<std::uint16_t>(p + 2);
    const bool valid = legacy ? le<std::uint32_t>(col + col_bytes - 4) == 0xffffffffu
                              : (le<std::uint16_t>(col + 10) & 1u) != 0;
    if (mid >= m.columns_per_frame) continue;  // corrupt measurement id
    if (scans.empty() || scans.back().frame_id != frame) scans.push_back(emptyScan(frame, m));
    OusterScan& s = scans.back();
    if (!valid || s.column_valid[mid]) continue;
    if (!inWindow(mid, m)) {
      ++stats.out_of_window;
      continue;
    }
    s.column_valid[mid] = 1;
    s.column_stamp_ns[mid] = stamp;
    ++s.columns_received;
    const std::uint8_t* px = col + (legacy ? kLegacyColHeader : kColHeaderBytes);
    for (int r = 0; r < h; ++r) {
      const std::size_t k = static_cast<std::size_t>(r) * s.width + mid;
      const std::uint8_t* q = px + r * pixel_bytes;
      if (legacy) {
        s.range_mm[k] = le<std::uint32_t>(q) & 0x000fffffu;
        s.reflectivity[k] = le<std::uint16_t>(q + 4);
        s.nir[k] = le<std::uint16_t>(q + 8);
      } else {
        decodePixel(q, m.udp_profile_lidar, s, k);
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

bool decodeOusterLidarPacket(const std::uint8_t* payload, std::size_t size, const OusterMetadata& meta, std::vector<OusterScan>& scans,
                             OusterPcapStats* stats) {
  OusterPcapStats local;
  OusterPcapStats& st = stats ? *stats : local;
  if (size != meta.lidarPacketSize()) {
    ++st.bad_size_packets;
    return false;
  }
  ++st.lidar_packets;
  decodePacket(payload, meta, scans, st);
  return true;
}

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
    } else {
      decodeOusterLidarPacket(payload, len, meta, scans, &stats);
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

core::PointCloud ousterToCloud(const OusterScan& scan, const OusterMetadata& meta, bool second_return) {
  if (second_return && scan.range2_mm.size() != scan.range_mm.size()) {
    throw std::invalid_argument("ousterToCloud: the scan has no second return (profile " + meta.udp_profile_lidar + ")");
  }
  const std::vector<std::uint32_t>& range = second_return ? scan.range2_mm : scan.range_mm;
  const std::vector<std::uint16_t>& reflectivity = second_return ? scan.reflectivity2 : scan.reflectivity;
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
      if (range[k] == 0) continue;
      const double rr = range[k] - n;
      const double theta_a = -2.0 * M_PI * meta.beam_azimuth_deg[r] / 360.0;
      const double phi = 2.0 * M_PI * meta.beam_altitude_deg[r] / 360.0;
      const Eigen::Vector3d p_lidar_mm(rr * std::cos(theta_e + theta_a) * std::cos(phi) + n * std::cos(theta_e),
                                       rr * std::sin(theta_e + theta_a) * std::cos(phi) + n * std::sin(theta_e),
                                       rr * std::sin(phi));
      const Eigen::Vector3d p_sensor_m = (R * p_lidar_mm + t) * 1e-3;
      cloud.push_back(p_sensor_m.cast<float>(), dt, reflectivity[k], static_cast<std::uint16_t>(r));
    }
  }
  return cloud;
}

}  // namespace semfuse::io
