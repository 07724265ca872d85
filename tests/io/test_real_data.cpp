// Tests on the real recordings in ../shared/data; each skips cleanly where it is absent.
#include <gtest/gtest.h>

#include <cmath>
#include <map>

#include "semfuse/core/label_space.hpp"
#include "semfuse/geometry/pinhole_camera.hpp"
#include "semfuse/io/image_io.hpp"
#include "semfuse/io/kitti.hpp"
#include "semfuse/io/ouster.hpp"
#include "test_utils/test_utils.hpp"

namespace semfuse::io {
namespace {

TEST(RealData, KittiScanProjectsIntoItsCarBoxes) {
  SEMFUSE_REQUIRE_SHARED_DATA(data);
  const auto dir = data / "kitti_object_000008";
  const auto cloud = readKittiBin(dir / "velodyne" / "000008.bin");
  ASSERT_EQ(cloud.size(), 17238u);
  const auto calib = KittiCalib::read(dir / "calib" / "000008.txt");
  const auto objects = readKittiObjects(dir / "label_2" / "000008.txt");
  const cv::Mat image = readImage(dir / "image_2" / "000008.png");
  // P2 = K [I | t]: the left colour camera, offset from the rectified reference camera.
  const Eigen::Matrix<double, 3, 4> P2 = calib.matrix3x4("P2");
  const Eigen::Matrix3d K = P2.leftCols<3>();
  const Eigen::Vector3d t_C2_rect = K.inverse() * P2.col(3);
  geometry::PinholeIntrinsics k;
  k.width = image.cols;
  k.height = image.rows;
  k.fx = K(0, 0);
  k.fy = K(1, 1);
  k.cx = K(0, 2);
  k.cy = K(1, 2);
  const geometry::PinholeCamera cam(k);
  const Eigen::Matrix4d T_rect_velo = calib.veloToRectCam();

  int cars = 0;
  for (const auto& car : objects) {
    if (car.type != "Car") continue;
    ++cars;
    std::size_t inside_3d = 0, inside_2d = 0;
    for (const auto& p : cloud.positions) {
      const Eigen::Vector3d p_rect = (T_rect_velo * p.cast<double>().homogeneous()).head<3>();
      if (!car.contains(p_rect)) continue;
      ++inside_3d;
      const auto uv = cam.project(p_rect + t_C2_rect);
      // Boxes are clipped to the image and given in whole pixels: allow one pixel.
      if (uv && uv->x() >= car.box.x_min - 1 && uv->x() <= car.box.x_max + 1 &&
          uv->y() >= car.box.y_min - 1 && uv->y() <= car.box.y_max + 1) {
        ++inside_2d;
      }
    }
    ASSERT_GT(inside_3d, 10u) << "car at z = " << car.location.z();
    EXPECT_GE(static_cast<double>(inside_2d) / inside_3d, 0.9)
        << "car at z = " << car.location.z() << ": " << inside_2d << " of " << inside_3d;
  }
  EXPECT_EQ(cars, 6);
}

TEST(RealData, SemanticKittiLabelHistogram) {
  SEMFUSE_REQUIRE_SHARED_DATA(data);
  const auto dir = data / "semantickitti_seq01";
  const auto cloud = readKittiBin(dir / "velodyne" / "000000.bin");
  const auto labels = readKittiLabels(dir / "labels" / "000000.label", cloud.size());
  ASSERT_EQ(labels.size(), 90404u);
  const auto space = core::LabelSpace::semfuse15();
  const auto& map = space.mapping("semantickitti");
  std::map<std::string, std::size_t> hist;
  for (const auto& l : labels) ++hist[space.nameOf(map.map(l.semantic))];
  EXPECT_EQ(hist["road"], 26387u);
  EXPECT_EQ(hist["terrain"], 34534u);
  EXPECT_EQ(hist["vegetation"], 16894u);
  EXPECT_EQ(hist["car"], 321u);
}

/// Every point of `cloud` (the returns of `range`, by column then beam) lies at its measured
/// range from the lidar origin, give or take the beam origin offset.
void expectPointsAtTheirRanges(const core::PointCloud& cloud, const OusterScan& s, const std::vector<std::uint32_t>& range,
                               const OusterMetadata& meta) {
  const Eigen::Vector3d origin = meta.lidar_to_sensor.topRightCorner<3, 1>() * 1e-3;
  std::vector<double> ranges;
  for (int c = 0; c < s.width; ++c)
    for (int r = 0; r < s.height; ++r)
      if (const auto rm = range[static_cast<std::size_t>(r) * s.width + c]) ranges.push_back(rm * 1e-3);
  ASSERT_EQ(cloud.size(), ranges.size());
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const double d = (cloud.positions[i].cast<double>() - origin).norm();
    ASSERT_NEAR(d, ranges[i], 0.001 * meta.lidar_origin_to_beam_origin_mm + 0.005) << "point " << i;
  }
}

TEST(RealData, OusterOs0FrameDecodes) {
  SEMFUSE_REQUIRE_SHARED_DATA(data);
  const auto dir = data / "ouster_os0_128";
  const auto meta = OusterMetadata::read(dir / "OS-0-128-U1_v2.3.0_1024x10.json");
  EXPECT_EQ(meta.udp_profile_lidar, "RNG15_RFL8_NIR8");
  OusterPcapStats stats;
  const auto scans = readOusterPcap(dir / "OS-0-128-U1_v2.3.0_1024x10.pcap", meta, &stats);
  EXPECT_EQ(stats.lidar_packets, 64u);  // 1024 columns / 16 per packet
  EXPECT_EQ(stats.bad_size_packets, 0u);
  ASSERT_EQ(scans.size(), 1u);
  const OusterScan& s = scans[0];
  EXPECT_TRUE(s.complete());
  const double valid = static_cast<double>(s.validReturns()) / (1024.0 * 128.0);
  EXPECT_NEAR(valid, 0.74, 0.01);  // the data README: ~74 % valid returns
  // Column stamps: one frame at 10 Hz, columns evenly spaced by 100 ms / 1024.
  const double span_s = (s.column_stamp_ns[1023] - s.column_stamp_ns[0]) * 1e-9;
  EXPECT_NEAR(span_s, 0.1 * 1023 / 1024, 2e-3);
  const auto cloud = ousterToCloud(s, meta);
  ASSERT_EQ(cloud.size(), s.validReturns());
  expectPointsAtTheirRanges(cloud, s, s.range_mm, meta);
  // Destaggering aligns the beams in azimuth: neighbouring rows then agree far better.
  auto rowDiff = [&](const std::vector<std::uint32_t>& img) {
    double sum = 0;
    std::size_t n = 0;
    for (int r = 0; r + 1 < s.height; ++r)
      for (int c = 0; c < s.width; ++c) {
        const auto a = img[r * s.width + c], b = img[(r + 1) * s.width + c];
        if (a && b) {
          sum += std::abs(static_cast<double>(a) - b);
          ++n;
        }
      }
    return sum / n;
  };
  EXPECT_LT(rowDiff(destagger(s.range_mm, meta)), 0.5 * rowDiff(s.range_mm));
}

TEST(RealData, OusterFirmwareDefaultAndFunctionalSafetyProfiles) {
  SEMFUSE_REQUIRE_SHARED_DATA(data);
  const auto dir = data / "ouster_more";
  // OS-2-128, firmware 2.3, the single-return profile RNG19_RFL8_SIG16_NIR16: a whole frame.
  const auto os2 = OusterMetadata::read(dir / "OS-2-128-U1_v2.3.0_1024x10.json");
  EXPECT_EQ(os2.udp_profile_lidar, "RNG19_RFL8_SIG16_NIR16");
  OusterPcapStats stats;
  const auto frames = readOusterPcap(dir / "OS-2-128-U1_v2.3.0_1024x10.pcap", os2, &stats);
  EXPECT_EQ(stats.lidar_packets, 64u);
  EXPECT_EQ(stats.bad_size_packets, 0u);
  ASSERT_EQ(frames.size(), 1u);
  EXPECT_TRUE(frames[0].complete());
  EXPECT_NEAR(static_cast<double>(frames[0].validReturns()) / (1024.0 * 128.0), 0.913, 0.01);
  expectPointsAtTheirRanges(ousterToCloud(frames[0], os2), frames[0], frames[0].range_mm, os2);
  // OS-1-128, firmware 3.1 (the nested metadata), FUSA_RNG15_RFL8_NIR8_DUAL: 8 packets of
  // one frame, both returns.
  const auto os1 = OusterMetadata::read(dir / "OS-1-128_767798045_1024x10_20230712_120049.json");
  EXPECT_EQ(os1.prod_line, "OS-1-128");
  EXPECT_TRUE(os1.dualReturn());
  EXPECT_DOUBLE_EQ(os1.lidar_origin_to_beam_origin_mm, 16.721);
  const auto part = readOusterPcap(dir / "OS-1-128_767798045_1024x10_20230712_120049.pcap", os1, &stats);
  ASSERT_EQ(part.size(), 1u);
  EXPECT_EQ(part[0].columns_received, 128);  // 8 packets of 16 columns
  EXPECT_FALSE(part[0].complete());
  const auto first = ousterToCloud(part[0], os1), second = ousterToCloud(part[0], os1, true);
  expectPointsAtTheirRanges(first, part[0], part[0].range_mm, os1);
  expectPointsAtTheirRanges(second, part[0], part[0].range2_mm, os1);
  EXPECT_GT(first.size(), 10000u);
  EXPECT_LT(second.size(), first.size() / 4);  // a second return is the exception
}

TEST(RealData, TruncatedPcapIsAnErrorNamingThePacket) {
  SEMFUSE_REQUIRE_SHARED_DATA(data);
  const auto dir = data / "ouster_os0_128";
  const auto meta = OusterMetadata::read(dir / "OS-0-128-U1_v2.3.0_1024x10.json");
  test::TempDir tmp;
  std::filesystem::copy_file(dir / "OS-0-128-U1_v2.3.0_1024x10.pcap", tmp / "cut.pcap");
  test::truncateFile(tmp / "cut.pcap", 300000);
  SEMFUSE_EXPECT_THROW_WITH(readOusterPcap(tmp / "cut.pcap", meta), "after packet");
}

}  // namespace
}  // namespace semfuse::io
