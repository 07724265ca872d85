// The vector kernels of image and cloud fusion (core/simd.hpp) against plain reference
// arithmetic, at every SIMD level this CPU runs, and for the class counts that take each
// kernel layout: 3 (the plain loop), 5 and 15 (4 lanes; 8 lanes at AVX2 for 15), 20.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>

#include "semfuse/core/log_prob.hpp"
#include "semfuse/fusion/cloud_fusion.hpp"
#include "semfuse/fusion/image_fusion.hpp"
#include "test_utils/test_utils.hpp"

namespace semfuse::fusion {
namespace {

/// A label space of n classes, every third one dynamic.
core::LabelSpace labelSpace(int n) {
  std::string yaml = "name: t" + std::to_string(n) + "\nclasses:\n";
  for (int c = 0; c < n; ++c) {
    yaml += "  - {name: c" + std::to_string(c) + ", color: [1, 2, 3], dynamic: " + (c % 3 == 0 ? "true" : "false") + "}\n";
  }
  return core::LabelSpace::fromYamlString(yaml, "test");
}

geometry::PinholeCamera oddCamera() {  // odd width: pairs and vectors leave tails
  geometry::PinholeIntrinsics k;
  k.width = 37;
  k.height = 11;
  k.fx = k.fy = 30;
  k.cx = 18.2;
  k.cy = 5.1;
  k.k1 = -0.05;
  k.p1 = 0.001;
  return geometry::PinholeCamera(k);
}

/// Logits of spread 3; every 7th pixel shifted by +150 and every 11th by -120, beyond the
/// range where the soft-max may skip the shift by the maximum.
core::ProbImage randomLogits(int w, int h, int C, std::mt19937& rng) {
  core::ProbImage img(w, h, C, core::ScoreKind::kLogits);
  std::normal_distribution<float> g(0, 3);
  for (std::size_t i = 0; i < img.data().size(); ++i) {
    const std::size_t pixel = i / static_cast<std::size_t>(C);
    img.data()[i] = g(rng) + (pixel % 7 == 0 ? 150.0f : 0.0f) - (pixel % 11 == 0 ? 120.0f : 0.0f);
  }
  return img;
}

template <class A, class B>
double maxAbsDiff(const A& a, const B& b) {
  double d = 0;
  for (std::size_t i = 0; i < a.size(); ++i) d = std::max(d, std::abs(static_cast<double>(a[i]) - b[i]));
  return d;
}

TEST(FusionKernels, ImageFusionIsEq2And7ByHandAndTheSameAtEveryLevel) {
  std::mt19937 rng(5);
  for (const int C : {3, 5, 15, 20}) {
    const core::LabelSpace space = labelSpace(C);
    const geometry::PinholeCamera cam = oddCamera();
    const core::ProbImage s1 = randomLogits(37, 11, C, rng), s2 = randomLogits(37, 11, C, rng);
    cv::Mat depth(11, 37, CV_32FC1);
    for (int v = 0; v < 11; ++v)
      for (int u = 0; u < 37; ++u) depth.at<float>(v, u) = (u + v) % 7 == 0 ? 0.0f : 3.0f + 0.05f * u;  // some holes
    core::Detection2D box;
    box.box = {4.0f, 2.0f, 20.0f, 9.0f};
    box.class_id = 1;
    box.score = 0.7f;
    const geometry::SE3 T0, T1 = geometry::SE3::fromYawPitchRoll(0.02, 0, 0, {0.03, 0, 0});
    const ThermalView thermal{&cam, geometry::SE3::fromYawPitchRoll(0, 0, 0, {0.05, 0, 0}), {box}};
    std::vector<core::ScoreBuffer> first, second;
    std::vector<ImageFusionStats> stats;
    for (const core::SimdLevel level : test::simdLevels()) {
      const test::ScopedSimdLevel scoped(level);
      ImageFusion fusion({}, space, cam);
      first.push_back(fusion.fuse(s1, cv::Mat(), T0, {box}, std::nullopt).data());
      ImageFusionStats st;
      second.push_back(fusion.fuse(s2, depth, T1, {box}, thermal, &st).data());  // no depth before: no smoothing yet
      stats.push_back(st);
      second.back() = fusion.fuse(s1, depth, T0, {box}, thermal, &st).data();  // smoothing over the motion
      stats.push_back(st);
    }
    // Frame 1 by hand: Eq. (2), then Eq. (7) with the Gaussian weight and the
    // maximum-entropy completion, in double.
    for (int v = 0; v < 11; ++v) {
      for (int u = 0; u < 37; ++u) {
        std::vector<double> p(C);
        double m = -1e30, z = 0;
        for (int c = 0; c < C; ++c) m = std::max<double>(m, s1.at(u, v)[c]);
        for (int c = 0; c < C; ++c) z += p[c] = std::exp(s1.at(u, v)[c] - m);
        if (box.box.contains(static_cast<float>(u), static_cast<float>(v))) {
          const double pd = std::clamp<double>(detectionProbability(box, u, v), 1e-6, 1 - 1e-6);
          z -= p[1];
          p[1] *= pd / ((1 - pd) / (C - 1));
          z += p[1];
        }
        for (int c = 0; c < C; ++c) {
          ASSERT_NEAR(first[0][(static_cast<std::size_t>(v) * 37 + u) * C + c], p[c] / z, 2e-6) << C << " classes, pixel " << u << "," << v;
        }
      }
    }
    if (first.size() < 2) continue;  // no AVX2 here: the baseline alone
    EXPECT_LT(maxAbsDiff(first[0], first[1]), 1e-6) << C;
    EXPECT_LT(maxAbsDiff(second[0], second[1]), 1e-6) << C;
    EXPECT_GT(stats[1].smoothed, 100u) << C;
    EXPECT_GT(stats[1].thermal_detection_pixels, 20u) << C;
    EXPECT_EQ(stats[1].smoothed, stats[3].smoothed) << C;
    EXPECT_EQ(stats[1].thermal_detection_pixels, stats[3].thermal_detection_pixels) << C;
  }
}

TEST(FusionKernels, CloudFusionIsTheScalarBayesUpdateAtEveryLevel) {
  std::mt19937 rng(9);
  for (const int C : {3, 5, 15, 20}) {
    geometry::PinholeIntrinsics k;
    k.width = 64, k.height = 48, k.fx = k.fy = 40, k.cx = 31.7, k.cy = 23.2, k.k1 = -0.03;
    const geometry::PinholeCamera cam(k);
    geometry::Trajectory still;
    still.append(0.0, geometry::SE3());
    still.append(1.0, geometry::SE3());
    const core::ProbImage scores = randomLogits(64, 48, C, rng);
    core::PointCloud cloud;
    std::uniform_real_distribution<float> lateral(-6, 6), depth(-2, 8);
    std::normal_distribution<float> g(0, 2);
    for (int i = 0; i < 3001; ++i) cloud.push_back({lateral(rng), lateral(rng), depth(rng)}, 0.5f, 0, 0);
    cloud.initLogProbs(C);
    for (std::size_t i = 0; i < cloud.size(); ++i) {
      std::vector<float> l(C);
      for (float& x : l) x = g(rng);
      core::logSoftmax(l.data(), cloud.logProbs(i), C);
    }
    // By hand: project() in double, interpolateScores and bayesUpdateScores.
    core::PointCloud expected = cloud;
    std::vector<bool> borderline(cloud.size(), false);
    for (std::size_t i = 0; i < cloud.size(); ++i) {
      const auto uv = cam.project(cloud.positions[i].cast<double>(), 0.3);
      if (!uv || !cam.inImage(*uv)) continue;
      borderline[i] = cam.inImage(*uv, -1e-3) != cam.inImage(*uv, 1e-3);
      std::vector<float> s(C);
      interpolateScores(scores, uv->x(), uv->y(), s.data());
      bayesUpdateScores(scores.kind(), s.data(), expected.logProbs(i), C);
    }
    std::vector<std::vector<float>> results;
    for (const core::SimdLevel level : test::simdLevels()) {
      const test::ScopedSimdLevel scoped(level);
      core::PointCloud fused = cloud;
      const CloudFusionStats st = fuseCloud(fused, C, still, geometry::SE3(), {{&cam, geometry::SE3(), 0.5, &scores, {}}}, {});
      EXPECT_GT(st.in_any_camera, 300u);
      for (std::size_t i = 0; i < cloud.size(); ++i) {
        if (borderline[i]) continue;
        for (int c = 0; c < C; ++c) {
          ASSERT_NEAR(fused.logProbs(i)[c], expected.logProbs(i)[c], 2e-4) << core::simdLevelName(level) << ", " << C << " classes, point " << i;
        }
      }
      results.push_back(fused.logProbData());
    }
    if (results.size() == 2) {  // pixels differ by float rounding (FMA or not): ~1e-5 px
      EXPECT_LT(maxAbsDiff(results[0], results[1]), 2e-4) << C;
    }
  }
}

}  // namespace
}  // namespace semfuse::fusion
