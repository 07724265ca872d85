// ESPNetv2: the EESP unit against hand arithmetic on a state dict made here, the loader's
// name and shape checks, determinism, the fast NHWC path against LibTorch's own operators on
// the real weights, and the real network on the real KITTI frame (skipped without ../shared).
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstring>
#include <thread>
#include <opencv2/imgcodecs.hpp>

#include "semfuse/core/error.hpp"
#include "semfuse/core/simd.hpp"
#include "semfuse/perception/espnetv2.hpp"
#include "semfuse/perception/lidar_segmenter.hpp"
#include "semfuse/perception/nhwc_kernels.hpp"
#include "kitti_boxes.hpp"
#include "test_utils/test_utils.hpp"

namespace semfuse::perception {
namespace {

namespace fs = std::filesystem;

void put(io::StateDict& sd, const std::string& name, const std::vector<std::int64_t>& shape, const std::vector<float>& v) {
  io::StoredTensor t;
  t.name = name;
  t.shape = shape;
  t.bytes.resize(v.size() * 4);
  std::memcpy(t.bytes.data(), v.data(), t.bytes.size());
  sd.tensors.push_back(std::move(t));
}

/// A batch normalisation that is the identity (var = 1 - eps, so that 1 / sqrt(var + eps) = 1).
void identityBn(io::StateDict& sd, const std::string& p, int c) {
  put(sd, p + ".weight", {c}, std::vector<float>(c, 1.0f));
  put(sd, p + ".bias", {c}, std::vector<float>(c, 0.0f));
  put(sd, p + ".running_mean", {c}, std::vector<float>(c, 0.0f));
  put(sd, p + ".running_var", {c}, std::vector<float>(c, 1.0f - 1e-5f));
  io::StoredTensor n;
  n.name = p + ".num_batches_tracked";
  n.dtype = io::TorchDType::kInt64;
  n.bytes.resize(8);
  sd.tensors.push_back(n);
}

/// One EESP unit of 16 channels (K = 4 branches of n = 4): the reduction passes channel 4j
/// to branch input j, branch k multiplies by k + 1 (its kernel's centre tap), the merge is
/// the identity, the BRs are identities, the last PReLU has slope 0.25.
io::StateDict handUnit() {
  io::StateDict sd;
  const std::string p = "u";
  std::vector<float> proj(4 * 4, 0.0f);
  for (int j = 0; j < 4; ++j) proj[j * 4 + 0] = 1.0f;  // group j's first input: channel 4j
  put(sd, p + ".proj_1x1.conv.weight", {4, 4, 1, 1}, proj);
  identityBn(sd, p + ".proj_1x1.bn", 4);
  put(sd, p + ".proj_1x1.act.weight", {4}, std::vector<float>(4, 1.0f));
  for (int k = 0; k < 4; ++k) {
    std::vector<float> w(4 * 9, 0.0f);
    for (int c = 0; c < 4; ++c) w[c * 9 + 4] = static_cast<float>(k + 1);
    put(sd, p + ".spp_dw." + std::to_string(k) + ".conv.weight", {4, 1, 3, 3}, w);
  }
  std::vector<float> exp(16 * 4, 0.0f);
  for (int o = 0; o < 16; ++o) exp[o * 4 + o % 4] = 1.0f;  // identity within each group of 4
  put(sd, p + ".conv_1x1_exp.conv.weight", {16, 4, 1, 1}, exp);
  identityBn(sd, p + ".conv_1x1_exp.bn", 16);
  identityBn(sd, p + ".br_after_cat.bn", 16);
  put(sd, p + ".br_after_cat.act.weight", {16}, std::vector<float>(16, 1.0f));
  put(sd, p + ".module_act.weight", {16}, std::vector<float>(16, 0.25f));
  sd.file = "hand.pth";
  return sd;
}

TEST(EspNetV2, EespUnitIsHierarchicalFeatureFusionPlusTheResidualByHand) {
  const int h = 5, w = 7;
  std::vector<float> x(16 * h * w);
  for (std::size_t i = 0; i < x.size(); ++i) x[i] = std::sin(0.37f * static_cast<float>(i));
  const std::vector<float> y = runEespUnit(handUnit(), "u", 16, 9, x, h, w);
  ASSERT_EQ(y.size(), x.size());
  // Branch k gives (k + 1) r; HFF sums them up: 1 r, 3 r, 6 r, 10 r. Output channel 4k + j
  // is PReLU_0.25(c_k x[4j] + x[4k + j]).
  const float c[4] = {1, 3, 6, 10};
  for (int k = 0; k < 4; ++k) {
    for (int j = 0; j < 4; ++j) {
      for (int p = 0; p < h * w; ++p) {
        const float v = c[k] * x[(4 * j) * h * w + p] + x[(4 * k + j) * h * w + p];
        const float want = v > 0 ? v : 0.25f * v;
        ASSERT_NEAR(y[(4 * k + j) * h * w + p], want, 1e-5f) << "channel " << 4 * k + j << " pixel " << p;
      }
    }
  }
}

TEST(EspNetV2, AMissingExtraOrMisshapenTensorIsAnErrorNamingIt) {
  const io::StateDict good = handUnit();
  const std::vector<float> x(16 * 4 * 4, 0.5f);
  io::StateDict missing = good;
  missing.tensors.erase(missing.tensors.begin() + 3);
  SEMFUSE_EXPECT_THROW_WITH(runEespUnit(missing, "u", 16, 9, x, 4, 4), "hand.pth: tensor 'u.proj_1x1.bn.running_mean' missing");
  io::StateDict shape = good;
  shape.tensors[0].shape = {4, 4, 1, 2};
  SEMFUSE_EXPECT_THROW_WITH(runEespUnit(shape, "u", 16, 9, x, 4, 4), "tensor 'u.proj_1x1.conv.weight' is 4x4x1x2");
  io::StateDict integer = good;
  integer.tensors[0].dtype = io::TorchDType::kInt64;
  integer.tensors[0].bytes.resize(integer.tensors[0].bytes.size() * 2);
  SEMFUSE_EXPECT_THROW_WITH(runEespUnit(integer, "u", 16, 9, x, 4, 4), "tensor 'u.proj_1x1.conv.weight' is int64, not floating point");
}

/// A deterministic NHWC tensor of h x w x c floats.
std::vector<float> pattern(std::int64_t h, std::int64_t w, std::int64_t c, float f) {
  std::vector<float> v(static_cast<std::size_t>(h * w * c));
  for (std::size_t i = 0; i < v.size(); ++i) v[i] = std::sin(f * static_cast<float>(i)) + 0.3f * std::cos(0.37f * static_cast<float>(i));
  return v;
}

/// PReLU(x * scale + shift) per channel of C, as nhwc::Affine defines it.
std::vector<float> affine(std::vector<float> x, std::int64_t C, const std::vector<float>& sc, const std::vector<float>& sh,
                          const std::vector<float>& al) {
  for (std::size_t i = 0; i < x.size(); ++i) {
    const std::size_t c = i % static_cast<std::size_t>(C);
    const float v = x[i] * sc[c] + sh[c];
    x[i] = v > 0 ? v : al[c] * v;
  }
  return x;
}

float maxAbsDiff(const std::vector<float>& a, const std::vector<float>& b) {
  float d = 0;
  for (std::size_t i = 0; i < a.size(); ++i) d = std::max(d, std::abs(a[i] - b[i]));
  return d;
}

// The depth-wise kernels against the convolution's definition, summed in double, for the
// decoder's 10 channels and others, dilations 1 and 2, rows whose length is not a multiple of
// the taps' period, and one output fed by several inputs (depthwiseSum).
TEST(NhwcKernels, DepthwiseConvolutionsAreTheirDefinitionAtEveryKernelLevel) {
  for (const core::SimdLevel level : test::simdLevels()) {
    const test::ScopedSimdLevel scoped(level);
    for (const auto [h, w, c] : {std::array<std::int64_t, 3>{7, 13, 10}, {5, 9, 3}, {4, 31, 12}, {3, 3, 10}}) {
      for (const int d : {1, 2}) {
        const std::vector<float> x = pattern(h, w, c, 0.11f), taps = pattern(9, 1, c, 0.7f);
        std::vector<float> got(x.size()), want(x.size());
        nhwc::View in{const_cast<float*>(x.data()), h, w, c}, out{got.data(), h, w, c};
        std::vector<float> tiled(static_cast<std::size_t>(nhwc::depthwiseScratch(c, w)));
        nhwc::depthwise(in, taps.data(), d, 1, nullptr, tiled.data(), out);
        for (std::int64_t y = 0; y < h; ++y) {
          for (std::int64_t u = 0; u < w; ++u) {
            for (std::int64_t ch = 0; ch < c; ++ch) {
              double sum = 0;
              for (int ky = 0; ky < 3; ++ky) {
                for (int kx = 0; kx < 3; ++kx) {
                  const std::int64_t iy = y + (ky - 1) * d, ix = u + (kx - 1) * d;
                  if (iy >= 0 && iy < h && ix >= 0 && ix < w) sum += double(taps[(ky * 3 + kx) * c + ch]) * x[(iy * w + ix) * c + ch];
                }
              }
              want[(y * w + u) * c + ch] = static_cast<float>(sum);
            }
          }
        }
        EXPECT_LT(maxAbsDiff(got, want), 1e-5f) << core::simdLevelName(level) << " " << h << "x" << w << "x" << c << " d " << d;
        // With an affine and PReLU after it, applied by the kernel.
        const std::vector<float> sc = pattern(1, 1, c, 0.8f), sh = pattern(1, 1, c, 0.4f), al = pattern(1, 1, c, 0.6f);
        const nhwc::Affine after{sc.data(), sh.data(), al.data()};
        nhwc::depthwise(in, taps.data(), d, 1, nullptr, tiled.data(), out, &after);
        EXPECT_LT(maxAbsDiff(got, affine(want, c, sc, sh, al)), 1e-5f) << core::simdLevelName(level) << " affine d " << d;
        if (d != 1) continue;
        // Two inputs into one output: the sum of the two convolutions.
        const std::vector<float> x2 = pattern(h, w, c, 0.05f), taps2 = pattern(9, 1, c, 0.3f);
        std::vector<float> second(x.size()), sum(x.size());
        nhwc::depthwise({const_cast<float*>(x2.data()), h, w, c}, taps2.data(), 1, 1, nullptr, tiled.data(), {second.data(), h, w, c});
        const nhwc::View ins[2] = {in, {const_cast<float*>(x2.data()), h, w, c}};
        const float* tp[2] = {taps.data(), taps2.data()};
        std::vector<float> scratch(static_cast<std::size_t>(2 * nhwc::depthwiseScratch(c, w)));
        nhwc::depthwiseSum(ins, tp, 2, scratch.data(), {sum.data(), h, w, c});
        for (std::size_t i = 0; i < want.size(); ++i) want[i] += second[i];
        EXPECT_LT(maxAbsDiff(sum, want), 1e-5f) << core::simdLevelName(level) << " sum " << h << "x" << w << "x" << c;
        nhwc::depthwiseSum(ins, tp, 2, scratch.data(), {sum.data(), h, w, c}, &after);
        EXPECT_LT(maxAbsDiff(sum, affine(want, c, sc, sh, al)), 1e-5f) << core::simdLevelName(level) << " sum, affine";
      }
    }
  }
}

// The grouped 3x3 with its affine and PReLU against the definition, summed in double: the
// gated projections' shapes (4 -> 3, 2 -> 1, 8 -> 3 channels per group), widths that fill
// neither the transposes' eight pixels nor the convolution's sixteen, channel counts that
// are not multiples of 8; the channel means, the planar copy and a planar 1x1 of the same
// inputs.
TEST(NhwcKernels, GroupedConvolutionChannelMeanAndPlanarOutputsAreTheirDefinitionAtEveryKernelLevel) {
  for (const core::SimdLevel level : test::simdLevels()) {
    const test::ScopedSimdLevel scoped(level);
    for (const auto [h, w, cin, cout, groups] : {std::array<std::int64_t, 5>{6, 21, 64, 48, 16}, {5, 16, 16, 8, 8},
                                                 {4, 9, 32, 12, 4}, {3, 35, 12, 6, 3}, {1, 3, 8, 8, 1}, {3, 7, 20, 20, 20}, {10, 15, 10, 20, 10}}) {
      const std::vector<float> x = pattern(h, w, cin, 0.13f), wt = pattern(cout * (cin / groups), 9, 1, 0.21f);
      const std::vector<float> sc = pattern(1, 1, cout, 0.8f), sh = pattern(1, 1, cout, 0.4f), al = pattern(1, 1, cout, 0.6f);
      std::vector<float> got(static_cast<std::size_t>(h * w * cout)), want(got.size());
      const nhwc::View in{const_cast<float*>(x.data()), h, w, cin};
      std::vector<float> scratch(static_cast<std::size_t>(nhwc::groupedConv3x3Scratch(in, cout)), std::nanf(""));
      nhwc::groupedConv3x3(in, wt.data(), groups, sc.data(), sh.data(), al.data(), scratch.data(), {got.data(), h, w, cout});
      const std::int64_t in_g = cin / groups, out_g = cout / groups;
      for (std::int64_t y = 0; y < h; ++y) {
        for (std::int64_t u = 0; u < w; ++u) {
          for (std::int64_t o = 0; o < cout; ++o) {
            double sum = 0;
            for (std::int64_t j = 0; j < in_g; ++j) {
              for (int ky = 0; ky < 3; ++ky) {
                for (int kx = 0; kx < 3; ++kx) {
                  const std::int64_t iy = y + ky - 1, ix = u + kx - 1;
                  if (iy < 0 || iy >= h || ix < 0 || ix >= w) continue;
                  sum += double(wt[(o * in_g + j) * 9 + ky * 3 + kx]) * x[(iy * w + ix) * cin + (o / out_g) * in_g + j];
                }
              }
            }
            const double v = sum * sc[o] + sh[o];
            want[(y * w + u) * cout + o] = static_cast<float>(v > 0 ? v : al[o] * v);
          }
        }
      }
      EXPECT_LT(maxAbsDiff(got, want), 1e-4f) << core::simdLevelName(level) << " " << h << "x" << w << " " << cin << "->" << cout << "/" << groups;
      std::vector<float> planar(x.size());
      nhwc::toPlanar(in, planar.data());
      for (std::int64_t p = 0; p < h * w; ++p) {
        for (std::int64_t c = 0; c < cin; ++c) ASSERT_EQ(planar[c * h * w + p], x[p * cin + c]) << p << " " << c;
      }
      // A 1x1 written planar (the classifier's), cout outputs from these inputs.
      const std::vector<float> pw_wt = pattern(cout, cin, 1, 0.17f);
      std::vector<float> pw(static_cast<std::size_t>(cout * h * w)), pw_scratch(static_cast<std::size_t>(nhwc::pointwisePlanarScratch(in)));
      nhwc::pointwisePlanar(in, pw_wt.data(), sh.data(), cout, pw_scratch.data(), pw.data());
      float pw_diff = 0;
      for (std::int64_t p = 0; p < h * w; ++p) {
        for (std::int64_t k = 0; k < cout; ++k) {
          double a = sh[k];
          for (std::int64_t c = 0; c < cin; ++c) a += double(pw_wt[k * cin + c]) * x[p * cin + c];
          pw_diff = std::max(pw_diff, std::abs(pw[k * h * w + p] - static_cast<float>(a)));
        }
      }
      EXPECT_LT(pw_diff, 1e-4f) << "pointwise " << h << "x" << w << " " << cin << "->" << cout;
      std::vector<float> mean(static_cast<std::size_t>(cin)), tmp(static_cast<std::size_t>(cin));
      nhwc::channelMean(in, tmp.data(), mean.data());
      for (std::int64_t c = 0; c < cin; ++c) {
        double m = 0;
        for (std::int64_t i = 0; i < h * w; ++i) m += x[i * cin + c];
        EXPECT_NEAR(mean[c], m / static_cast<double>(h * w), 1e-6) << c;
      }
    }
  }
}

// The decoder's step up a level with a depth-wise merge made inside the pass, against the
// merge's tensor made first (depth-wise convolution, then its gate) and the step after.
TEST(NhwcKernels, UpSamplingWithTheMergeMadeInThePassIsTheTwoStepsAtEveryKernelLevel) {
  for (const core::SimdLevel level : test::simdLevels()) {
    const test::ScopedSimdLevel scoped(level);
    for (const auto [h, w, c] : {std::array<std::int64_t, 3>{6, 11, 32}, {4, 5, 10}, {1, 2, 8}}) {
      const std::vector<float> low = pattern(h, w, c, 0.07f), x = pattern(2 * h, 2 * w, c, 0.19f), taps = pattern(9, 1, c, 0.45f);
      const std::vector<float> gs = pattern(1, 1, c, 0.3f), gt = pattern(1, 1, c, 0.9f), ga = pattern(1, 1, c, 0.2f);
      const std::vector<float> sc = pattern(1, 1, c, 0.8f), sh = pattern(1, 1, c, 0.4f), al = pattern(1, 1, c, 0.6f);
      const nhwc::Affine gate{gs.data(), gt.data(), ga.data()};
      const nhwc::View in{const_cast<float*>(low.data()), h, w, c}, xv{const_cast<float*>(x.data()), 2 * h, 2 * w, c};
      std::vector<float> merged(x.size()), want(x.size()), got(x.size());
      std::vector<float> tiled(static_cast<std::size_t>(nhwc::depthwiseScratch(c, 2 * w) + 2 * w * c));
      nhwc::depthwise(xv, taps.data(), 1, 1, nullptr, tiled.data(), {merged.data(), 2 * h, 2 * w, c}, &gate);
      nhwc::resizeAffinePrelu(in, merged.data(), sc.data(), sh.data(), al.data(), tiled.data(), {want.data(), 2 * h, 2 * w, c});
      std::vector<float> scratch(static_cast<std::size_t>(nhwc::resizeDepthwiseAffinePreluScratch(in, xv)), std::nanf(""));
      nhwc::resizeDepthwiseAffinePrelu(in, xv, taps.data(), gate, sc.data(), sh.data(), al.data(), scratch.data(), {got.data(), 2 * h, 2 * w, c});
      EXPECT_LT(maxAbsDiff(got, want), 1e-5f) << core::simdLevelName(level) << " " << h << "x" << w << "x" << c;
      EXPECT_GT(maxAbsDiff(want, std::vector<float>(want.size(), 0.0f)), 0.5f);
    }
  }
}

/// PReLU(conv(x) + bias [+ add]) of a grouped 1x1 (weights cout x cin / groups), summed in
/// double, as nhwc::pointwise defines it; alpha empty: no PReLU.
std::vector<float> pointwiseByDefinition(const std::vector<float>& x, std::int64_t pixels, std::int64_t cin, const std::vector<float>& wt,
                                         const std::vector<float>& bias, const std::vector<float>& alpha, std::int64_t cout,
                                         std::int64_t groups, const std::vector<float>& add = {}) {
  std::vector<float> y(static_cast<std::size_t>(pixels * cout));
  const std::int64_t in_g = cin / groups, out_g = cout / groups;
  for (std::int64_t p = 0; p < pixels; ++p) {
    for (std::int64_t o = 0; o < cout; ++o) {
      double v = bias[o] + (add.empty() ? 0.0 : add[p * cout + o]);
      for (std::int64_t j = 0; j < in_g; ++j) v += double(wt[o * in_g + j]) * x[p * cin + (o / out_g) * in_g + j];
      y[p * cout + o] = static_cast<float>(alpha.empty() || v > 0 ? v : alpha[o] * v);
    }
  }
  return y;
}

// The 1x1 convolution against its definition: dense and grouped, groups narrower than a
// vector (merged by the packing), widths that are no multiple of 8 (the decoder's 10, the
// classifier's 20), pixel counts that leave a short last tile, with and without the PReLU,
// the residual and the channel sums, at every kernel level; and the first layer's stride-2
// 3x3 on odd and even sizes.
TEST(NhwcKernels, PointwiseAndStridedConvolutionsAreTheirDefinitionAtEveryKernelLevel) {
  for (const core::SimdLevel level : test::simdLevels()) {
    const test::ScopedSimdLevel scoped(level);
    for (const auto [pixels, cin, cout, groups] : {std::array<std::int64_t, 4>{101, 32, 8, 4}, {37, 64, 16, 4}, {50, 128, 128, 4},
                                                   {23, 32, 10, 1}, {9, 3, 64, 1}, {300, 10, 20, 1}, {7, 48, 48, 1}, {1, 256, 40, 2}}) {
      const std::vector<float> x = pattern(pixels, 1, cin, 0.11f), wt = pattern(cout, cin / groups, 1, 0.23f);
      const std::vector<float> bias = pattern(1, 1, cout, 0.5f), alpha = pattern(1, 1, cout, 0.7f), add = pattern(pixels, 1, cout, 0.31f);
      const nhwc::View in{const_cast<float*>(x.data()), 1, pixels, cin};
      const std::string what = std::string(core::simdLevelName(level)) + " " + std::to_string(pixels) + " px " + std::to_string(cin) + "->" +
                               std::to_string(cout) + "/" + std::to_string(groups);
      for (const bool act : {false, true}) {
        const nhwc::Pointwise pw = nhwc::packPointwise(wt.data(), bias.data(), act ? alpha.data() : nullptr, cin, cout, groups);
        for (const bool residual : {false, true}) {
          std::vector<float> got(static_cast<std::size_t>(pixels * cout) + 16, 1234.5f), sums(static_cast<std::size_t>(cout));
          nhwc::pointwise(in, pw, residual ? add.data() : nullptr, {got.data(), 1, pixels, cout}, sums.data());
          const std::vector<float> want = pointwiseByDefinition(x, pixels, cin, wt, bias, act ? alpha : std::vector<float>{}, cout, groups,
                                                                residual ? add : std::vector<float>{});
          for (std::size_t i = want.size(); i < got.size(); ++i) ASSERT_EQ(got[i], 1234.5f) << what << ": wrote past the output";
          got.resize(want.size());
          EXPECT_LT(maxAbsDiff(got, want), 1e-4f) << what << (act ? " PReLU" : "") << (residual ? " residual" : "");
          for (std::int64_t o = 0; o < cout; ++o) {
            double m = 0;
            for (std::int64_t p = 0; p < pixels; ++p) m += got[p * cout + o];
            EXPECT_NEAR(sums[o], m, 1e-3 * (1 + std::abs(m))) << what << " channel " << o;
          }
        }
      }
    }
    for (const auto [h, w, cin, cout] : {std::array<std::int64_t, 4>{9, 13, 3, 32}, {8, 16, 3, 16}, {3, 1, 2, 24}}) {
      const std::vector<float> x = pattern(h, w, cin, 0.09f), wt = pattern(cout * cin, 9, 1, 0.27f);
      const std::vector<float> bias = pattern(1, 1, cout, 0.5f), alpha = pattern(1, 1, cout, 0.7f);
      const std::int64_t oh = (h - 1) / 2 + 1, ow = (w - 1) / 2 + 1;
      std::vector<float> got(static_cast<std::size_t>(oh * ow * cout)), want(got.size()), sums(static_cast<std::size_t>(cout));
      const nhwc::Pointwise pw = nhwc::packConv3x3(wt.data(), bias.data(), alpha.data(), cin, cout);
      nhwc::conv3x3s2({const_cast<float*>(x.data()), h, w, cin}, pw, {got.data(), oh, ow, cout}, sums.data());
      for (std::int64_t y = 0; y < oh; ++y) {
        for (std::int64_t u = 0; u < ow; ++u) {
          for (std::int64_t o = 0; o < cout; ++o) {
            double v = bias[o];
            for (std::int64_t c = 0; c < cin; ++c) {
              for (int ky = 0; ky < 3; ++ky) {
                for (int kx = 0; kx < 3; ++kx) {
                  const std::int64_t iy = 2 * y + ky - 1, ix = 2 * u + kx - 1;
                  if (iy >= 0 && iy < h && ix >= 0 && ix < w) v += double(wt[(o * cin + c) * 9 + ky * 3 + kx]) * x[(iy * w + ix) * cin + c];
                }
              }
            }
            want[(y * ow + u) * cout + o] = static_cast<float>(v > 0 ? v : alpha[o] * v);
          }
        }
      }
      EXPECT_LT(maxAbsDiff(got, want), 1e-4f) << core::simdLevelName(level) << " 3x3/2 " << h << "x" << w << " " << cin << "->" << cout;
      double m0 = 0;
      for (std::int64_t p = 0; p < oh * ow; ++p) m0 += got[p * cout];
      EXPECT_NEAR(sums[0], m0, 1e-3 * (1 + std::abs(m0)));
    }
  }
  const std::vector<float> wt(24, 1.0f);
  SEMFUSE_EXPECT_THROW_WITH(nhwc::packPointwise(wt.data(), nullptr, nullptr, 6, 4, 4), "not divisible by the groups");
}

// The decoder's step up a level with the next level's projection made on each finished row
// (`then`), against the step and the projection one after the other.
TEST(NhwcKernels, UpSamplingWithTheProjectionInThePassIsTheTwoStepsAtEveryKernelLevel) {
  for (const core::SimdLevel level : test::simdLevels()) {
    const test::ScopedSimdLevel scoped(level);
    for (const auto [h, w, c, k] : {std::array<std::int64_t, 4>{6, 11, 32, 10}, {3, 5, 48, 10}, {2, 3, 16, 20}}) {
      const std::vector<float> low = pattern(h, w, c, 0.07f), x = pattern(2 * h, 2 * w, c, 0.19f), taps = pattern(9, 1, c, 0.45f);
      const std::vector<float> gs = pattern(1, 1, c, 0.3f), gt = pattern(1, 1, c, 0.9f), ga = pattern(1, 1, c, 0.2f);
      const std::vector<float> sc = pattern(1, 1, c, 0.8f), sh = pattern(1, 1, c, 0.4f), al = pattern(1, 1, c, 0.6f);
      const std::vector<float> wt = pattern(k, c, 1, 0.23f), bias = pattern(1, 1, k, 0.5f), alpha = pattern(1, 1, k, 0.7f);
      const nhwc::Pointwise proj = nhwc::packPointwise(wt.data(), bias.data(), alpha.data(), c, k, 1);
      const nhwc::Affine gate{gs.data(), gt.data(), ga.data()};
      const nhwc::View in{const_cast<float*>(low.data()), h, w, c}, xv{const_cast<float*>(x.data()), 2 * h, 2 * w, c};
      const std::int64_t pixels = 4 * h * w;
      std::vector<float> tmp(static_cast<std::size_t>(w * c)), step(x.size()), got(static_cast<std::size_t>(pixels * k));
      // Added x: resizeAffinePrelu.
      nhwc::resizeAffinePrelu(in, x.data(), sc.data(), sh.data(), al.data(), tmp.data(), {step.data(), 2 * h, 2 * w, c});
      std::vector<float> want = pointwiseByDefinition(step, pixels, c, wt, bias, alpha, k, 1);
      nhwc::resizeAffinePrelu(in, x.data(), sc.data(), sh.data(), al.data(), tmp.data(), {got.data(), 2 * h, 2 * w, k}, &proj);
      EXPECT_LT(maxAbsDiff(got, want), 1e-4f) << core::simdLevelName(level) << " " << h << "x" << w << "x" << c << " added";
      // The depth-wise merge made in the pass: resizeDepthwiseAffinePrelu.
      std::vector<float> scratch(static_cast<std::size_t>(nhwc::resizeDepthwiseAffinePreluScratch(in, xv)), std::nanf(""));
      nhwc::resizeDepthwiseAffinePrelu(in, xv, taps.data(), gate, sc.data(), sh.data(), al.data(), scratch.data(), {step.data(), 2 * h, 2 * w, c});
      want = pointwiseByDefinition(step, pixels, c, wt, bias, alpha, k, 1);
      nhwc::resizeDepthwiseAffinePrelu(in, xv, taps.data(), gate, sc.data(), sh.data(), al.data(), scratch.data(), {got.data(), 2 * h, 2 * w, k},
                                       &proj);
      EXPECT_LT(maxAbsDiff(got, want), 1e-4f) << core::simdLevelName(level) << " " << h << "x" << w << "x" << c << " depth-wise merge";
      EXPECT_GT(maxAbsDiff(want, std::vector<float>(want.size(), 0.0f)), 0.5f);
    }
  }
}

// The EESP unit's middle in one pass against its steps one by one: the activation, four
// dilated depth-wise convolutions, their cumulative sums, the concatenation's BR; dilations
// up to 4 on inputs shorter than the ring of rows they need.
TEST(NhwcKernels, EespBranchesInOnePassAreTheStepsOneByOneAtEveryKernelLevel) {
  for (const core::SimdLevel level : test::simdLevels()) {
    const test::ScopedSimdLevel scoped(level);
    for (const auto [h, w, n] : {std::array<std::int64_t, 3>{9, 13, 8}, {3, 5, 4}, {12, 7, 16}}) {
      for (const std::array<int, 4> dil : {std::array<int, 4>{1, 2, 3, 4}, {1, 1, 2, 3}}) {
        const std::vector<float> r = pattern(h, w, n, 0.23f), one(n, 1.0f), zero(n, 0.0f), slope = pattern(1, 1, n, 0.5f);
        const std::vector<float> sc = pattern(1, 1, 4 * n, 0.8f), sh = pattern(1, 1, 4 * n, 0.4f), al = pattern(1, 1, 4 * n, 0.6f);
        std::vector<std::vector<float>> taps;
        for (int k = 0; k < 4; ++k) taps.push_back(pattern(9, 1, n, 0.3f + 0.1f * k));
        // One by one.
        const std::vector<float> a = affine(r, n, one, zero, slope);
        std::vector<float> want(static_cast<std::size_t>(4 * n * h * w)), sum(r.size(), 0.0f), branch(r.size());
        std::vector<float> tiled(static_cast<std::size_t>(nhwc::depthwiseScratch(n, w)));
        for (int k = 0; k < 4; ++k) {
          nhwc::depthwise({const_cast<float*>(a.data()), h, w, n}, taps[k].data(), dil[k], 1, nullptr, tiled.data(), {branch.data(), h, w, n});
          for (std::size_t i = 0; i < sum.size(); ++i) sum[i] += branch[i];
          for (std::int64_t p = 0; p < h * w; ++p) {
            for (std::int64_t c = 0; c < n; ++c) want[(p * 4 + k) * n + c] = sum[p * n + c];
          }
        }
        want = affine(want, 4 * n, sc, sh, al);
        // In one pass.
        const nhwc::View in{const_cast<float*>(r.data()), h, w, n};
        const nhwc::Affine act{one.data(), zero.data(), slope.data()}, br{sc.data(), sh.data(), al.data()};
        const float* tp[4] = {taps[0].data(), taps[1].data(), taps[2].data(), taps[3].data()};
        std::vector<float> scratch(static_cast<std::size_t>(nhwc::eespBranchesScratch(in, *std::max_element(dil.begin(), dil.end()))), std::nanf(""));
        std::vector<float> got(want.size());
        nhwc::eespBranches(in, act, tp, dil.data(), br, scratch.data(), {got.data(), h, w, 4 * n});
        EXPECT_LT(maxAbsDiff(got, want), 1e-5f) << core::simdLevelName(level) << " " << h << "x" << w << "x" << n << " dilations from " << dil[0];
      }
    }
  }
}

// The BN + PReLU pass's channel sums, taken while it writes, against summing what it wrote
// (in double): few channels (the flat path), two parts, the EESP's cumulative parts; more
// pixels than one fold of the float partial sums.
TEST(NhwcKernels, AffinePreluChannelSumsAreTheSumsOfItsOutputAtEveryKernelLevel) {
  for (const core::SimdLevel level : test::simdLevels()) {
    const test::ScopedSimdLevel scoped(level);
    for (const auto [pixels, c, parts, cumulative] : {std::array<std::int64_t, 4>{70000, 10, 1, 0}, {9000, 32, 2, 0}, {5000, 16, 4, 1},
                                                       {17, 24, 2, 0}}) {
      std::vector<std::vector<float>> in;
      nhwc::Parts p;
      p.cumulative = cumulative != 0;
      for (int k = 0; k < parts; ++k) {
        in.push_back(pattern(pixels, 1, c, 0.01f * (k + 1)));
        p.p[p.n] = in.back().data();
        p.channels[p.n++] = c;
      }
      const std::int64_t C = c * parts;
      const std::vector<float> sc = pattern(1, 1, C, 0.8f), sh = pattern(1, 1, C, 0.4f), al = pattern(1, 1, C, 0.6f);
      std::vector<float> y(static_cast<std::size_t>(pixels * C)), sums(static_cast<std::size_t>(C), std::nanf(""));
      nhwc::affinePrelu(p, nullptr, sc.data(), sh.data(), al.data(), pixels, y.data(), sums.data());
      for (std::int64_t ch = 0; ch < C; ++ch) {
        double want = 0;
        for (std::int64_t i = 0; i < pixels; ++i) want += y[i * C + ch];
        EXPECT_NEAR(sums[ch], want, 1e-5 * pixels) << core::simdLevelName(level) << " " << pixels << " x " << C << " channel " << ch;
      }
    }
  }
}

// The pyramid's up-scaled stage, computed at the source's resolution, against resizing to
// hs x ws, convolving there and pooling back with the kernels that do each step (those are
// held to LibTorch's operators by the network's test): scales 2 and 1.5, odd sizes, the
// 5-sample floor, the decoder's 10 channels and others.
TEST(NhwcKernels, UpscaledStageIsResizeConvolvePoolAtEveryKernelLevel) {
  for (const core::SimdLevel level : test::simdLevels()) {
    const test::ScopedSimdLevel scoped(level);
    for (const auto [h, w, c] : {std::array<std::int64_t, 3>{15, 26, 10}, {7, 9, 3}, {4, 5, 16}, {30, 53, 10}, {12, 20, 8}}) {
      for (const double s : {2.0, 1.5}) {
        const std::int64_t hs = std::max<std::int64_t>(5, static_cast<std::int64_t>(std::ceil(h * s)));
        const std::int64_t ws = std::max<std::int64_t>(5, static_cast<std::int64_t>(std::ceil(w * s)));
        const std::vector<float> x = pattern(h, w, c, 0.09f), taps = pattern(9, 1, c, 0.5f);
        const nhwc::View in{const_cast<float*>(x.data()), h, w, c};
        std::vector<float> up(static_cast<std::size_t>(hs * ws * c)), conv(up.size()), want(x.size()), got(x.size());
        std::vector<float> tmp(static_cast<std::size_t>(std::max(ws, w) * c + nhwc::depthwiseScratch(c, ws)));
        nhwc::resize(in, tmp.data(), {up.data(), hs, ws, c});
        nhwc::depthwise({up.data(), hs, ws, c}, taps.data(), 1, 1, nullptr, tmp.data(), {conv.data(), hs, ws, c});
        nhwc::adaptivePool({conv.data(), hs, ws, c}, tmp.data(), {want.data(), h, w, c});
        std::vector<float> scratch(static_cast<std::size_t>(nhwc::resizeDwPoolScratch(in)), std::nanf(""));
        nhwc::resizeDwPool(in, hs, ws, taps.data(), scratch.data(), {got.data(), h, w, c});
        EXPECT_LT(maxAbsDiff(got, want), 2e-5f) << core::simdLevelName(level) << " " << h << "x" << w << "x" << c << " scale " << s;
        // The same, and the resizing alone, with an affine and PReLU applied by the kernel.
        const std::vector<float> sc = pattern(1, 1, c, 0.8f), sh = pattern(1, 1, c, 0.4f), al = pattern(1, 1, c, 0.6f);
        const nhwc::Affine after{sc.data(), sh.data(), al.data()};
        nhwc::resizeDwPool(in, hs, ws, taps.data(), scratch.data(), {got.data(), h, w, c}, &after);
        EXPECT_LT(maxAbsDiff(got, affine(want, c, sc, sh, al)), 2e-5f) << core::simdLevelName(level) << " affine, scale " << s;
        std::vector<float> up_after(up.size());
        nhwc::resize(in, tmp.data(), {up_after.data(), hs, ws, c}, &after);
        EXPECT_LT(maxAbsDiff(up_after, affine(up, c, sc, sh, al)), 1e-5f) << core::simdLevelName(level) << " resize, affine";
      }
    }
  }
}

std::optional<fs::path> weights(const std::string& s) {
  const auto data = test::sharedDataDir();
  if (!data) return std::nullopt;
  const fs::path f = data->parent_path() / "models" / "espnetv2_cityscapes" / ("espnetv2_s_" + s + "_city_1024x512.pth");
  return fs::is_regular_file(f) ? std::optional<fs::path>(f) : std::nullopt;
}

TEST(EspNetV2, LoadsEveryTensorOfEachWidthByNameAndRefusesAnotherWidth) {
  for (const char* s : {"0.5", "1.0", "1.5", "2.0"}) {
    const auto f = weights(s);
    if (!f) SEMFUSE_SKIP_WITHOUT_SHARED("../shared/models/espnetv2_cityscapes");
    const io::StateDict sd = io::readLegacyTorchStateDict(*f);
    const EspNetV2 net(sd, std::stod(s), 20);
    EXPECT_EQ(net.tensorsLoaded(), 526) << s;
    EXPECT_EQ(espNetV2WidthOf(sd), std::optional<double>(std::stod(s))) << s;
  }
  const io::StateDict half = io::readLegacyTorchStateDict(*weights("0.5"));
  SEMFUSE_EXPECT_THROW_WITH(EspNetV2(half, 1.0, 20), "tensor 'base_net.level1.conv.weight' is 16x3x3x3, ESPNetv2 at width s = 1 expects 32x3x3x3");
  SEMFUSE_EXPECT_THROW_WITH(EspNetV2(half, 0.5, 19), "tensor 'bu_dec_l1.projection_layer.cbr.0.weight' is 10x128x1x1");
  io::StateDict extra = half;
  extra.tensors.push_back(extra.tensors.front());
  extra.tensors.back().name = "classifier.weight";
  SEMFUSE_EXPECT_THROW_WITH(EspNetV2(extra, 0.5, 20), "tensor 'classifier.weight' is not part of ESPNetv2");
  EXPECT_THROW(espNetV2Channels(0.7), std::invalid_argument);
  EXPECT_EQ(espNetV2WidthOf(handUnit()), std::nullopt);
}

TEST(EspNetV2, IsDeterministicAndItsFastPathIsLibTorchsOwnOperators) {
  const auto f = weights("0.5");
  if (!f) SEMFUSE_SKIP_WITHOUT_SHARED("../shared/models/espnetv2_cityscapes");
  const io::StateDict sd = io::readLegacyTorchStateDict(*f);
  const EspNetV2 fast(sd, 0.5, 20);
  EspNetV2Options ref_options;
  ref_options.reference_ops = true;
  const EspNetV2 ref(sd, 0.5, 20, ref_options);
  const int h = 96, w = 160;  // not square, so that width and height cannot be swapped unnoticed
  std::vector<float> x(3 * h * w);
  for (std::size_t i = 0; i < x.size(); ++i) x[i] = 2.0f * std::sin(0.013f * static_cast<float>(i)) * std::cos(0.0007f * static_cast<float>(i));
  const std::vector<float> r = ref.forward(x.data(), h, w);
  // Every kernel level the CPU has (the SSE2 baseline, AVX2, AVX-512) against the reference.
  for (const core::SimdLevel level : test::simdLevels()) {
    const test::ScopedSimdLevel scoped(level);
    const std::string what = core::simdLevelName(level);
    const std::vector<float> a = fast.forward(x.data(), h, w), b = fast.forward(x.data(), h, w);
    ASSERT_EQ(a.size(), static_cast<std::size_t>(20 * (h / 2) * (w / 2)));
    EXPECT_EQ(a, b) << what;  // bit for bit
    float max_diff = 0, max_abs = 0;
    for (std::size_t i = 0; i < a.size(); ++i) {
      max_diff = std::max(max_diff, std::abs(a[i] - r[i]));
      max_abs = std::max(max_abs, std::abs(r[i]));
    }
    EXPECT_GT(max_abs, 1.0f);
    EXPECT_LT(max_diff, 1e-3f * max_abs) << what;
  }
  SEMFUSE_EXPECT_THROW_WITH(fast.forward(x.data(), 90, 160), "not a multiple of 16");
}

// Two cameras' networks run at once while another thread changes LibTorch's thread count (the
// LiDAR stage and every forward set it): LibTorch's operators that the fast path still calls
// must not run on the process's pthreadpool being re-created under them (ASan in CI), and
// every output is the one of a call alone, bit for bit.
TEST(EspNetV2, ConcurrentCallsWhileTheThreadCountChangesGiveTheOutputOfOneCall) {
  const auto f = weights("0.5");
  if (!f) SEMFUSE_SKIP_WITHOUT_SHARED("../shared/models/espnetv2_cityscapes");
  const io::StateDict sd = io::readLegacyTorchStateDict(*f);
  EspNetV2Options one_thread;
  one_thread.threads = 1;
  const EspNetV2 a(sd, 0.5, 20, one_thread), b(sd, 0.5, 20, one_thread);
  const int h = 64, w = 96;
  std::vector<float> x(3 * h * w);
  for (std::size_t i = 0; i < x.size(); ++i) x[i] = std::sin(0.021f * static_cast<float>(i));
  const std::vector<float> alone = a.forward(x.data(), h, w);
  std::atomic<bool> done{false};
  std::thread changer([&] {
    for (int n = 0; !done; n = 1 - n) configureTorchRuntime(1 + n);
  });
  std::vector<float> out_a[6], out_b[6];
  std::thread ta([&] {
    for (auto& o : out_a) o = a.forward(x.data(), h, w);
  });
  std::thread tb([&] {
    for (auto& o : out_b) o = b.forward(x.data(), h, w);
  });
  ta.join();
  tb.join();
  done = true;
  changer.join();
  configureTorchRuntime(1);
  for (int i = 0; i < 6; ++i) {
    EXPECT_EQ(out_a[i], alone) << i;
    EXPECT_EQ(out_b[i], alone) << i;
  }
}

TEST(EspNetV2, SegmentsTheRealKittiFrameAtItsOwnAspect) {
  const auto f = weights("1.0");
  const auto data = test::sharedDataDir();
  if (!f || !data) SEMFUSE_SKIP_WITHOUT_SHARED("../shared");
  const auto space = core::LabelSpace::semfuse15();
  ImageModelConfig c = loadImageModelConfig(fs::path(SEMFUSE_CONFIG_DIR) / "models" / "espnetv2_s1.0.yaml");
  c.model = *f;
  const ImageSegmenter seg(c, space);
  const cv::Mat img = cv::imread((*data / "kitti_object_000008" / "image_2" / "000008.png").string());
  EXPECT_EQ(networkInputSize(img.cols, img.rows, c.input), cv::Size(1248, 384));  // 1242 x 375 padded, not stretched
  const core::ProbImage p = seg.segment(img);
  ASSERT_EQ(p.width(), img.cols);
  ASSERT_EQ(p.height(), img.rows);
  const auto labels = p.argmaxLabels();
  // Measured 0.80 (the 2D boxes hold background too); ENet's stretched frame gave 0.6-0.7.
  EXPECT_GT(test::carBoxPixelShare(labels, img.cols, *data / "kitti_object_000008" / "label_2" / "000008.txt", space.id("car")), 0.72);
  const auto at = [&](int u, int v) { return labels[static_cast<std::size_t>(v) * img.cols + u]; };
  EXPECT_EQ(at(760, img.rows - 30), space.id("road"));
  EXPECT_EQ(at(450, 40), space.id("building"));  // the house ENet called car
  EXPECT_EQ(at(100, 60), space.id("vegetation"));
  EXPECT_EQ(at(800, 20), space.id("sky"));
}

}  // namespace
}  // namespace semfuse::perception
