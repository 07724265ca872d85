#include <gtest/gtest.h>

#include <cstring>
#include <functional>
#include <opencv2/core.hpp>

#include "semfuse/io/file_util.hpp"
#include "semfuse/io/image_io.hpp"
#include "semfuse/io/ouster.hpp"
#include "test_utils/test_utils.hpp"

namespace semfuse::io {
namespace {

using test::TempDir;

TEST(ImageIo, SixteenBitPngRoundTripAndBadFiles) {
  TempDir dir;
  cv::Mat depth(48, 64, CV_16UC1);
  for (int v = 0; v < depth.rows; ++v)
    for (int u = 0; u < depth.cols; ++u) depth.at<std::uint16_t>(v, u) = static_cast<std::uint16_t>(1000 * v + u);
  writeImage(dir / "depth.png", depth);
  const cv::Mat back = readImage(dir / "depth.png");
  ASSERT_EQ(back.type(), CV_16UC1);
  EXPECT_EQ(cv::norm(back, depth, cv::NORM_INF), 0.0);
  test::writeBytes(dir / "broken.png", "\x89PNG\r\n\x1a\n garbage");
  SEMFUSE_EXPECT_THROW_WITH(readImage(dir / "broken.png"), "broken.png");
  SEMFUSE_EXPECT_THROW_WITH(readImage(dir / "none.png"), "no such image file");
  SEMFUSE_EXPECT_THROW_WITH(writeImage(dir / "x.png", cv::Mat()), "empty image");
  SEMFUSE_EXPECT_THROW_WITH(writeImage(dir / "x.unknownext", depth), "cannot encode");
}

std::string metadataJson(const std::string& altitudes, const std::string& shifts) {
  return R"({"lidar_mode": "512x10", "prod_line": "OS-0-32",
    "beam_altitude_angles": )" + altitudes + R"(, "beam_azimuth_angles": [0, 0, 0],
    "lidar_origin_to_beam_origin_mm": 27.67,
    "lidar_to_sensor_transform": [-1,0,0,0, 0,-1,0,0, 0,0,1,36.18, 0,0,0,1],
    "data_format": {"columns_per_frame": 512, "columns_per_packet": 16, "pixels_per_column": 3,
      "pixel_shift_by_row": )" + shifts + R"(, "udp_profile_lidar": "RNG15_RFL8_NIR8",
      "column_window": [0, 511]}})";
}

TEST(OusterMetadata, ReadsAndChecksFields) {
  TempDir dir;
  atomicWriteText(dir / "m.json", metadataJson("[10, 0, -10]", "[6, 3, 0]"));
  const auto m = OusterMetadata::read(dir / "m.json");
  EXPECT_EQ(m.columns_per_frame, 512);
  EXPECT_EQ(m.lidarPacketSize(), 32u + 16u * (12u + 4u * 3u) + 32u);
  EXPECT_DOUBLE_EQ(m.frameRateHz(), 10.0);
  EXPECT_NEAR(m.projectionConfig().beam_elevations_rad[0], 10 * M_PI / 180, 1e-12);
  atomicWriteText(dir / "m.json", metadataJson("[10, 0]", "[6, 3, 0]"));
  SEMFUSE_EXPECT_THROW_WITH(OusterMetadata::read(dir / "m.json"), "pixels_per_column (3)");
  atomicWriteText(dir / "m.json", R"({"lidar_mode": "1024x10"})");
  SEMFUSE_EXPECT_THROW_WITH(OusterMetadata::read(dir / "m.json"), "'beam_altitude_angles' missing");
  atomicWriteText(dir / "m.json", "{ not json");
  SEMFUSE_EXPECT_THROW_WITH(OusterMetadata::read(dir / "m.json"), "invalid JSON");
}

/// The same sensor in the nested layout of firmware 2.4 and 3.x, with `profile`, `window`
/// and, unless empty, the beam-origin field `origin`.
std::string nestedMetadataJson(const std::string& profile, const std::string& window, const std::string& origin) {
  return R"({"sensor_info": {"prod_line": "OS-0-32", "image_rev": "ousteros-image-prod-aries-v3.0.1"},
    "config_params": {"lidar_mode": "512x10", "udp_port_lidar": 7502, "udp_profile_lidar": ")" + profile + R"("},
    "beam_intrinsics": {"beam_altitude_angles": [10, 0, -10], "beam_azimuth_angles": [0, 0, 0])" + origin + R"(},
    "lidar_intrinsics": {"lidar_to_sensor_transform": [-1,0,0,0, 0,-1,0,0, 0,0,1,36.18, 0,0,0,1]},
    "lidar_data_format": {"columns_per_frame": 512, "columns_per_packet": 16, "pixels_per_column": 3,
      "pixel_shift_by_row": [6, 3, 0], "udp_profile_lidar": ")" + profile + R"(", "column_window": )" + window + "}}";
}

