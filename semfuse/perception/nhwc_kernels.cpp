// The NHWC kernels of perception/nhwc_kernels.hpp: each body is written once, inlined into a
// baseline (SSE2) and an AVX2 wrapper (core/simd.hpp), and the public function picks one at
// run time. Loops run over channels innermost (or over whole rows), with __restrict pointers
// and branch-free arithmetic so that GCC vectorises them.
#include "semfuse/perception/nhwc_kernels.hpp"

#include <algorithm>
#include <utility>
#include <vector>

#include "semfuse/core/simd.hpp"

namespace semfuse::perception::nhwc {
namespace {

/// out[i] (+)= w[i % C] * in[i] over a row of n floats: the weight pattern is pre-tiled to
/// the row's length (wrow), so that the loop runs over whole rows, not C-long pixel vectors.
inline __attribute__((always_inline)) void rowMulAdd(const float* __restrict in, const float* __restrict wrow, std::int64_t n,
                                                     float* __restrict out) {
  for (std::int64_t i = 0; i < n; ++i) out[i] += wrow[i] * in[i];
}

/// Depth-wise 3x3 convolution, dilation d, stride s, padding d (the reference's CDilated),
/// added to `out` when `accumulate`. taps9c: the 9 taps channel-innermost ([ky * 3 + kx][c]).
/// Stride 1 runs over rows: tap (ky, kx) adds a shifted input row times the tap's weights
/// tiled along the row (`tiled`: 9 rows of out.w * C floats).
inline __attribute__((always_inline)) void depthwiseBody(const View& in, const float* __restrict taps9c, int d, int s, bool accumulate,
                                                         float* __restrict tiled, const View& out) {
  const std::int64_t C = in.c, row = out.w * C;
  if (s == 1) {
    for (int t = 0; t < 9; ++t) {
      float* dst = tiled + t * row;
      std::copy(taps9c + t * C, taps9c + (t + 1) * C, dst);
      for (std::int64_t n = C; n < row; n *= 2) std::copy(dst, dst + std::min(n, row - n), dst + n);  // doubling
    }
  }
  // Stride 1: the columns where all three horizontal taps fall inside the input take the
  // three in one pass over the row (a third of the read-modify-writes of the output).
  const std::int64_t in0 = std::min<std::int64_t>(d, out.w), in1 = std::max<std::int64_t>(in0, std::min<std::int64_t>(out.w, in.w - d));
  for (std::int64_t oy = 0; oy < out.h; ++oy) {
    float* __restrict orow = out.at(oy, 0);
    if (!accumulate) std::fill(orow, orow + row, 0.0f);
    for (int ky = 0; ky < 3; ++ky) {
      const std::int64_t iy = oy * s + (ky - 1) * d;
      if (iy < 0 || iy >= in.h) continue;
      if (s == 1 && in1 > in0) {
        const float* __restrict ip = in.at(iy, in0);
        const float* __restrict w0 = tiled + (ky * 3) * row + in0 * C;
        const float* __restrict w1 = w0 + row;
        const float* __restrict w2 = w1 + row;
        float* __restrict op = orow + in0 * C;
        const std::int64_t n = (in1 - in0) * C, dc = d * C;
        for (std::int64_t i = 0; i < n; ++i) op[i] += w0[i] * ip[i - dc] + w1[i] * ip[i] + w2[i] * ip[i + dc];
      }
      for (int kx = 0; kx < 3; ++kx) {
        const float* __restrict wt = taps9c + (ky * 3 + kx) * C;
        const std::int64_t off = (kx - 1) * d;  // ix = ox * s + off
        const std::int64_t ox0 = off < 0 ? (-off + s - 1) / s : 0;
        const std::int64_t ox1 = std::min<std::int64_t>(out.w, (in.w - 1 - off) / s + 1);
        if (ox1 <= ox0) continue;
        if (s == 1) {
          // The border columns the fused pass above left out.
          const float* t = tiled + (ky * 3 + kx) * row;
          if (in1 > in0) {
            if (ox0 < in0) rowMulAdd(in.at(iy, ox0 + off), t + ox0 * C, (std::min(in0, ox1) - ox0) * C, orow + ox0 * C);
            if (ox1 > in1) rowMulAdd(in.at(iy, std::max(in1, ox0) + off), t + std::max(in1, ox0) * C, (ox1 - std::max(in1, ox0)) * C,
                                     orow + std::max(in1, ox0) * C);
          } else {
            rowMulAdd(in.at(iy, ox0 + off), t + ox0 * C, (ox1 - ox0) * C, orow + ox0 * C);
          }
          continue;
        }
        for (std::int64_t ox = ox0; ox < ox1; ++ox) {
          const float* __restrict ip = in.at(iy, ox * s + off);
          float* __restrict op = orow + ox * C;
          for (std::int64_t c = 0; c < C; ++c) op[c] += wt[c] * ip[c];
        }
      }
    }
  }
}

/// Bilinear resizing with align_corners = true (source = target * (n_in - 1) / (n_out - 1)):
/// the vertical blend of two input rows over whole rows into `tmp` (in.w * C floats), then
/// the horizontal one per pixel.
/// kC: the channel count at compile time (0: in.c), so that the per-pixel loops of the
/// decoder's 10 channels (and the input image's 3) unroll instead of running a vector and a
/// scalar remainder per pixel.
template <int kC>
inline __attribute__((always_inline)) void resizeBody(const View& in, float* __restrict tmp, const View& out) {
  const std::int64_t C = kC ? kC : in.c, row = in.w * C;
  const auto taps = [](std::int64_t n_in, std::int64_t n_out, std::int64_t i, std::int64_t& i0, std::int64_t& i1, float& f) {
    const float scale = n_out > 1 ? static_cast<float>(n_in - 1) / static_cast<float>(n_out - 1) : 0.0f;
    const float src = scale * static_cast<float>(i);
    i0 = std::min<std::int64_t>(static_cast<std::int64_t>(src), n_in - 1);
    i1 = std::min<std::int64_t>(i0 + 1, n_in - 1);
    f = src - static_cast<float>(i0);
  };
  std::vector<std::int64_t> x0(out.w), x1(out.w);
  std::vector<float> fx(out.w);
  for (std::int64_t x = 0; x < out.w; ++x) taps(in.w, out.w, x, x0[x], x1[x], fx[x]);
  for (std::int64_t y = 0; y < out.h; ++y) {
    std::int64_t y0, y1;
    float fy;
    taps(in.h, out.h, y, y0, y1, fy);
    const float* __restrict r0 = in.at(y0, 0);
    const float* __restrict r1 = in.at(y1, 0);
    for (std::int64_t i = 0; i < row; ++i) tmp[i] = r0[i] + fy * (r1[i] - r0[i]);
    for (std::int64_t x = 0; x < out.w; ++x) {
      const float* __restrict a = tmp + x0[x] * C;
      const float* __restrict b = tmp + x1[x] * C;
      const float f = fx[x];
      float* __restrict o = out.at(y, x);
      for (std::int64_t c = 0; c < C; ++c) o[c] = a[c] + f * (b[c] - a[c]);
    }
  }
}

/// Average pooling over the bins [start(i), end(i)) per axis, summed over rows into `tmp`
/// (in.w * C floats) first, then over the columns of each bin; `divisor(yi, xi)` gives the
/// count a bin is divided by (padding counted or not).
template <int kC, class Bins, class Divisor>
inline __attribute__((always_inline)) void poolBody(const View& in, Bins rows, Bins cols, Divisor divisor, float* __restrict tmp,
                                                    const View& out) {
  const std::int64_t C = kC ? kC : in.c, row = in.w * C;
  for (std::int64_t y = 0; y < out.h; ++y) {
    const auto [ys, ye] = rows(y);
    std::fill(tmp, tmp + row, 0.0f);
    for (std::int64_t iy = ys; iy < ye; ++iy) {
      const float* __restrict r = in.at(iy, 0);
      for (std::int64_t i = 0; i < row; ++i) tmp[i] += r[i];
    }
    for (std::int64_t x = 0; x < out.w; ++x) {
      const auto [xs, xe] = cols(x);
      const float inv = 1.0f / divisor(y, x);
      float* __restrict o = out.at(y, x);
      for (std::int64_t c = 0; c < C; ++c) o[c] = 0.0f;
      for (std::int64_t ix = xs; ix < xe; ++ix) {
        const float* __restrict t = tmp + ix * C;
        for (std::int64_t c = 0; c < C; ++c) o[c] += t[c];
      }
      for (std::int64_t c = 0; c < C; ++c) o[c] *= inv;
    }
  }
}

/// Adaptive average pooling: output cell i averages input [floor(i n / m), ceil((i + 1) n / m)).
template <int kC>
inline __attribute__((always_inline)) void adaptivePoolBody(const View& in, float* tmp, const View& out) {
  const auto bins = [](std::int64_t n, std::int64_t m) {
    return [n, m](std::int64_t i) { return std::make_pair(i * n / m, ((i + 1) * n + m - 1) / m); };
  };
  const auto rows = bins(in.h, out.h), cols = bins(in.w, out.w);
  poolBody<kC>(in, rows, cols, [&](std::int64_t y, std::int64_t x) {
    const auto [ys, ye] = rows(y);
    const auto [xs, xe] = cols(x);
    return static_cast<float>((ye - ys) * (xe - xs));
  }, tmp, out);
}

/// Average pooling 3x3, stride 2, padding 1, the padding counted in the divisor where the
/// window lies within [-1, n + 1) (PyTorch's avg_pool2d default, count_include_pad = true).
template <int kC>
inline __attribute__((always_inline)) void avgPool3s2Body(const View& in, float* tmp, const View& out) {
  const auto clipped = [](std::int64_t n) {
    return [n](std::int64_t i) { return std::make_pair(std::max<std::int64_t>(2 * i - 1, 0), std::min<std::int64_t>(2 * i + 2, n)); };
  };
  const std::int64_t h = in.h, w = in.w;
  poolBody<kC>(in, clipped(h), clipped(w), [h, w](std::int64_t y, std::int64_t x) {
    const std::int64_t ys = 2 * y - 1, xs = 2 * x - 1;
    return static_cast<float>((std::min(ys + 3, h + 1) - ys) * (std::min(xs + 3, w + 1) - xs));
  }, tmp, out);
}

/// y = PReLU((x [+ add]) * scale + shift) per channel (see affinePrelu). Branch-free
/// (max + alpha min): a PReLU's sign is a coin toss per element, and the mispredicted branch
/// of `v > 0 ? v : alpha v` cost 20x (37 ms instead of 1.7 on the decoder's 5 M values).
inline __attribute__((always_inline)) void affinePreluBody(const float* __restrict x, const float* __restrict add,
                                                           const float* __restrict sc, const float* __restrict sh,
                                                           const float* __restrict al, std::int64_t pixels, std::int64_t C,
                                                           float* __restrict y) {
  for (std::int64_t p = 0; p < pixels; ++p) {
    const float* __restrict xi = x + p * C;
    float* __restrict yi = y + p * C;
    if (add) {
      const float* __restrict ai = add + p * C;
      for (std::int64_t c = 0; c < C; ++c) {
        const float v = (xi[c] + ai[c]) * sc[c] + sh[c];
        yi[c] = std::max(v, 0.0f) + al[c] * std::min(v, 0.0f);
      }
    } else {
      for (std::int64_t c = 0; c < C; ++c) {
        const float v = xi[c] * sc[c] + sh[c];
        yi[c] = std::max(v, 0.0f) + al[c] * std::min(v, 0.0f);
      }
    }
  }
}

void depthwiseBase(const View& i, const float* t, int d, int s, bool acc, float* tiled, const View& o) { depthwiseBody(i, t, d, s, acc, tiled, o); }
void resizeBase(const View& i, float* tmp, const View& o) { i.c == 10 ? resizeBody<10>(i, tmp, o) : resizeBody<0>(i, tmp, o); }
void adaptivePoolBase(const View& i, float* tmp, const View& o) {
  i.c == 10 ? adaptivePoolBody<10>(i, tmp, o) : adaptivePoolBody<0>(i, tmp, o);
}
void avgPool3s2Base(const View& i, float* tmp, const View& o) { i.c == 3 ? avgPool3s2Body<3>(i, tmp, o) : avgPool3s2Body<0>(i, tmp, o); }
void affinePreluBase(const float* x, const float* a, const float* sc, const float* sh, const float* al, std::int64_t n, std::int64_t c, float* y) {
  affinePreluBody(x, a, sc, sh, al, n, c, y);
}
#if SEMFUSE_HAVE_AVX2_KERNELS
SEMFUSE_TARGET_AVX2 void depthwiseAvx2(const View& i, const float* t, int d, int s, bool acc, float* tiled, const View& o) {
  depthwiseBody(i, t, d, s, acc, tiled, o);
}
SEMFUSE_TARGET_AVX2 void resizeAvx2(const View& i, float* tmp, const View& o) {
  i.c == 10 ? resizeBody<10>(i, tmp, o) : resizeBody<0>(i, tmp, o);
}
SEMFUSE_TARGET_AVX2 void adaptivePoolAvx2(const View& i, float* tmp, const View& o) {
  i.c == 10 ? adaptivePoolBody<10>(i, tmp, o) : adaptivePoolBody<0>(i, tmp, o);
}
SEMFUSE_TARGET_AVX2 void avgPool3s2Avx2(const View& i, float* tmp, const View& o) {
  i.c == 3 ? avgPool3s2Body<3>(i, tmp, o) : avgPool3s2Body<0>(i, tmp, o);  // 3: the input image's pyramid
}
SEMFUSE_TARGET_AVX2 void affinePreluAvx2(const float* x, const float* a, const float* sc, const float* sh, const float* al, std::int64_t n,
                                         std::int64_t c, float* y) {
  affinePreluBody(x, a, sc, sh, al, n, c, y);
}
#endif

bool avx2() {
#if SEMFUSE_HAVE_AVX2_KERNELS
  return core::simdLevel() == core::SimdLevel::kAvx2;
#else
  return false;
#endif
}

}  // namespace

#if SEMFUSE_HAVE_AVX2_KERNELS
#define SEMFUSE_PICK(name, ...) (avx2() ? name##Avx2(__VA_ARGS__) : name##Base(__VA_ARGS__))
#else
#define SEMFUSE_PICK(name, ...) name##Base(__VA_ARGS__)
#endif

void depthwise(const View& in, const float* taps9c, int d, int s, bool accumulate, float* tiled, const View& out) {
  SEMFUSE_PICK(depthwise, in, taps9c, d, s, accumulate, tiled, out);
}
void resize(const View& in, float* tmp, const View& out) { SEMFUSE_PICK(resize, in, tmp, out); }
void adaptivePool(const View& in, float* tmp, const View& out) { SEMFUSE_PICK(adaptivePool, in, tmp, out); }
void avgPool3s2(const View& in, float* tmp, const View& out) { SEMFUSE_PICK(avgPool3s2, in, tmp, out); }
void affinePrelu(const float* x, const float* add, const float* scale, const float* shift, const float* alpha, std::int64_t pixels,
                 std::int64_t channels, float* y) {
  SEMFUSE_PICK(affinePrelu, x, add, scale, shift, alpha, pixels, channels, y);
}

}  // namespace semfuse::perception::nhwc
