#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

#include <zlib.h>

#include "semfuse/core/error.hpp"
#include "semfuse/core/log_prob.hpp"
#include "semfuse/io/file_util.hpp"
#include "semfuse/io/kitti.hpp"
#include "semfuse/io/ply.hpp"
#include "semfuse/mapping/map_export.hpp"
#include "semfuse/mapping/semantic_map.hpp"
#include "test_utils/test_utils.hpp"

namespace semfuse::mapping {
namespace {

constexpr std::size_t kC = 3;

/// A cloud of points at the given positions, each with the distribution p.
core::PointCloud cloudAt(const std::vector<Eigen::Vector3f>& pts, const std::vector<float>& p) {
  core::PointCloud c;
  for (const auto& x : pts) c.push_back(x, 0, 0, 0);
  c.initLogProbs(p.size());
  for (std::size_t i = 0; i < c.size(); ++i) core::probToLog(p.data(), c.logProbs(i), p.size());
  return c;
}

std::vector<double> probsAt(const SemanticMap& m, const Eigen::Vector3d& x, Horizon h = Horizon::kShort) {
  const auto v = m.at(x, h);
  EXPECT_TRUE(v.has_value());
  std::vector<float> lp(m.numClasses());
  m.logProbs(v->index, lp.data(), h);
  std::vector<double> p;
  for (float l : lp) p.push_back(std::exp(static_cast<double>(l)));
  return p;
}

SemanticMapConfig infinite() {
  SemanticMapConfig c;
  c.horizon_scans = 0;
  return c;
}

TEST(SemanticMap, KIdenticalObservationsGiveTheClosedFormPosterior) {
  const std::vector<float> p = {0.5f, 0.3f, 0.2f};
  for (const SemanticMapConfig& cfg : {infinite(), SemanticMapConfig{}}) {  // n = 0 and n = 10 >= k
    SemanticMap map(cfg, kC);
    const int k = 4;
    for (int s = 0; s < k; ++s) map.integrate(cloudAt({{1.1f, 2.1f, 0.1f}}, p), geometry::SE3());
    // P(l_i | X_1:k) = p_i^k / sum_j p_j^k (Eq. 8 applied k times).
    double z = 0;
    for (float v : p) z += std::pow(v, k);
    const auto post = probsAt(map, {1.1, 2.1, 0.1});
    for (std::size_t i = 0; i < kC; ++i) EXPECT_NEAR(post[i], std::pow(p[i], k) / z, 1e-5) << i;
    EXPECT_EQ(map.size(), 1u);
    EXPECT_EQ(map.stats().voxel_updates, 4u);
  }
}

TEST(SemanticMap, ConfidentContradictionsDoNotCollapse) {
  // The paper's failure case for a naive product: P(a | X_1) ~ 1, P(b | X_2) ~ 1.
  SemanticMap map(infinite(), kC);
  map.integrate(cloudAt({{0, 0, 0}}, {1.0f - 1e-7f, 1e-7f, 0.0f}), geometry::SE3());
  map.integrate(cloudAt({{0, 0, 0}}, {1e-7f, 1.0f - 1e-7f, 0.0f}), geometry::SE3());
  const auto post = probsAt(map, {0, 0, 0});
  double sum = 0;
  for (double v : post) {
    EXPECT_TRUE(std::isfinite(v));
    sum += v;
  }
  EXPECT_NEAR(sum, 1.0, 1e-6);
  EXPECT_NEAR(post[0], 0.5, 1e-3);  // equal evidence both ways: undecided, not lost
  EXPECT_NEAR(post[1], 0.5, 1e-3);
  // ... and it can still change its mind.
  map.integrate(cloudAt({{0, 0, 0}}, {0.2f, 0.8f, 0.0f}), geometry::SE3());
  EXPECT_EQ(map.at({0, 0, 0})->label, 1);
}

TEST(SemanticMap, PointsOfOneScanMergeBeforeTheUpdate) {
  SemanticMap map(SemanticMapConfig{}, kC);
  const std::vector<float> p = {0.6f, 0.3f, 0.1f};
  map.integrate(cloudAt({{0.05f, 0.05f, 0.05f}, {0.15f, 0.15f, 0.15f}, {5, 5, 5}}, p), geometry::SE3(Eigen::Quaterniond::Identity(), {10, 0, 0}));
  EXPECT_EQ(map.size(), 2u);
  EXPECT_EQ(map.stats().voxel_updates, 2u);  // one per voxel, not per point
  const auto v = map.at({10.1, 0.1, 0.1});
  ASSERT_TRUE(v);
  EXPECT_EQ(v->count, 2u);
  EXPECT_TRUE(v->mean.isApprox(Eigen::Vector3f(10.1f, 0.1f, 0.1f), 1e-5f));  // world frame, pose applied
  const auto post = probsAt(map, {10.1, 0.1, 0.1});
  const double z = 0.36 + 0.09 + 0.01;  // the two points' product
  EXPECT_NEAR(post[0], 0.36 / z, 1e-5);
}

TEST(SemanticMap, DequeHorizonDropsOrFoldsTheOldestScan) {
  const std::vector<float> first = {0.9f, 0.05f, 0.05f}, flat = {1.0f / 3, 1.0f / 3, 1.0f / 3};
  for (HorizonMode mode : {HorizonMode::kDrop, HorizonMode::kFold}) {
    SemanticMapConfig cfg;
    cfg.horizon_scans = 2;
    cfg.horizon_mode = mode;
    SemanticMap map(cfg, kC);
    map.integrate(cloudAt({{0, 0, 0}}, first), geometry::SE3());
    map.integrate(cloudAt({{0, 0, 0}}, flat), geometry::SE3());
    EXPECT_NEAR(probsAt(map, {0, 0, 0})[0], 0.9, 1e-5);  // still inside the horizon
    map.integrate(cloudAt({{0, 0, 0}}, flat), geometry::SE3());  // scan n + 1
    EXPECT_NEAR(probsAt(map, {0, 0, 0})[0], 1.0 / 3, 1e-5) << "the first scan left the short horizon";
    if (mode == HorizonMode::kFold) {
      EXPECT_NEAR(probsAt(map, {0, 0, 0}, Horizon::kInfinite)[0], 0.9, 1e-5) << "... into the infinite one";
    } else {
      std::vector<float> lp(kC);
      SEMFUSE_EXPECT_THROW_WITH(map.logProbs(0, lp.data(), Horizon::kInfinite), "drop mode");
    }
  }
}

TEST(SemanticMap, QueriesByPointRayAndBox) {
  SemanticMap map(SemanticMapConfig{}, kC);
  std::vector<Eigen::Vector3f> wall;
  for (int y = 0; y < 8; ++y) wall.push_back({2.1f, 0.25f * y + 0.1f, 0.1f});
  map.integrate(cloudAt(wall, {0.1f, 0.8f, 0.1f}), geometry::SE3());
  map.integrate(cloudAt({{1.1f, 0.1f, 0.1f}}, {0.7f, 0.2f, 0.1f}), geometry::SE3());
  EXPECT_FALSE(map.at({-3, 0, 0}).has_value());
  EXPECT_EQ(map.at({2.2, 0.1, 0.1})->label, 1);
  const auto ray = map.alongRay({0.1, 0.1, 0.1}, {3.0, 0.1, 0.1});
  ASSERT_EQ(ray.size(), 2u);  // the voxel at x = 1.1, then the wall, in order
  EXPECT_EQ(ray[0].label, 0);
  EXPECT_EQ(ray[1].label, 1);
  EXPECT_EQ(map.alongRay({3.0, 0.1, 0.1}, {0.1, 0.1, 0.1}).front().label, 1);  // and backwards
  EXPECT_EQ(map.inBox({2.0, 0.0, 0.0}, {2.5, 1.0, 0.25}).size(), 4u);  // wall voxels with centres y < 1
  EXPECT_EQ(map.inBox({-100, -100, -100}, {100, 100, 100}).size(), map.size());
}

TEST(SemanticMap, CropAndVoxelCapBoundMemory) {
  SemanticMapConfig cfg;
  cfg.crop_radius_m = 10;
  SemanticMap cropped(cfg, kC);
  cropped.integrate(cloudAt({{1, 0, 0}, {5, 0, 0}}, {0.5f, 0.3f, 0.2f}), geometry::SE3());
  cropped.integrate(cloudAt({{1, 0, 0}}, {0.5f, 0.3f, 0.2f}), geometry::SE3(Eigen::Quaterniond::Identity(), {12, 0, 0}));
  EXPECT_EQ(cropped.size(), 2u);  // (1,0,0) is 11 m away now, (5,0,0) 7 m, (13,0,0) 1 m
  EXPECT_EQ(cropped.stats().voxels_cropped, 1u);
  EXPECT_FALSE(cropped.at({1, 0, 0}).has_value());
  cfg = {};
  cfg.max_voxels = 3;
  SemanticMap capped(cfg, kC);
  for (int s = 0; s < 5; ++s) capped.integrate(cloudAt({{static_cast<float>(s), 0, 0}}, {0.5f, 0.3f, 0.2f}), geometry::SE3());
  EXPECT_EQ(capped.size(), 3u);
  EXPECT_EQ(capped.stats().voxels_evicted, 2u);
  EXPECT_FALSE(capped.at({0.1, 0, 0}).has_value());  // the least recently observed went
  EXPECT_TRUE(capped.at({4.1, 0, 0}).has_value());
  EXPECT_GT(capped.bytesPerVoxel(), 0.0);
}

TEST(SemanticMap, BadInputIsNamedOrCounted) {
  SemanticMap map(SemanticMapConfig{}, kC);
  core::PointCloud c = cloudAt({{0, 0, 0}, {std::nanf(""), 0, 0}, {1e9f, 0, 0}}, {0.5f, 0.3f, 0.2f});
  map.integrate(c, geometry::SE3());
  EXPECT_EQ(map.stats().points_integrated, 1u);
  EXPECT_EQ(map.stats().points_non_finite, 1u);
  EXPECT_EQ(map.stats().points_out_of_range, 1u);
  core::PointCloud four = cloudAt({{0, 0, 0}}, {0.25f, 0.25f, 0.25f, 0.25f});
  SEMFUSE_EXPECT_THROW_WITH(map.integrate(four, geometry::SE3()), "4 class log-probabilities");
  SemanticMapConfig bad;
  bad.voxel_size_m = 0;
  SEMFUSE_EXPECT_THROW_WITH(SemanticMap(bad, kC), "voxel_size_m");
}

SemanticMap sampleMap(HorizonMode mode) {
  SemanticMapConfig cfg;
  cfg.horizon_scans = 3;
  cfg.horizon_mode = mode;
  SemanticMap map(cfg, kC);
  for (int s = 0; s < 6; ++s) {
    std::vector<Eigen::Vector3f> pts;
    for (int k = 0; k < 50; ++k) pts.push_back({0.3f * k, 0.1f * s, std::sin(0.1f * k)});
    map.integrate(cloudAt(pts, {0.2f + 0.1f * s, 0.5f, 0.3f - 0.1f * s + 0.05f}), geometry::SE3());
  }
  return map;
}

TEST(SemanticMap, SaveLoadIsBitExactAndCorruptFilesAreRejected) {
  test::TempDir dir;
  for (HorizonMode mode : {HorizonMode::kDrop, HorizonMode::kFold}) {
    const SemanticMap map = sampleMap(mode);
    map.save(dir / "map.sfmap");
    const SemanticMap back = SemanticMap::load(dir / "map.sfmap");
    EXPECT_TRUE(back.identical(map));
    EXPECT_EQ(back.stats().scans, 6u);
    const auto a = map.at({0.31, 0.11, 0.11}), b = back.at({0.31, 0.11, 0.11});
    ASSERT_TRUE(a && b);
    EXPECT_EQ(a->label, b->label);
    EXPECT_EQ(a->confidence, b->confidence);
  }
  const auto bytes = io::readBinaryFile(dir / "map.sfmap");
  std::string s(bytes.begin(), bytes.end());
  std::string flipped = s;
  flipped[s.size() / 2] ^= 0x10;
  test::writeBytes(dir / "flipped.sfmap", flipped);
  SEMFUSE_EXPECT_THROW_WITH(SemanticMap::load(dir / "flipped.sfmap"), "checksum mismatch");
  test::writeBytes(dir / "short.sfmap", s.substr(0, s.size() - 100));
  SEMFUSE_EXPECT_THROW_WITH(SemanticMap::load(dir / "short.sfmap"), "checksum mismatch");
  test::writeBytes(dir / "tiny.sfmap", s.substr(0, 10));
  SEMFUSE_EXPECT_THROW_WITH(SemanticMap::load(dir / "tiny.sfmap"), "truncated");
  test::writeBytes(dir / "foreign.sfmap", "ply\nformat ascii 1.0\n");
  SEMFUSE_EXPECT_THROW_WITH(SemanticMap::load(dir / "foreign.sfmap"), "not a semfuse map");
  SEMFUSE_EXPECT_THROW_WITH(SemanticMap::load(dir / "missing.sfmap"), "missing.sfmap");
}

/// Recomputes a map file's trailing CRC-32 after an edit, so that the checks behind it run.
std::string withCrc(std::string s) {
  const uLong c = crc32(crc32(0L, Z_NULL, 0), reinterpret_cast<const Bytef*>(s.data()), static_cast<uInt>(s.size() - 4));
  const auto v = static_cast<std::uint32_t>(c);
  std::memcpy(s.data() + s.size() - 4, &v, 4);
  return s;
}

TEST(SemanticMap, TheChecksBehindTheChecksumNameWhatIsWrong) {
  // Each field edited and the CRC recomputed, so that the reader's own checks are reached.
  // Offsets of the full form (semantic_map.cpp): version 8, classes 12, horizon 16, mode 20,
  // voxel size 21, voxels 45, keys from 109 (after the 7 u64 stats).
  test::TempDir dir;
  const SemanticMap map = sampleMap(HorizonMode::kDrop);
  ASSERT_GE(map.size(), 2u);
  map.save(dir / "map.sfmap");
  const auto bytes = io::readBinaryFile(dir / "map.sfmap");
  const std::string s(bytes.begin(), bytes.end());
  const auto edited = [&](std::size_t offset, const void* value, std::size_t size) {
    std::string e = s;
    std::memcpy(e.data() + offset, value, size);
    return withCrc(e);
  };
  const auto expectError = [&](const std::string& file, const std::string& needle) {
    test::writeBytes(dir / "e.sfmap", file);
    SEMFUSE_EXPECT_THROW_WITH(SemanticMap::load(dir / "e.sfmap"), needle);
  };
  const std::uint32_t v7 = 7;
  expectError(edited(8, &v7, 4), "map format version 7, this build reads 1");
  const std::uint8_t mode = 5;
  expectError(edited(20, &mode, 1), "horizon_mode 5 is not drop (0) or fold (1)");
  const double negative = -0.25;
  expectError(edited(21, &negative, 8), "voxel_size");
  std::uint64_t key0;
  std::memcpy(&key0, s.data() + 109, 8);
  expectError(edited(109 + 8, &key0, 8), "voxel 1: duplicate cell");
  const std::size_t n = map.size();
  const std::size_t ring_len = 109 + n * (8 + 12 + 4 + 4 + 1);  // keys, means, counts, last scan, ring heads
  const std::uint8_t too_long = 200;
  expectError(edited(ring_len, &too_long, 1), "voxel 0: deque state out of range");
  std::string extra = s;
  extra.insert(extra.size() - 4, "junk");
  expectError(withCrc(extra), "unexpected bytes after the voxel arrays");
  const std::uint64_t more = n + 1000;
  expectError(edited(45, &more, 8), "e.sfmap");  // the arrays of more voxels than the file holds
}

TEST(SemanticMap, CompactFormKeepsTheDistributionInFortyBytesAVoxel) {
  test::TempDir dir;
  for (HorizonMode mode : {HorizonMode::kDrop, HorizonMode::kFold}) {
    const SemanticMap map = sampleMap(mode);
    map.saveCompact(dir / "map.sfmapc");
    const std::size_t header = 8 + 4 + 4 + 1 + 8 + 8 + 7 * 8, per_voxel = 8 + 2 + 2 * kC;
    EXPECT_EQ(std::filesystem::file_size(dir / "map.sfmapc"), header + map.size() * per_voxel + 4);
    const SemanticMap back = SemanticMap::load(dir / "map.sfmapc");
    ASSERT_EQ(back.size(), map.size());
    EXPECT_EQ(back.config().horizon_scans, 0u);
    EXPECT_EQ(back.stats().scans, 6u);
    double worst = 0;
    for (std::size_t i = 0; i < map.size(); ++i) {
      const Voxel a = map.voxel(i), b = back.voxel(i);
      EXPECT_EQ(a.cell, b.cell);
      EXPECT_EQ(a.label, b.label);
      EXPECT_EQ(a.count, b.count);
      std::vector<float> la(kC), lb(kC);
      map.logProbs(i, la.data());
      back.logProbs(i, lb.data());
      for (std::size_t c = 0; c < kC; ++c) worst = std::max(worst, std::abs(std::exp(double(la[c])) - std::exp(double(lb[c]))));
    }
    EXPECT_LT(worst, 1e-3);  // binary16 keeps 11 bits: a probability to about 5e-4
    // Queries work on the loaded map.
    const auto q = back.at({0.31, 0.11, 0.11});
    ASSERT_TRUE(q);
    EXPECT_EQ(q->label, map.at({0.31, 0.11, 0.11})->label);
  }
  // The checks behind the CRC: each edit is re-checksummed so that it reaches them.
  const auto bytes = io::readBinaryFile(dir / "map.sfmapc");
  const std::string s(bytes.begin(), bytes.end());
  std::string v2 = s;
  v2[8] = 2;
  test::writeBytes(dir / "v2.sfmapc", withCrc(v2));
  SEMFUSE_EXPECT_THROW_WITH(SemanticMap::load(dir / "v2.sfmapc"), "compact map format version 2");
  std::string dup = s;
  const std::size_t keys = 8 + 4 + 4 + 1 + 8 + 8 + 7 * 8;
  dup.replace(keys + 8, 8, dup.substr(keys, 8));  // voxel 1 gets voxel 0's cell
  test::writeBytes(dir / "dup.sfmapc", withCrc(dup));
  SEMFUSE_EXPECT_THROW_WITH(SemanticMap::load(dir / "dup.sfmapc"), "voxel 1: duplicate cell");
  std::string extra = s;
  extra.insert(extra.size() - 4, "junk");
  test::writeBytes(dir / "extra.sfmapc", withCrc(extra));
  SEMFUSE_EXPECT_THROW_WITH(SemanticMap::load(dir / "extra.sfmapc"), "unexpected bytes after the voxel arrays");
  std::string horizon = s;
  horizon[16] = 7;
  test::writeBytes(dir / "horizon.sfmapc", withCrc(horizon));
  SEMFUSE_EXPECT_THROW_WITH(SemanticMap::load(dir / "horizon.sfmapc"), "neither short (0) nor infinite (1)");
  std::string flipped = s;
  flipped[s.size() / 2] ^= 0x10;
  test::writeBytes(dir / "flipped.sfmapc", flipped);
  SEMFUSE_EXPECT_THROW_WITH(SemanticMap::load(dir / "flipped.sfmapc"), "checksum mismatch");
}

TEST(SemanticMap, ExportsPlyAndSemanticKitti) {
  const core::LabelSpace space = core::LabelSpace::semfuse15();
  SemanticMap map(SemanticMapConfig{}, space.size());
  std::vector<float> p(space.size(), 0.02f);
  p[space.id("car")] = 1.0f - 0.02f * (space.size() - 1);
  map.integrate(cloudAt({{1, 2, 3}, {4, 5, 6}}, p), geometry::SE3());
  test::TempDir dir;
  writeMapPly(dir / "map.ply", map, space, {Horizon::kShort, true});
  const auto cols = io::readPlyColumns(dir / "map.ply");
  auto column = [&](const std::string& name) -> const io::Column& {
    for (const auto& c : cols) {
      if (c.name == name) return c;
    }
    throw std::runtime_error("no column " + name);
  };
  EXPECT_EQ(column("label").values.size(), 2u);
  EXPECT_EQ(column("label").values[0], space.id("car"));
  EXPECT_NEAR(column("confidence").values[0], p[space.id("car")], 1e-5);
  EXPECT_NEAR(column("prob_" + std::to_string(space.id("car"))).values[1], p[space.id("car")], 1e-5);
  EXPECT_GT(column("entropy").values[0], 0.0);
  EXPECT_EQ(column("red").values[0], space.colorOf(space.id("car"))[0]);
  writeMapKitti(dir / "map.bin", dir / "map.label", map);
  const auto labels = io::readKittiLabels(dir / "map.label", 2);
  EXPECT_EQ(labels[0].semantic, space.id("car") + 1);
  EXPECT_EQ(io::readKittiBin(dir / "map.bin").size(), 2u);
}

}  // namespace
}  // namespace semfuse::mapping
