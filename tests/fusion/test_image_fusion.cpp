#include <gtest/gtest.h>

#include <cmath>

#include "semfuse/core/log_prob.hpp"
#include "semfuse/fusion/image_fusion.hpp"
#include "test_utils/test_utils.hpp"

namespace semfuse::fusion {
namespace {

const core::LabelSpace& space() {
  static const core::LabelSpace s = core::LabelSpace::semfuse15();
  return s;
}

geometry::PinholeCamera smallCamera() {
  geometry::PinholeIntrinsics k;
  k.width = 32;
  k.height = 24;
  k.fx = k.fy = 50;
  k.cx = 15.5;
  k.cy = 11.5;
  return geometry::PinholeCamera(k);
}

/// Every pixel the same distribution: `p` on class `a`, the rest on class `b`.
core::ProbImage uniformImage(core::ClassId a, float p, core::ClassId b) {
  core::ProbImage img(32, 24, 15, core::ScoreKind::kProbabilities, 0.0f);
  for (int v = 0; v < 24; ++v)
    for (int u = 0; u < 32; ++u) img.at(u, v)[a] = p, img.at(u, v)[b] = 1 - p;
  return img;
}

/// Like uniformImage, but every other class keeps 1 % (a soft-max never gives exactly 0).
core::ProbImage softImage(core::ClassId a, float p, core::ClassId b) {
  core::ProbImage img(32, 24, 15, core::ScoreKind::kProbabilities, 0.01f);
  for (int v = 0; v < 24; ++v)
    for (int u = 0; u < 32; ++u) img.at(u, v)[a] = p - 0.065f, img.at(u, v)[b] = 1 - p - 0.065f;
  return img;
}

cv::Mat flatDepth(float z) { return cv::Mat(24, 32, CV_32FC1, cv::Scalar(z)); }

TEST(ImageFusion, TemporalSmoothingIsEq6WithPerClassAlpha) {
  const core::ClassId building = space().id("building"), road = space().id("road"), person = space().id("person");
  ImageFusion fusion({}, space(), smallCamera());
  ImageFusionStats st;
  const core::ProbImage first = fusion.fuse(uniformImage(building, 0.9f, road), flatDepth(5), geometry::SE3(), {}, {}, &st);
  EXPECT_EQ(st.smoothed, 0u);
  EXPECT_NEAR(first.at(3, 3)[building], 0.9, 1e-6);
  const core::ProbImage second = fusion.fuse(uniformImage(road, 0.9f, building), flatDepth(5), geometry::SE3(), {}, {}, &st);
  EXPECT_EQ(st.smoothed, 32u * 24u);
  // Both static (alpha 0.25): p_road = 0.25 * 0.9 + 0.75 * 0.1, p_building = 0.25 * 0.1 + 0.75 * 0.9.
  EXPECT_NEAR(second.at(10, 7)[road], 0.25 * 0.9 + 0.75 * 0.1, 1e-6);
  EXPECT_NEAR(second.at(10, 7)[building], 0.25 * 0.1 + 0.75 * 0.9, 1e-6);
  // A person walking in: alpha 0.8 lets the current frame win at once.
  const core::ProbImage third = fusion.fuse(uniformImage(person, 0.9f, road), flatDepth(5), geometry::SE3(), {}, {}, &st);
  const float* p = third.at(10, 7);
  const double raw_person = 0.8 * 0.9, raw_road = 0.25 * 0.1 + 0.75 * second.at(10, 7)[road],
               raw_building = 0.75 * second.at(10, 7)[building];
  const double z = raw_person + raw_road + raw_building;
  EXPECT_NEAR(p[person], raw_person / z, 1e-5);
  EXPECT_EQ(core::argmax(p, 15), person);
}

/// The same from logits (the vector pair kernels' path): every pixel corresponds to itself.
TEST(ImageFusion, TemporalSmoothingFromLogitsIsEq6) {
  const core::ClassId building = space().id("building"), road = space().id("road"), person = space().id("person");
  auto logits = [](const core::ProbImage& p, float shift) {
    core::ProbImage l(p.width(), p.height(), p.channels(), core::ScoreKind::kLogits);
    for (std::size_t i = 0; i < p.data().size(); ++i) l.data()[i] = std::log(p.data()[i]) + shift;
    return l;
  };
  ImageFusion fusion({}, space(), smallCamera());
  ImageFusionStats st;
  const core::ProbImage a = softImage(building, 0.9f, road), b = softImage(person, 0.9f, road);
  fusion.fuse(logits(a, 3.0f), flatDepth(5), geometry::SE3(), {}, {}, &st);
  const core::ProbImage out = fusion.fuse(logits(b, -7.0f), flatDepth(5), geometry::SE3(), {}, {}, &st);
  EXPECT_EQ(st.smoothed, 32u * 24u);
  for (int v = 0; v < 24; v += 5) {
    for (int u = 0; u < 32; u += 3) {
      // Eq. (6): normalize(alpha o p + (1 - alpha) o p_prev), alpha 0.8 for dynamic classes, 0.25 else.
      std::vector<double> q(15);
      double z = 0;
      for (int c = 0; c < 15; ++c) {
        const double alpha = space().isDynamic(static_cast<core::ClassId>(c)) ? 0.8 : 0.25;
        z += q[c] = alpha * b.at(u, v)[c] + (1 - alpha) * a.at(u, v)[c];
      }
      for (int c = 0; c < 15; ++c) ASSERT_NEAR(out.at(u, v)[c], q[c] / z, 1e-6) << u << "," << v << " class " << c;
    }
  }
}

TEST(ImageFusion, CorrespondencesFollowTheMotionAndFailOnDepthDisagreement) {
  ImageFusion fusion({}, space(), smallCamera());
  ImageFusionStats st;
  fusion.fuse(uniformImage(2, 0.9f, 0), flatDepth(5), geometry::SE3(), {}, {}, &st);
  // The camera moves 0.1 m to the right: the plane at 5 m shifts by one pixel.
  const geometry::SE3 moved = geometry::SE3::fromYawPitchRoll(0, 0, 0, {0.1, 0, 0});
  fusion.fuse(uniformImage(2, 0.9f, 0), flatDepth(5), moved, {}, {}, &st);
  EXPECT_GE(st.smoothed, 31u * 24u - 24u);
  EXPECT_LT(st.smoothed, 32u * 24u);  // the newly seen column has no correspondence
  fusion.fuse(uniformImage(2, 0.9f, 0), flatDepth(6), moved, {}, {}, &st);  // 20 % deeper: occlusion
  EXPECT_EQ(st.smoothed, 0u);
}

TEST(ImageFusion, SmoothingReducesLabelFlipsOfStaticPixels) {
  // A static scene whose CNN output hesitates between two static classes from frame to frame.
  auto run = [](float alpha_static) {
    ImageFusionConfig cfg;
    cfg.alpha_static = alpha_static;
    ImageFusion fusion(cfg, space(), smallCamera());
    int flips = 0;
    core::ClassId last = core::kUnknownClass;
    for (int f = 0; f < 40; ++f) {
      const float p = (f % 3 == 0) ? 0.45f : 0.6f;  // every third frame the wrong class leads
      const core::ProbImage out = fusion.fuse(uniformImage(6, p, 7), flatDepth(8), geometry::SE3(), {}, {});
      const core::ClassId now = core::argmax(out.at(5, 5), 15);
      flips += (f > 0 && now != last);
      last = now;
    }
    return flips;
  };
  const int raw = run(1.0f), smoothed = run(0.25f);
  EXPECT_GT(raw, 20);           // a flip at nearly every third frame
  EXPECT_LT(smoothed, raw / 5);  // only while the smoothed estimate settles
}

TEST(ImageFusion, RgbAndThermalDetectionsReachTheImage) {
  const core::ClassId person = space().id("person");
  ImageFusion fusion({}, space(), smallCamera());
  const auto thermal_cam = smallCamera();
  core::Detection2D rgb;
  rgb.box = {2, 2, 8, 8};
  rgb.class_id = person;
  rgb.score = 0.9f;
  core::Detection2D warm = rgb;
  warm.box = {20, 10, 30, 20};  // in the thermal image, which here sees what the RGB camera sees
  ThermalView thermal{&thermal_cam, geometry::SE3(), {warm}};
  cv::Mat depth = flatDepth(7);
  depth(cv::Rect(26, 10, 6, 10)).setTo(0);  // no depth: thermal detections cannot reach these
  ImageFusionStats st;
  const core::ProbImage out = fusion.fuse(softImage(0, 0.7f, 1), depth, geometry::SE3(), {rgb}, thermal, &st);
  EXPECT_EQ(core::argmax(out.at(5, 5), 15), person);   // RGB box centre
  EXPECT_EQ(core::argmax(out.at(24, 15), 15), person); // thermal box, with depth
  EXPECT_EQ(core::argmax(out.at(28, 15), 15), 0);      // thermal box, no depth
  EXPECT_EQ(core::argmax(out.at(15, 2), 15), 0);       // outside every box
  EXPECT_EQ(st.rgb_detection_pixels, 36u);
  EXPECT_EQ(st.thermal_detection_pixels, 6u * 10u);
}

TEST(ImageFusion, WrongSizesAreNamed) {
  ImageFusion fusion({}, space(), smallCamera());
  core::ProbImage wrong(16, 24, 15, core::ScoreKind::kLogits);
  SEMFUSE_EXPECT_THROW_WITH(fusion.fuse(wrong, cv::Mat(), geometry::SE3(), {}, {}), "the camera needs 32x24x15");
  SEMFUSE_EXPECT_THROW_WITH(fusion.fuse(uniformImage(0, 0.5f, 1), cv::Mat(10, 10, CV_32FC1), geometry::SE3(), {}, {}), "depth");
  ImageFusionConfig bad;
  bad.alpha_dynamic = 1.5f;
  SEMFUSE_EXPECT_THROW_WITH(ImageFusion(bad, space(), smallCamera()), "alpha_dynamic");
}

}  // namespace
}  // namespace semfuse::fusion
