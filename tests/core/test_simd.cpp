#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>

#include "semfuse/core/fast_math.hpp"
#include "semfuse/core/log_prob.hpp"
#include "semfuse/core/simd.hpp"
#include "test_utils/test_utils.hpp"

namespace semfuse::core {
namespace {

TEST(Simd, LevelsAreNamedParsedAndRefusedWhereTheCpuLacksThem) {
  EXPECT_EQ(parseSimdLevel("baseline"), SimdLevel::kBaseline);
  EXPECT_EQ(parseSimdLevel("avx2"), SimdLevel::kAvx2);
  EXPECT_EQ(parseSimdLevel("avx512"), SimdLevel::kAvx512);
  EXPECT_STREQ(simdLevelName(SimdLevel::kAvx2), "avx2");
  EXPECT_STREQ(simdLevelName(SimdLevel::kAvx512), "avx512");
  SEMFUSE_EXPECT_THROW_WITH(parseSimdLevel("sse9"), "baseline, avx2, avx512");
  EXPECT_LE(simdLevel(), bestSimdLevel());
  if (bestSimdLevel() == SimdLevel::kBaseline) {
    SEMFUSE_EXPECT_THROW_WITH(setSimdLevel(SimdLevel::kAvx2), "lacks avx2");
  }
  if (bestSimdLevel() < SimdLevel::kAvx512) {
    SEMFUSE_EXPECT_THROW_WITH(setSimdLevel(SimdLevel::kAvx512), "lacks avx512");
  }
  const test::ScopedSimdLevel baseline(SimdLevel::kBaseline);
  EXPECT_EQ(simdLevel(), SimdLevel::kBaseline);
}

/// ClassChunks' reductions and log-space normalisation against plain loops, for every
/// class count and chunk layout the kernels use at the baseline level (4 lanes and the
/// one-lane plain loop). Overlapping last chunks must neither double-count nor touch
/// memory outside [p, p + C): the guard floats around the distribution stay put.
template <int W, int K>
void checkChunks(int C, std::mt19937& rng) {
  using Chunks = ClassChunks<W, K>;
  ASSERT_TRUE(Chunks::fits(C)) << C;
  std::normal_distribution<float> g(0, 4);
  std::vector<float> buf(C + 2, 12345.0f), x(C);
  for (float& v : x) v = g(rng);
  std::copy(x.begin(), x.end(), buf.begin() + 1);
  const Chunks ch(C);
  typename Chunks::V v[Chunks::kArray];
  ch.load(buf.data() + 1, v);
  double sum = 0, mx = -1e30;
  for (float e : x) sum += e, mx = std::max<double>(mx, e);
  EXPECT_NEAR(ch.sum(v), sum, 1e-4) << "C " << C;
  EXPECT_EQ(ch.max(v), mx) << "C " << C;
  ch.normalizeLog(v, kLogProbFloor);
  ch.store(buf.data() + 1, v);
  std::vector<float> ref = x;
  normalizeLog(ref.data(), C);
  for (int c = 0; c < C; ++c) EXPECT_NEAR(buf[c + 1], ref[c], 2e-6) << "C " << C << " class " << c;
  EXPECT_EQ(buf.front(), 12345.0f);
  EXPECT_EQ(buf.back(), 12345.0f);
}

TEST(Simd, ClassChunksMatchPlainLoops) {
  std::mt19937 rng(7);
  for (int rep = 0; rep < 20; ++rep) {
    checkChunks<4, 1>(4, rng);
    for (int C = 5; C <= 8; ++C) checkChunks<4, 2>(C, rng);
    for (int C = 13; C <= 16; ++C) checkChunks<4, 4>(C, rng);
    for (int C : {1, 2, 3, 15, 40}) checkChunks<1, 0>(C, rng);
  }
}

/// minv/maxv are the ?: of their definition, lane for lane, NaN and signed zeros included
/// (x86 builds them from minps/maxps), at both widths.
const float kMinMaxCases[] = {1.0f, -2.0f, 0.0f, -0.0f, std::nanf(""), 3.5f, -0.0f, 0.0f};

template <class V>
SEMFUSE_INLINE void minMaxBothWays(V& min_ab, V& max_ab, V& min_ba, V& max_ba) {
  V a, b;
  for (int l = 0; l < kLanes<V>; ++l) a[l] = kMinMaxCases[l % 8], b[l] = kMinMaxCases[(l * 3 + 1) % 8];
  min_ab = minv(a, b), max_ab = maxv(a, b), min_ba = minv(b, a), max_ba = maxv(b, a);
}

template <class V>
void expectTernary(const V& min_ab, const V& max_ab, const V& min_ba, const V& max_ba) {
  for (int l = 0; l < kLanes<V>; ++l) {
    const float a = kMinMaxCases[l % 8], b = kMinMaxCases[(l * 3 + 1) % 8];
    auto same = [](float x, float y) { return std::memcmp(&x, &y, sizeof x) == 0; };  // bits: -0 and NaN
    EXPECT_TRUE(same(min_ab[l], a < b ? a : b)) << a << " " << b;
    EXPECT_TRUE(same(max_ab[l], a > b ? a : b)) << a << " " << b;
    EXPECT_TRUE(same(min_ba[l], b < a ? b : a)) << a << " " << b;
    EXPECT_TRUE(same(max_ba[l], b > a ? b : a)) << a << " " << b;
  }
}

#if SEMFUSE_HAVE_AVX2_KERNELS
SEMFUSE_TARGET_AVX2 void minMaxAvx2(float* out) {
  Simd<8>::F r[4];
  minMaxBothWays(r[0], r[1], r[2], r[3]);
  std::memcpy(out, r, sizeof r);
}
#endif

TEST(Simd, MinAndMaxAreTheirTernaryAtEveryWidth) {
  Float4 r[4];
  minMaxBothWays(r[0], r[1], r[2], r[3]);
  expectTernary(r[0], r[1], r[2], r[3]);
#if SEMFUSE_HAVE_AVX2_KERNELS
  if (bestSimdLevel() >= SimdLevel::kAvx2) {  // else the 4-lane forms alone, as the kernels
    Simd<8>::F r8[4];
    minMaxAvx2(reinterpret_cast<float*>(r8));
    expectTernary(r8[0], r8[1], r8[2], r8[3]);
  }
#endif
}

}  // namespace
}  // namespace semfuse::core
