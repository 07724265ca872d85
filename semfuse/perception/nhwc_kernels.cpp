// The NHWC kernels of perception/nhwc_kernels.hpp: each body is written once, inlined into a
// baseline (SSE2) and an AVX2 wrapper (core/simd.hpp), some also into an AVX-512 one (kWide:
// 16-float vectors), and the public function picks one at run time. Loops run over channels innermost (or over whole rows), with __restrict pointers
// and branch-free arithmetic so that GCC vectorises them.
#include "semfuse/perception/nhwc_kernels.hpp"

#include <algorithm>
#include <cstring>
#include <stdexcept>
#include <utility>
#include <vector>

#include "semfuse/core/simd.hpp"

namespace semfuse::perception::nhwc {
namespace {

/// Eight floats as GCC's generic vector: one AVX register in the AVX2 kernels, two SSE
/// ones in the baseline; for loops whose channel counts GCC would not vectorise by itself.
typedef float V8 __attribute__((vector_size(32)));
typedef float V8Unaligned __attribute__((vector_size(32), aligned(4), may_alias));
inline __attribute__((always_inline)) V8 loadV8(const float* p) { return *reinterpret_cast<const V8Unaligned*>(p); }
inline __attribute__((always_inline)) void storeV8(float* p, V8 v) { *reinterpret_cast<V8Unaligned*>(p) = v; }

/// Sixteen floats: one AVX-512 register (the kernels' wide forms at that level); loadV and
/// storeV for either width.
typedef float V16 __attribute__((vector_size(64)));
template <class V>
inline __attribute__((always_inline)) V loadV(const float* p) {
  typedef float U __attribute__((vector_size(sizeof(V)), aligned(4), may_alias));
  return *reinterpret_cast<const U*>(p);
}
template <class V>
inline __attribute__((always_inline)) void storeV(float* p, V v) {
  typedef float U __attribute__((vector_size(sizeof(V)), aligned(4), may_alias));
  *reinterpret_cast<U*>(p) = v;
}

/// r[i][k] -> r[k][i]: an 8 x 8 transpose in three rounds of shuffles (pairs of floats,
/// pairs of pairs, then halves).
inline __attribute__((always_inline)) void transpose8(V8* r) {
  typedef std::int32_t M __attribute__((vector_size(32)));
  V8 t[8], u[8];
  for (int i = 0; i < 4; ++i) {
    t[2 * i] = __builtin_shuffle(r[2 * i], r[2 * i + 1], M{0, 8, 1, 9, 4, 12, 5, 13});
    t[2 * i + 1] = __builtin_shuffle(r[2 * i], r[2 * i + 1], M{2, 10, 3, 11, 6, 14, 7, 15});
  }
  for (int i = 0; i < 2; ++i) {
    for (int h = 0; h < 2; ++h) {
      u[4 * i + 2 * h] = __builtin_shuffle(t[4 * i + h], t[4 * i + h + 2], M{0, 1, 8, 9, 4, 5, 12, 13});
      u[4 * i + 2 * h + 1] = __builtin_shuffle(t[4 * i + h], t[4 * i + h + 2], M{2, 3, 10, 11, 6, 7, 14, 15});
    }
  }
  for (int k = 0; k < 4; ++k) {
    r[k] = __builtin_shuffle(u[k], u[k + 4], M{0, 1, 2, 3, 8, 9, 10, 11});
    r[k + 4] = __builtin_shuffle(u[k], u[k + 4], M{4, 5, 6, 7, 12, 13, 14, 15});
  }
}

/// The length over which a depth-wise layer's weights repeat along a row of C-channel pixels:
/// the smallest multiple of C that is a multiple of 8 lanes.
inline std::int64_t tapPeriod(std::int64_t C) {
  std::int64_t p = C;
  while (p % 8) p += C;
  return p;
}

/// The scratch of a stride-1 depth-wise row: the 9 taps tiled over one period each, then a
/// row of zeros (the padding rows above and below the input).
inline std::int64_t depthwiseRowScratch(std::int64_t C, std::int64_t w) { return 9 * tapPeriod(C) + w * C; }

/// Fills that scratch for rows of w pixels.
inline __attribute__((always_inline)) void tileTaps(const float* __restrict taps9c, std::int64_t C, std::int64_t w, float* __restrict tiled) {
  const std::int64_t P = tapPeriod(C);
  for (int t = 0; t < 9; ++t) {
    for (std::int64_t i = 0; i < P; ++i) tiled[t * P + i] = taps9c[t * C + i % C];
  }
  std::fill(tiled + 9 * P, tiled + 9 * P + w * C, 0.0f);
}

/// An Affine's parameters tiled over one period of C-channel pixels (scale, shift, alpha:
/// P floats each), so that it applies to flat rows with whole vectors.
struct TiledAffine {
  std::int64_t P = 0;
  std::vector<float> p;
  TiledAffine(const Affine* a, std::int64_t C) {
    if (!a) return;
    P = tapPeriod(C);
    p.resize(static_cast<std::size_t>(3 * P));
    for (std::int64_t i = 0; i < P; ++i) {
      p[i] = a->scale[i % C];
      p[P + i] = a->shift[i % C];
      p[2 * P + i] = a->alpha[i % C];
    }
  }
  explicit operator bool() const { return P > 0; }
};

/// PReLU(v * scale + shift) in place over the n floats of a row (n a multiple of C).
inline __attribute__((always_inline)) void applyAffine(const TiledAffine& a, std::int64_t n, float* __restrict row) {
  const std::int64_t P = a.P;
  const float* __restrict sc = a.p.data();
  const float* __restrict sh = sc + P;
  const float* __restrict al = sh + P;
  for (std::int64_t i0 = 0; i0 < n; i0 += P) {
    const std::int64_t m = std::min(P, n - i0);
    float* __restrict r = row + i0;
    for (std::int64_t j = 0; j < m; ++j) {
      const float v = r[j] * sc[j] + sh[j];
      r[j] = std::max(v, 0.0f) + al[j] * std::min(v, 0.0f);
    }
  }
}

/// One output row of a stride-1 depth-wise 3x3 of dilation d over rows of w pixels, added to
/// `orow`: rows[ky] is input row oy + (ky - 1) d, or null outside the
/// input (zero padding). The columns where all three horizontal taps fall inside the row take
/// all nine taps in one pass; the d border columns on each side go pixel by pixel.
/// kP: the period at compile time (0: at run time), so that the taps' offsets are immediates.
template <std::int64_t kP>
inline __attribute__((always_inline)) void depthwiseRowP(const float* const* rows, std::int64_t w, std::int64_t C, int d,
                                                         const float* __restrict taps9c, const float* __restrict tiled,
                                                         float* __restrict orow) {
  const std::int64_t P = kP ? kP : tapPeriod(C);
  const float* zero = tiled + 9 * P;
  // [ia, ib): the columns whose three horizontal taps all fall inside the row.
  const std::int64_t ia = std::min<std::int64_t>(d, w), ib = std::max<std::int64_t>(ia, w - d);
  if (ib > ia) {
    const std::int64_t n = (ib - ia) * C, dc = d * C;
    const float* __restrict a = (rows[0] ? rows[0] : zero) + ia * C;
    const float* __restrict b = (rows[1] ? rows[1] : zero) + ia * C;
    const float* __restrict c = (rows[2] ? rows[2] : zero) + ia * C;
    float* __restrict op = orow + ia * C;
    // Vector by vector, one phase of the period at a time: the nine taps of a phase stay in
    // registers while every P-th vector is summed (the loads: nine inputs and the output, not
    // nine taps as well), in chunks of whole periods that keep the four rows' spans in L1
    // while the phases pass over them. The decoder's sum of five at 424 x 240: 3.5 -> 2.5 ms.
    const std::int64_t n8 = n / 8 * 8, chunk = std::max<std::int64_t>(1, 1024 / P) * P;
    for (std::int64_t c0 = 0; c0 < n8; c0 += chunk) {
      for (std::int64_t ph = 0; ph < std::min(P, n8 - c0); ph += 8) {
        const float* __restrict t = tiled + ph;
        const V8 t0 = loadV8(t), t1 = loadV8(t + P), t2 = loadV8(t + 2 * P), t3 = loadV8(t + 3 * P), t4 = loadV8(t + 4 * P),
                 t5 = loadV8(t + 5 * P), t6 = loadV8(t + 6 * P), t7 = loadV8(t + 7 * P), t8 = loadV8(t + 8 * P);
        for (std::int64_t i = c0 + ph; i < std::min(n8, c0 + chunk); i += P) {
          const V8 s0 = t0 * loadV8(a + i - dc) + t1 * loadV8(a + i) + t2 * loadV8(a + i + dc);
          const V8 s1 = t3 * loadV8(b + i - dc) + t4 * loadV8(b + i) + t5 * loadV8(b + i + dc);
          const V8 s2 = t6 * loadV8(c + i - dc) + t7 * loadV8(c + i) + t8 * loadV8(c + i + dc);
          storeV8(op + i, loadV8(op + i) + (s0 + (s1 + s2)));
        }
      }
    }
    for (std::int64_t j = n8; j < n; ++j) {
      const float* __restrict t = tiled + j % P;
      const float s0 = t[0] * a[j - dc] + t[P] * a[j] + t[2 * P] * a[j + dc];
      const float s1 = t[3 * P] * b[j - dc] + t[4 * P] * b[j] + t[5 * P] * b[j + dc];
      const float s2 = t[6 * P] * c[j - dc] + t[7 * P] * c[j] + t[8 * P] * c[j + dc];
      op[j] += s0 + (s1 + s2);
    }
  }
  for (int ky = 0; ky < 3; ++ky) {
    const float* __restrict irow = rows[ky];
    if (!irow) continue;
    for (int kx = 0; kx < 3; ++kx) {
      const std::int64_t off = (kx - 1) * d;  // ix = ox + off
      const std::int64_t ox0 = std::max<std::int64_t>(0, -off), ox1 = std::min<std::int64_t>(w, w - off);
      const float* __restrict wt = taps9c + (ky * 3 + kx) * C;
      const auto span = [&](std::int64_t from, std::int64_t to) __attribute__((always_inline)) {
        for (std::int64_t ox = std::max(from, ox0); ox < std::min(to, ox1); ++ox) {
          for (std::int64_t ch = 0; ch < C; ++ch) orow[ox * C + ch] += wt[ch] * irow[(ox + off) * C + ch];
        }
      };
      if (ib > ia) {
        span(0, ia);
        span(ib, w);
      } else {
        span(0, w);
      }
    }
  }
}

inline __attribute__((always_inline)) void depthwiseRow(const float* const* rows, std::int64_t w, std::int64_t C, int d,
                                                        const float* __restrict taps9c, const float* __restrict tiled,
                                                        float* __restrict orow) {
  // ESPNetv2 sends only its decoder's 10 channels here (LibTorch's kernel takes the widths
  // that fill vectors, espnetv2.cpp): one period at compile time, the rest at run time (each
  // specialisation is inlined at every call site, for both instruction sets).
  if (tapPeriod(C) == 40) return depthwiseRowP<40>(rows, w, C, d, taps9c, tiled, orow);
  depthwiseRowP<0>(rows, w, C, d, taps9c, tiled, orow);
}

/// A stride-2 depth-wise 3x3 (the down-samplers' branches), one output pixel at a time, its
/// kC channels summed in a local array (which the compiler knows aliases nothing, so that
/// it keeps them in vector registers: through the output pointer it went scalar).
template <int kC>
inline __attribute__((always_inline)) void depthwiseStride2(const View& in, const float* __restrict taps9c, int d, const float* init,
                                                            const View& out) {
  for (std::int64_t oy = 0; oy < out.h; ++oy) {
    for (std::int64_t ox = 0; ox < out.w; ++ox) {
      float acc[kC];
      const float* i0 = init ? (init == out.p ? out.at(oy, ox) : init + (oy * out.w + ox) * kC) : nullptr;
      for (int c = 0; c < kC; ++c) acc[c] = i0 ? i0[c] : 0.0f;
      for (int ky = 0; ky < 3; ++ky) {
        const std::int64_t iy = 2 * oy + (ky - 1) * d;
        if (iy < 0 || iy >= in.h) continue;
        for (int kx = 0; kx < 3; ++kx) {
          const std::int64_t ix = 2 * ox + (kx - 1) * d;
          if (ix < 0 || ix >= in.w) continue;
          const float* ip = in.at(iy, ix);
          const float* wt = taps9c + (ky * 3 + kx) * kC;
          for (int c = 0; c < kC; ++c) acc[c] += wt[c] * ip[c];
        }
      }
      float* o = out.at(oy, ox);
      for (int c = 0; c < kC; ++c) o[c] = acc[c];
    }
  }
}

/// Output row oy (of `row` floats) before a convolution adds into it: zero without `init`,
/// init's row with another tensor, untouched when init is the output itself.
inline void startRow(const float* init, const float* out, std::int64_t oy, std::int64_t row, float* orow) {
  if (!init) {
    std::fill(orow, orow + row, 0.0f);
  } else if (init != out) {
    std::copy(init + oy * row, init + (oy + 1) * row, orow);
  }
}

/// The same for any channel count, tap by tap over the output row.
inline __attribute__((always_inline)) void depthwiseStrided(const View& in, const float* __restrict taps9c, int d, int s, const float* init,
                                                            const View& out) {
  const std::int64_t C = in.c, row = out.w * C;
  for (std::int64_t oy = 0; oy < out.h; ++oy) {
    float* __restrict orow = out.at(oy, 0);
    startRow(init, out.p, oy, row, orow);
    for (int ky = 0; ky < 3; ++ky) {
      const std::int64_t iy = oy * s + (ky - 1) * d;
      if (iy < 0 || iy >= in.h) continue;
      for (int kx = 0; kx < 3; ++kx) {
        const float* __restrict wt = taps9c + (ky * 3 + kx) * C;
        const std::int64_t off = (kx - 1) * d;  // ix = ox * s + off
        const std::int64_t ox0 = off < 0 ? (-off + s - 1) / s : 0;
        const std::int64_t ox1 = std::min<std::int64_t>(out.w, (in.w - 1 - off) / s + 1);
        for (std::int64_t ox = ox0; ox < ox1; ++ox) {
          const float* __restrict ip = in.at(iy, ox * s + off);
          float* __restrict op = orow + ox * C;
          for (std::int64_t c = 0; c < C; ++c) op[c] += wt[c] * ip[c];
        }
      }
    }
  }
}

/// Depth-wise 3x3 convolution, dilation d, stride s (1 or 2), padding d (the reference's
/// CDilated): out = init + conv(in), init null (zero), another tensor, or out itself
/// (accumulate). taps9c: the 9 taps channel-innermost ([ky * 3 + kx][c]).
/// Stride 1 runs row by row (depthwiseRow).
inline __attribute__((always_inline)) void depthwiseBody(const View& in, const float* __restrict taps9c, int d, int s, const float* init,
                                                         float* __restrict tiled, const Affine* ep, const View& out) {
  const std::int64_t C = in.c, row = out.w * C;
  const TiledAffine after(ep, C);
  if (s != 1) {
    // The first down-sampler's branches at s = 0.5 (4 channels; the wider ones run on
    // LibTorch's kernel), the rest tap by tap.
    if (ep) throw std::logic_error("nhwc::depthwise: an affine after a strided convolution");
    if (s == 2 && C == 4) return depthwiseStride2<4>(in, taps9c, d, init, out);
    return depthwiseStrided(in, taps9c, d, s, init, out);
  }
  tileTaps(taps9c, C, out.w, tiled);
  for (std::int64_t oy = 0; oy < out.h; ++oy) {
    float* __restrict orow = out.at(oy, 0);
    startRow(init, out.p, oy, row, orow);
    const float* rows[3];
    for (int ky = 0; ky < 3; ++ky) {
      const std::int64_t iy = oy + (ky - 1) * d;
      rows[ky] = iy >= 0 && iy < in.h ? in.at(iy, 0) : nullptr;
    }
    depthwiseRow(rows, out.w, C, d, taps9c, tiled, orow);
    if (after) applyAffine(after, row, orow);
  }
}

/// out = sum over g of the stride-1 undilated depth-wise 3x3 of ins[g] with taps[g]: each
/// output row stays in L1 while every input adds into it (one pass over the output instead
/// of one per input). scratch: n * depthwiseRowScratch(C, out.w) floats.
inline __attribute__((always_inline)) void depthwiseSumBody(const View* ins, const float* const* taps, int n, float* scratch, const Affine* ep,
                                                            const View& out) {
  const std::int64_t C = out.c, row = out.w * C, per = depthwiseRowScratch(C, out.w);
  const TiledAffine after(ep, C);
  for (int g = 0; g < n; ++g) tileTaps(taps[g], C, out.w, scratch + g * per);
  for (std::int64_t oy = 0; oy < out.h; ++oy) {
    float* __restrict orow = out.at(oy, 0);
    std::fill(orow, orow + row, 0.0f);
    for (int g = 0; g < n; ++g) {
      const View& in = ins[g];
      const float* rows[3] = {oy > 0 ? in.at(oy - 1, 0) : nullptr, in.at(oy, 0), oy + 1 < in.h ? in.at(oy + 1, 0) : nullptr};
      depthwiseRow(rows, out.w, C, 1, taps[g], scratch + g * per, orow);
    }
    if (after) applyAffine(after, row, orow);
  }
}

/// dst[c * stride + p] = src[p * C + c] for p < n pixels and c < C channels (pixel-major to
/// planar): 8 x 8 transposes where eight pixels and eight channels fill vectors, the rest one
/// by one.
inline __attribute__((always_inline)) void planarFrom(const float* __restrict src, std::int64_t n, std::int64_t C, std::int64_t stride,
                                                      float* __restrict dst) {
  const std::int64_t n8 = n / 8 * 8, c8 = C / 8 * 8;
  for (std::int64_t p = 0; p < n8; p += 8) {
    for (std::int64_t c = 0; c < c8; c += 8) {
      V8 b[8];
      for (int i = 0; i < 8; ++i) b[i] = loadV8(src + (p + i) * C + c);
      transpose8(b);
      for (int k = 0; k < 8; ++k) storeV8(dst + (c + k) * stride + p, b[k]);
    }
    for (std::int64_t c = c8; c < C; ++c) {
      for (int i = 0; i < 8; ++i) dst[c * stride + p + i] = src[(p + i) * C + c];
    }
  }
  for (std::int64_t p = n8; p < n; ++p) {
    for (std::int64_t c = 0; c < C; ++c) dst[c * stride + p] = src[p * C + c];
  }
}

/// Align-corners bilinear taps: output i of n_out samples input i * (n_in - 1) / (n_out - 1),
/// between i0 and i1 at fraction f.
inline void alignedTap(std::int64_t n_in, std::int64_t n_out, std::int64_t i, std::int64_t& i0, std::int64_t& i1, float& f) {
  const float scale = n_out > 1 ? static_cast<float>(n_in - 1) / static_cast<float>(n_out - 1) : 0.0f;
  const float src = scale * static_cast<float>(i);
  i0 = std::min<std::int64_t>(static_cast<std::int64_t>(src), n_in - 1);
  i1 = std::min<std::int64_t>(i0 + 1, n_in - 1);
  f = src - static_cast<float>(i0);
}

/// The horizontal taps of resizing rows of `in_w` pixels to `out_w`.
struct RowTaps {
  std::vector<std::int64_t> x0, x1;
  std::vector<float> fx;
  RowTaps(std::int64_t in_w, std::int64_t out_w) : x0(out_w), x1(out_w), fx(out_w) {
    for (std::int64_t x = 0; x < out_w; ++x) alignedTap(in_w, out_w, x, x0[x], x1[x], fx[x]);
  }
};

/// Columns [xa, xb) of the row r0 + fy (r1 - r0) resampled horizontally by the taps (x0,
/// x1, fx per output column): the
/// vertical blend over the input columns those need into `tmp` (at their places), then the
/// horizontal one per pixel. kC: the channel count at compile time (0: C).
template <int kC>
inline __attribute__((always_inline)) void blendResampleRow(const float* __restrict r0, const float* __restrict r1, float fy, std::int64_t C_,
                                                            const std::int64_t* x0, const std::int64_t* x1, const float* fx,
                                                            float* __restrict tmp, float* __restrict orow, std::int64_t xa, std::int64_t xb) {
  const std::int64_t C = kC ? kC : C_;
  // The taps are monotonic: columns x0[xa] .. x1[xb - 1] are all that is read.
  for (std::int64_t i = x0[xa] * C; i < (x1[xb - 1] + 1) * C; ++i) tmp[i] = r0[i] + fy * (r1[i] - r0[i]);
  for (std::int64_t x = xa; x < xb; ++x) {
    const float* __restrict a = tmp + x0[x] * C;
    const float* __restrict b = tmp + x1[x] * C;
    const float f = fx[x];
    float* __restrict o = orow + x * C;
    for (std::int64_t c = 0; c < C; ++c) o[c] = a[c] + f * (b[c] - a[c]);
  }
}

/// e^x for x in [-87, 0], vectorisable: x = n ln 2 + r with n rounded to the nearest (the
/// truncation of x log2(e) - 1/2 rounds to nearest for x <= 0), e^r by Cephes' degree-5
/// polynomial on |r| <= ln(2)/2, 2^n built in the exponent bits. Relative error about 2e-7.
inline __attribute__((always_inline)) float expNonPositive(float x) {
  const std::int32_t n = static_cast<std::int32_t>(x * 1.44269504088896341f - 0.5f);
  const float fn = static_cast<float>(n);
  const float r = (x - fn * 0.693359375f) + fn * 2.12194440e-4f;  // ln 2 in two parts, for the rounding
  float p = 1.9875691500e-4f;
  p = p * r + 1.3981999507e-3f;
  p = p * r + 8.3334519073e-3f;
  p = p * r + 4.1665795894e-2f;
  p = p * r + 1.6666665459e-1f;
  p = p * r + 5.0000001201e-1f;
  const float er = p * r * r + r + 1.0f;
  const std::int32_t bits = (n + 127) << 23;
  float scale;
  std::memcpy(&scale, &bits, sizeof scale);
  return er * scale;
}

/// See softmaxRow. scratch: (classes + 2) * w floats.
inline __attribute__((always_inline)) void softmaxRowBody(const float* const* planes, const int* target, int K, int classes, std::int64_t w,
                                                          float* __restrict scratch, float* __restrict out) {
  float* __restrict mx = scratch;
  float* __restrict kept = mx + w;
  float* __restrict acc = kept + w;  // classes rows of w
  std::copy(planes[0], planes[0] + w, mx);
  for (int k = 1; k < K; ++k) {
    const float* __restrict s = planes[k];
    for (std::int64_t x = 0; x < w; ++x) mx[x] = std::max(mx[x], s[x]);
  }
  std::fill(kept, kept + w, 0.0f);
  std::fill(acc, acc + classes * w, 0.0f);
  for (int k = 0; k < K; ++k) {
    if (target[k] < 0) continue;
    const float* __restrict s = planes[k];
    float* __restrict a = acc + target[k] * w;
    for (std::int64_t x = 0; x < w; ++x) {
      // Clamped at -80: below -87 e^x is denormal, and denormal arithmetic is 100x slower.
      const float e = expNonPositive(std::max(s[x] - mx[x], -80.0f));
      a[x] += e;
      kept[x] += e;
    }
  }
  const float uniform = 1.0f / static_cast<float>(classes);
  for (std::int64_t x = 0; x < w; ++x) kept[x] = kept[x] > 0 ? 1.0f / kept[x] : 0.0f;
  std::int64_t x0 = 0;
  if (classes <= 16) {
    // Pixel-major eight pixels at a time: each block of eight classes transposed, then stored
    // pixel by pixel with whole vectors. A pixel's high block runs past its classes into the
    // next pixel's (and past the row's end: out has 16 floats of room), which the next
    // pixel's low block, stored after it, overwrites. 0.5 ms of the 848 x 480 frame's scalar
    // stores before.
    const V8 zero = {}, uni = zero + uniform;
    for (; x0 + 8 <= w; x0 += 8) {
      const V8 k = loadV8(kept + x0);
      V8 blk[2][8];
      for (int b = 0; b * 8 < classes; ++b) {
        for (int i = 0; i < 8; ++i) {
          const int c = b * 8 + i;
          const V8 v = c < classes ? loadV8(acc + c * w + x0) * k : zero;
          blk[b][i] = k > zero ? v : uni;
        }
        transpose8(blk[b]);
      }
      for (int i = 0; i < 8; ++i) {
        for (int b = 0; b * 8 < classes; ++b) storeV8(out + (x0 + i) * classes + 8 * b, blk[b][i]);
      }
    }
  }
  for (int c = 0; c < classes; ++c) {
    const float* __restrict a = acc + c * w;
    for (std::int64_t x = x0; x < w; ++x) out[x * classes + c] = kept[x] > 0 ? a[x] * kept[x] : uniform;
  }
}

/// Output row y of the align-corners resizing of `in` to out_h rows and taps.x0.size()
/// columns (blendResampleRow of the two input rows it falls between; tmp: in.w * C floats). kC: the channel count at compile time (0:
/// in.c), so that the per-pixel loops of the decoder's 10 channels (and the input image's 3)
/// unroll instead of running a vector and a scalar remainder per pixel.
template <int kC>
inline __attribute__((always_inline)) void resizeRow(const View& in, std::int64_t out_h, std::int64_t y, const RowTaps& taps,
                                                     float* __restrict tmp, float* __restrict orow) {
  std::int64_t y0, y1;
  float fy;
  alignedTap(in.h, out_h, y, y0, y1, fy);
  blendResampleRow<kC>(in.at(y0, 0), in.at(y1, 0), fy, in.c, taps.x0.data(), taps.x1.data(), taps.fx.data(), tmp, orow, 0,
                       static_cast<std::int64_t>(taps.fx.size()));
}

/// Bilinear resizing with align_corners = true (source = target * (n_in - 1) / (n_out - 1)).
template <int kC>
inline __attribute__((always_inline)) void resizeBody(const View& in, float* __restrict tmp, const Affine* ep, const View& out) {
  const RowTaps taps(in.w, out.w);
  const TiledAffine after(ep, in.c);
  for (std::int64_t y = 0; y < out.h; ++y) {
    resizeRow<kC>(in, out.h, y, taps, tmp, out.at(y, 0));
    if (after) applyAffine(after, out.w * in.c, out.at(y, 0));
  }
}

/// Adaptive average pooling's bins: output cell i of m averages input [floor(i n / m), ceil((i + 1) n / m)).
inline std::pair<std::int64_t, std::int64_t> adaptiveBin(std::int64_t n, std::int64_t m, std::int64_t i) {
  return {i * n / m, ((i + 1) * n + m - 1) / m};
}

/// One axis of adaptivePool(depthwise(resize(x))) (the pyramid's scales above 1): for the
/// depth-wise tap at offset d in {-1, 0, 1}, output i of n_out is a weighted sum of the
/// source samples [first, first + band). Its weights: the mean over i's pooling bin of the
/// up-sampled positions r of n_up (PyTorch's adaptive bins) of the align-corners
/// interpolation at r + d, nothing where r + d falls outside [0, n_up) (the depth-wise
/// convolution's zero padding). Resizing, the convolution and pooling are all linear and
/// separable per tap, so the 2x and 1.5x up-sampled tensors never need to exist.
struct UpscaledAxis {
  std::int64_t band = 1;
  std::vector<std::int64_t> first;  // [i * 3 + d + 1]
  std::vector<float> weight;        // [(i * 3 + d + 1) * band + t], zero past the entry's own span

