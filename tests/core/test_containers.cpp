#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "semfuse/core/log_prob.hpp"
#include "semfuse/core/point_cloud.hpp"
#include "semfuse/core/prob_image.hpp"
#include "test_utils/test_utils.hpp"

namespace semfuse::core {
namespace {

PointCloud threePoints() {
  PointCloud c;
  c.stamp_s = 10.0;
  c.push_back({1, 2, 3}, 0.01f, 5.0f, 0);
  c.push_back({4, 5, 6}, 0.02f, 6.0f, 1);
  c.push_back({7, 8, 9}, 0.03f, 7.0f, 2);
  return c;
}

TEST(PointCloud, FieldsStayAlignedAndTimesAreAbsolute) {
  PointCloud c = threePoints();
  EXPECT_EQ(c.size(), 3u);
  EXPECT_DOUBLE_EQ(c.pointTime(1), 10.0 + 0.02f);
  EXPECT_NEAR(c.pointTime(2), 10.03, 1e-6);
  c.initLogProbs(4);
  EXPECT_NEAR(std::exp(c.logProbs(2)[3]), 0.25, 1e-6);
  c.logProbs(1)[2] = 0.0f;
  normalizeLog(c.logProbs(1), 4);
  EXPECT_EQ(c.argmaxLabels()[1], 2);
  c.push_back({1, 1, 1}, 0.04f, 8.0f, 3);  // a point added later starts uniform
  ASSERT_EQ(c.logProbData().size(), 4u * 4u);
  EXPECT_NEAR(std::exp(c.logProbs(3)[0]), 0.25, 1e-6);
  EXPECT_NO_THROW(c.validate());
  c.intensity.pop_back();
  SEMFUSE_EXPECT_THROW_WITH(c.validate(), "intensity");
}

TEST(PointCloud, NonFinitePointsAreNamedAndRemovable) {
  PointCloud c = threePoints();
  c.initLogProbs(3);
  c.labels = {0, 1, 2};
  c.logProbs(2)[1] = 0.5f;
  c.positions[1].y() = std::numeric_limits<float>::quiet_NaN();
  SEMFUSE_EXPECT_THROW_WITH(c.validate(), "point 1");
  EXPECT_EQ(c.removeNonFinite(), 1u);
  ASSERT_EQ(c.size(), 2u);
  EXPECT_EQ(c.positions[1], Eigen::Vector3f(7, 8, 9));
  EXPECT_EQ(c.labels[1], 2);
  EXPECT_EQ(c.ring[1], 2);
  EXPECT_FLOAT_EQ(c.logProbs(1)[1], 0.5f);  // log-probabilities moved with their point
  EXPECT_NO_THROW(c.validate());
}

TEST(ProbImage, PixelMajorLayoutAndArgmax) {
  ProbImage img(4, 3, 5, ScoreKind::kLogits, 0.0f);
  img.at(2, 1)[4] = 3.0f;
  img.at(0, 2)[1] = 1.0f;
  const auto labels = img.argmaxLabels();
  EXPECT_EQ(labels[1 * 4 + 2], 4);
  EXPECT_EQ(labels[2 * 4 + 0], 1);
  EXPECT_EQ(labels[0], 0);
  EXPECT_EQ(img.data().size(), 4u * 3u * 5u);
  EXPECT_THROW(ProbImage(0, 3, 5, ScoreKind::kLogits), std::invalid_argument);
}

TEST(Box2D, IntersectionOverUnion) {
  const Box2D a{0, 0, 10, 10}, b{5, 0, 15, 10}, c{20, 20, 30, 30};
  EXPECT_NEAR(a.iou(b), 50.0 / 150.0, 1e-6);
  EXPECT_EQ(a.iou(c), 0.0f);
  EXPECT_NEAR(a.iou(a), 1.0, 1e-6);
  EXPECT_TRUE(a.contains(0, 0));
  EXPECT_FALSE(a.contains(10, 5));
}

}  // namespace
}  // namespace semfuse::core
