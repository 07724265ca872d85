#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <random>
#include <tuple>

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

/// A scan stored beam after beam: `beams` beams from +2 deg down in 0.4 deg steps, each
/// sweeping `sector_deg` from `start_deg` in `direction`, with elevation and azimuth noise.
core::PointCloud beamOrderedScan(int beams, double start_deg, double sector_deg, double direction, std::mt19937& rng) {
  std::normal_distribution<double> noise(0.0, 0.1);
  core::PointCloud c;
  const int per_beam = 400;
  for (int b = 0; b < beams; ++b) {
    for (int k = 0; k < per_beam; ++k) {
      const double az = (start_deg + direction * sector_deg * k / per_beam + noise(rng)) * M_PI / 180.0;
      const double el = (2.0 - 0.4 * b + noise(rng)) * M_PI / 180.0, r = 5.0 + 10.0 * k / per_beam;
      c.push_back(Eigen::Vector3f(static_cast<float>(r * std::cos(el) * std::cos(az)), static_cast<float>(r * std::cos(el) * std::sin(az)),
                                  static_cast<float>(r * std::sin(el))),
                  0.0f, 0.0f, 0);
    }
  }
  return c;
}

TEST(KittiRings, RecoveredFromTheBeamOrderOfWholeTurnsAndCrops) {
  std::mt19937 rng(4);
  for (const auto& [start, sector, direction] : {std::tuple{14.0, 359.5, 1.0}, std::tuple{180.0, 359.5, -1.0}, std::tuple{-45.0, 90.0, 1.0}}) {
    core::PointCloud c = beamOrderedScan(64, start, sector, direction, rng);
    ASSERT_TRUE(recoverRingsFromOrder(c, 64)) << "start " << start << ", sector " << sector;
    std::size_t wrong = 0;
    for (std::size_t i = 0; i < c.size(); ++i) wrong += c.ring[i] != i / 400 ? 1 : 0;
    // Only points at a beam's ends, where the noise crosses the turn, may go to a neighbour.
    EXPECT_LT(wrong, c.size() / 200) << "start " << start << ", sector " << sector;
    EXPECT_TRUE(c.hasRings());
  }
  // Another beam count, or the points in another order, is no recovery: the rings stay 0.
  core::PointCloud c = beamOrderedScan(64, 14.0, 359.5, 1.0, rng);
  EXPECT_FALSE(recoverRingsFromOrder(c, 32));
  std::shuffle(c.positions.begin(), c.positions.end(), rng);
  EXPECT_FALSE(recoverRingsFromOrder(c, 64));
  EXPECT_FALSE(c.hasRings());
  // Beams that rise instead of falling are not a LiDAR's firing order either.
  core::PointCloud up = beamOrderedScan(64, 14.0, 359.5, 1.0, rng);
  for (auto& p : up.positions) p.z() = -p.z();
  EXPECT_FALSE(recoverRingsFromOrder(up, 64));
}

TEST(KittiRings, BeamElevationsMeasureTheBeamTable) {
  // Beam 0: elevations 1, 2, ..., 10 degrees; beam 2: -3 degrees; beam 1: no points.
  core::PointCloud c;
  auto at = [](double el_deg, double az) {
    const double el = el_deg * M_PI / 180;
    return Eigen::Vector3f(static_cast<float>(10 * std::cos(el) * std::cos(az)), static_cast<float>(10 * std::cos(el) * std::sin(az)),
                           static_cast<float>(10 * std::sin(el)));
  };
  for (int k = 10; k >= 1; --k) c.push_back(at(k, 0.1 * k), 0.0f, 0.0f, 0);
  for (int k = 0; k < 3; ++k) c.push_back(at(-3, 0.2 * k), 0.0f, 0.0f, 2);
  EXPECT_TRUE(beamElevations(core::PointCloud()).empty());  // no rings: no table
  const std::vector<BeamElevation> t = beamElevations(c);
  ASSERT_EQ(t.size(), 3u);
  constexpr double kDeg = M_PI / 180;
  EXPECT_EQ(t[0].points, 10u);
  EXPECT_NEAR(t[0].p10_rad, 2 * kDeg, 1e-6);  // the sample at floor(q n)
  EXPECT_NEAR(t[0].median_rad, 6 * kDeg, 1e-6);
  EXPECT_NEAR(t[0].p90_rad, 10 * kDeg, 1e-6);
  EXPECT_EQ(t[1].points, 0u);
  EXPECT_EQ(t[2].points, 3u);
  EXPECT_NEAR(t[2].median_rad, -3 * kDeg, 1e-6);
}

TEST(KittiRings, RealSemanticKittiScanHasItsSixtyFourBeams) {
  SEMFUSE_REQUIRE_SHARED_DATA(data);
  // Sequence 04 is stored in the sensor's order: every laser's turn in turn.
  const core::PointCloud c = readKittiBin(data / "semantickitti_seq04" / "velodyne" / "000000.bin");
  ASSERT_TRUE(c.hasRings());
  std::vector<std::size_t> count(kKittiBeams, 0);
  for (const auto r : c.ring) ++count.at(r);
  // A whole turn of 2,000-odd returns per laser (the top ones see the sky in part).
  EXPECT_GT(*std::min_element(count.begin(), count.end()), 500u);
  EXPECT_LT(*std::max_element(count.begin(), count.end()), 2300u);
  // Sequence 01's file is in another order: no beams, the rows come from the elevations.
  EXPECT_FALSE(readKittiBin(data / "semantickitti_seq01" / "velodyne" / "000000.bin").hasRings());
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
  // Found by fuzz_kitti: an occlusion beyond int's range was cast (undefined behaviour).
  test::writeBytes(dir / "bad.txt", "Car 0 6.7e61 0 1 2 3 4 1 1 1 0 0 10 0\n");
  SEMFUSE_EXPECT_THROW_WITH(readKittiObjects(dir / "bad.txt"), "line 1: occluded 6.7e61 is not -1, 0, 1, 2 or 3");
  test::writeBytes(dir / "dontcare.txt", "DontCare -1 -1 -10 1 2 3 4 -1 -1 -1 -1000 -1000 -1000 -10\n");
  EXPECT_EQ(readKittiObjects(dir / "dontcare.txt").at(0).occluded, -1);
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

TEST(ContentDigest, IsFnv1aOfTheBytesAcrossReadChunks) {
  TempDir dir;
  // FNV-1a 64's published test vectors.
  const std::pair<const char*, const char*> known[] = {{"", "cbf29ce484222325"}, {"a", "af63dc4c8601ec8c"}, {"foobar", "85944171f73967e8"}};
  for (const auto& [text, digest] : known) {
    atomicWriteText(dir / "f.bin", text);
    EXPECT_EQ(contentDigest(dir / "f.bin"), digest) << "'" << text << "'";
  }
  // Larger than one read (64 KiB): one changed byte past the first chunk changes the digest,
  // the same bytes give the same one.
  std::string big(200000, 'x');
  atomicWriteText(dir / "big.bin", big);
  const std::string d = contentDigest(dir / "big.bin");
  big[150000] = 'y';
  atomicWriteText(dir / "big2.bin", big);
  EXPECT_NE(contentDigest(dir / "big2.bin"), d);
  big[150000] = 'x';
  atomicWriteText(dir / "big3.bin", big);
  EXPECT_EQ(contentDigest(dir / "big3.bin"), d);
  SEMFUSE_EXPECT_THROW_WITH(contentDigest(dir / "missing.pt"), "missing.pt");
}

}  // namespace
}  // namespace semfuse::io
