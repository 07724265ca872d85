#include <gtest/gtest.h>

#include <opencv2/calib3d.hpp>
#include <limits>
#include <random>

#include "semfuse/geometry/pinhole_camera.hpp"
#include "semfuse/geometry/se3.hpp"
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

/// The vectorised float projection of whole point arrays gives project()'s pixels (to
/// float precision) for exactly the points project() and inImage() accept, at every SIMD
/// level: behind the camera, NaN, far off-axis (where the distortion folds back) and outside
/// the image are all left out; n is no multiple of the vector width.
TEST_P(PinholeRoundTrip, ProjectVisibleAgreesWithProject) {
  PinholeIntrinsics k = d455();
  if (!GetParam()) k.k1 = k.k2 = k.p1 = k.p2 = k.k3 = 0;
  const PinholeCamera cam(k);
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> lateral(-40, 40), depth(-5, 40);
  const SE3 T_C_X(Eigen::AngleAxisd(0.3, Eigen::Vector3d(0.2, 1, 0.1).normalized()).toRotationMatrix(), Eigen::Vector3d(0.5, -0.2, 1.0));
  const std::size_t n = 5003;
  std::vector<float> x(n), y(n), z(n);
  for (std::size_t i = 0; i < n; ++i) x[i] = lateral(rng), y[i] = lateral(rng), z[i] = depth(rng);
  x[17] = std::numeric_limits<float>::quiet_NaN();
  z[4242] = std::numeric_limits<float>::quiet_NaN();
  const Eigen::Matrix<float, 3, 4> M = T_C_X.matrix3x4().cast<float>();
  for (const core::SimdLevel level : test::simdLevels()) {
    const test::ScopedSimdLevel scoped(level);
    std::vector<std::uint32_t> index(n);
    std::vector<float> u(n), v(n);
    const std::size_t seen = cam.projectVisible(M, x.data(), y.data(), z.data(), n, 0.3f, index.data(), u.data(), v.data());
    std::size_t expected = 0, near_border = 0, j = 0;
    for (std::size_t i = 0; i < n; ++i) {
      const Eigen::Vector3d p = M.cast<double>().leftCols<3>() * Eigen::Vector3d(x[i], y[i], z[i]) + M.cast<double>().col(3);
      const auto uv = cam.project(p, 0.3);
      const bool in = uv && cam.inImage(*uv);
      // Float and double may disagree within rounding of the border: such points are skipped.
      const bool borderline = uv && (cam.inImage(*uv, -1e-3) != cam.inImage(*uv, 1e-3));
      near_border += borderline;
      const bool got = j < seen && index[j] == i;
      if (!borderline) {
        EXPECT_EQ(got, in) << core::simdLevelName(level) << " point " << i;
      }
      if (got && in) {
        EXPECT_NEAR(u[j], uv->x(), 2e-3) << i;
        EXPECT_NEAR(v[j], uv->y(), 2e-3) << i;
      }
      expected += in;
      j += got;
    }
    EXPECT_EQ(j, seen);
    EXPECT_GT(expected, n / 10);  // a fair share of the points is seen
    EXPECT_NEAR(static_cast<double>(seen), static_cast<double>(expected), static_cast<double>(near_border));
  }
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
