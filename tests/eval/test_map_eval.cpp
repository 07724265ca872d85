#include <algorithm>
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "semfuse/core/log_prob.hpp"
#include "semfuse/eval/map_eval.hpp"
#include "semfuse/eval/report.hpp"
#include "semfuse/io/file_util.hpp"
#include "semfuse/io/kitti.hpp"
#include "test_utils/test_utils.hpp"

namespace semfuse::eval {
namespace {

TEST(Report, CsvFieldsAreQuotedOnlyWhenTheyMustBe) {
  EXPECT_EQ(eval::csvField("camera-map"), "camera-map");
  EXPECT_EQ(eval::csvField("source (pretrained), AdaBN"), "\"source (pretrained), AdaBN\"");
  EXPECT_EQ(eval::csvField("a \"b\""), "\"a \"\"b\"\"\"");
  EXPECT_EQ(eval::csvField("two\nlines"), "\"two\nlines\"");
  EXPECT_EQ(eval::csvField(""), "");
}

TEST(MapEval, RealSemanticKittiIouEqualsTheDefinition) {
  SEMFUSE_REQUIRE_SHARED_DATA(data);
  const auto dir = data / "semantickitti_seq01";
  core::PointCloud cloud = io::readKittiBin(dir / "velodyne" / "000000.bin");
  const auto raw = io::readKittiLabels(dir / "labels" / "000000.label", cloud.size());
  const auto space = core::LabelSpace::semfuse15();
  const auto& mapping = space.mapping("semantickitti");
  for (const auto& l : raw) cloud.labels.push_back(mapping.map(l.semantic));
  // A prediction with structured errors: near-ground points called road, far points
  // called vegetation, the rest as labelled.
  std::vector<core::ClassId> pred(cloud.size());
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const auto& p = cloud.positions[i];
    pred[i] = p.z() < -1.6f ? space.id("road") : (p.head<2>().norm() > 30 ? space.id("vegetation") : cloud.labels[i]);
  }
  ConfusionMatrix cm(space.size());
  addPointWise(cm, cloud, pred);
  // The reference, from the definition: IoU_c = |pred = c and gt = c| / |pred = c or gt = c|
  // over the points with a ground-truth class.
  double sum = 0;
  int present = 0;
  for (std::size_t c = 0; c < space.size(); ++c) {
    std::size_t inter = 0, uni = 0, gt_c = 0;
    for (std::size_t i = 0; i < cloud.size(); ++i) {
      const auto g = cloud.labels[i];
      if (g == core::kUnknownClass) continue;
      inter += g == c && pred[i] == c;
      uni += g == c || pred[i] == c;
      gt_c += g == c;
    }
    if (gt_c == 0) {
      EXPECT_FALSE(cm.iou(c).has_value()) << space.nameOf(static_cast<core::ClassId>(c));
      continue;
    }
    const double ref = static_cast<double>(inter) / uni;
    ASSERT_TRUE(cm.iou(c).has_value());
    EXPECT_NEAR(*cm.iou(c), ref, 1e-12) << space.nameOf(static_cast<core::ClassId>(c));
    sum += ref, ++present;
  }
  EXPECT_NEAR(cm.meanIou(), sum / present, 1e-12);
  EXPECT_GT(present, 3);
  EXPECT_LT(cm.meanIou(), 0.99);  // the errors show
}

TEST(MapEval, PointVsMapAndVoxelWiseByHand) {
  const std::size_t C = 3;
  GroundTruthMap gt(1.0, {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}, {5, 5, 5}}, {0, 1, 2, 1});
  EXPECT_EQ(gt.at({0.5, 0.5, 0.5}), 0);
  EXPECT_EQ(gt.at({-0.5, 0.5, 0.5}), core::kUnknownClass);
  core::PointCloud cloud;
  for (float x : {0.5f, 1.5f, 2.5f, 9.5f}) cloud.push_back({x, 0.5f, 0.5f}, 0, 0, 0);
  const std::vector<core::ClassId> pred = {0, 2, 2, 1};
  ConfusionMatrix cm(C);
  addPointVsMap(cm, gt, cloud, geometry::SE3(), pred);
  EXPECT_EQ(cm.total(), 3u);  // the point at x = 9.5 has no ground-truth voxel: not counted
  EXPECT_DOUBLE_EQ(*cm.iou(0), 1.0);
  EXPECT_DOUBLE_EQ(*cm.iou(1), 0.0);
  EXPECT_DOUBLE_EQ(*cm.iou(2), 0.5);
  const std::vector<bool> fov = {true, false, false, false};
  ConfusionMatrix in_fov(C);
  addPointVsMap(in_fov, gt, cloud, geometry::SE3(), pred, {&fov});
  EXPECT_EQ(in_fov.total(), 1u);
  // Voxel-wise: a map that saw three of the four ground-truth voxels, one of them wrongly.
  mapping::SemanticMapConfig mc;
  mc.voxel_size_m = 1.0;
  mapping::SemanticMap map(mc, C);
  cloud.initLogProbs(C);
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const float p[3] = {pred[i] == 0 ? 0.8f : 0.1f, pred[i] == 1 ? 0.8f : 0.1f, pred[i] == 2 ? 0.8f : 0.1f};
    core::probToLog(p, cloud.logProbs(i), C);
  }
  map.integrate(cloud, geometry::SE3());
  const MapVsMap r = mapVsMap(map, gt);
  EXPECT_EQ(r.gt_voxels, 4u);
  EXPECT_EQ(r.observed, 3u);
  EXPECT_DOUBLE_EQ(r.coverage(), 0.75);
  EXPECT_DOUBLE_EQ(*r.cm.iou(0), 1.0);
  EXPECT_DOUBLE_EQ(*r.cm.iou(2), 0.5);
  // Per ground-truth voxel: the map's label, unknown for the one it never saw.
  ASSERT_EQ(r.predicted.size(), 4u);
  EXPECT_EQ(std::count(r.predicted.begin(), r.predicted.end(), core::kUnknownClass), 1);
  ConfusionMatrix again(C);
  for (std::size_t i = 0; i < gt.size(); ++i) {
    if (r.predicted[i] != core::kUnknownClass) again.add(gt.labels()[i], r.predicted[i]);
  }
  EXPECT_EQ(again.total(), r.cm.total());
  EXPECT_DOUBLE_EQ(again.meanIou(), r.cm.meanIou());
  const std::vector<core::ClassId> short_pred = {0};
  SEMFUSE_EXPECT_THROW_WITH(addPointVsMap(cm, gt, cloud, geometry::SE3(), short_pred), "1 predictions for 4 points");
}

