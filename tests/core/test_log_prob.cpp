#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>

#include "semfuse/core/log_prob.hpp"

namespace semfuse::core {
namespace {

constexpr std::size_t kC = 15;

std::vector<float> randomDistribution(std::mt19937& rng, std::size_t n, float sharpness) {
  std::normal_distribution<float> g(0.0f, sharpness);
  std::vector<float> logits(n), out(n);
  for (auto& l : logits) l = g(rng);
  logSoftmax(logits.data(), out.data(), n);
  return out;
}

double sumExp(const std::vector<float>& l) {
  double s = 0;
  for (float v : l) s += std::exp(static_cast<double>(v));
  return s;
}

TEST(LogProb, LogSumExpFactorsOutTheLargestTerm) {
  const float big[3] = {1000.0f, 1000.0f, -1000.0f};  // exp(1000) overflows a naive sum
  EXPECT_NEAR(logSumExp(big, 3), 1000.0f + std::log(2.0f), 1e-3);
  const float small[2] = {-1000.0f, -1000.0f};  // exp(-1000) underflows a naive sum
  EXPECT_NEAR(logSumExp(small, 2), -1000.0f + std::log(2.0f), 1e-3);
  const float mixed[3] = {std::log(0.2f), std::log(0.3f), std::log(0.5f)};
  EXPECT_NEAR(logSumExp(mixed, 3), 0.0f, 1e-6);
}

TEST(LogProb, LogSoftmaxIsEq2) {
  const float c[4] = {1.0f, 2.0f, -0.5f, 3.0f};
  float out[4];
  logSoftmax(c, out, 4);
  double z = 0;
  for (float v : c) z += std::exp(static_cast<double>(v));
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(std::exp(out[i]), std::exp(c[i]) / z, 1e-6);
}

TEST(LogProb, BayesUpdateEqualsNormalisedProductInLongDouble) {
  std::mt19937 rng(42);
  for (int trial = 0; trial < 50; ++trial) {
    std::vector<float> post = randomDistribution(rng, kC, 3.0f);
    std::vector<long double> ref(kC);
    for (std::size_t i = 0; i < kC; ++i) ref[i] = std::exp(static_cast<long double>(post[i]));
    for (int k = 0; k < 5; ++k) {
      const std::vector<float> obs = randomDistribution(rng, kC, 3.0f);
      bayesUpdateLog(post.data(), obs.data(), kC);
      long double z = 0;  // Eq. (8) computed directly
      for (std::size_t i = 0; i < kC; ++i) {
        ref[i] *= std::exp(static_cast<long double>(obs[i]));
        z += ref[i];
      }
      for (auto& r : ref) r /= z;
    }
    for (std::size_t i = 0; i < kC; ++i) {
      const long double p = std::exp(static_cast<long double>(post[i]));
      EXPECT_NEAR(static_cast<double>(p), static_cast<double>(ref[i]), 2e-5) << "class " << i;
    }
    EXPECT_NEAR(sumExp(post), 1.0, 1e-5);
  }
}

TEST(LogProb, ConfidentContradictingObservationsStayFinite) {
  // The paper's failure case (Sec. 3.4): P(l_i|X_k) ~ 1, P(l_j|X_k+1) ~ 1, and ~0 for the
  // other class in each. A float product of probabilities underflows to 0/0.
  std::vector<float> a(2), b(2);
  const float pa[2] = {1.0f - 1e-30f, 1e-30f};
  const float pb[2] = {1e-30f, 1.0f - 1e-30f};
  probToLog(pa, a.data(), 2);
  probToLog(pb, b.data(), 2);
  const float naive0 = pa[0] * pb[0], naive1 = pa[1] * pb[1];
  EXPECT_EQ(naive0 * naive1, 0.0f);  // the naive product has lost all information
  bayesUpdateLog(a.data(), b.data(), 2);
  EXPECT_TRUE(std::isfinite(a[0]) && std::isfinite(a[1]));
  EXPECT_NEAR(std::exp(a[0]), 0.5, 1e-6);  // equal evidence both ways: undecided
  EXPECT_NEAR(sumExp(a), 1.0, 1e-5);
}

TEST(LogProb, ThousandRepeatedUpdatesStayFiniteAndNormalised) {
  std::mt19937 rng(7);
  std::vector<float> post(kC, -std::log(static_cast<float>(kC)));
  const std::vector<float> confident = [] {
    std::vector<float> l(kC);
    maxEntropyLog(3, 0.99f, l.data(), kC);
    return l;
  }();
  for (int k = 0; k < 1000; ++k) {
    const std::vector<float> obs = k % 3 == 0 ? randomDistribution(rng, kC, 5.0f) : confident;
    bayesUpdateLog(post.data(), obs.data(), kC);
    for (float v : post) ASSERT_TRUE(std::isfinite(v)) << "update " << k;
    ASSERT_NEAR(sumExp(post), 1.0, 1e-5) << "update " << k;
    for (float v : post) ASSERT_GE(v, kLogProbFloor);
  }
  EXPECT_EQ(argmax(post.data(), kC), 3);
  // The floor lets the estimate recover from 1,000 confident updates in a few dozen.
  std::vector<float> other(kC);
  maxEntropyLog(5, 0.99f, other.data(), kC);
  int steps = 0;
  while (argmax(post.data(), kC) != 5 && steps < 1000) {
    bayesUpdateLog(post.data(), other.data(), kC);
    ++steps;
  }
  EXPECT_LT(steps, 1000);
}

TEST(LogProb, MaxEntropyDistribution) {
  std::vector<float> l(kC);
  maxEntropyLog(9, 0.8f, l.data(), kC);
  EXPECT_NEAR(std::exp(l[9]), 0.8, 1e-6);
  for (std::size_t i = 0; i < kC; ++i) {
    if (i != 9) {
      EXPECT_NEAR(std::exp(l[i]), 0.2 / 14.0, 1e-7);
    }
  }
  EXPECT_NEAR(sumExp(l), 1.0, 1e-6);
  maxEntropyLog(0, 1.0f, l.data(), kC);  // clamped: stays finite
  for (float v : l) EXPECT_TRUE(std::isfinite(v));
}

TEST(LogProb, ProbToLogHandlesZerosAndEntropy) {
  const float p[3] = {0.0f, 0.5f, 0.5f};
  float l[3];
  probToLog(p, l, 3);
  EXPECT_TRUE(std::isfinite(l[0]));
  EXPECT_NEAR(std::exp(l[1]), 0.5, 1e-6);
  EXPECT_NEAR(entropyLog(l, 3), std::log(2.0), 1e-5);
  float back[3];
  logToProb(l, back, 3);
  EXPECT_NEAR(back[2], 0.5f, 1e-6);
}

TEST(LogProb, ExpFastMatchesStdExp) {
  double worst = 0.0;
  for (float x = -87.0f; x <= 88.0f; x += 0.0137f) {
    const double ref = std::exp(static_cast<double>(x));
    worst = std::max(worst, std::abs(expFast(x) - ref) / ref);
  }
  EXPECT_LT(worst, 2e-7);
  EXPECT_EQ(expFast(0.0f), 1.0f);
  EXPECT_GT(expFast(-1000.0f), 0.0f);  // clamped, never 0 or denormal garbage
  EXPECT_LT(expFast(-1000.0f), 1e-37f);
  EXPECT_TRUE(std::isfinite(expFast(1000.0f)));
}

TEST(LogProb, ShiftToMaxKeepsTheDistributionUpToItsNormaliser) {
  float l[3] = {std::log(0.2f) + 7.0f, std::log(0.5f) + 7.0f, -5000.0f};
  shiftToMaxLog(l, 3);
  EXPECT_EQ(l[1], 0.0f);
  EXPECT_EQ(l[2], kLogProbFloor);  // bounded
  normalizeLog(l, 3);
  EXPECT_NEAR(std::exp(l[0]), 0.2 / 0.7, 1e-6);
}

TEST(LogProb, Log1pFastIsAccurateSmallAndLarge) {
  for (float s : {0.0f, 1e-9f, 1e-6f, 9.9e-4f, 1e-3f, 0.5f, 14.0f, 1e6f}) {
    const double ref = std::log1p(static_cast<double>(s));
    EXPECT_NEAR(log1pFast(s), ref, 2e-7 * std::max(1.0, ref) + 1e-7 * ref) << s;
  }
  EXPECT_GT(log1pFast(1e-9f), 0.0f);  // log(1 + 1e-9f) in float would be exactly 0
}

TEST(LogProb, LogFastMatchesStdLog) {
  double worst = 0.0;
  for (float x = 1e-30f; x < 1e30f; x *= 1.0013f) {
    const double ref = std::log(static_cast<double>(x));
    worst = std::max(worst, std::abs(logFast(x) - ref) / std::max(1.0, std::abs(ref)));
  }
  for (float x = 0.5f; x < 2.0f; x += 1e-5f) {  // near 1, where the result is small
    const double ref = std::log(static_cast<double>(x));
    worst = std::max(worst, std::abs(logFast(x) - ref) / std::max(1e-3, std::abs(ref)));
  }
  EXPECT_LT(worst, 3e-7);
  EXPECT_EQ(logFast(1.0f), 0.0f);
}

}  // namespace
}  // namespace semfuse::core
