#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <tuple>

#include "semfuse/core/label_space.hpp"
#include "semfuse/core/log_prob.hpp"
#include "semfuse/io/file_util.hpp"
#include "semfuse/io/npz.hpp"
#include "semfuse/io/pcd.hpp"
#include "semfuse/io/ply.hpp"
#include "test_utils/test_utils.hpp"

namespace semfuse::io {
namespace {

using test::TempDir;

core::PointCloud labelledCloud() {
  core::PointCloud c;
  c.stamp_s = 3.0;
  for (int i = 0; i < 50; ++i) {
    c.push_back(Eigen::Vector3f(i * 0.1f, -i * 0.2f, 1.0f + i), 0.001f * i, 10.0f + i,
                static_cast<std::uint16_t>(i % 16));
  }
  c.initLogProbs(15);
  for (std::size_t i = 0; i < c.size(); ++i) core::maxEntropyLog(i % 15, 0.7f, c.logProbs(i), 15);
  return c;
}

void expectSameCloud(const core::PointCloud& a, const core::PointCloud& b, bool probs) {
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a.positions[i], b.positions[i]) << i;
    EXPECT_EQ(a.intensity[i], b.intensity[i]);
    EXPECT_EQ(a.ring[i], b.ring[i]);
    EXPECT_EQ(a.time_offset_s[i], b.time_offset_s[i]);
  }
  EXPECT_EQ(b.labels, a.argmaxLabels());
  if (!probs) return;
  ASSERT_EQ(b.numClasses(), 15u);
  for (std::size_t i = 0; i < a.size(); ++i) {
    for (std::size_t k = 0; k < 15; ++k) {
      EXPECT_NEAR(std::exp(b.logProbs(i)[k]), std::exp(a.logProbs(i)[k]), 1e-6);
    }
  }
}

TEST(Ply, BinaryRoundTripWithProbabilitiesAndColours) {
  TempDir dir;
  const auto space = core::LabelSpace::semfuse15();
  const core::PointCloud c = labelledCloud();
  writePly(dir / "c.ply", c, &space, {/*probabilities=*/true, /*colors=*/true});
  const core::PointCloud back = readPly(dir / "c.ply");
  expectSameCloud(c, back, true);
  EXPECT_EQ(back.stamp_s, 3.0);  // from the "comment stamp_s" line
  const auto cols = readPlyColumns(dir / "c.ply");
  const auto red = std::find_if(cols.begin(), cols.end(), [](auto& col) { return col.name == "red"; });
  ASSERT_NE(red, cols.end());
  EXPECT_EQ(red->values[11], space.colorOf(11)[0]);  // point 11 is class 11 (car)
}

TEST(Ply, ReadsAsciiFromOtherTools) {
  TempDir dir;
  test::writeBytes(dir / "a.ply",
                   "ply\nformat ascii 1.0\ncomment from CloudCompare\nelement vertex 2\n"
                   "property double x\nproperty double y\nproperty double z\n"
                   "property float scalar_intensity\nproperty uchar label\n"
                   "element face 0\nproperty list uchar int vertex_indices\nend_header\n"
                   "1 2 3 0.5 4\n-1 -2 -3 0.25 9\n");
  const auto c = readPly(dir / "a.ply");
  ASSERT_EQ(c.size(), 2u);
  EXPECT_EQ(c.positions[1], Eigen::Vector3f(-1, -2, -3));
  EXPECT_FLOAT_EQ(c.intensity[0], 0.5f);
  EXPECT_EQ(c.labels[1], 9);
}

TEST(Ply, MalformedFilesNameWhatIsWrong) {
  TempDir dir;
  const auto path = dir / "c.ply";
  writePly(path, labelledCloud());
  const auto size = std::filesystem::file_size(path);
  test::truncateFile(path, size - 10);
  SEMFUSE_EXPECT_THROW_WITH(readPly(path), "vertex 49 is incomplete");
  test::writeBytes(path, "ply\nformat binary_big_endian 1.0\nelement vertex 1\nend_header\n");
  SEMFUSE_EXPECT_THROW_WITH(readPly(path), "binary_big_endian");
  test::writeBytes(path, "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n");
  SEMFUSE_EXPECT_THROW_WITH(readPly(path), "no end_header");
  test::writeBytes(path, "PLY?\n");
  SEMFUSE_EXPECT_THROW_WITH(readPly(path), "does not start with 'ply'");
  test::writeBytes(path, "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n"
                         "property float y\nproperty float z\nproperty float prob_0\n"
                         "property float prob_1\nend_header\n0 0 0 0.9 0.9\n");
  SEMFUSE_EXPECT_THROW_WITH(readPly(path), "probabilities sum to");
  test::writeBytes(path, "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n"
                         "property float y\nproperty float z\nend_header\n0 nan 0\n");
  SEMFUSE_EXPECT_THROW_WITH(readPly(path), "not finite");
  // Counts beyond any size or not whole (a double cast to size_t would be undefined).
  for (const char* count : {"1e30", "2.5", "-1"}) {
    test::writeBytes(path, std::string("ply\nformat ascii 1.0\nelement vertex ") + count + "\nproperty float x\nend_header\n");
    SEMFUSE_EXPECT_THROW_WITH(readPly(path), std::string("line 3, value 3: '") + count + "' is not a count");
  }
  // Values a float or a ring cannot hold (converting them would be undefined; fuzz_clouds).
  for (const auto& [row, needle] : {std::pair<const char*, const char*>{"1e300 0 0 0", "point 0: x 1e+300 is beyond float's range"},
                                    {"0 0 0 9.3e9", "point 0: ring 9.3e+09 is not a beam 0..65535"},
                                    {"0 0 0 2.5", "point 0: ring 2.5 is not a beam"}}) {
    test::writeBytes(path, std::string("ply\nformat ascii 1.0\nelement vertex 1\nproperty double x\nproperty double y\n"
                                       "property double z\nproperty double ring\nend_header\n") + row + "\n");
    SEMFUSE_EXPECT_THROW_WITH(readPly(path), needle);
  }
  // A count the file cannot hold is refused before anything is allocated (fuzz_clouds: an
  // ascii header of 1,091,409,692 vertices asked for 8.7 GB).
  test::writeBytes(path, "ply\nformat ascii 1.0\nelement vertex 1091409692\nproperty float x\nend_header\n1\n");
  SEMFUSE_EXPECT_THROW_WITH(readPly(path), "truncated: 1091409692 points need at least 2 bytes each, the file has 2 after its header");
}