TEST(OusterMetadata, NumbersOutOfTheirTypesRangeAreErrors) {
  // The fuzzer's find: 1e103 where an int belongs was converted (undefined behaviour).
  TempDir dir;
  std::string j = nestedMetadataJson("LEGACY", "[0, 511]", "");
  j.replace(j.find("\"columns_per_packet\": 16"), 24, "\"columns_per_packet\": 1e103");
  atomicWriteText(dir / "big.json", j);
  SEMFUSE_EXPECT_THROW_WITH(OusterMetadata::read(dir / "big.json"), "'lidar_data_format.columns_per_packet': 1e+103 is not a whole number in range");
  j = nestedMetadataJson("LEGACY", "[0, 511.5]", "");
  atomicWriteText(dir / "half.json", j);
  SEMFUSE_EXPECT_THROW_WITH(OusterMetadata::read(dir / "half.json"), "'lidar_data_format.column_window[1]': 511.5 is not a whole number");
  j = nestedMetadataJson("LEGACY", "[0, \"x\"]", "");
  atomicWriteText(dir / "text.json", j);
  SEMFUSE_EXPECT_THROW_WITH(OusterMetadata::read(dir / "text.json"), "'lidar_data_format.column_window[1]': not a number");
}

TEST(OusterMetadata, NestedLayoutProfilesAndDefaults) {
  TempDir dir;
  atomicWriteText(dir / "n.json", nestedMetadataJson("RNG19_RFL8_SIG16_NIR16", "[0, 511]", R"(, "lidar_origin_to_beam_origin_mm": 27.67)"));
  const auto m = OusterMetadata::read(dir / "n.json");
  EXPECT_EQ(m.prod_line, "OS-0-32");
  EXPECT_EQ(m.firmware, "ousteros-image-prod-aries-v3.0.1");
  EXPECT_EQ(m.lidar_mode, "512x10");
  EXPECT_EQ(m.columns_per_frame, 512);
  EXPECT_DOUBLE_EQ(m.lidar_to_sensor(2, 3), 36.18);
  EXPECT_EQ(m.pixel_shift_by_row, (std::vector<int>{6, 3, 0}));
  EXPECT_EQ(m.lidarPacketSize(), 32u + 16u * (12u + 12u * 3u) + 32u);  // 12 bytes a pixel
  EXPECT_FALSE(m.dualReturn());
  atomicWriteText(dir / "d.json", nestedMetadataJson("RNG19_RFL8_SIG16_NIR16_DUAL", "[0, 511]", ""));
  const auto d = OusterMetadata::read(dir / "d.json");
  EXPECT_EQ(d.lidarPacketSize(), 32u + 16u * (12u + 16u * 3u) + 32u);
  EXPECT_TRUE(d.dualReturn());
  EXPECT_DOUBLE_EQ(d.lidar_origin_to_beam_origin_mm, 27.67);  // no field: the OS-0's design value
  atomicWriteText(dir / "f.json", nestedMetadataJson("FUSA_RNG15_RFL8_NIR8_DUAL", "[0, 511]", ""));
  EXPECT_EQ(OusterMetadata::read(dir / "f.json").lidarPacketSize(), 32u + 16u * (12u + 8u * 3u) + 32u);
  // A window that wraps past the last column.
  atomicWriteText(dir / "w.json", nestedMetadataJson("RNG15_RFL8_NIR8", "[500, 20]", ""));
  EXPECT_EQ(OusterMetadata::read(dir / "w.json").windowColumns(), 33);
  atomicWriteText(dir / "w.json", nestedMetadataJson("RNG15_RFL8_NIR8", "[0, 512]", ""));
  SEMFUSE_EXPECT_THROW_WITH(OusterMetadata::read(dir / "w.json"), "'lidar_data_format.column_window': 512 is not a column of 512");
  atomicWriteText(dir / "p.json", nestedMetadataJson("RNG99", "[0, 511]", ""));
  SEMFUSE_EXPECT_THROW_WITH(OusterMetadata::read(dir / "p.json"), "profile 'RNG99' not decoded (LEGACY, RNG19_RFL8_SIG16_NIR16,");
  atomicWriteText(dir / "x.json", R"({"sensor_info": {}, "config_params": {"lidar_mode": "512x10"}})");
  SEMFUSE_EXPECT_THROW_WITH(OusterMetadata::read(dir / "x.json"), "'beam_intrinsics.beam_altitude_angles' missing");
  atomicWriteText(dir / "x.json", R"({"sensor_info": {}, "config_params": {"lidar_mode": "fast"}, "beam_intrinsics": {"beam_altitude_angles": [1],
    "beam_azimuth_angles": [0]}, "lidar_intrinsics": {"lidar_to_sensor_transform": [1,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1]}})");
  SEMFUSE_EXPECT_THROW_WITH(OusterMetadata::read(dir / "x.json"), "'config_params.lidar_mode': 'fast' is not COLUMNSxRATE");
}