TEST(Report, TablesJsonAndChartNameTheIouKind) {
  const auto space = core::LabelSpace::semfuse15();
  ConfusionMatrix a(space.size()), b(space.size());
  a.add(space.id("road"), space.id("road"), 3);
  a.add(space.id("road"), space.id("car"), 1);
  b.add(space.id("car"), space.id("car"), 2);
  const std::vector<IouResult> results = {{"fused", "point-vs-map", a}, {"map", "voxel-wise", b}};
  const std::string md = iouTableMarkdown(results, space);
  EXPECT_NE(md.find("fused (point-vs-map IoU, %)"), std::string::npos);
  EXPECT_NE(md.find("| road | 75.0 | absent |"), std::string::npos) << md;
  EXPECT_NE(md.find("fused: absent from the ground truth, left out of the mean: sidewalk"), std::string::npos);
  const std::string csv = iouTableCsv(results, space);
  EXPECT_NE(csv.find("road,75.0,\n"), std::string::npos) << csv;
  EXPECT_NE(csv.find("car,,100.0\n"), std::string::npos) << csv;  // absent from the first: empty
  const auto j = nlohmann::json::parse(iouJson(results, space));
  EXPECT_EQ(j[0]["iou_kind"], "point-vs-map");
  EXPECT_NEAR(j[0]["miou"].get<double>(), 0.75, 1e-12);  // road only: car is absent from its ground truth
  EXPECT_EQ(j[1]["ground_truth_counts"]["car"], 2);
  // The confusion: row ground truth, column prediction.
  ASSERT_EQ(j[0]["confusion"].size(), space.size());
  EXPECT_EQ(j[0]["confusion"][space.id("road")][space.id("car")], 1);
  EXPECT_EQ(j[0]["confusion"][space.id("road")][space.id("road")], 3);
  EXPECT_EQ(j[0]["confusion"][space.id("car")][space.id("road")], 0);
  test::TempDir dir;
  writeIouBarChart(dir / "chart.png", results, space, "test");
  const cv::Mat chart = cv::imread((dir / "chart.png").string());
  ASSERT_FALSE(chart.empty());
  EXPECT_GT(chart.cols, 500);
}

}  // namespace
}  // namespace semfuse::eval