TEST(Pcd, BinaryRoundTripAndAscii) {
  TempDir dir;
  const auto space = core::LabelSpace::semfuse15();
  const core::PointCloud c = labelledCloud();
  writePcd(dir / "c.pcd", c, &space, {true, true});
  expectSameCloud(c, readPcd(dir / "c.pcd"), true);
  test::writeBytes(dir / "a.pcd",
                   "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z intensity\nSIZE 4 4 4 4\n"
                   "TYPE F F F F\nCOUNT 1 1 1 1\nWIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA ascii\n"
                   "1 2 3 7\n4 5 6 8\n");
  const auto a = readPcd(dir / "a.pcd");
  ASSERT_EQ(a.size(), 2u);
  EXPECT_EQ(a.positions[1], Eigen::Vector3f(4, 5, 6));
  EXPECT_FLOAT_EQ(a.intensity[1], 8.0f);
}

TEST(Pcd, MalformedFilesNameWhatIsWrong) {
  TempDir dir;
  const auto path = dir / "c.pcd";
  const std::string head = "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 2\nHEIGHT 1\nPOINTS 2\n";
  test::writeBytes(path, head + "DATA binary_compressed\n");
  SEMFUSE_EXPECT_THROW_WITH(readPcd(path), "binary_compressed is not supported");
  test::writeBytes(path, head + "DATA binary\n" + std::string(20, '\0'));
  SEMFUSE_EXPECT_THROW_WITH(readPcd(path), "truncated");
  test::writeBytes(path, head + "DATA ascii\n1 2 3\nnan 0 0\n");
  SEMFUSE_EXPECT_THROW_WITH(readPcd(path), "point 1 has a non-finite coordinate");
  test::writeBytes(path, "VERSION 0.7\nFIELDS x y z\nSIZE 4 4\nTYPE F F F\nPOINTS 0\nDATA ascii\n");
  SEMFUSE_EXPECT_THROW_WITH(readPcd(path), "differ in length");
  test::writeBytes(path, "VERSION 0.7\nFIELDS x y z\n");
  SEMFUSE_EXPECT_THROW_WITH(readPcd(path), "no DATA line");
  // SIZE and POINTS beyond their range or not whole.
  for (const auto& [sizes, points, bad] : {std::tuple<const char*, const char*, const char*>{"4 4 4", "6.7e61", "6.7e61"},
                                           {"4 4 -4", "1", "-4"}, {"4 4 4.5", "1", "4.5"}}) {
    test::writeBytes(path, std::string("VERSION 0.7\nFIELDS x y z\nSIZE ") + sizes + "\nTYPE F F F\nPOINTS " + points + "\nDATA ascii\n");
    SEMFUSE_EXPECT_THROW_WITH(readPcd(path), std::string("'") + bad + "' is not a count");
  }
  test::writeBytes(path, "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nPOINTS 900000000\nDATA ascii\n1 2 3\n");
  SEMFUSE_EXPECT_THROW_WITH(readPcd(path), "truncated: 900000000 points need at least 6 bytes each");
  test::writeBytes(path, "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nPOINTS 900000000\nDATA binary\n");
  SEMFUSE_EXPECT_THROW_WITH(readPcd(path), "truncated: 900000000 points need");
}

TEST(Npz, ForgedZipFieldsAreErrors) {
  // Found by fuzz_clouds: the central directory's name length was trusted before the check.
  TempDir dir;
  writeNpz(dir / "a.npz", {{"cells", makeNpyArray(std::vector<std::int32_t>{1, 2, 3}, {3})}});
  std::string bytes = readTextFile(dir / "a.npz");
  const std::size_t cd = bytes.find("PK\x01\x02");
  ASSERT_NE(cd, std::string::npos);
  bytes[cd + 28] = '\x00';
  bytes[cd + 29] = '\xb0';  // name length 45056
  test::writeBytes(dir / "b.npz", bytes);
  SEMFUSE_EXPECT_THROW_WITH(readNpz(dir / "b.npz"), "zip central directory entry 0: its name runs past the end");
  // Found by fuzz_clouds: a forged uncompressed size of 3.4 GB was allocated up front. Now
  // beyond 1 GiB it is refused, below it the output grows only as the data expand.
  for (const auto& [forged, needle] : {std::pair<std::uint32_t, const char*>{0xcaac3cdcu, "a chunk of 3400285404 bytes is beyond the 1024 MiB limit"},
                                       {1000000000u, "the data expand to 140 bytes, the record says 1000000000"}}) {
    bytes = readTextFile(dir / "a.npz");
    std::memcpy(bytes.data() + cd + 24, &forged, 4);
    test::writeBytes(dir / "c.npz", bytes);
    SEMFUSE_EXPECT_THROW_WITH(readNpz(dir / "c.npz"), std::string("array 'cells': corrupt compressed data (") + needle);
  }
  EXPECT_EQ(readNpz(dir / "a.npz").at("cells").shape, std::vector<std::size_t>{3});
}

}  // namespace
}  // namespace semfuse::io