/// One lidar packet of 16 columns from `first`, every pixel from `pixel(column, row, bytes)`.
std::vector<std::uint8_t> packet(const OusterMetadata& m, std::size_t pixel_bytes, int first, std::uint16_t frame,
                                 const std::function<void(int, int, std::uint8_t*)>& pixel) {
  std::vector<std::uint8_t> p(m.lidarPacketSize(), 0);
  std::memcpy(p.data() + 2, &frame, 2);
  const std::size_t col_bytes = 12 + pixel_bytes * 3;
  for (int c = 0; c < 16; ++c) {
    std::uint8_t* col = p.data() + 32 + c * col_bytes;
    const std::uint64_t stamp = 1000000ull * (first + c);
    const std::uint16_t mid = static_cast<std::uint16_t>(first + c), status = 1;
    std::memcpy(col, &stamp, 8);
    std::memcpy(col + 8, &mid, 2);
    std::memcpy(col + 10, &status, 2);
    for (int r = 0; r < 3; ++r) pixel(first + c, r, col + 12 + r * pixel_bytes);
  }
  return p;
}

TEST(OusterPackets, DualReturnBitLayoutAndColumnWindow) {
  TempDir dir;
  atomicWriteText(dir / "d.json", nestedMetadataJson("RNG19_RFL8_SIG16_NIR16_DUAL", "[16, 47]", R"(, "lidar_origin_to_beam_origin_mm": 27.67)"));
  const auto m = OusterMetadata::read(dir / "d.json");
  // Range 19 bits (mm) with flags above them, reflectivity in byte 3; the second return in
  // bytes 4-7; signal, signal 2 and NIR as u16 at 8, 10 and 12.
  auto pixel = [](int c, int r, std::uint8_t* q) {
    const std::uint32_t w1 = (static_cast<std::uint32_t>(400000 + 1000 * c + r)) | (0x1fu << 19) | (static_cast<std::uint32_t>(100 + r) << 24);
    const std::uint32_t w2 = static_cast<std::uint32_t>(500000 + c) | (static_cast<std::uint32_t>(7) << 24);
    const std::uint16_t nir = static_cast<std::uint16_t>(3000 + c);
    std::memcpy(q, &w1, 4);
    std::memcpy(q + 4, &w2, 4);
    std::memcpy(q + 12, &nir, 2);
  };
  std::vector<OusterScan> scans;
  OusterPcapStats stats;
  for (const int first : {0, 16, 32, 48}) {
    const auto p = packet(m, 16, first, 9, pixel);
    EXPECT_TRUE(decodeOusterLidarPacket(p.data(), p.size(), m, scans, &stats));
  }
  ASSERT_EQ(scans.size(), 1u);
  const OusterScan& s = scans[0];
  EXPECT_EQ(stats.out_of_window, 32u);  // columns 0-15 and 48-63
  EXPECT_EQ(s.columns_received, 32);
  EXPECT_TRUE(s.complete());  // the window's 32 columns
  const std::size_t k = 2u * 512u + 20u;  // row 2, column 20
  EXPECT_EQ(s.range_mm[k], 420002u);
  EXPECT_EQ(s.reflectivity[k], 102u);
  EXPECT_EQ(s.range2_mm[k], 500020u);
  EXPECT_EQ(s.reflectivity2[k], 7u);
  EXPECT_EQ(s.nir[k], 3020u);
  EXPECT_EQ(s.range_mm[2u * 512u + 5u], 0u);  // outside the window
  const auto first = ousterToCloud(s, m), second = ousterToCloud(s, m, true);
  EXPECT_EQ(first.size(), 96u);
  EXPECT_EQ(second.size(), 96u);
  EXPECT_NEAR(second.positions[0].norm(), 500.016, 0.1);  // column 16's second return, about the origin
  const auto short_packet = packet(m, 16, 0, 9, pixel);
  EXPECT_FALSE(decodeOusterLidarPacket(short_packet.data(), short_packet.size() - 1, m, scans, &stats));
  EXPECT_EQ(stats.bad_size_packets, 1u);
  atomicWriteText(dir / "s.json", nestedMetadataJson("RNG19_RFL8_SIG16_NIR16", "[0, 511]", ""));
  const auto single = OusterMetadata::read(dir / "s.json");
  std::vector<OusterScan> one;
  const auto p = packet(single, 12, 0, 3, [](int c, int, std::uint8_t* q) {
    const std::uint32_t w1 = static_cast<std::uint32_t>(300000 + c);
    std::memcpy(q, &w1, 4);
    q[4] = 55;  // reflectivity in byte 4 in the single-return layout
  });
  ASSERT_TRUE(decodeOusterLidarPacket(p.data(), p.size(), single, one));
  EXPECT_EQ(one[0].range_mm[3], 300003u);
  EXPECT_EQ(one[0].reflectivity[3], 55u);
  EXPECT_TRUE(one[0].range2_mm.empty());
  SEMFUSE_EXPECT_THROW_WITH(ousterToCloud(one[0], single, true), "no second return");
}

