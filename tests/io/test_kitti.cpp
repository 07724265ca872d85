#include <gtest/gtest.h>

#include <fstream>
#include <limits>

#include "semfuse/io/file_util.hpp"
#include "semfuse/io/kitti.hpp"
#include "test_utils/test_utils.hpp"

namespace semfuse::io {
namespace {

using test::TempDir;

core::PointCloud someCloud(std::size_t n) {
  core::PointCloud c;
  for (std::size_t i = 0; i < n; ++i) {
    c.push_back(Eigen::Vector3f(0.5f * i, -1.0f * i, 0.25f), 0.0f, 0.01f * i, 0);
  }
  return c;
}

TEST(KittiBin, RoundTripAndMalformedFiles) {
  TempDir dir;
  const auto path = dir / "000000.bin";
  writeKittiBin(path, someCloud(100));
  const core::PointCloud back = readKittiBin(path);
  ASSERT_EQ(back.size(), 100u);
  EXPECT_EQ(back.positions[7], Eigen::Vector3f(3.5f, -7.0f, 0.25f));
  EXPECT_FLOAT_EQ(back.intensity[9], 0.09f);
  test::truncateFile(path, 100 * 16 - 5);
  SEMFUSE_EXPECT_THROW_WITH(readKittiBin(path), "not a multiple of 16");
  core::PointCloud bad = someCloud(3);
  bad.positions[2].z() = std::numeric_limits<float>::infinity();
  EXPECT_THROW(writeKittiBin(path, bad), std::invalid_argument);
  const float raw[8] = {1, 2, 3, 4, std::numeric_limits<float>::quiet_NaN(), 0, 0, 0};
  atomicWriteBytes(path, raw, sizeof(raw));
  SEMFUSE_EXPECT_THROW_WITH(readKittiBin(path), "byte offset 16");
  SEMFUSE_EXPECT_THROW_WITH(readKittiBin(dir / "missing.bin"), "missing.bin");
}

TEST(KittiLabels, InstanceBitsRoundTripAndCountsMustMatch) {
  TempDir dir;
  const auto path = dir / "000000.label";
  writeKittiLabels(path, {{40, 0}, {10, 7}, {254, 65535}});
  const auto labels = readKittiLabels(path, 3);
  ASSERT_EQ(labels.size(), 3u);
  EXPECT_EQ(labels[1].semantic, 10);
  EXPECT_EQ(labels[1].instance, 7);
  EXPECT_EQ(labels[2].raw(), (65535u << 16) | 254u);
  SEMFUSE_EXPECT_THROW_WITH(readKittiLabels(path, 4), "3 labels for a scan of 4 points");
  test::writeBytes(path, "abcdef");
  SEMFUSE_EXPECT_THROW_WITH(readKittiLabels(path), "multiple of 4");
}

TEST(KittiPosesTimes, RoundTripAndErrorsNameTheLine) {
  TempDir dir;
  const std::vector<geometry::SE3> poses = {
      geometry::SE3(), geometry::SE3::fromYawPitchRoll(0.3, -0.1, 0.05, {1.5, -2.0, 0.25})};
  writeKittiPoses(dir / "poses.txt", poses);
  const auto back = readKittiPoses(dir / "poses.txt");
  ASSERT_EQ(back.size(), 2u);
  EXPECT_TRUE(back[1].matrix().isApprox(poses[1].matrix(), 1e-10));
  test::writeBytes(dir / "poses.txt", "1 0 0 0 0 1 0 0 0 0 1 0\n1 0 0 0 0 1 0 0 0 0 1\n");
  SEMFUSE_EXPECT_THROW_WITH(readKittiPoses(dir / "poses.txt"), "line 2: 11 values");
  test::writeBytes(dir / "poses.txt", "1 0 0 0 0 1 0 0 0 0 1 nan\n");
  SEMFUSE_EXPECT_THROW_WITH(readKittiPoses(dir / "poses.txt"), "not finite");
  test::writeBytes(dir / "poses.txt", "1 0 0 0 0 1 0 0 0 0 x 0\n");
  SEMFUSE_EXPECT_THROW_WITH(readKittiPoses(dir / "poses.txt"), "line 1, value 11");

  writeKittiTimes(dir / "times.txt", {0.0, 0.1, 0.2});
  EXPECT_EQ(readKittiTimes(dir / "times.txt").size(), 3u);
  EXPECT_NEAR(readKittiTimes(dir / "times.txt")[2], 0.2, 1e-9);
  test::writeBytes(dir / "times.txt", "0.0\n0.2\n0.1\n");
  SEMFUSE_EXPECT_THROW_WITH(readKittiTimes(dir / "times.txt"), "line 3");
}

TEST(KittiCalib, OdometryAndObjectLayouts) {
  TempDir dir;
  test::writeBytes(dir / "calib.txt",
                   "P0: 718.8 0 607.2 0 0 718.8 185.2 0 0 0 1 0\n"
                   "Tr: 0 -1 0 0.1 0 0 -1 0.2 1 0 0 0.3\n");
  const auto odo = KittiCalib::read(dir / "calib.txt");
  EXPECT_DOUBLE_EQ(odo.matrix3x4("P0")(1, 2), 185.2);
  const Eigen::Matrix4d T = odo.veloToRectCam();
  EXPECT_TRUE((T * Eigen::Vector4d(1, 0, 0, 1)).isApprox(Eigen::Vector4d(0.1, 0.2, 1.3, 1)));
  SEMFUSE_EXPECT_THROW_WITH(odo.matrix3x3("P0"), "needs 9");
  SEMFUSE_EXPECT_THROW_WITH(odo.values("R0_rect"), "'R0_rect' missing");
  odo.write(dir / "copy.txt");
  EXPECT_TRUE(KittiCalib::read(dir / "copy.txt").matrix3x4("Tr").isApprox(odo.matrix3x4("Tr")));
  test::writeBytes(dir / "bad.txt", "P0 1 2 3\n");
  SEMFUSE_EXPECT_THROW_WITH(KittiCalib::read(dir / "bad.txt"), "line 1: expected 'KEY: values'");
  test::writeBytes(dir / "bad.txt", "P0: 1 2\nP0: 3 4\n");
  SEMFUSE_EXPECT_THROW_WITH(KittiCalib::read(dir / "bad.txt"), "twice");
}

TEST(KittiObjects, RoundTripAndBoxContainment) {
  TempDir dir;
  KittiObject car;
  car.type = "Car";
  car.box = {100, 150, 300, 260};
  car.dimensions_hwl = {1.5, 1.6, 4.0};
  car.location = {2.0, 1.7, 10.0};
  car.rotation_y = M_PI / 2;  // length along the camera z axis
  writeKittiObjects(dir / "label.txt", {car});
  const auto back = readKittiObjects(dir / "label.txt");
  ASSERT_EQ(back.size(), 1u);
  EXPECT_EQ(back[0].type, "Car");
  EXPECT_FLOAT_EQ(back[0].box.x_max, 300.0f);
  EXPECT_TRUE(back[0].contains({2.0, 1.0, 11.9}));   // inside along its length
  EXPECT_FALSE(back[0].contains({2.0, 1.0, 12.1}));  // beyond the front
  EXPECT_FALSE(back[0].contains({2.0, 1.8, 10.0}));  // below its bottom
  EXPECT_FALSE(back[0].contains({3.0, 1.0, 10.0}));  // beyond its half width
  test::writeBytes(dir / "bad.txt", "Car 0 0 0 1 2 3\n");
  SEMFUSE_EXPECT_THROW_WITH(readKittiObjects(dir / "bad.txt"), "line 1: 7 fields");
}

TEST(AtomicWrite, AFailedWriteLeavesTheOldFileAndNoTemporary) {
  TempDir dir;
  const auto path = dir / "result.txt";
  atomicWriteText(path, "old");
  EXPECT_THROW(atomicWrite(path,
                           [](std::ostream& out) {
                             out << "partial";
                             throw std::runtime_error("interrupted");
                           }),
               std::runtime_error);
  EXPECT_EQ(readTextFile(path), "old");
  std::size_t files = 0;
  for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator(dir.path())) ++files;
  EXPECT_EQ(files, 1u);
  atomicWriteText(dir / "sub" / "new.txt", "fresh");  // creates the folder
  EXPECT_EQ(readTextFile(dir / "sub" / "new.txt"), "fresh");
}

}  // namespace
}  // namespace semfuse::io