  UpscaledAxis(std::int64_t n_in, std::int64_t n_up, std::int64_t n_out) : first(3 * n_out, 0) {
    // Calls f(source sample, weight) for every interpolation tap that entry (i, d) sums.
    const auto taps = [&](std::int64_t i, int d, const auto& f) {
      const auto [rs, re] = adaptiveBin(n_up, n_out, i);
      const float inv = 1.0f / static_cast<float>(re - rs);
      for (std::int64_t r = rs; r < re; ++r) {
        if (r + d < 0 || r + d >= n_up) continue;
        std::int64_t a0, a1;
        float f1;
        alignedTap(n_in, n_up, r + d, a0, a1, f1);
        f(a0, (1.0f - f1) * inv);
        f(a1, f1 * inv);
      }
    };
    std::vector<std::int64_t> lo(3 * n_out, n_in);
    for (std::int64_t i = 0; i < n_out; ++i) {
      for (int d = -1; d <= 1; ++d) {
        const std::int64_t e = i * 3 + d + 1;
        std::int64_t hi = -1;
        taps(i, d, [&](std::int64_t a, float) {
          lo[e] = std::min(lo[e], a);
          hi = std::max(hi, a);
        });
        if (hi >= 0) band = std::max(band, hi - lo[e] + 1);
      }
    }
    weight.assign(3 * n_out * band, 0.0f);
    for (std::int64_t e = 0; e < 3 * n_out; ++e) {
      // Windows kept inside [0, n_in) so that a reader never needs bounds (band <= n_in).
      // An entry with no taps (a bin of one sample at the border, shifted out) takes the
      // window of its d = 0 neighbour, which always has taps, so as not to widen a row's reach.
      const std::int64_t at = lo[e] < n_in ? lo[e] : lo[e - e % 3 + 1];
      first[e] = std::min(at, n_in - band);
      taps(e / 3, static_cast<int>(e % 3) - 1, [&](std::int64_t a, float wt) { weight[e * band + a - first[e]] += wt; });
    }
  }
};

/// adaptivePool(depthwise(resize(in to hs x ws)), out's size) computed at the source's
/// resolution (UpscaledAxis): per output row, a row pass sums the source rows the row's
/// taps read into three rows Q_dx (one per horizontal tap, the vertical weights and the
/// taps' per-channel weights folded together), then a column pass sums each output pixel
/// from them: about 27 multiply-adds per output value instead of the 50-odd of resizing,
/// convolving and pooling 2.25-4x as many values. At the decoder's last level (s = 1.0,
/// 848 x 480): 4.1 -> 1.6 ms for scale 2, 3.2 -> 1.6 ms for 1.5 (the same rows streamed at
/// the up-sampled resolution before). kWide (AVX-512): the passes 16 floats at a time.
/// scratch: resizeDwPoolScratch(in) floats.
template <int kC, bool kWide>
inline __attribute__((always_inline)) void resizeDwPoolBody(const View& in, std::int64_t hs, std::int64_t ws, const float* __restrict taps9c,
                                                            float* __restrict scratch, const Affine* ep, const View& out) {
  const TiledAffine after(ep, in.c);
  constexpr std::int64_t kV = (kC + 7) / 8 * 8;  // kC rounded up to whole 8-lane vectors
  const std::int64_t C = kC ? kC : in.c, row = in.w * C, P = tapPeriod(C);
  // k's rows: a period, then its first 16 floats again, so that a 16-float load from any
  // phase of the period (a multiple of 8) reads the right weights.
  const std::int64_t Pk = P + 16;
  const UpscaledAxis rows(in.h, hs, out.h), cols(in.w, ws, out.w);
  float* __restrict q = scratch;          // 3 rows of in.w pixels: Q_dx (and kV floats of padding)
  float* __restrict k = q + 3 * row + kV; // [(a * 3 + dx) * Pk + j]: source row lo + a's weights on Q_dx
  float* __restrict tiled = k + 3 * in.h * Pk;  // [t * P + j]: tap t tiled over one period
  std::fill(q + 3 * row, q + 3 * row + kV, 0.0f);  // read, never used: zeros, not whatever was there (a denormal is slow)
  for (int t = 0; t < 9; ++t) {
    for (std::int64_t j = 0; j < P; ++j) tiled[t * P + j] = taps9c[t * C + j % C];
  }
  for (std::int64_t y = 0; y < out.h; ++y) {
    std::int64_t lo = in.h, hi = 0;
    for (int e = 0; e < 3; ++e) {
      lo = std::min(lo, rows.first[y * 3 + e]);
      hi = std::max(hi, rows.first[y * 3 + e] + rows.band);
    }
    // The per-channel weights, tiled over one period: sum over dy of tap (dy, dx) times row
    // (y, dy)'s weight on source row lo + a.
    for (std::int64_t a = 0; a < hi - lo; ++a) {
      for (int dx = 0; dx < 3; ++dx) {
        float* __restrict kk = k + (a * 3 + dx) * Pk;
        std::fill(kk, kk + P, 0.0f);
        for (int dy = 0; dy < 3; ++dy) {
          const std::int64_t e = y * 3 + dy, t = lo + a - rows.first[e];
          if (t < 0 || t >= rows.band) continue;
          const float wr = rows.weight[e * rows.band + t];
          const float* __restrict tap = tiled + (dy * 3 + dx) * P;
          for (std::int64_t j = 0; j < P; ++j) kk[j] += wr * tap[j];
        }
        for (std::int64_t j = P; j < Pk; ++j) kk[j] = kk[j - P];
      }
    }
    // Row pass: Q_dx = sum over a of k[a][dx] * source row lo + a, 16 (kWide) or 8 floats at
    // a time summed in registers over the rows, each Q value stored once.
    const std::int64_t L = hi - lo, n8 = row / 8 * 8;
    const float* x0 = in.at(lo, 0);
    const auto rowPass = [&](auto zero, std::int64_t from, std::int64_t to) __attribute__((always_inline)) {
      using V = decltype(zero);
      constexpr std::int64_t n = sizeof(V) / sizeof(float);
      for (std::int64_t i = from; i + n <= to; i += n) {
        V s0 = zero, s1 = zero, s2 = zero;
        const float* kk = k + i % P;
        for (std::int64_t a = 0; a < L; ++a, kk += 3 * Pk) {
          const V v = loadV<V>(x0 + a * row + i);
          s0 += loadV<V>(kk) * v;
          s1 += loadV<V>(kk + Pk) * v;
          s2 += loadV<V>(kk + 2 * Pk) * v;
        }
        storeV<V>(q + i, s0);
        storeV<V>(q + row + i, s1);
        storeV<V>(q + 2 * row + i, s2);
      }
    };
    const std::int64_t n16 = kWide ? row / 16 * 16 : 0;
    if constexpr (kWide) rowPass(V16{}, 0, n16);
    rowPass(V8{}, n16, n8);
    for (std::int64_t i = n8; i < row; ++i) {
      float s0 = 0, s1 = 0, s2 = 0;
      for (std::int64_t a = 0; a < L; ++a) {
        const float v = x0[a * row + i], *kk = k + a * 3 * Pk + i % P;
        s0 += kk[0] * v;
        s1 += kk[Pk] * v;
        s2 += kk[2 * Pk] * v;
      }
      q[i] = s0;
      q[row + i] = s1;
      q[2 * row + i] = s2;
    }
    // Column pass: output pixel x sums Q_dx over its window for each dx. The channels are
    // summed kV at a time (padded to whole vectors: the reads past a pixel's channels fall
    // into the next pixel or the scratch's padding, and are not written).
    const std::int64_t* __restrict cf = cols.first.data();
    const float* __restrict cw = cols.weight.data();
    const std::int64_t B = cols.band;
    for (std::int64_t x = 0; x < out.w; ++x) {
      if constexpr (kWide && kV == 16) {
        V16 a0 = {};
        for (int dx = 0; dx < 3; ++dx) {
          const std::int64_t e = x * 3 + dx;
          const float* __restrict wc = cw + e * B;
          const float* __restrict qq = q + dx * row + cf[e] * C;
          for (std::int64_t t = 0; t < B; ++t) a0 += wc[t] * loadV<V16>(qq + t * C);
        }
        float* __restrict o = out.at(y, x);
        for (std::int64_t c = 0; c < C; ++c) o[c] = a0[c];
        continue;
      }
      if constexpr (kV == 8 || kV == 16) {
        V8 a0 = {}, a1 = {};
        for (int dx = 0; dx < 3; ++dx) {
          const std::int64_t e = x * 3 + dx;
          const float* __restrict wc = cw + e * B;
          const float* __restrict qq = q + dx * row + cf[e] * C;
          for (std::int64_t t = 0; t < B; ++t) {
            a0 += wc[t] * loadV8(qq + t * C);
            if constexpr (kV == 16) a1 += wc[t] * loadV8(qq + t * C + 8);
          }
        }
        float* __restrict o = out.at(y, x);
        for (std::int64_t c = 0; c < std::min<std::int64_t>(C, 8); ++c) o[c] = a0[c];
        for (std::int64_t c = 8; c < C; ++c) o[c] = a1[c - 8];
        continue;
      }
      float* __restrict o = out.at(y, x);
      for (std::int64_t c = 0; c < C; ++c) o[c] = 0.0f;
      for (int dx = 0; dx < 3; ++dx) {
        const std::int64_t e = x * 3 + dx;
        const float* __restrict wc = cols.weight.data() + e * cols.band;
        const float* __restrict qq = q + dx * row + cols.first[e] * C;
        for (std::int64_t t = 0; t < cols.band; ++t) {
          for (std::int64_t c = 0; c < C; ++c) o[c] += wc[t] * qq[t * C + c];
        }
      }
    }
    if (after) applyAffine(after, out.w * C, out.at(y, 0));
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
    return [n, m](std::int64_t i) __attribute__((always_inline)) { return adaptiveBin(n, m, i); };
  };
  const auto rows = bins(in.h, out.h), cols = bins(in.w, out.w);
  poolBody<kC>(in, rows, cols, [&](std::int64_t y, std::int64_t x) __attribute__((always_inline)) {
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
    return [n](std::int64_t i) __attribute__((always_inline)) {
      return std::make_pair(std::max<std::int64_t>(2 * i - 1, 0), std::min<std::int64_t>(2 * i + 2, n));
    };
  };
  const std::int64_t h = in.h, w = in.w;
  poolBody<kC>(in, clipped(h), clipped(w), [h, w](std::int64_t y, std::int64_t x) __attribute__((always_inline)) {
    const std::int64_t ys = 2 * y - 1, xs = 2 * x - 1;
    return static_cast<float>((std::min(ys + 3, h + 1) - ys) * (std::min(xs + 3, w + 1) - xs));
  }, tmp, out);
}

/// outputs [o0, o0 + kOut) of group g of a grouped 3x3 on planar rows (rows[ky]: input row
/// y + ky - 1 as cin planes of Wp floats, pixel x at 1 + x, zeros around; null: outside),
/// into planar result rows res[o * W16 + x], 16 pixels at a time: each input vector loaded is
/// used by kOut outputs, each weight broadcast by two vectors.
template <int kOut>
inline __attribute__((always_inline)) void groupedConvBlock(const float* const* rows, const float* __restrict wt, std::int64_t in_g,
                                                            std::int64_t g, std::int64_t o0, std::int64_t W16, std::int64_t Wp,
                                                            float* __restrict res) {
  for (std::int64_t x0 = 0; x0 < W16; x0 += 16) {
    V8 acc[kOut][2] = {};
    for (std::int64_t j = 0; j < in_g; ++j) {
      const std::int64_t c = g * in_g + j;
      for (int ky = 0; ky < 3; ++ky) {
        if (!rows[ky]) continue;
        const float* __restrict rp = rows[ky] + c * Wp + x0;
        for (int kx = 0; kx < 3; ++kx) {
          const V8 v0 = loadV8(rp + kx), v1 = loadV8(rp + kx + 8);
          for (int r = 0; r < kOut; ++r) {
            const float wv = wt[((o0 + r) * in_g + j) * 9 + ky * 3 + kx];
            acc[r][0] += wv * v0;
            acc[r][1] += wv * v1;
          }
        }
      }
    }
    for (int r = 0; r < kOut; ++r) {
      storeV8(res + (o0 + r) * W16 + x0, acc[r][0]);
      storeV8(res + (o0 + r) * W16 + x0 + 8, acc[r][1]);
    }
  }
}

/// See groupedConv3x3. The input rows go planar (channel-major) through a ring of three, so
/// that the convolution runs along pixels with whole vectors whatever the groups' widths; the
/// results are written back channels-last with the affine and PReLU applied.
inline __attribute__((always_inline)) void groupedConv3x3Body(const View& in, const float* __restrict wt, std::int64_t groups,
                                                              const float* __restrict sc, const float* __restrict sh,
                                                              const float* __restrict al, float* __restrict scratch, const View& out) {
  const std::int64_t cin = in.c, cout = out.c, in_g = cin / groups, out_g = cout / groups, w = in.w;
  const std::int64_t W16 = (w + 15) / 16 * 16, Wp = W16 + 8;
  float* ring = scratch;             // 3 x cin x Wp
  float* res = ring + 3 * cin * Wp;  // cout x W16
  std::int64_t held[3] = {-1, -1, -1};
  const auto planar = [&](std::int64_t r) __attribute__((always_inline)) -> const float* {
    if (r < 0 || r >= in.h) return nullptr;
    float* slot = ring + (r % 3) * cin * Wp;
    if (held[r % 3] != r) {
      for (std::int64_t c = 0; c < cin; ++c) {
        float* __restrict t = slot + c * Wp;
        t[0] = 0.0f;
        std::fill(t + 1 + w, t + Wp, 0.0f);
      }
      planarFrom(in.at(r, 0), w, cin, Wp, slot + 1);
      held[r % 3] = r;
    }
    return slot;
  };
  for (std::int64_t y = 0; y < out.h; ++y) {
    const float* rows[3] = {planar(y - 1), planar(y), planar(y + 1)};
    for (std::int64_t g = 0; g < groups; ++g) {
      std::int64_t o = g * out_g;
      for (; o + 3 <= (g + 1) * out_g; o += 3) groupedConvBlock<3>(rows, wt, in_g, g, o, W16, Wp, res);
      for (; o < (g + 1) * out_g; ++o) groupedConvBlock<1>(rows, wt, in_g, g, o, W16, Wp, res);
    }
    float* __restrict orow = out.at(y, 0);
    std::int64_t x = 0;
    if (cout % 8 == 0) {
      // Back to channels-last eight pixels by eight channels (the results' rows are W16 long).
      for (; x + 8 <= w; x += 8) {
        for (std::int64_t c = 0; c < cout; c += 8) {
          V8 b[8];
          for (int k = 0; k < 8; ++k) b[k] = loadV8(res + (c + k) * W16 + x);
          transpose8(b);
          const V8 s8 = loadV8(sc + c), h8 = loadV8(sh + c), a8 = loadV8(al + c), zero = {};
          for (int i = 0; i < 8; ++i) {
            const V8 v = b[i] * s8 + h8;
            storeV8(orow + (x + i) * cout + c, (v > zero ? v : zero) + a8 * (v < zero ? v : zero));
          }
        }
      }
    }
    for (; x < w; ++x) {
      for (std::int64_t c = 0; c < cout; ++c) {
        const float v = res[c * W16 + x] * sc[c] + sh[c];
        orow[x * cout + c] = std::max(v, 0.0f) + al[c] * std::min(v, 0.0f);
      }
    }
  }
}

inline __attribute__((always_inline)) void toPlanarBody(const View& in, float* __restrict out) {
  planarFrom(in.p, in.h * in.w, in.c, in.h * in.w, out);
}

/// See eespBranches. The activated input rows go through a ring of 2 dmax + 1 (each row once).
inline __attribute__((always_inline)) void eespBranchesBody(const View& r, const Affine& act, const float* const* taps, const int* dil,
                                                            const Affine& br, float* __restrict scratch, const View& out) {
  const std::int64_t n = r.c, w = r.w, row = w * n, per = depthwiseRowScratch(n, w);
  int dmax = 1;
  for (int k = 0; k < 4; ++k) dmax = std::max(dmax, dil[k]);
  const std::int64_t R = 2 * dmax + 1;
  float* ring = scratch;           // R activated rows
  float* tiled = ring + R * row;   // 4 x per
  float* part = tiled + 4 * per;   // 4 rows: the branches, summed cumulatively
  for (int k = 0; k < 4; ++k) tileTaps(taps[k], n, w, tiled + k * per);
  const TiledAffine a(&act, n);
  std::vector<std::int64_t> held(static_cast<std::size_t>(R), -1);
  const auto activated = [&](std::int64_t y) __attribute__((always_inline)) -> const float* {
    if (y < 0 || y >= r.h) return nullptr;
    float* slot = ring + (y % R) * row;
    if (held[y % R] != y) {
      std::copy(r.at(y, 0), r.at(y, 0) + row, slot);
      applyAffine(a, row, slot);
      held[y % R] = y;
    }
    return slot;
  };
  const float* __restrict sc = br.scale;
  const float* __restrict sh = br.shift;
  const float* __restrict al = br.alpha;
  for (std::int64_t y = 0; y < out.h; ++y) {
    for (int k = 0; k < 4; ++k) {
      const int d = dil[k];
      const float* rows[3] = {activated(y - d), activated(y), activated(y + d)};
      float* __restrict pk = part + k * row;
      if (k == 0) {
        std::fill(pk, pk + row, 0.0f);
      } else {
        std::copy(pk - row, pk, pk);  // HFF: branch k adds onto the sum of the branches before it
      }
      depthwiseRow(rows, w, n, d, taps[k], tiled + k * per, pk);
    }
    // The concatenation with its BR, written once.
    float* __restrict orow = out.at(y, 0);
    for (std::int64_t x = 0; x < w; ++x) {
      for (int k = 0; k < 4; ++k) {
        const float* __restrict v = part + k * row + x * n;
        float* __restrict o = orow + x * 4 * n + k * n;
        const std::int64_t c0 = k * n;
        for (std::int64_t c = 0; c < n; ++c) {
          const float u = v[c] * sc[c0 + c] + sh[c0 + c];
          o[c] = std::max(u, 0.0f) + al[c0 + c] * std::min(u, 0.0f);
        }
      }
    }
  }
}

/// See pointwisePlanar: 64 pixels at a time go planar (planarFrom) into `tmp`, then each
/// output plane's 64 values are summed in eight registers over the channels.
inline __attribute__((always_inline)) void pointwisePlanarBody(const View& in, const float* __restrict wt, const float* __restrict bias,
                                                               std::int64_t K, float* __restrict tmp, float* __restrict out) {
  constexpr std::int64_t kBlock = 64;
  const std::int64_t C = in.c, n = in.h * in.w;
  const float* __restrict src = in.p;
  for (std::int64_t p0 = 0; p0 < n; p0 += kBlock) {
    const std::int64_t m = std::min(kBlock, n - p0);
    if (m == kBlock) {
      planarFrom(src + p0 * C, kBlock, C, kBlock, tmp);
      for (std::int64_t k = 0; k < K; ++k) {
        V8 acc[kBlock / 8];
        for (auto& a : acc) a = V8{} + bias[k];
        for (std::int64_t c = 0; c < C; ++c) {
          const float w = wt[k * C + c];
          for (std::int64_t v = 0; v < kBlock / 8; ++v) acc[v] += w * loadV8(tmp + c * kBlock + 8 * v);
        }
        for (std::int64_t v = 0; v < kBlock / 8; ++v) storeV8(out + k * n + p0 + 8 * v, acc[v]);
      }
      continue;
    }
    for (std::int64_t i = 0; i < m; ++i) {
      for (std::int64_t k = 0; k < K; ++k) {
        float a = bias[k];
        for (std::int64_t c = 0; c < C; ++c) a += wt[k * C + c] * src[(p0 + i) * C + c];
        out[k * n + p0 + i] = a;
      }
    }
  }
}

/// One tile of a convolution as a matrix product (nhwc::pointwise, nhwc::conv3x3s2): MR
/// pixels (x, xs floats apart) times NV vectors V of one group's output channels, summed in
/// MR x NV registers over the inputs, then bias [+ add] [PReLU] and the store. A pixel's
/// inputs are S segments of K floats, segment s at x + s * seg (the rows of a 3x3 window;
/// one segment for a 1x1); w: S * K rows of ws floats. Pixels from `rows` on repeat the last
/// one and are not stored (a block's last tile); lanes from `lanes` on are not stored (a
/// group whose width is not a multiple of 8).
template <class V, int MR, int NV, int S = 1>
inline __attribute__((always_inline)) void pointwiseTile(const float* __restrict x, std::int64_t xs, std::int64_t rows, std::int64_t K,
                                                         const float* __restrict w, std::int64_t ws, const float* __restrict bias,
                                                         const float* __restrict alpha, const float* __restrict add, float* __restrict y,
                                                         std::int64_t ys, std::int64_t lanes, double* __restrict channel_sum,
                                                         std::int64_t seg = 0) {
  constexpr int L = sizeof(V) / sizeof(float);
  const float* xr[MR];
  for (int r = 0; r < MR; ++r) xr[r] = x + std::min<std::int64_t>(r, rows - 1) * xs;
  V acc[MR][NV];
  for (int v = 0; v < NV; ++v) {
    const V b = loadV<V>(bias + L * v);
    for (int r = 0; r < MR; ++r) acc[r][v] = b;
  }
  for (int sg = 0; sg < S; ++sg) {
    const float* __restrict ws0 = w + sg * K * ws;
    for (std::int64_t k = 0; k < K; ++k) {
      V wv[NV];
      for (int v = 0; v < NV; ++v) wv[v] = loadV<V>(ws0 + k * ws + L * v);
      for (int r = 0; r < MR; ++r) {
        const float b = xr[r][sg * seg + k];
        for (int v = 0; v < NV; ++v) acc[r][v] += b * wv[v];
      }
    }
  }
  // The epilogue unrolled, so that the accumulators stay in registers.
  const V zero{};
  V a[NV], sum[NV];
  for (int v = 0; v < NV; ++v) {
    a[v] = alpha ? loadV<V>(alpha + L * v) : zero;
    sum[v] = zero;
  }
#pragma GCC unroll 16
  for (int r = 0; r < MR; ++r) {
    if (r >= rows) break;
#pragma GCC unroll 4
    for (int v = 0; v < NV; ++v) {
      const std::int64_t c = L * v, n = std::min<std::int64_t>(L, lanes - c);
      float* yp = y + r * ys + c;
      V o = acc[r][v];
      if (n == L) {
        if (add) o += loadV<V>(add + r * ys + c);
        if (alpha) o = (o > zero ? o : zero) + a[v] * (o < zero ? o : zero);
        storeV<V>(yp, o);
      } else {
        float part[L] = {};
        if (add) std::copy(add + r * ys + c, add + r * ys + c + n, part);
        o += loadV<V>(part);
        if (alpha) o = (o > zero ? o : zero) + a[v] * (o < zero ? o : zero);
        storeV<V>(part, o);
        std::copy(part, part + n, yp);
      }
      if (channel_sum) sum[v] += o;
    }
  }
  if (channel_sum) {
    for (int v = 0; v < NV; ++v) {
      for (std::int64_t l = 0; l < std::min<std::int64_t>(L, lanes - L * v); ++l) channel_sum[L * v + l] += sum[v][l];
    }
  }
}

/// A pointwiseTile's shape: kRows pixels times kVectors vectors V.
template <class Vec, int R, int N>
struct TileShape {
  using V = Vec;
  static constexpr int kRows = R, kVectors = N;
};

/// Calls f(j, width, shape) for the panels of a group's og output channels: of 32, 16 or 8
/// channels with AVX-512 (kWide: 16-float vectors), of 16 or 8 otherwise, each the widest
/// that the channels left fill more than half of; shape the TileShape for that width.
template <bool kWide, class F>
inline __attribute__((always_inline)) void eachPanel(std::int64_t og, const F& f) {
  for (std::int64_t j = 0; j < og;) {
    const std::int64_t rest = og - j, width = kWide ? (rest > 16 ? 32 : rest > 8 ? 16 : 8) : (rest > 8 ? 16 : 8);
    if constexpr (kWide) {  // (16-float tiles instantiated only in the AVX-512 kernels)
      if (width == 32) f(j, width, TileShape<V16, 6, 2>{});
      if (width == 16) f(j, width, TileShape<V16, 8, 1>{});
    } else {
      if (width == 16) f(j, width, TileShape<V8, 6, 2>{});
    }
    if (width == 8) f(j, width, TileShape<V8, 8, 1>{});
    j += width;
  }
}

/// See pointwise. Blocks of pixels whose inputs stay in L2; in each, group by group and a
/// panel of output channels at a time (eachPanel), whose weights stay in L1, tiles of pixels.
template <bool kWide>
inline __attribute__((always_inline)) void pointwiseBody(const View& in, const Pointwise& pw, const float* __restrict add, const View& out,
                                                         float* __restrict channel_sum) {
  const std::int64_t n = in.h * in.w, C = in.c, Co = out.c;
  constexpr std::int64_t kBlockBytes = 128 * 1024;
  const std::int64_t block = std::max<std::int64_t>(24, kBlockBytes / (C * 4) / 24 * 24);
  std::vector<double> total(channel_sum ? Co : 0, 0.0);
  const float* alpha = pw.alpha.empty() ? nullptr : pw.alpha.data();
  for (std::int64_t p0 = 0; p0 < n; p0 += block) {
    const std::int64_t m = std::min(block, n - p0);
    for (std::int64_t g = 0; g < pw.groups; ++g) {
      const float* wg = pw.w.data() + g * pw.ig * pw.ogp;
      eachPanel<kWide>(pw.og, [&](std::int64_t j, std::int64_t width, auto shape) __attribute__((always_inline)) {
        using T = decltype(shape);
        const std::int64_t lanes = std::min(width, pw.og - j), co = g * pw.og + j, cp = g * pw.ogp + j;
        for (std::int64_t r = 0; r < m; r += T::kRows) {
          const std::int64_t p = p0 + r;
          pointwiseTile<typename T::V, T::kRows, T::kVectors>(in.p + p * C + g * pw.ig, C, std::min<std::int64_t>(T::kRows, m - r), pw.ig,
                                                              wg + j, pw.ogp, pw.bias.data() + cp, alpha ? alpha + cp : nullptr,
                                                              add ? add + p * Co + co : nullptr, out.p + p * Co + co, Co, lanes,
                                                              channel_sum ? total.data() + co : nullptr);
        }
      });
    }
  }
  for (std::int64_t c = 0; c < (channel_sum ? Co : 0); ++c) channel_sum[c] = static_cast<float>(total[c]);
}

/// See conv3x3s2: output row by output row, its three input rows copied with a pixel of
/// zeros on either side, so that each output pixel's window is three runs of 3C floats
/// (pointwiseTile's segments) and no tile looks outside the image.
template <bool kWide>
inline __attribute__((always_inline)) void conv3x3s2Body(const View& in, const Pointwise& pw, const View& out, float* __restrict channel_sum) {
  const std::int64_t C = in.c, Co = out.c, padded = (in.w + 2) * C;
  std::vector<float> rows(static_cast<std::size_t>(3 * padded), 0.0f);
  std::vector<double> total(channel_sum ? Co : 0, 0.0);
  const float* alpha = pw.alpha.empty() ? nullptr : pw.alpha.data();
  for (std::int64_t y = 0; y < out.h; ++y) {
    for (std::int64_t ky = 0; ky < 3; ++ky) {
      const std::int64_t iy = 2 * y - 1 + ky;
      float* r = rows.data() + ky * padded;
      if (iy < 0 || iy >= in.h) {
        std::fill(r, r + padded, 0.0f);
      } else {
        std::copy(in.at(iy, 0), in.at(iy, 0) + in.w * C, r + C);  // the padding columns stay zero
      }
    }
    eachPanel<kWide>(pw.og, [&](std::int64_t j, std::int64_t width, auto shape) __attribute__((always_inline)) {
      using T = decltype(shape);
      const std::int64_t lanes = std::min(width, pw.og - j);
      for (std::int64_t x = 0; x < out.w; x += T::kRows) {
        pointwiseTile<typename T::V, T::kRows, T::kVectors, 3>(rows.data() + 2 * x * C, 2 * C, std::min<std::int64_t>(T::kRows, out.w - x),
                                                               3 * C, pw.w.data() + j, pw.ogp, pw.bias.data() + j,
                                                               alpha ? alpha + j : nullptr, nullptr, out.at(y, x) + j, Co, lanes,
                                                               channel_sum ? total.data() + j : nullptr, padded);
      }
    });
  }
  for (std::int64_t c = 0; c < (channel_sum ? Co : 0); ++c) channel_sum[c] = static_cast<float>(total[c]);
}

/// The mean over all pixels per channel: each row's pixels summed in float (the C channels of
/// a pixel added as vectors), the rows' sums added in double.
inline __attribute__((always_inline)) void channelMeanBody(const View& in, float* __restrict tmp, float* __restrict mean) {
  const std::int64_t C = in.c;
  std::vector<double> total(static_cast<std::size_t>(C), 0.0);
  for (std::int64_t y = 0; y < in.h; ++y) {
    const float* __restrict r = in.at(y, 0);
    std::copy(r, r + C, tmp);
    for (std::int64_t x = 1; x < in.w; ++x) {
      const float* __restrict p = r + x * C;
      for (std::int64_t c = 0; c < C; ++c) tmp[c] += p[c];
    }
    for (std::int64_t c = 0; c < C; ++c) total[c] += tmp[c];
  }
  for (std::int64_t c = 0; c < C; ++c) mean[c] = static_cast<float>(total[c] / static_cast<double>(in.h * in.w));
}

constexpr std::int64_t kFlatChannels = 48, kFlatPixels = 16;

/// y[i] = PReLU((x[i] [+ add[i]]) * s[i] + t[i]) with slope a[i], over n floats.
inline __attribute__((always_inline)) void affinePreluSpan(const float* __restrict x, const float* __restrict add, const float* __restrict s,
                                                           const float* __restrict t, const float* __restrict a, std::int64_t n,
                                                           float* __restrict y) {
  if (add) {
    for (std::int64_t i = 0; i < n; ++i) {
      const float v = (x[i] + add[i]) * s[i] + t[i];
      y[i] = std::max(v, 0.0f) + a[i] * std::min(v, 0.0f);
    }
  } else {
    for (std::int64_t i = 0; i < n; ++i) {
      const float v = x[i] * s[i] + t[i];
      y[i] = std::max(v, 0.0f) + a[i] * std::min(v, 0.0f);
    }
  }
}

/// y = PReLU((concat(parts) [+ add]) * scale + shift) per channel (see affinePrelu).
/// Branch-free (max + alpha min): a PReLU's sign is a coin toss per element, and the
/// mispredicted branch of `v > 0 ? v : alpha v` cost 20x (37 ms instead of 1.7 on the
/// decoder's 5 M values).
inline __attribute__((always_inline)) void affinePreluBody(const Parts& x, const float* __restrict add, const float* __restrict sc,
                                                           const float* __restrict sh, const float* __restrict al, std::int64_t pixels,
                                                           float* __restrict y, float* __restrict channel_sum) {
  std::int64_t C = 0;
  for (int k = 0; k < x.n; ++k) C += x.channels[k];
  if (x.n == 1 && C < kFlatChannels) {
    // Few channels (the decoder's 10, 16, 32): a per-pixel loop of C would be a vector and a
    // remainder per pixel. The parameters tiled over kFlatPixels pixels let the loop run
    // flat over blocks of that many pixels instead.
    float ts[kFlatPixels * kFlatChannels], tt[kFlatPixels * kFlatChannels], ta[kFlatPixels * kFlatChannels];
    for (std::int64_t i = 0; i < kFlatPixels * C; ++i) {
      ts[i] = sc[i % C];
      tt[i] = sh[i % C];
      ta[i] = al[i % C];
    }
    // The sums per channel, where asked for, over each block just written (in L1), in a
    // tile of kFlatPixels pixels folded into double every 4096 blocks and at the end.
    float tile[kFlatPixels * kFlatChannels] = {};
    std::vector<double> total(channel_sum ? C : 0, 0.0);
    const auto fold = [&]() __attribute__((always_inline)) {
      for (std::int64_t i = 0; i < kFlatPixels * C; ++i) {
        total[i % C] += tile[i];
        tile[i] = 0.0f;
      }
    };
    for (std::int64_t p0 = 0, blocks = 0; p0 < pixels; p0 += kFlatPixels) {
      const std::int64_t n = std::min<std::int64_t>(kFlatPixels, pixels - p0) * C;
      affinePreluSpan(x.p[0] + p0 * C, add ? add + p0 * C : nullptr, ts, tt, ta, n, y + p0 * C);
      if (!channel_sum) continue;
      const float* __restrict yb = y + p0 * C;
      for (std::int64_t i = 0; i < n; ++i) tile[i] += yb[i];
      if (++blocks % 4096 == 0) fold();
    }
    if (channel_sum) {
      fold();
      for (std::int64_t c = 0; c < C; ++c) channel_sum[c] = static_cast<float>(total[c]);
    }
    return;
  }
  // Elsewhere the sums per channel, where asked for, in floats folded into double every
  // 4096 pixels.
  std::vector<float> part(channel_sum ? C : 0, 0.0f);
  std::vector<double> total(channel_sum ? C : 0, 0.0);
  const auto sumPixel = [&](std::int64_t p, const float* __restrict yp) __attribute__((always_inline)) {
    if (!channel_sum) return;
    float* __restrict s = part.data();
    for (std::int64_t c = 0; c < C; ++c) s[c] += yp[c];
    if ((p + 1) % 4096 == 0 || p + 1 == pixels) {
      for (std::int64_t c = 0; c < C; ++c) {
        total[c] += s[c];
        s[c] = 0.0f;
      }
    }
    if (p + 1 == pixels) {
      for (std::int64_t c = 0; c < C; ++c) channel_sum[c] = static_cast<float>(total[c]);
    }
  };
  if (x.cumulative) {
    const std::int64_t n = x.channels[0];
    constexpr std::int64_t kMaxRun = 512;
    float run[kMaxRun];
    if (n > kMaxRun) throw std::logic_error("affinePrelu: cumulative parts over 512 channels");
    for (std::int64_t p = 0; p < pixels; ++p) {
      float* __restrict yp = y + p * C;
      const float* __restrict ap = add ? add + p * C : nullptr;
      for (int k = 0; k < x.n; ++k) {
        const float* __restrict xi = x.p[k] + p * n;
        const std::int64_t c0 = k * n;
        for (std::int64_t c = 0; c < n; ++c) {
          run[c] = k ? run[c] + xi[c] : xi[c];
          const float v = (run[c] + (ap ? ap[c0 + c] : 0.0f)) * sc[c0 + c] + sh[c0 + c];
          yp[c0 + c] = std::max(v, 0.0f) + al[c0 + c] * std::min(v, 0.0f);
        }
      }
      sumPixel(p, yp);
    }
    return;
  }
  for (std::int64_t p = 0; p < pixels; ++p) {
    float* __restrict yp = y + p * C;
    std::int64_t c0 = 0;
    for (int k = 0; k < x.n; ++k) {
      const std::int64_t n = x.channels[k];
      affinePreluSpan(x.p[k] + p * n, add ? add + p * C + c0 : nullptr, sc + c0, sh + c0, al + c0, n, yp + c0);
      c0 += n;
    }
    sumPixel(p, yp);
  }
}

/// out = PReLU((resize(in) + add) * scale + shift): each resized row is finished while it is
/// in cache instead of written out whole and read back. addRow(y): output row y's addend.
/// `then` (null: none): out = then(that), a packed 1x1 applied to each finished row while it
/// is in cache (out.c = then->out_c), which is the only use of the finished tensor.
template <int kC, bool kWide, class AddRow>
inline __attribute__((always_inline)) void resizeAddPreluRows(const View& in, const AddRow& addRow, const float* __restrict sc,
                                                              const float* __restrict sh, const float* __restrict al, float* __restrict tmp,
                                                              const View& out, const Pointwise* then) {
  const std::int64_t C = kC ? kC : in.c;
  const RowTaps taps(in.w, out.w);
  std::vector<float> finished(then ? out.w * C : 0);
  for (std::int64_t y = 0; y < out.h; ++y) {
    float* __restrict orow = then ? finished.data() : out.at(y, 0);
    resizeRow<kC>(in, out.h, y, taps, tmp, orow);
    const float* __restrict arow = addRow(y);
    for (std::int64_t x = 0; x < out.w; ++x) {
      float* __restrict o = orow + x * C;
      const float* __restrict a = arow + x * C;
      for (std::int64_t c = 0; c < C; ++c) {
        const float v = (o[c] + a[c]) * sc[c] + sh[c];
        o[c] = std::max(v, 0.0f) + al[c] * std::min(v, 0.0f);
      }
    }
    if (then) pointwiseBody<kWide>(View{orow, 1, out.w, C}, *then, nullptr, View{out.at(y, 0), 1, out.w, out.c}, nullptr);
  }
}

template <bool kWide>
inline __attribute__((always_inline)) void resizeAffinePreluBody(const View& in, const float* __restrict add, const float* __restrict sc,
                                                                 const float* __restrict sh, const float* __restrict al,
                                                                 float* __restrict tmp, const View& out, const Pointwise* then) {
  const std::int64_t row = out.w * in.c;
  resizeAddPreluRows<0, kWide>(in, [&](std::int64_t y) __attribute__((always_inline)) { return add + y * row; }, sc, sh, al, tmp, out,
                               then);
}

/// The same with the addend gate(depthwise(x)) made row by row in the pass (the decoder's
/// last merge: its 32-channel tensor at half the image's resolution never goes to memory).
template <bool kWide>
inline __attribute__((always_inline)) void resizeDepthwiseAffinePreluBody(const View& in, const View& x, const float* __restrict taps9c,
                                                                          const Affine& gate, const float* __restrict sc,
                                                                          const float* __restrict sh, const float* __restrict al,
                                                                          float* __restrict scratch, const View& out, const Pointwise* then) {
  const std::int64_t C = x.c, row = x.w * C;
  float* tiled = scratch;                                   // depthwiseRowScratch(C, x.w)
  float* dw = tiled + depthwiseRowScratch(C, x.w);          // a depth-wise row
  float* tmp = dw + row;                                    // in.w * in.c: the resizing's blend
  tileTaps(taps9c, C, x.w, tiled);
  const TiledAffine g(&gate, C);
  // always_inline: a lambda is a function of its own, compiled for the baseline unless
  // inlined into the AVX2 kernel.
  const auto addRow = [&](std::int64_t y) __attribute__((always_inline)) -> const float* {
    const float* rows[3] = {y > 0 ? x.at(y - 1, 0) : nullptr, x.at(y, 0), y + 1 < x.h ? x.at(y + 1, 0) : nullptr};
    std::fill(dw, dw + row, 0.0f);
    depthwiseRow(rows, x.w, C, 1, taps9c, tiled, dw);
    applyAffine(g, row, dw);
    return dw;
  };
  resizeAddPreluRows<0, kWide>(in, addRow, sc, sh, al, tmp, out, then);
}

std::int64_t rdpScratch(const View& in) { return 3 * in.w * in.c + 16 + 3 * in.h * (tapPeriod(in.c) + 16) + 9 * tapPeriod(in.c); }

void depthwiseBase(const View& i, const float* t, int d, int s, const float* init, float* tiled, const Affine* ep, const View& o) {
  depthwiseBody(i, t, d, s, init, tiled, ep, o);
}
void depthwiseSumBase(const View* i, const float* const* t, int n, float* sc, const Affine* ep, const View& o) {
  depthwiseSumBody(i, t, n, sc, ep, o);
}
void resizeBase(const View& i, float* tmp, const Affine* ep, const View& o) {
  i.c == 10 ? resizeBody<10>(i, tmp, ep, o) : resizeBody<0>(i, tmp, ep, o);
}
void resizeDwPoolBase(const View& i, std::int64_t hs, std::int64_t ws, const float* t, float* sc, const Affine* ep, const View& o) {
  i.c == 10 ? resizeDwPoolBody<10, false>(i, hs, ws, t, sc, ep, o) : resizeDwPoolBody<0, false>(i, hs, ws, t, sc, ep, o);
}
void resizeAffinePreluBase(const View& i, const float* a, const float* sc, const float* sh, const float* al, float* tmp, const View& o,
                           const Pointwise* pw) {
  resizeAffinePreluBody<false>(i, a, sc, sh, al, tmp, o, pw);
}
void resizeDepthwiseAffinePreluBase(const View& i, const View& x, const float* t, const Affine& g, const float* sc, const float* sh,
                                    const float* al, float* s, const View& o, const Pointwise* pw) {
  resizeDepthwiseAffinePreluBody<false>(i, x, t, g, sc, sh, al, s, o, pw);
}
void softmaxRowBase(const float* const* p, const int* t, int K, int n, std::int64_t w, float* sc, float* out) {
  softmaxRowBody(p, t, K, n, w, sc, out);
}
void blendResampleBase(const float* r0, const float* r1, float fy, std::int64_t C, const std::int64_t* x0, const std::int64_t* x1, const float* fx,
                       std::int64_t n, float* tmp, float* out) {
  C == 15 ? blendResampleRow<15>(r0, r1, fy, C, x0, x1, fx, tmp, out, 0, n)  // semfuse15
          : blendResampleRow<0>(r0, r1, fy, C, x0, x1, fx, tmp, out, 0, n);
}
void adaptivePoolBase(const View& i, float* tmp, const View& o) {
  i.c == 10 ? adaptivePoolBody<10>(i, tmp, o) : adaptivePoolBody<0>(i, tmp, o);
}
void avgPool3s2Base(const View& i, float* tmp, const View& o) { i.c == 3 ? avgPool3s2Body<3>(i, tmp, o) : avgPool3s2Body<0>(i, tmp, o); }
void channelMeanBase(const View& i, float* tmp, float* m) { channelMeanBody(i, tmp, m); }
void toPlanarBase(const View& i, float* o) { toPlanarBody(i, o); }
void eespBranchesBase(const View& r, const Affine& a, const float* const* t, const int* d, const Affine& b, float* s, const View& o) {
  eespBranchesBody(r, a, t, d, b, s, o);
}
void pointwisePlanarBase(const View& i, const float* w, const float* b, std::int64_t K, float* t, float* o) { pointwisePlanarBody(i, w, b, K, t, o); }
void pointwiseBase(const View& i, const Pointwise& pw, const float* a, const View& o, float* cs) { pointwiseBody<false>(i, pw, a, o, cs); }
void conv3x3s2Base(const View& i, const Pointwise& pw, const View& o, float* cs) { conv3x3s2Body<false>(i, pw, o, cs); }
void groupedConv3x3Base(const View& i, const float* wt, std::int64_t g, const float* sc, const float* sh, const float* al, float* s, const View& o) {
  groupedConv3x3Body(i, wt, g, sc, sh, al, s, o);
}
void affinePreluBase(const Parts& x, const float* a, const float* sc, const float* sh, const float* al, std::int64_t n, float* y, float* cs) {
  affinePreluBody(x, a, sc, sh, al, n, y, cs);
}
#if SEMFUSE_HAVE_AVX2_KERNELS
SEMFUSE_TARGET_AVX2 void depthwiseAvx2(const View& i, const float* t, int d, int s, const float* init, float* tiled, const Affine* ep,
                                       const View& o) {
  depthwiseBody(i, t, d, s, init, tiled, ep, o);
}
SEMFUSE_TARGET_AVX2 void depthwiseSumAvx2(const View* i, const float* const* t, int n, float* sc, const Affine* ep, const View& o) {
  depthwiseSumBody(i, t, n, sc, ep, o);
}
SEMFUSE_TARGET_AVX2 void resizeAvx2(const View& i, float* tmp, const Affine* ep, const View& o) {
  i.c == 10 ? resizeBody<10>(i, tmp, ep, o) : resizeBody<0>(i, tmp, ep, o);
}
SEMFUSE_TARGET_AVX2 void resizeDwPoolAvx2(const View& i, std::int64_t hs, std::int64_t ws, const float* t, float* sc, const Affine* ep,
                                          const View& o) {
  i.c == 10 ? resizeDwPoolBody<10, false>(i, hs, ws, t, sc, ep, o) : resizeDwPoolBody<0, false>(i, hs, ws, t, sc, ep, o);
}
SEMFUSE_TARGET_AVX2 void resizeAffinePreluAvx2(const View& i, const float* a, const float* sc, const float* sh, const float* al, float* tmp,
                                               const View& o, const Pointwise* pw) {
  resizeAffinePreluBody<false>(i, a, sc, sh, al, tmp, o, pw);
}
SEMFUSE_TARGET_AVX2 void resizeDepthwiseAffinePreluAvx2(const View& i, const View& x, const float* t, const Affine& g, const float* sc,
                                                        const float* sh, const float* al, float* s, const View& o, const Pointwise* pw) {
  resizeDepthwiseAffinePreluBody<false>(i, x, t, g, sc, sh, al, s, o, pw);
}
SEMFUSE_TARGET_AVX512 void resizeDwPoolAvx512(const View& i, std::int64_t hs, std::int64_t ws, const float* t, float* sc, const Affine* ep,
                                              const View& o) {
  i.c == 10 ? resizeDwPoolBody<10, true>(i, hs, ws, t, sc, ep, o) : resizeDwPoolBody<0, true>(i, hs, ws, t, sc, ep, o);
}
// The passes that end in a 1x1 at AVX-512 too, for that 1x1's 16-lane tiles.
SEMFUSE_TARGET_AVX512 void resizeAffinePreluAvx512(const View& i, const float* a, const float* sc, const float* sh, const float* al, float* tmp,
                                                   const View& o, const Pointwise* pw) {
  resizeAffinePreluBody<true>(i, a, sc, sh, al, tmp, o, pw);
}
SEMFUSE_TARGET_AVX512 void resizeDepthwiseAffinePreluAvx512(const View& i, const View& x, const float* t, const Affine& g, const float* sc,
                                                            const float* sh, const float* al, float* s, const View& o, const Pointwise* pw) {
  resizeDepthwiseAffinePreluBody<true>(i, x, t, g, sc, sh, al, s, o, pw);
}
SEMFUSE_TARGET_AVX2 void softmaxRowAvx2(const float* const* p, const int* t, int K, int n, std::int64_t w, float* sc, float* out) {
  softmaxRowBody(p, t, K, n, w, sc, out);
}
SEMFUSE_TARGET_AVX2 void blendResampleAvx2(const float* r0, const float* r1, float fy, std::int64_t C, const std::int64_t* x0, const std::int64_t* x1,
                                           const float* fx, std::int64_t n, float* tmp, float* out) {
  C == 15 ? blendResampleRow<15>(r0, r1, fy, C, x0, x1, fx, tmp, out, 0, n)  // semfuse15
          : blendResampleRow<0>(r0, r1, fy, C, x0, x1, fx, tmp, out, 0, n);
}
SEMFUSE_TARGET_AVX2 void adaptivePoolAvx2(const View& i, float* tmp, const View& o) {
  i.c == 10 ? adaptivePoolBody<10>(i, tmp, o) : adaptivePoolBody<0>(i, tmp, o);
}
SEMFUSE_TARGET_AVX2 void avgPool3s2Avx2(const View& i, float* tmp, const View& o) {
  i.c == 3 ? avgPool3s2Body<3>(i, tmp, o) : avgPool3s2Body<0>(i, tmp, o);  // 3: the input image's pyramid
}
SEMFUSE_TARGET_AVX2 void channelMeanAvx2(const View& i, float* tmp, float* m) { channelMeanBody(i, tmp, m); }
SEMFUSE_TARGET_AVX2 void toPlanarAvx2(const View& i, float* o) { toPlanarBody(i, o); }
SEMFUSE_TARGET_AVX2 void eespBranchesAvx2(const View& r, const Affine& a, const float* const* t, const int* d, const Affine& b, float* s,
                                          const View& o) {
  eespBranchesBody(r, a, t, d, b, s, o);
}
SEMFUSE_TARGET_AVX2 void pointwisePlanarAvx2(const View& i, const float* w, const float* b, std::int64_t K, float* t, float* o) {
  pointwisePlanarBody(i, w, b, K, t, o);
}
SEMFUSE_TARGET_AVX2 void pointwiseAvx2(const View& i, const Pointwise& pw, const float* a, const View& o, float* cs) {
  pointwiseBody<false>(i, pw, a, o, cs);
}
SEMFUSE_TARGET_AVX512 void pointwiseAvx512(const View& i, const Pointwise& pw, const float* a, const View& o, float* cs) {
  pointwiseBody<true>(i, pw, a, o, cs);
}
SEMFUSE_TARGET_AVX2 void conv3x3s2Avx2(const View& i, const Pointwise& pw, const View& o, float* cs) { conv3x3s2Body<false>(i, pw, o, cs); }
SEMFUSE_TARGET_AVX512 void conv3x3s2Avx512(const View& i, const Pointwise& pw, const View& o, float* cs) { conv3x3s2Body<true>(i, pw, o, cs); }
SEMFUSE_TARGET_AVX2 void groupedConv3x3Avx2(const View& i, const float* wt, std::int64_t g, const float* sc, const float* sh, const float* al,
                                            float* s, const View& o) {
  groupedConv3x3Body(i, wt, g, sc, sh, al, s, o);
}
SEMFUSE_TARGET_AVX2 void affinePreluAvx2(const Parts& x, const float* a, const float* sc, const float* sh, const float* al, std::int64_t n,
                                         float* y, float* cs) {
  affinePreluBody(x, a, sc, sh, al, n, y, cs);
}
#endif

bool avx2() {
#if SEMFUSE_HAVE_AVX2_KERNELS
  return core::simdLevel() >= core::SimdLevel::kAvx2;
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

void depthwise(const View& in, const float* taps9c, int d, int s, const float* init, float* tiled, const View& out, const Affine* after) {
  SEMFUSE_PICK(depthwise, in, taps9c, d, s, init, tiled, after, out);
}
void depthwiseSum(const View* ins, const float* const* taps, int n, float* scratch, const View& out, const Affine* after) {
  SEMFUSE_PICK(depthwiseSum, ins, taps, n, scratch, after, out);
}
void resize(const View& in, float* tmp, const View& out, const Affine* after) { SEMFUSE_PICK(resize, in, tmp, after, out); }
std::int64_t resizeDwPoolScratch(const View& in) { return rdpScratch(in); }
std::int64_t depthwiseScratch(std::int64_t channels, std::int64_t out_w) { return depthwiseRowScratch(channels, out_w); }
void resizeDwPool(const View& in, std::int64_t hs, std::int64_t ws, const float* taps9c, float* scratch, const View& out, const Affine* after) {
#if SEMFUSE_HAVE_AVX2_KERNELS
  if (core::simdLevel() == core::SimdLevel::kAvx512) return resizeDwPoolAvx512(in, hs, ws, taps9c, scratch, after, out);
#endif
  SEMFUSE_PICK(resizeDwPool, in, hs, ws, taps9c, scratch, after, out);
}
void resizeAffinePrelu(const View& in, const float* add, const float* scale, const float* shift, const float* alpha, float* tmp,
                       const View& out, const Pointwise* then) {
  if (then && (then->in_c != in.c || then->out_c != out.c)) throw std::logic_error("resizeAffinePrelu: the 1x1's channels");
#if SEMFUSE_HAVE_AVX2_KERNELS
  if (then && core::simdLevel() == core::SimdLevel::kAvx512) return resizeAffinePreluAvx512(in, add, scale, shift, alpha, tmp, out, then);
#endif
  SEMFUSE_PICK(resizeAffinePrelu, in, add, scale, shift, alpha, tmp, out, then);
}
std::int64_t resizeDepthwiseAffinePreluScratch(const View& in, const View& x) {
  return depthwiseRowScratch(x.c, x.w) + x.w * x.c + in.w * in.c;
}
void resizeDepthwiseAffinePrelu(const View& in, const View& x, const float* taps9c, const Affine& gate, const float* scale, const float* shift,
                                const float* alpha, float* scratch, const View& out, const Pointwise* then) {
  if (x.h != out.h || x.w != out.w || in.c != x.c || out.c != (then ? then->out_c : x.c) || (then && then->in_c != x.c)) {
    throw std::logic_error("resizeDepthwiseAffinePrelu: shapes");
  }
#if SEMFUSE_HAVE_AVX2_KERNELS
  if (then && core::simdLevel() == core::SimdLevel::kAvx512) {
    return resizeDepthwiseAffinePreluAvx512(in, x, taps9c, gate, scale, shift, alpha, scratch, out, then);
  }
#endif
  SEMFUSE_PICK(resizeDepthwiseAffinePrelu, in, x, taps9c, gate, scale, shift, alpha, scratch, out, then);
}
void softmaxRow(const float* const* planes, const int* target, int K, int classes, std::int64_t w, float* scratch, float* out) {
  SEMFUSE_PICK(softmaxRow, planes, target, K, classes, w, scratch, out);
}
void blendResample(const float* r0, const float* r1, float fy, std::int64_t channels, const std::int64_t* x0, const std::int64_t* x1,
                   const float* fx, std::int64_t out_w, float* tmp, float* out) {
  SEMFUSE_PICK(blendResample, r0, r1, fy, channels, x0, x1, fx, out_w, tmp, out);
}
void adaptivePool(const View& in, float* tmp, const View& out) { SEMFUSE_PICK(adaptivePool, in, tmp, out); }
void avgPool3s2(const View& in, float* tmp, const View& out) { SEMFUSE_PICK(avgPool3s2, in, tmp, out); }
void channelMean(const View& in, float* tmp, float* mean) { SEMFUSE_PICK(channelMean, in, tmp, mean); }
void toPlanar(const View& in, float* out) { SEMFUSE_PICK(toPlanar, in, out); }
std::int64_t eespBranchesScratch(const View& reduced, int max_dilation) {
  const std::int64_t row = reduced.w * reduced.c;
  return (2 * max_dilation + 1) * row + 4 * depthwiseRowScratch(reduced.c, reduced.w) + 4 * row;
}
void eespBranches(const View& reduced, const Affine& act, const float* const* taps, const int* dilations, const Affine& br, float* scratch,
                  const View& out) {
  if (out.c != 4 * reduced.c || out.h != reduced.h || out.w != reduced.w) throw std::logic_error("eespBranches: shapes");
  SEMFUSE_PICK(eespBranches, reduced, act, taps, dilations, br, scratch, out);
}
std::int64_t pointwisePlanarScratch(const View& in) { return 64 * in.c; }
void pointwisePlanar(const View& in, const float* weights, const float* bias, std::int64_t out_c, float* scratch, float* out) {
  SEMFUSE_PICK(pointwisePlanar, in, weights, bias, out_c, scratch, out);
}
Pointwise packPointwise(const float* weights, const float* bias, const float* alpha, std::int64_t in_c, std::int64_t out_c,
                         std::int64_t groups) {
  if (groups < 1 || in_c % groups || out_c % groups) throw std::logic_error("packPointwise: channels not divisible by the groups");
  const std::int64_t ig = in_c / groups, og = out_c / groups;
  // Groups narrower than a vector are merged with their neighbours, zeros off the diagonal
  // blocks, until they fill whole vectors (where the group count allows): the EESP's 64 -> 16
  // in 4 groups as 2 groups of 32 -> 8.
  std::int64_t f = 1;
  while ((og * f) % 8 && groups % (2 * f) == 0) f *= 2;
  Pointwise pw;
  pw.in_c = in_c;
  pw.out_c = out_c;
  pw.groups = groups / f;
  pw.ig = ig * f;
  pw.og = og * f;
  pw.ogp = (pw.og + 15) / 16 * 16;
  pw.w.assign(static_cast<std::size_t>(pw.groups * pw.ig * pw.ogp), 0.0f);
  pw.bias.assign(static_cast<std::size_t>(pw.groups * pw.ogp), 0.0f);
  if (alpha) pw.alpha.assign(pw.bias.size(), 0.0f);
  for (std::int64_t o = 0; o < out_c; ++o) {
    const std::int64_t g = o / og, G = o / pw.og, j = o % pw.og;  // original group, merged group, column in it
    for (std::int64_t k = 0; k < ig; ++k) pw.w[(G * pw.ig + (g % f) * ig + k) * pw.ogp + j] = weights[o * ig + k];
    pw.bias[G * pw.ogp + j] = bias ? bias[o] : 0.0f;
    if (alpha) pw.alpha[G * pw.ogp + j] = alpha[o];
  }
  return pw;
}
void pointwise(const View& in, const Pointwise& pw, const float* add, const View& out, float* channel_sum) {
  if (in.c != pw.in_c || out.c != pw.out_c || out.h != in.h || out.w != in.w) throw std::logic_error("pointwise: shapes");
#if SEMFUSE_HAVE_AVX2_KERNELS
  if (core::simdLevel() == core::SimdLevel::kAvx512) return pointwiseAvx512(in, pw, add, out, channel_sum);
#endif
  SEMFUSE_PICK(pointwise, in, pw, add, out, channel_sum);
}
Pointwise packConv3x3(const float* weights, const float* bias, const float* alpha, std::int64_t in_c, std::int64_t out_c) {
  // As a 1x1 of 9 in_c inputs, ordered as conv3x3s2 reads a window: row, column, channel.
  std::vector<float> w(static_cast<std::size_t>(out_c * 9 * in_c));
  for (std::int64_t o = 0; o < out_c; ++o) {
    for (std::int64_t c = 0; c < in_c; ++c) {
      for (std::int64_t t = 0; t < 9; ++t) w[(o * 9 + t) * in_c + c] = weights[(o * in_c + c) * 9 + t];
    }
  }
  Pointwise pw = packPointwise(w.data(), bias, alpha, 9 * in_c, out_c, 1);
  pw.in_c = in_c;
  return pw;
}
void conv3x3s2(const View& in, const Pointwise& pw, const View& out, float* channel_sum) {
  if (in.c != pw.in_c || pw.ig != 9 * in.c || out.c != pw.out_c || out.h != (in.h - 1) / 2 + 1 || out.w != (in.w - 1) / 2 + 1) {
    throw std::logic_error("conv3x3s2: shapes");
  }
#if SEMFUSE_HAVE_AVX2_KERNELS
  if (core::simdLevel() == core::SimdLevel::kAvx512) return conv3x3s2Avx512(in, pw, out, channel_sum);
#endif
  SEMFUSE_PICK(conv3x3s2, in, pw, out, channel_sum);
}
std::int64_t groupedConv3x3Scratch(const View& in, std::int64_t out_c) {
  const std::int64_t W16 = (in.w + 15) / 16 * 16;
  return 3 * in.c * (W16 + 8) + out_c * W16;
}
void groupedConv3x3(const View& in, const float* weights, std::int64_t groups, const float* scale, const float* shift, const float* alpha,
                    float* scratch, const View& out) {
  if (in.c % groups || out.c % groups || out.h != in.h || out.w != in.w) throw std::logic_error("groupedConv3x3: shapes");
  SEMFUSE_PICK(groupedConv3x3, in, weights, groups, scale, shift, alpha, scratch, out);
}
void affinePrelu(const Parts& x, const float* add, const float* scale, const float* shift, const float* alpha, std::int64_t pixels,
                 float* y, float* channel_sum) {
  SEMFUSE_PICK(affinePrelu, x, add, scale, shift, alpha, pixels, y, channel_sum);
}

}  // namespace semfuse::perception::nhwc