/// A pcap (libpcap format, Ethernet) of the given frames, written byte by byte as tcpdump would.
class PcapWriter {
 public:
  void udp(const std::vector<std::uint8_t>& payload, std::uint16_t port, bool fragment = false, std::uint8_t protocol = 17,
           bool vlan = false) {
    std::vector<std::uint8_t> f(12, 0x11);  // destination and source MAC
    if (vlan) f.insert(f.end(), {0x81, 0x00, 0x00, 0x05});
    f.insert(f.end(), {0x08, 0x00});
    const std::size_t ip_len = 20 + 8 + payload.size();
    const std::uint8_t ip[20] = {0x45, 0, static_cast<std::uint8_t>(ip_len >> 8), static_cast<std::uint8_t>(ip_len), 0, 1,
                                 static_cast<std::uint8_t>(fragment ? 0x20 : 0x40), 0, 64, protocol, 0, 0, 10, 5, 5, 1, 10, 5, 5, 2};
    f.insert(f.end(), ip, ip + 20);
    const std::size_t udp_len = 8 + payload.size();
    const std::uint8_t udp[8] = {0x1d, 0x4c, static_cast<std::uint8_t>(port >> 8), static_cast<std::uint8_t>(port),
                                 static_cast<std::uint8_t>(udp_len >> 8), static_cast<std::uint8_t>(udp_len), 0, 0};
    f.insert(f.end(), udp, udp + 8);
    f.insert(f.end(), payload.begin(), payload.end());
    frames_.push_back(std::move(f));
  }
  void write(const std::filesystem::path& path) const {
    std::string bytes;
    const auto put = [&](std::uint32_t v, int n) { bytes.append(reinterpret_cast<const char*>(&v), n); };
    put(0xa1b2c3d4u, 4), put(2, 2), put(4, 2), put(0, 4), put(0, 4), put(65535, 4), put(1, 4);  // v2.4, Ethernet
    for (std::size_t i = 0; i < frames_.size(); ++i) {
      put(static_cast<std::uint32_t>(i), 4), put(0, 4);
      put(static_cast<std::uint32_t>(frames_[i].size()), 4), put(static_cast<std::uint32_t>(frames_[i].size()), 4);
      bytes.append(frames_[i].begin(), frames_[i].end());
    }
    test::writeBytes(path, bytes);
  }

 private:
  std::vector<std::vector<std::uint8_t>> frames_;
};

