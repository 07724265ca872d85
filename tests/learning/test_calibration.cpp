// Temperature scaling (learning/calibration.hpp): the fit recovers the temperature of scores
// made over- or underconfident by a known factor, and lowers the NLL and the calibration
// error; bad samples are named.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "semfuse/learning/calibration.hpp"
#include "test_utils/test_utils.hpp"

namespace semfuse::learning {
namespace {

/// Samples whose labels are drawn from softmax(z) and whose scores are z * factor: a network
/// `factor` times too confident (factor > 1) or too timid (< 1). T = factor calibrates them.
CalibrationSamples scaledSamples(double factor, std::size_t n, std::uint64_t seed) {
  constexpr std::size_t C = 5;
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> logit(0.0, 1.5);
  CalibrationSamples s;
  s.classes = C;
  std::vector<double> z(C), p(C);
  for (std::size_t i = 0; i < n; ++i) {
    double sum = 0;
    for (std::size_t c = 0; c < C; ++c) z[c] = logit(rng) + (c == i % C ? 2.0 : 0.0), sum += p[c] = std::exp(z[c]);
    std::discrete_distribution<int> draw(p.begin(), p.end());
    s.labels.push_back(draw(rng));
    for (std::size_t c = 0; c < C; ++c) s.log_probs.push_back(static_cast<float>(z[c] * factor + 3.0));  // any offset
  }
  return s;
}

TEST(Calibration, TheFitRecoversTheTemperatureOfScaledScores) {
  for (const double factor : {2.5, 0.5}) {
    const TemperatureFit f = fitTemperature(scaledSamples(factor, 40'000, 3));
    EXPECT_NEAR(f.temperature, factor, 0.05 * factor) << factor;
    EXPECT_EQ(f.samples, 40'000u);
    EXPECT_LT(f.after.nll, f.before.nll - 0.01) << factor;
    EXPECT_LT(f.after.ece, 0.02) << factor;
    EXPECT_GT(f.before.ece, 0.05) << factor;
    // The arg-max, and so the accuracy, does not depend on T.
    EXPECT_DOUBLE_EQ(f.after.accuracy, f.before.accuracy);
    // Overconfident scores lose confidence, timid ones gain it.
    EXPECT_EQ(f.after.confidence < f.before.confidence, factor > 1) << factor;
  }
  // Calibrated scores keep T near 1.
  EXPECT_NEAR(fitTemperature(scaledSamples(1.0, 40'000, 4)).temperature, 1.0, 0.05);
}

TEST(Calibration, ScoresOfKnownCases) {
  // Two classes, scores (0, log 3): p = (1/4, 3/4). Label 1 twice: NLL = log(4/3), confidence
  // 3/4, accuracy 1, ECE |1 - 3/4|.
  CalibrationSamples s;
  s.classes = 2;
  s.log_probs = {0.0f, std::log(3.0f), 0.0f, std::log(3.0f)};
  s.labels = {1, 1};
  const CalibrationScore r = scoreCalibration(s, 1.0);
  EXPECT_NEAR(r.nll, std::log(4.0 / 3.0), 1e-6);
  EXPECT_NEAR(r.confidence, 0.75, 1e-6);
  EXPECT_DOUBLE_EQ(r.accuracy, 1.0);
  EXPECT_NEAR(r.ece, 0.25, 1e-6);
  // At T = 2 the scores halve: p = (1 / (1 + sqrt 3), sqrt 3 / (1 + sqrt 3)).
  EXPECT_NEAR(scoreCalibration(s, 2.0).confidence, std::sqrt(3.0) / (1 + std::sqrt(3.0)), 1e-6);
}

TEST(Calibration, BadSamplesAreNamed) {
  CalibrationSamples s;
  s.classes = 3;
  SEMFUSE_EXPECT_THROW_WITH(scoreCalibration(s, 1.0), "no samples");
  s.log_probs = {0, 0, 0, 0, 0, 0};
  s.labels = {0, 3};
  SEMFUSE_EXPECT_THROW_WITH(scoreCalibration(s, 1.0), "sample 1 has label 3 outside [0, 3)");
  s.labels = {0, 1};
  SEMFUSE_EXPECT_THROW_WITH(scoreCalibration(s, 0.0), "the temperature must be positive");
  s.log_probs.pop_back();
  SEMFUSE_EXPECT_THROW_WITH(scoreCalibration(s, 1.0), "5 scores for 2 samples of 3 classes");
}

}  // namespace
}  // namespace semfuse::learning
