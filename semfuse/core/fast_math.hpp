#pragma once
/// Vector math for the hot loops of fusion and mapping (Sec. 3.3, 3.4): every Bayes update
/// and every soft-max spends its time in C exponentials, and std::exp neither vectorises
/// (without -ffast-math) nor needs its full range here.
///
/// GCC/Clang vector extensions, no intrinsics: vectors of W floats, W = 4 (SSE2 on x86-64,
/// NEON on aarch64) or W = 8 (AVX2, inside functions compiled for it, see simd.hpp). Every
/// helper is forced inline, so that it takes the instruction set of the kernel it is used
/// in; none is ever called through the ABI with a vector argument (hence -Wno-psabi).

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>

#define SEMFUSE_INLINE inline __attribute__((always_inline))
/// Fully unrolls a loop over the chunks of a distribution (GCC leaves loops of two big
/// iterations rolled, which spills the vectors the kernels keep in registers).
#define SEMFUSE_UNROLL _Pragma("GCC unroll 8")

namespace semfuse::core {

/// W floats (F) and W 32-bit integers (I: comparison results, -1 for true).
template <int W>
struct Simd {
  typedef float F __attribute__((vector_size(4 * W)));
  typedef std::int32_t I __attribute__((vector_size(4 * W)));
  typedef std::uint32_t U __attribute__((vector_size(4 * W)));  ///< bit work that may wrap
};
typedef Simd<4>::F Float4;
typedef Simd<4>::I Int4;

template <class V>
inline constexpr int kLanes = static_cast<int>(sizeof(V) / sizeof(float));

template <class V>
SEMFUSE_INLINE V loadv(const float* p) {
  V v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
template <class V>
SEMFUSE_INLINE void storev(float* p, V v) {
  std::memcpy(p, &v, sizeof v);
}
template <class V>
SEMFUSE_INLINE V splat(float x) {
  return V{} + x;
}
template <class V>
SEMFUSE_INLINE V minv(V a, V b) {
  return a < b ? a : b;
}
template <class V>
SEMFUSE_INLINE V maxv(V a, V b) {
  return a > b ? a : b;
}
#if (defined(__x86_64__) || defined(__i386__)) && defined(__GNUC__) && !defined(__clang__)
// GCC compiles the ?: above to a compare and a blend (SSE2: a compare and three logic
// operations), though minps/maxps compute exactly it, NaN and signed zeros included (the
// second operand wins unless the first is less, or greater): the clamps of every exp would
// cost twice the instructions. Hence the instructions themselves. The 8-lane forms cannot
// be builtins (a helper compiled for AVX cannot inline into the generic templates that the
// AVX2 kernels instantiate), so they are one instruction of inline assembly, only ever
// inlined into those kernels (simd.hpp).
SEMFUSE_INLINE Simd<4>::F minv(Simd<4>::F a, Simd<4>::F b) { return __builtin_ia32_minps(a, b); }
SEMFUSE_INLINE Simd<4>::F maxv(Simd<4>::F a, Simd<4>::F b) { return __builtin_ia32_maxps(a, b); }
SEMFUSE_INLINE Simd<8>::F minv(Simd<8>::F a, Simd<8>::F b) {
  Simd<8>::F r;
  asm("vminps %2, %1, %0" : "=x"(r) : "x"(a), "xm"(b));  // a < b ? a : b
  return r;
}
SEMFUSE_INLINE Simd<8>::F maxv(Simd<8>::F a, Simd<8>::F b) {
  Simd<8>::F r;
  asm("vmaxps %2, %1, %0" : "=x"(r) : "x"(a), "xm"(b));  // a > b ? a : b
  return r;
}
#endif

/// True when any lane of a comparison result is set.
template <class I>
SEMFUSE_INLINE bool anyLane(I mask) {
  std::uint64_t w[sizeof(I) / 8];
  std::memcpy(w, &mask, sizeof w);
  std::uint64_t any = 0;
  for (std::size_t k = 0; k < sizeof(I) / 8; ++k) any |= w[k];
  return any != 0;
}

template <bool kMax, class V>
SEMFUSE_INLINE V maxOrSum(V x, V y) {
  if constexpr (kMax) return maxv(x, y);
  return x + y;
}

/// Horizontal maximum or sum, by halving (log2 W shuffles).
template <bool kMax, class V>
SEMFUSE_INLINE float hreduce(V v) {
  using I = decltype(v < v);
  if constexpr (kLanes<V> == 8) {
    v = maxOrSum<kMax>(v, __builtin_shuffle(v, I{4, 5, 6, 7, 0, 1, 2, 3}));
    v = maxOrSum<kMax>(v, __builtin_shuffle(v, I{2, 3, 0, 1, 6, 7, 4, 5}));
    v = maxOrSum<kMax>(v, __builtin_shuffle(v, I{1, 0, 3, 2, 5, 4, 7, 6}));
  } else if constexpr (kLanes<V> == 4) {
    v = maxOrSum<kMax>(v, __builtin_shuffle(v, I{2, 3, 0, 1}));
    v = maxOrSum<kMax>(v, __builtin_shuffle(v, I{1, 0, 3, 2}));
  }
  return v[0];
}
template <class V>
SEMFUSE_INLINE float hmax(V v) {
  return hreduce<true>(v);
}
template <class V>
SEMFUSE_INLINE float hsum(V v) {
  return hreduce<false>(v);
}

/// Horizontal maximum or sum of two vectors at once (W = 4 or 8): the result holds a's in
/// lane 0 and b's in lane W / 2, for half the shuffles of two separate reductions.
template <class V, bool kMax>
SEMFUSE_INLINE V hreduce2(V a, V b) {
  using I = decltype(a < a);
  if constexpr (kLanes<V> == 8) {
    V t = maxOrSum<kMax>(__builtin_shuffle(a, b, I{0, 1, 2, 3, 8, 9, 10, 11}), __builtin_shuffle(a, b, I{4, 5, 6, 7, 12, 13, 14, 15}));
    t = maxOrSum<kMax>(t, __builtin_shuffle(t, I{2, 3, 0, 1, 6, 7, 4, 5}));
    return maxOrSum<kMax>(t, __builtin_shuffle(t, I{1, 0, 3, 2, 5, 4, 7, 6}));
  } else {
    static_assert(kLanes<V> == 4, "hreduce2: 4 or 8 lanes");
    const V t = maxOrSum<kMax>(__builtin_shuffle(a, b, I{0, 1, 4, 5}), __builtin_shuffle(a, b, I{2, 3, 6, 7}));
    return maxOrSum<kMax>(t, __builtin_shuffle(t, I{1, 0, 3, 2}));
  }
}

/// Horizontal sums of four vectors at once (W = 4 or 8): a's in lane 0, b's in lane W / 2,
/// c's in lane W / 4, d's in lane 3W / 4, in as many steps as one reduction.
template <class V>
SEMFUSE_INLINE V hsum4(V a, V b, V c, V d) {
  using I = decltype(a < a);
  if constexpr (kLanes<V> == 8) {
    const V ab = __builtin_shuffle(a, b, I{0, 1, 2, 3, 8, 9, 10, 11}) + __builtin_shuffle(a, b, I{4, 5, 6, 7, 12, 13, 14, 15});
    const V cd = __builtin_shuffle(c, d, I{0, 1, 2, 3, 8, 9, 10, 11}) + __builtin_shuffle(c, d, I{4, 5, 6, 7, 12, 13, 14, 15});
    const V t = __builtin_shuffle(ab, cd, I{0, 1, 8, 9, 4, 5, 12, 13}) + __builtin_shuffle(ab, cd, I{2, 3, 10, 11, 6, 7, 14, 15});
    return t + __builtin_shuffle(t, I{1, 0, 3, 2, 5, 4, 7, 6});
  } else {
    static_assert(kLanes<V> == 4, "hsum4: 4 or 8 lanes");
    const V ab = __builtin_shuffle(a, b, I{0, 1, 4, 5}) + __builtin_shuffle(a, b, I{2, 3, 6, 7});
    const V cd = __builtin_shuffle(c, d, I{0, 1, 4, 5}) + __builtin_shuffle(c, d, I{2, 3, 6, 7});
    return __builtin_shuffle(ab, cd, I{0, 4, 2, 6}) + __builtin_shuffle(ab, cd, I{1, 5, 3, 7});
  }
}

/// Lane L of v in every lane.
template <int L, class V>
SEMFUSE_INLINE V broadcastLane(V v) {
  using I = decltype(v < v);
  return __builtin_shuffle(v, I{} + L);
}

/// exp of W floats: Cody-Waite range reduction x = n ln2 + r with |r| <= ln2/2, a
/// degree-6 minimax polynomial for exp(r) (fitted for float evaluation), and 2^n added to
/// the result's exponent bits. Relative error below 2e-7 (tested against std::exp). Input
/// is clamped to [-87.33, 88] (the result stays a normal float): exp(-87.33) = 1.2e-38
/// stands in for zero, which the log-space code never needs (it clamps at -1000 first).
/// kHigh = false skips the upper clamp, for input known to be <= 0 (scores minus their
/// maximum). NaN input gives an unspecified finite value: callers check for NaN.
template <class V, bool kHigh = true>
SEMFUSE_INLINE V expv(V x) {
  x = maxv(x, splat<V>(-87.33f));  // n >= -126 with r >= 0 there: 2^n p is normal
  if constexpr (kHigh) x = minv(x, splat<V>(88.0f));
  // n = round(x / ln2) by the 1.5 * 2^23 trick: y holds n in its low mantissa bits.
  constexpr float kMagic = 12582912.0f;
  const V y = x * 1.44269504088896341f + kMagic;
  const V n = y - kMagic;
  V r = x - n * 0.693359375f;  // ln2 split into an exact high part ...
  r = r - n * -2.12194440e-4f;  // ... and the rest
  V p = splat<V>(1.3836830412e-3f);
  p = p * r + 8.3748377545e-3f;
  p = p * r + 4.1668227047e-2f;
  p = p * r + 1.6666419910e-1f;
  p = p * r + 4.9999992068e-1f;
  p = p * r + 1.0000000364e+0f;
  p = p * r + 1.0000000006e+0f;
  using U = typename Simd<kLanes<V>>::U;
  U bits, shift;
  std::memcpy(&bits, &p, sizeof bits);
  std::memcpy(&shift, &y, sizeof shift);
  bits += shift << 23;  // times 2^n: the magic's own bits shift out (unsigned: wraps, no UB)
  std::memcpy(&p, &bits, sizeof p);
  return p;
}

SEMFUSE_INLINE Float4 expFast4(Float4 x) { return expv(x); }
SEMFUSE_INLINE float expFast(float x) { return expv(Float4{x, x, x, x})[0]; }

/// out[i] = exp(x[i] - shift); `out` may alias `x`.
inline void expShifted(const float* x, float shift, float* out, std::size_t n) {
  std::size_t i = 0;
  for (; i + 4 <= n; i += 4) storev(out + i, expFast4(loadv<Float4>(x + i) - shift));
  if (i < n) {  // the tail through one padded vector (element loops: no memcpy call)
    Float4 tail = {};
    for (std::size_t j = 0; i + j < n; ++j) tail[j] = x[i + j];
    tail = expFast4(tail - shift);
    for (std::size_t j = 0; i + j < n; ++j) out[i + j] = tail[j];
  }
}

/// log of W positive, normal, finite floats: x = 2^e m with m in [sqrt(1/2), sqrt(2)), and
/// log(m) by Cephes' logf polynomial. Relative error below 2e-7 (tested against std::log).
template <class V>
SEMFUSE_INLINE V logv(V x) {
  using I = typename Simd<kLanes<V>>::I;
  I bits;
  std::memcpy(&bits, &x, sizeof bits);
  I e = ((bits >> 23) & 0xff) - 126;  // x = 2^e m, m in [0.5, 1)
  bits = (bits & 0x007fffff) | 0x3f000000;
  V m;
  std::memcpy(&m, &bits, sizeof m);
  const I small = m < 0.70710678f;
  m = small ? m + m : m;
  e += small;  // true is -1
  const V f = m - 1.0f;
  const V z = f * f;
  V p = splat<V>(7.0376836292e-2f);
  p = p * f - 1.1514610310e-1f;
  p = p * f + 1.1676998740e-1f;
  p = p * f - 1.2420140846e-1f;
  p = p * f + 1.4249322787e-1f;
  p = p * f - 1.6668057665e-1f;
  p = p * f + 2.0000714765e-1f;
  p = p * f - 2.4999993993e-1f;
  p = p * f + 3.3333331174e-1f;
  const V fe = __builtin_convertvector(e, V);
  const V y = f * z * p - 0.5f * z + fe * -2.12194440e-4f;  // ln2 split as in expv
  return f + y + fe * 0.693359375f;
}

/// log(1 + s) for s >= 0, as Eq. (17) needs it: the series where s is small (where
/// log(1 + s) would lose s to rounding), logv elsewhere. glibc's log1pf costs several
/// times logf.
template <class V>
SEMFUSE_INLINE V log1pv(V s) {
  const V series = s * (1.0f - s * (0.5f - s * (1.0f / 3.0f)));  // error < s^4 / 4
  return s < 1e-3f ? series : logv(1.0f + s);
}

/// One float through the vector forms (inline, where the library's logf is a call).
SEMFUSE_INLINE float logFast(float x) { return logv(Float4{x, x, x, x})[0]; }
SEMFUSE_INLINE float log1pFast(float s) { return log1pv(Float4{s, s, s, s})[0]; }

/// Sum of n floats in four lanes (a float sum the compiler may not reorder by itself).
inline float sum4(const float* x, std::size_t n) {
  Float4 acc = {};
  std::size_t i = 0;
  for (; i + 4 <= n; i += 4) acc += loadv<Float4>(x + i);
  float s = (acc[0] + acc[1]) + (acc[2] + acc[3]);
  for (; i < n; ++i) s += x[i];
  return s;
}

/// Largest of n >= 1 floats (NaN-free input).
inline float max4(const float* x, std::size_t n) {
  std::size_t i = 0;
  float m = x[0];
  if (n >= 4) {
    Float4 acc = loadv<Float4>(x);
    for (i = 4; i + 4 <= n; i += 4) acc = maxv(acc, loadv<Float4>(x + i));
    m = std::max(std::max(acc[0], acc[1]), std::max(acc[2], acc[3]));
  }
  for (; i < n; ++i) m = m < x[i] ? x[i] : m;
  return m;
}

/// A class distribution of C >= W floats as K = ceil(C / W) vectors: chunk k starts at
/// min(k W, C - W), so the last chunk overlaps its predecessor instead of reading or
/// writing past [p, p + C) (no padding, no masked loads). Element-wise work gives the
/// overlapping lanes identical values in both chunks; sums leave the repeated ones out.
/// K = 0: K is taken from C at run time (up to 255 classes), for label spaces the fixed
/// instantiations do not cover; with W = 1 that is the plain loop for any C.
template <int W, int K>
struct ClassChunks {
  using V = typename Simd<W>::F;
  using I = typename Simd<W>::I;
  /// Size of the V arrays the callers hold a distribution in.
  static constexpr int kArray = K > 0 ? K : (255 + W - 1) / W;
  int chunks = K;  ///< K, or the run-time count
  int last = 0;    ///< offset of the last chunk
  I fresh{};       ///< -1 in the lanes of the last chunk that no other chunk holds

  explicit ClassChunks(int classes) : chunks(K > 0 ? K : (classes + W - 1) / W), last(classes - W) {
    for (int l = 0; l < W; ++l) fresh[l] = (last + l >= (count() - 1) * W) ? -1 : 0;
  }
  static bool fits(int classes) {
    return classes >= W && (K > 0 ? (classes + W - 1) / W == K : classes <= kArray * W);
  }
  SEMFUSE_INLINE int count() const {
    if constexpr (K > 0) return K;
    return chunks;
  }
  SEMFUSE_INLINE int offset(int k) const { return k == count() - 1 ? last : k * W; }
  SEMFUSE_INLINE void load(const float* p, V* v) const {
    SEMFUSE_UNROLL
    for (int k = 0, n_k = count(); k < n_k; ++k) v[k] = loadv<V>(p + offset(k));
  }
  /// v += w * (the distribution at p).
  SEMFUSE_INLINE void addScaled(V* v, const float* p, float w) const {
    SEMFUSE_UNROLL
    for (int k = 0, n_k = count(); k < n_k; ++k) v[k] += w * loadv<V>(p + offset(k));
  }
  SEMFUSE_INLINE void store(float* p, const V* v) const {
    SEMFUSE_UNROLL
    for (int k = 0, n_k = count(); k < n_k; ++k) storev(p + offset(k), v[k]);
  }
  SEMFUSE_INLINE float max(const V* v) const {
    V m = v[0];
    SEMFUSE_UNROLL
    for (int k = 1, n_k = count(); k < n_k; ++k) m = maxv(m, v[k]);
    return hmax(m);
  }
  SEMFUSE_INLINE float sum(const V* v) const { return hsum(lanes(v)); }
  /// The chunks added lane by lane, the last without its repeated lanes: the sum is the
  /// sum of the lanes.
  SEMFUSE_INLINE V lanes(const V* v) const {
    V s = fresh ? v[count() - 1] : V{};
    SEMFUSE_UNROLL
    for (int k = 0, n_k = count() - 1; k < n_k; ++k) s += v[k];
    return s;
  }
  /// sum() of two distributions at once: a's in lane 0, b's in lane W / 2.
  SEMFUSE_INLINE V sum2(const V* a, const V* b) const { return hreduce2<V, false>(lanes(a), lanes(b)); }
  /// sum() of four: a's in lane 0, b's in lane W / 2, c's in lane W / 4, d's in lane 3W / 4.
  SEMFUSE_INLINE V sum4(const V* a, const V* b, const V* c, const V* d) const {
    return hsum4(lanes(a), lanes(b), lanes(c), lanes(d));
  }
  SEMFUSE_INLINE void scale(V* v, float f) const {
    SEMFUSE_UNROLL
    for (int k = 0, n_k = count(); k < n_k; ++k) v[k] *= f;
  }
  SEMFUSE_INLINE void scale(V* v, V f) const {
    SEMFUSE_UNROLL
    for (int k = 0, n_k = count(); k < n_k; ++k) v[k] *= f;
  }
  /// Soft-max in place, Eq. (2): exp(x - max x) / sum.
  SEMFUSE_INLINE void softmax(V* v) const {
    const float m = max(v);
    SEMFUSE_UNROLL
    for (int k = 0, n_k = count(); k < n_k; ++k) v[k] = expv(v[k] - m);
    scale(v, 1.0f / sum(v));  // >= 1: the largest term is exp(0)
  }
  /// The parts of Eq. (15)-(17)'s log sum with the largest term factored out, log sum =
  /// x_m + log(1 + rest): returns rest = sum_{i != m} exp(x_i - x_m) and sets x_m. Terms
  /// equal to x_m are counted rather than summed, so the small remainder keeps its
  /// precision (as core::logSumExp; finite input only).
  SEMFUSE_INLINE float logSumExpRest(const V* v, float& x_m) const {
    const float m = max(v);
    V rest{}, ties{};
    SEMFUSE_UNROLL
    for (int k = 0, n_k = count(); k < n_k; ++k) {
      const I is_max = v[k] == m;
      const I counted = k == count() - 1 ? fresh : ~I{};
      rest += (is_max | ~counted) ? V{} : expv(v[k] - m);
      ties += (is_max & counted) ? splat<V>(1.0f) : V{};
    }
    x_m = m;
    if constexpr (W >= 4) {
      const V r = hreduce2<V, false>(rest, ties);
      return r[0] + (r[W / 2] - 1.0f);
    } else {
      return hsum(rest) + (hsum(ties) - 1.0f);
    }
  }
  /// v - lse, clamped at `floor`: the end of the normalisation (Eq. 13).
  SEMFUSE_INLINE void subtractClamped(V* v, float lse, float floor) const {
    SEMFUSE_UNROLL
    for (int k = 0, n_k = count(); k < n_k; ++k) v[k] = maxv(v[k] - lse, splat<V>(floor));
  }
  /// Log-space normalisation in place, L_i - logsumexp(L) clamped at `floor` (Eq. 13, 17).
  SEMFUSE_INLINE void normalizeLog(V* v, float floor) const {
    float m;
    const float rest = logSumExpRest(v, m);
    subtractClamped(v, m + log1pFast(rest), floor);
  }
};

}  // namespace semfuse::core
