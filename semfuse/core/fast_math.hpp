#pragma once
/// A vectorised exp for the log-space class distributions (Sec. 3.3, 3.4): every Bayes
/// update and every soft-max spends its time in C exponentials, and std::exp neither
/// vectorises (without -ffast-math) nor needs its full range here.
///
/// GCC/Clang vector extensions: SSE2 on x86-64, NEON on aarch64, no intrinsics.

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>

namespace semfuse::core {

typedef float Float4 __attribute__((vector_size(16)));
typedef std::int32_t Int4 __attribute__((vector_size(16)));

inline Float4 min4(Float4 a, Float4 b) { return a < b ? a : b; }
inline Float4 max4(Float4 a, Float4 b) { return a > b ? a : b; }
inline Float4 load4(const float* p) {
  Float4 v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
inline void store4(float* p, Float4 v) { std::memcpy(p, &v, sizeof v); }

/// exp of four floats: Cody-Waite range reduction x = n ln2 + r with |r| <= ln2/2, Cephes'
/// degree-6 polynomial for exp(r), and 2^n built in the exponent bits. Relative error below
/// 2e-7 (tested against std::exp). Input is clamped to [-87, 88]: exp(-87) = 1.6e-38
/// stands in for zero, which the log-space code never needs (it clamps at -1000 first).
/// NaN input gives an unspecified finite value: callers check for NaN.
inline Float4 expFast4(Float4 x) {
  x = min4(max4(x, Float4{} - 87.0f), Float4{} + 88.0f);
  // Round x / ln2 to the nearest integer by the 1.5 * 2^23 trick (no floor() call).
  constexpr float kMagic = 12582912.0f;
  const Float4 n = (x * 1.44269504088896341f + kMagic) - kMagic;
  Float4 r = x - n * 0.693359375f;  // ln2 split into an exact high part ...
  r = r - n * -2.12194440e-4f;      // ... and the rest
  Float4 p = Float4{} + 1.9875691500e-4f;
  p = p * r + 1.3981999507e-3f;
  p = p * r + 8.3334519073e-3f;
  p = p * r + 4.1665795894e-2f;
  p = p * r + 1.6666665459e-1f;
  p = p * r + 5.0000001201e-1f;
  p = p * r * r + r + 1.0f;
  const Int4 bits = (__builtin_convertvector(n, Int4) + 127) << 23;  // 2^n
  Float4 scale;
  std::memcpy(&scale, &bits, sizeof scale);
  return p * scale;
}

inline float expFast(float x) { return expFast4(Float4{x, x, x, x})[0]; }

/// out[i] = exp(x[i] - shift); `out` may alias `x`.
inline void expShifted(const float* x, float shift, float* out, std::size_t n) {
  std::size_t i = 0;
  for (; i + 4 <= n; i += 4) store4(out + i, expFast4(load4(x + i) - shift));
  if (i < n) {  // the tail through one padded vector (element loops: no memcpy call)
    Float4 tail = {};
    for (std::size_t j = 0; i + j < n; ++j) tail[j] = x[i + j];
    tail = expFast4(tail - shift);
    for (std::size_t j = 0; i + j < n; ++j) out[i + j] = tail[j];
  }
}

/// log(1 + s) for s >= 0, as Eq. (17) needs it: the series where s is small (where
/// log(1 + s) would lose s to rounding), std::log elsewhere. glibc's log1pf costs several
/// times logf.
inline float log1pFast(float s) {
  if (s < 1e-3f) return s * (1.0f - s * (0.5f - s * (1.0f / 3.0f)));  // error < s^4 / 4
  return std::log(1.0f + s);
}

/// Sum of n floats in four lanes (a float sum the compiler may not reorder by itself).
inline float sum4(const float* x, std::size_t n) {
  Float4 acc = {};
  std::size_t i = 0;
  for (; i + 4 <= n; i += 4) acc += load4(x + i);
  float s = (acc[0] + acc[1]) + (acc[2] + acc[3]);
  for (; i < n; ++i) s += x[i];
  return s;
}

/// Largest of n >= 1 floats (NaN-free input).
inline float max4(const float* x, std::size_t n) {
  std::size_t i = 0;
  float m = x[0];
  if (n >= 4) {
    Float4 acc = load4(x);
    for (i = 4; i + 4 <= n; i += 4) acc = max4(acc, load4(x + i));
    m = std::max(std::max(acc[0], acc[1]), std::max(acc[2], acc[3]));
  }
  for (; i < n; ++i) m = m < x[i] ? x[i] : m;
  return m;
}

}  // namespace semfuse::core
