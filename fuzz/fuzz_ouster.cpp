// libFuzzer target: the Ouster readers on arbitrary bytes. The first byte picks what the rest
// is: 0 the metadata JSON, 1 a pcap capture (decoded with fixed metadata of each profile),
// else one lidar UDP payload for each profile's metadata: as it is (mostly a wrong size,
// which must be refused) and cut or zero-padded to the profile's packet size (so that the
// fuzzer explores the packet's contents).
#include <vector>

#include "fuzz_input.hpp"
#include "semfuse/io/file_util.hpp"
#include "semfuse/io/ouster.hpp"

namespace io = semfuse::io;

namespace {

/// Metadata of a small OS-0-32-like sensor (16 columns a packet, 3 beams), nested layout.
const std::vector<io::OusterMetadata>& metadata() {
  static const std::vector<io::OusterMetadata> all = [] {
    std::vector<io::OusterMetadata> m;
    for (const char* profile : {"LEGACY", "RNG19_RFL8_SIG16_NIR16", "RNG19_RFL8_SIG16_NIR16_DUAL", "RNG15_RFL8_NIR8"}) {
      const std::string json = std::string(R"({"sensor_info": {"prod_line": "OS-0-32"},
        "config_params": {"lidar_mode": "512x10", "udp_port_lidar": 7502, "udp_profile_lidar": ")") + profile + R"("},
        "beam_intrinsics": {"beam_altitude_angles": [10, 0, -10], "beam_azimuth_angles": [0, 0, 0], "lidar_origin_to_beam_origin_mm": 27.67},
        "lidar_intrinsics": {"lidar_to_sensor_transform": [-1,0,0,0, 0,-1,0,0, 0,0,1,36.18, 0,0,0,1]},
        "lidar_data_format": {"columns_per_frame": 512, "columns_per_packet": 16, "pixels_per_column": 3,
          "pixel_shift_by_row": [6, 3, 0], "udp_profile_lidar": ")" + profile + R"(", "column_window": [0, 511]}})";
      const auto p = std::filesystem::temp_directory_path() / ("semfuse-fuzz-meta-" + std::string(profile) + ".json");
      io::atomicWriteText(p, json);
      m.push_back(io::OusterMetadata::read(p));
    }
    return m;
  }();
  return all;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  try {
    if (data[0] == 0) {
      const io::OusterMetadata m = io::OusterMetadata::read(semfuse::fuzz::inputFile(data + 1, size - 1, ".json"));
      (void)m;
    } else if (data[0] == 1) {
      const auto path = semfuse::fuzz::inputFile(data + 1, size - 1, ".pcap");
      for (const auto& m : metadata()) {
        try {
          for (const auto& scan : io::readOusterPcap(path, m)) (void)io::ousterToCloud(scan, m);
        } catch (const std::exception&) {
        }
      }
    } else {
      for (const auto& m : metadata()) {
        std::vector<io::OusterScan> scans;
        io::decodeOusterLidarPacket(data + 1, size - 1, m, scans);
        std::vector<std::uint8_t> packet(data + 1, data + size);
        packet.resize(m.lidarPacketSize(), 0);
        for (int k = 0; k < 2; ++k) io::decodeOusterLidarPacket(packet.data(), packet.size(), m, scans);  // two: a frame change
        for (const auto& s : scans) (void)io::ousterToCloud(s, m);
      }
    }
  } catch (const std::exception&) {
  }
  return 0;
}
