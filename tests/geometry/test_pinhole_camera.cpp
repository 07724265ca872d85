#include <gtest/gtest.h>

#include <opencv2/calib3d.hpp>
#include <random>

#include "semfuse/geometry/pinhole_camera.hpp"
#include "test_utils/test_utils.hpp"

namespace semfuse::geometry {
namespace {

PinholeIntrinsics d455() {
  PinholeIntrinsics k;
  k.width = 848;
  k.height = 480;
  k.fx = 430.0;
  k.fy = 429.0;
  k.cx = 421.5;
  k.cy = 242.0;
  k.k1 = -0.055;
  k.k2 = 0.065;
  k.p1 = 0.0008;
  k.p2 = -0.0004;
  k.k3 = -0.02;
  return k;
}

class PinholeRoundTrip : public ::testing::TestWithParam<bool> {};

TEST_P(PinholeRoundTrip, ProjectThenUnprojectIsTheIdentity) {
  PinholeIntrinsics k = d455();
  if (!GetParam()) k.k1 = k.k2 = k.p1 = k.p2 = k.k3 = 0;
  const PinholeCamera cam(k);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(0, k.width - 1), v(0, k.height - 1), d(0.5, 60);
  for (int i = 0; i < 2000; ++i) {
    const Eigen::Vector2d px(u(rng), v(rng));
    const Eigen::Vector3d p_C = cam.unproject(px) * d(rng);
    const auto back = cam.project(p_C);
    ASSERT_TRUE(back.has_value());
    EXPECT_LT((*back - px).norm(), 1e-6) << px.transpose();
    EXPECT_TRUE(cam.inImage(*back));
  }
}
INSTANTIATE_TEST_SUITE_P(WithAndWithoutDistortion, PinholeRoundTrip, ::testing::Bool());

TEST(PinholeCamera, MatchesOpenCvProjectPoints) {
  const PinholeIntrinsics k = d455();
  const PinholeCamera cam(k);
  std::vector<cv::Point3d> pts;
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> xy(-0.8, 0.8), z(1, 30);
  for (int i = 0; i < 500; ++i) {
    const double depth = z(rng);
    pts.emplace_back(xy(rng) * depth, xy(rng) * 0.6 * depth, depth);
  }
  const cv::Matx33d K(k.fx, 0, k.cx, 0, k.fy, k.cy, 0, 0, 1);
  const std::vector<double> dist = {k.k1, k.k2, k.p1, k.p2, k.k3};
  std::vector<cv::Point2d> ref;
  cv::projectPoints(pts, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K, dist, ref);
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const auto px = cam.project({pts[i].x, pts[i].y, pts[i].z});
    ASSERT_TRUE(px.has_value());
    EXPECT_NEAR(px->x(), ref[i].x, 1e-6);
    EXPECT_NEAR(px->y(), ref[i].y, 1e-6);
  }
}

TEST(PinholeCamera, RejectsPointsBehindOrFarOffAxis) {
  const PinholeCamera cam(d455());
  EXPECT_FALSE(cam.project({0, 0, -1}).has_value());
  EXPECT_FALSE(cam.project({0, 0, 0}).has_value());
  EXPECT_FALSE(cam.project({std::nan(""), 0, 1}).has_value());
  // 80 deg off axis: the distortion polynomial would fold this back into the image.
  EXPECT_FALSE(cam.project({std::tan(80.0 * M_PI / 180), 0, 1}).has_value());
  const auto px = cam.project({0, 0, 5});
  ASSERT_TRUE(px.has_value());
  EXPECT_NEAR(px->x(), 421.5, 1e-9);
  EXPECT_FALSE(cam.inImage({848.0, 10.0}));
  EXPECT_TRUE(cam.inImage({847.4, 479.4}));
  EXPECT_FALSE(cam.inImage({5.0, 5.0}, 10.0));
}

TEST(PinholeIntrinsics, ValidateNamesTheField) {
  PinholeIntrinsics k = d455();
  k.fx = 0;
  SEMFUSE_EXPECT_THROW_WITH(PinholeCamera{k}, "fx");
  k = d455();
  k.width = 0;
  SEMFUSE_EXPECT_THROW_WITH(PinholeCamera{k}, "width");
}

}  // namespace
}  // namespace semfuse::geometry
