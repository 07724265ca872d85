#include <cmath>
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "semfuse/core/log_prob.hpp"
#include "semfuse/eval/viewer.hpp"
#include "semfuse/io/file_util.hpp"
#include "test_utils/test_utils.hpp"

namespace semfuse::eval {
namespace {

std::vector<std::uint8_t> unbase64(const std::string& s) {
  std::vector<std::uint8_t> out;
  std::uint32_t acc = 0;
  int bits = 0;
  for (char c : s) {
    int v;
    if (c >= 'A' && c <= 'Z') v = c - 'A';
    else if (c >= 'a' && c <= 'z') v = c - 'a' + 26;
    else if (c >= '0' && c <= '9') v = c - '0' + 52;
    else if (c == '+') v = 62;
    else if (c == '/') v = 63;
    else break;  // '=' padding
    acc = (acc << 6) | static_cast<std::uint32_t>(v);
    bits += 6;
    if (bits >= 8) {
      bits -= 8;
      out.push_back(static_cast<std::uint8_t>(acc >> bits));
    }
  }
  return out;
}

/// A layer as viewer.js reads it: the meta JSON and the dequantised points.
struct ReadLayer {
  nlohmann::json meta;
  std::vector<Eigen::Vector3d> positions;
  std::vector<std::uint8_t> labels, confidence;
};

ReadLayer readLayer(const std::filesystem::path& file) {
  const std::string text = io::readTextFile(file);
  const std::size_t meta_start = text.find(", {") + 2, meta_end = text.find(",\n\"");
  const std::size_t b64_start = meta_end + 3, b64_end = text.rfind("\");");
  EXPECT_EQ(text.rfind("semfuseData(", 0), 0u) << file;
  ReadLayer r;
  r.meta = nlohmann::json::parse(text.substr(meta_start, meta_end - meta_start));
  const std::vector<std::uint8_t> bytes = unbase64(text.substr(b64_start, b64_end - b64_start));
  const std::size_t n = r.meta["count"];
  EXPECT_EQ(bytes.size(), 8 * n);
  const double scale = r.meta["scale"];
  for (std::size_t i = 0; i < n; ++i) {
    Eigen::Vector3d p;
    for (int k = 0; k < 3; ++k) {
      std::int16_t q;
      std::memcpy(&q, &bytes[(3 * i + k) * 2], 2);
      p[k] = r.meta["origin"][k].get<double>() + scale * q;
    }
    r.positions.push_back(p);
    r.labels.push_back(bytes[6 * n + i]);
    r.confidence.push_back(bytes[7 * n + i]);
  }
  return r;
}

mapping::SemanticMap smallMap() {
  mapping::SemanticMapConfig cfg;
  cfg.voxel_size_m = 0.25;
  mapping::SemanticMap map(cfg, 15);
  core::PointCloud cloud;
  for (int i = 0; i < 40; ++i) cloud.push_back({0.3f * i - 5.0f, 0.1f * i, 0.05f * i}, 0.0f, 0.0f, 0);
  cloud.initLogProbs(15);
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    std::vector<float> p(15, 0.2f / 14);
    p[i % 15] = 0.8f;
    for (std::size_t c = 0; c < 15; ++c) cloud.logProbs(i)[c] = std::log(p[c]);
  }
  map.integrate(cloud, geometry::SE3());
  return map;
}

TEST(Viewer, LayersRoundTripThroughTheirDataFiles) {
  if (!viewerAvailable()) GTEST_FAIL() << "built without three.js: run scripts/install-npm-deps.sh and configure again";
  const auto space = core::LabelSpace::semfuse15();
  const mapping::SemanticMap map = smallMap();
  core::PointCloud cloud;
  cloud.stamp_s = 12.5;
  for (int i = 0; i < 100; ++i) cloud.push_back({0.37f * i, -80.0f + 1.3f * i, 2.0f}, 0.0f, 0.0f, 0);
  cloud.labels.assign(100, space.id("car"));
  ViewerScene scene;
  scene.title = "test";
  scene.map = viewerLayerFromMap(map);
  scene.scans.push_back(viewerLayerFromCloud(cloud, "scan_a", 0));
  scene.trajectory = {{12.0, geometry::SE3()}, {13.0, geometry::SE3(Eigen::Quaterniond::Identity(), {1, 2, 3})}};
  scene.cameras.push_back({"rgb", 848, 480, 420, 420, 424, 240, geometry::SE3()});
  test::TempDir dir;
  const auto written = writeViewer(dir.path(), scene, space);
  EXPECT_EQ(written.back(), dir / "index.html");  // the page last
  for (const char* f : {"index.html", "viewer.js", "three.min.js", "three.LICENSE", "data/scene.js"})
    EXPECT_GT(std::filesystem::file_size(dir / f), 100u) << f;
  EXPECT_NE(io::readTextFile(dir / "index.html").find("data/scene.js"), std::string::npos);

  // The map: every voxel at its cell centre (the step is the voxel size: exact), its argmax
  // and probability.
  const ReadLayer m = readLayer(dir / "data" / "map.js");
  ASSERT_EQ(m.positions.size(), map.size());
  EXPECT_DOUBLE_EQ(m.meta["scale"].get<double>(), 0.25);
  for (std::size_t i = 0; i < map.size(); ++i) {
    const mapping::Voxel v = map.voxel(i);
    EXPECT_LT((m.positions[i] - map.cellCenter(v.cell)).norm(), 1e-6) << i;
    EXPECT_EQ(m.labels[i], v.label);
    EXPECT_NEAR(m.confidence[i], v.confidence * 255.0f, 0.5f);
  }
  // The scan: 160 m across, quantised to within half a step of 160 / 65534 m.
  const ReadLayer s = readLayer(dir / "data" / "scan_a.js");
  ASSERT_EQ(s.positions.size(), 100u);
  const double step = s.meta["scale"];
  EXPECT_LT(step, 0.0025);
  for (std::size_t i = 0; i < 100; ++i) {
    EXPECT_LE((s.positions[i] - cloud.positions[i].cast<double>()).cwiseAbs().maxCoeff(), step / 2 + 1e-6) << i;
    EXPECT_EQ(s.labels[i], space.id("car"));
    EXPECT_EQ(s.confidence[i], 255);
  }
  // The scene: classes, the slider's scans, the trajectory and the camera.
  const std::string text = io::readTextFile(dir / "data" / "scene.js");
  const auto desc = nlohmann::json::parse(text.substr(text.find('(') + 1, text.rfind(')') - text.find('(') - 1));
  EXPECT_EQ(desc["classes"].size(), space.size());
  EXPECT_EQ(desc["classes"][space.id("car")]["name"], "car");
  EXPECT_EQ(desc["map"]["count"], map.size());
  ASSERT_EQ(desc["scans"].size(), 1u);
  EXPECT_EQ(desc["scans"][0]["stamp"], 12.5);
  EXPECT_EQ(desc["trajectory"].size(), 2u);
  EXPECT_EQ(desc["trajectory"][1][1], 1.0);
  EXPECT_EQ(desc["cameras"][0]["width"], 848);
}

TEST(Viewer, CloudLayersSubsampleDropNonFinitePointsAndTakeTheSoftmax) {
  core::PointCloud cloud;
  for (int i = 0; i < 10; ++i) cloud.push_back({static_cast<float>(i), 0, 0}, 0.0f, 0.0f, 0);
  cloud.positions[3].x() = std::numeric_limits<float>::quiet_NaN();
  cloud.initLogProbs(3);
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    cloud.logProbs(i)[0] = 1.0f;  // unnormalised: the layer normalises
    cloud.logProbs(i)[1] = 2.0f;
    cloud.logProbs(i)[2] = 0.0f;
  }
  const ViewerLayer all = viewerLayerFromCloud(cloud, "c", 0);
  EXPECT_EQ(all.positions.size(), 9u);  // the NaN point left out
  EXPECT_EQ(all.labels[0], 1);
  const double p1 = std::exp(2.0) / (std::exp(1.0) + std::exp(2.0) + 1.0);
  EXPECT_NEAR(all.confidence[0], p1 * 255, 0.5);
  const ViewerLayer thin = viewerLayerFromCloud(cloud, "c", 4);  // every 3rd: 0, 3 (NaN), 6, 9
  EXPECT_EQ(thin.stride, 3u);
  EXPECT_EQ(thin.source_count, 10u);
  EXPECT_EQ(thin.positions.size(), 3u);
  EXPECT_FLOAT_EQ(thin.positions[1].x(), 6.0f);
}

TEST(Viewer, BadScenesAreErrors) {
  if (!viewerAvailable()) GTEST_FAIL() << "built without three.js";
  const auto space = core::LabelSpace::semfuse15();
  test::TempDir dir;
  SEMFUSE_EXPECT_THROW_WITH(writeViewer(dir.path(), ViewerScene{}, space), "neither a map nor a scan");
  ViewerScene scene;
  core::PointCloud cloud;
  for (int i = 0; i < 3; ++i) cloud.push_back({0, 0, static_cast<float>(i)}, 0.0f, 0.0f, 0);
  cloud.labels = {0, 200, 1};
  scene.scans.push_back(viewerLayerFromCloud(cloud, "s", 0));
  SEMFUSE_EXPECT_THROW_WITH(writeViewer(dir.path(), scene, space), "point 1: label 200 is not a class of semfuse15");
  scene.scans[0].name = "../escape";
  SEMFUSE_EXPECT_THROW_WITH(writeViewer(dir.path(), scene, space), "viewer layer name '../escape'");
  EXPECT_FALSE(std::filesystem::exists(dir / "index.html"));  // nothing half written
}

}  // namespace
}  // namespace semfuse::eval
