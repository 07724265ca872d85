#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "semfuse/geometry/spherical_projection.hpp"
#include "test_utils/test_utils.hpp"

namespace semfuse::geometry {
namespace {

constexpr double kDeg = M_PI / 180.0;

SphericalProjectionConfig os0(int w, int h) {
  SphericalProjectionConfig c;
  c.width = w;
  c.height = h;
  c.fov_up_rad = 45 * kDeg;
  c.fov_down_rad = 45 * kDeg;
  return c;
}

TEST(SphericalProjection, Eq18ByHand) {
  const SphericalProjection proj(os0(1024, 128));
  // u = 1/2 (1 - atan2(y,x)/pi) w: +x -> w/2, +y -> w/4, -y -> 3w/4.
  EXPECT_NEAR(proj.continuousPixel({10, 0, 0}).x(), 512.0, 1e-9);
  EXPECT_NEAR(proj.continuousPixel({0, 10, 0}).x(), 256.0, 1e-9);
  EXPECT_NEAR(proj.continuousPixel({0, -10, 0}).x(), 768.0, 1e-9);
  // v = (1 - (asin(z/r) + f_down)/f) h: horizon -> h/2, +45 deg -> 0, -45 deg -> h.
  EXPECT_NEAR(proj.continuousPixel({10, 0, 0}).y(), 64.0, 1e-9);
  EXPECT_NEAR(proj.continuousPixel({1, 0, 1}).y(), 0.0, 1e-6);
  EXPECT_NEAR(proj.continuousPixel({1, 0, -1}).y(), 128.0, 1e-6);
  // Straight backwards is the seam: atan2 = +pi is column 0, and -pi (u = w) wraps to it.
  EXPECT_EQ(proj.pixelOf({-10, 1e-9f, 0})->u, 0);
  EXPECT_EQ(proj.pixelOf({-10, -0.0f, 0})->u, 0);
  EXPECT_EQ(proj.pixelOf({-10, -1e-9f, 0})->u, 1023);
  // Outside the vertical FoV by more than half a row: no pixel.
  EXPECT_FALSE(proj.pixelOf({1, 0, 1.2f}).has_value());
  EXPECT_FALSE(proj.pixelOf({0, 0, 0}).has_value());
}

class SphericalRoundTrip : public ::testing::TestWithParam<std::tuple<int, int>> {};

TEST_P(SphericalRoundTrip, UnprojectThenProjectIsTheIdentityOnPixelCentres) {
  const auto [w, h] = GetParam();
  const SphericalProjection proj(os0(w, h));
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> range(0.5f, 80.0f);
  for (int v = 0; v < h; v += 3) {
    for (int u = 0; u < w; u += 7) {
      const float r = range(rng);
      const Eigen::Vector3f p = proj.unproject(u, v, r);
      EXPECT_NEAR(p.norm(), r, 1e-4 * r);
      const auto px = proj.pixelOf(p);
      ASSERT_TRUE(px.has_value());
      EXPECT_EQ(px->u, u);
      EXPECT_EQ(px->v, v);
    }
  }
}
INSTANTIATE_TEST_SUITE_P(Sizes, SphericalRoundTrip,
                         ::testing::Values(std::make_tuple(1024, 128), std::make_tuple(512, 64),
                                           std::make_tuple(2048, 128), std::make_tuple(2048, 64)));

TEST(SphericalProjection, FastColumnIsEq18ButWithinMicroradiansOfAnEdge) {
  // The polynomial atan2 against libm's over every direction (1e-5 rad bound), and the
  // column it gives equal to columnOf's away from the columns' edges.
  SphericalProjectionConfig c;
  c.width = 1024;
  const SphericalProjection proj(c);
  double worst = 0;
  std::size_t differ = 0, far_from_edge = 0;
  for (int k = 0; k < 200000; ++k) {
    const double a = -M_PI + 2 * M_PI * (k + 0.37) / 200000;
    const float x = static_cast<float>(7 * std::cos(a)), y = static_cast<float>(7 * std::sin(a));
    worst = std::max(worst, std::abs(double(SphericalProjection::fastAtan2(y, x)) - std::atan2(double(y), double(x))));
    const double u_cont = 0.5 * (1 - std::atan2(double(y), double(x)) / M_PI) * 1024;
    if (std::abs(u_cont - std::round(u_cont)) < 2e-3) continue;  // within 1.2e-5 rad of an edge
    ++far_from_edge;
    differ += proj.columnOfFast(x, y) != proj.pixelOf({x, y, 0.0f})->u;
  }
  EXPECT_LT(worst, 1.2e-5);
  EXPECT_GT(far_from_edge, 199000u);
  EXPECT_EQ(differ, 0u);
  // The seams: +x is column 512's edge, -x (either sign of zero) wraps to column 0.
  EXPECT_EQ(proj.columnOfFast(-1.0f, 0.0f), 0);
  EXPECT_EQ(proj.columnOfFast(-1.0f, -0.0f), 0);
  EXPECT_EQ(SphericalProjection::fastAtan2(0.0f, 0.0f), 0.0f);
}

TEST(SphericalProjection, ClosestPointWinsAndEveryPointKeepsItsPixel) {
  const SphericalProjection proj(os0(512, 64));
  const Eigen::Vector3f dir = proj.unproject(100, 20, 1.0f);
  const std::vector<Eigen::Vector3f> pts = {dir * 20.0f, dir * 5.0f, dir * 12.0f,
                                            proj.unproject(3, 3, 7.0f)};
  const RangeImage img = proj.project(pts);
  const std::size_t k = 20 * 512 + 100;
  EXPECT_EQ(img.index[k], 1);
  EXPECT_NEAR(img.range_m[k], 5.0f, 1e-4);
  EXPECT_EQ(img.num_projected, 4u);
  EXPECT_EQ(img.num_occluded, 2u);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(img.point_pixel[i].u, 100);
    EXPECT_EQ(img.point_pixel[i].v, 20);
  }
  EXPECT_EQ(img.index[3 * 512 + 3], 3);
  std::size_t filled = 0;
  for (auto idx : img.index) filled += idx >= 0;
  EXPECT_EQ(filled, 2u);
}

TEST(SphericalProjection, RangeLimitsDropPoints) {
  SphericalProjectionConfig c = os0(512, 64);
  c.min_range_m = 1.0;
  c.max_range_m = 50.0;
  const SphericalProjection proj(c);
  EXPECT_FALSE(proj.pixelOf({0.5f, 0, 0}).has_value());
  EXPECT_FALSE(proj.pixelOf({50.5f, 0, 0}).has_value());
  EXPECT_TRUE(proj.pixelOf({49.5f, 0, 0}).has_value());
}

TEST(SphericalProjection, BeamTableForAKittiLikeSensor) {
  // HDL-64E-like: 64 beams from +2 to -24.9 deg, unevenly spaced as real sensors are.
  SphericalProjectionConfig c;
  c.width = 2048;
  c.height = 64;
  for (int i = 0; i < 64; ++i) {
    const double s = i / 63.0;
    c.beam_elevations_rad.push_back((2.0 - 26.9 * (0.6 * s + 0.4 * s * s)) * kDeg);
  }
  c.fov_up_rad = 2.0 * kDeg;
  c.fov_down_rad = 24.9 * kDeg;
  const SphericalProjection proj(c);
  for (int v = 0; v < 64; ++v) {
    const Eigen::Vector3f p = proj.unproject(1000, v, 15.0f);
    EXPECT_NEAR(std::asin(p.z() / p.norm()), c.beam_elevations_rad[v], 1e-6);
    EXPECT_EQ(proj.pixelOf(p)->v, v) << v;
  }
  EXPECT_FALSE(proj.pixelOf({10, 0, 5}).has_value());  // 26.6 deg up: above every beam
  c.beam_elevations_rad[10] = c.beam_elevations_rad[9];
  SEMFUSE_EXPECT_THROW_WITH(SphericalProjection{c}, "beam_elevations_rad[10]");
}

TEST(SphericalProjection, RowsFromRingsTakeTheBeamWhateverTheElevation) {
  SphericalProjectionConfig c;
  c.width = 360;
  c.height = 4;
  c.fov_up_rad = 2.0 * kDeg;
  c.fov_down_rad = 6.0 * kDeg;  // 2 deg rows
  const SphericalProjection proj(c);
  // Three points of beam 2 whose elevations scatter over rows 1 to 3 (and one beyond the
  // FoV), as a real sensor's do.
  const std::vector<Eigen::Vector3f> pts = {{10, 0, std::tan(-1.0f * 0.01745f) * 10}, {0, 10, std::tan(-4.5f * 0.01745f) * 10},
                                            {-10, 0, std::tan(-5.9f * 0.01745f) * 10}, {0, -10, std::tan(5.0f * 0.01745f) * 10}};
  const std::vector<std::uint16_t> rings = {2, 2, 2, 2};
  const RangeImage by_elevation = proj.project(pts), by_ring = proj.project(pts, &rings);
  EXPECT_EQ(by_elevation.point_pixel[0].v, 1);
  EXPECT_EQ(by_elevation.point_pixel[2].v, 3);
  EXPECT_EQ(by_elevation.point_pixel[3].v, -1);  // above the FoV
  for (std::size_t i = 0; i < pts.size(); ++i) {
    EXPECT_EQ(by_ring.point_pixel[i].v, 2) << i;
    if (i < 3) {
      EXPECT_EQ(by_ring.point_pixel[i].u, by_elevation.point_pixel[i].u) << i;  // the columns are Eq. (18)'s
    }
  }
  EXPECT_EQ(by_ring.point_pixel[3].u, 270);  // azimuth -90 deg: 0.5 (1 + 1/2) 360
  EXPECT_EQ(by_ring.num_projected, 4u);
  // Halved rows (a subsampled image): beam 5 goes to row 2; a beam beyond the image gets none.
  const std::vector<std::uint16_t> high = {5, 1, 9, 7};
  const RangeImage halved = proj.project(pts, &high, 2);
  EXPECT_EQ(halved.point_pixel[0].v, 2);
  EXPECT_EQ(halved.point_pixel[1].v, 0);
  EXPECT_EQ(halved.point_pixel[2].v, -1);
  EXPECT_EQ(halved.point_pixel[3].v, 3);
  const std::vector<std::uint16_t> short_rings = {1, 2};
  SEMFUSE_EXPECT_THROW_WITH(proj.project(pts, &short_rings), "2 rings for 4 points");
}

TEST(SphericalProjectionConfig, ValidateNamesTheField) {
  SphericalProjectionConfig c = os0(0, 64);
  SEMFUSE_EXPECT_THROW_WITH(c.validate(), "width");
  c = os0(512, 64);
  c.max_range_m = 0;
  SEMFUSE_EXPECT_THROW_WITH(c.validate(), "max_range_m");
  c = os0(512, 64);
  c.beam_elevations_rad = {0.1, 0.0};
  SEMFUSE_EXPECT_THROW_WITH(c.validate(), "beam_elevations_rad");
}

}  // namespace
}  // namespace semfuse::geometry
