#include <gtest/gtest.h>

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