TEST(OusterPcap, EveryKindOfBadPacketIsCountedAndSkipped) {
  TempDir dir;
  atomicWriteText(dir / "m.json", metadataJson("[10, 0, -10]", "[6, 3, 0]"));  // RNG15_RFL8_NIR8, 512 x 3, port 7502
  const auto m = OusterMetadata::read(dir / "m.json");
  const auto pixel = [](int c, int r, std::uint8_t* q) {
    const auto v = static_cast<std::uint16_t>(100 + c + 1000 * r);  // range (100 + c + 1000 r) * 8 mm
    std::memcpy(q, &v, 2);
  };
  const auto lidar = [&](int first, std::uint16_t frame) { return packet(m, 4, first, frame, pixel); };
  const std::size_t col_bytes = 12 + 4 * 3;
  PcapWriter w;
  w.udp(lidar(0, 9), 7502);                      // frame 9, columns 0-15
  w.udp(lidar(16, 9), 7502);                     // columns 16-31
  auto short_payload = lidar(32, 9);
  short_payload.resize(short_payload.size() - 8);
  w.udp(short_payload, 7502);                    // wrong size: bad_size_packets
  w.udp(lidar(32, 9), 7502, /*fragment=*/true);  // an IP fragment
  w.udp(lidar(32, 9), 7503);                     // the IMU port: other
  w.udp(lidar(32, 9), 7502, false, /*TCP*/ 6);   // not UDP: other
  auto bad_ids = lidar(48, 9);
  for (int c = 0; c < 16; ++c) {
    const std::uint16_t mid = 600;  // beyond the 512 columns
    std::memcpy(bad_ids.data() + 32 + c * col_bytes + 8, &mid, 2);
  }
  w.udp(bad_ids, 7502);
  auto invalid = lidar(64, 9);
  for (int c = 0; c < 16; ++c) invalid[32 + c * col_bytes + 10] = 0;  // status: column not valid
  w.udp(invalid, 7502);
  auto duplicate = lidar(0, 9);
  for (int c = 0; c < 16; ++c) duplicate[32 + c * col_bytes + 12] = 0xee;  // other ranges: must not replace the first
  w.udp(duplicate, 7502);
  w.udp(lidar(0, 10), 7502);                     // frame 10 starts a new scan
  w.udp(lidar(16, 10), 7502, false, 17, /*vlan=*/true);
  w.write(dir / "t.pcap");

  OusterPcapStats stats;
  const auto scans = readOusterPcap(dir / "t.pcap", m, &stats);
  EXPECT_EQ(stats.packets, 11u);
  EXPECT_EQ(stats.lidar_packets, 7u);  // the good ones, bad ids, invalid columns, the duplicate, frame 10's two
  EXPECT_EQ(stats.bad_size_packets, 1u);
  EXPECT_EQ(stats.fragments, 1u);
  EXPECT_EQ(stats.other_packets, 2u);
  EXPECT_EQ(stats.out_of_window, 0u);
  ASSERT_EQ(scans.size(), 2u);
  EXPECT_EQ(scans[0].frame_id, 9);
  EXPECT_EQ(scans[1].frame_id, 10);
  EXPECT_EQ(scans[0].columns_received, 32);  // 0-31: not the bad ids, the invalid ones or the duplicates
  EXPECT_EQ(scans[1].columns_received, 32);
  EXPECT_FALSE(scans[0].complete());
  for (int c = 0; c < 80; ++c) EXPECT_EQ(scans[0].column_valid[c] != 0, c < 32) << c;
  EXPECT_EQ(scans[0].range_mm[5], (100u + 5u) * 8u);            // row 0, column 5: the first packet's, not the duplicate's
  EXPECT_EQ(scans[0].range_mm[2 * 512 + 20], (100u + 20u + 2000u) * 8u);
  EXPECT_EQ(scans[0].column_stamp_ns[20], 20000000u);
  EXPECT_EQ(scans[1].range_mm[512 + 17], (100u + 17u + 1000u) * 8u);  // through the VLAN tag
  EXPECT_EQ(ousterToCloud(scans[0], m).size(), 96u);  // 32 columns x 3 beams

  test::writeBytes(dir / "cut.pcap", io::readTextFile(dir / "t.pcap").substr(0, 600));  // the second packet cut short
  OusterPcapStats cut_stats;
  SEMFUSE_EXPECT_THROW_WITH(readOusterPcap(dir / "cut.pcap", m, &cut_stats), "cut.pcap: after packet 1");
}

TEST(OusterDestagger, ShiftsEachRowByItsOffset) {
  TempDir dir;
  atomicWriteText(dir / "m.json", metadataJson("[10, 0, -10]", "[6, 3, 0]"));
  const auto m = OusterMetadata::read(dir / "m.json");
  std::vector<std::uint16_t> img(3 * 512, 0);
  for (int r = 0; r < 3; ++r) img[r * 512 + 510] = static_cast<std::uint16_t>(r + 1);
  const auto d = destagger(img, m);
  EXPECT_EQ(d[0 * 512 + 4], 1);    // (510 + 6) mod 512
  EXPECT_EQ(d[1 * 512 + 1], 2);    // (510 + 3) mod 512
  EXPECT_EQ(d[2 * 512 + 510], 3);  // no shift
  EXPECT_THROW(destagger(std::vector<std::uint16_t>(10), m), std::invalid_argument);
}

}  // namespace
}  // namespace semfuse::io
