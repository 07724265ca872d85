#include "semfuse/fusion/image_fusion.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "semfuse/core/fast_math.hpp"
#include "semfuse/core/log_prob.hpp"
#include "semfuse/core/simd.hpp"
#include "semfuse/fusion/cloud_fusion.hpp"
#include "semfuse/geometry/projection_kernel.hpp"

namespace semfuse::fusion {

namespace {

/// What the pixel kernels see of a frame.
struct Frame {
  int C = 0;
  core::ScoreKind kind = core::ScoreKind::kLogits;
  const float* alpha = nullptr;  ///< alpha of Eq. (6) per class, 0 past C (padded to 256)
  const float* beta = nullptr;   ///< 1 - alpha, likewise
  const float* prev = nullptr;   ///< the previous fused image, if smoothing
  const float* zeros = nullptr;  ///< 256 zeros
};

/// Pixels [begin, end) of a row, one at a time: Eq. (2) from the scores, then Eq. (6) where
/// source[u] >= 0 names the previous fused pixel that corresponds. Returns the number of
/// smoothed pixels.
template <int W, int K>
SEMFUSE_INLINE std::size_t fuseEachPixelT(const Frame& f, int begin, int end, const float* scores, const int* source,
                                          float* out) {
  using Chunks = core::ClassChunks<W, K>;
  using V = typename Chunks::V;
  const Chunks ch(f.C);
  V a[Chunks::kArray], b[Chunks::kArray];
  ch.load(f.alpha, a);
  ch.load(f.beta, b);
  const bool probabilities = f.kind == core::ScoreKind::kProbabilities;
  const std::size_t C = static_cast<std::size_t>(f.C);
  std::size_t smoothed = 0;
  for (int u = begin; u < end; ++u) {
    V p[Chunks::kArray];
    ch.load(scores + u * C, p);
    float sum;  // the distribution of Eq. (2) is p / sum
    if (probabilities) {
      SEMFUSE_UNROLL
      for (int k = 0, n_k = ch.count(); k < n_k; ++k) p[k] = core::maxv(p[k], V{});
      sum = ch.sum(p);
      if (!(sum > 0)) {
        SEMFUSE_UNROLL
        for (int k = 0, n_k = ch.count(); k < n_k; ++k) p[k] = core::splat<V>(1.0f);
        sum = static_cast<float>(f.C);
      }
    } else {  // logits and log-probabilities alike: exp(x - max x), Eq. (2)
      const float m = ch.max(p);
      SEMFUSE_UNROLL
      for (int k = 0, n_k = ch.count(); k < n_k; ++k) p[k] = core::expv(p[k] - m);
      sum = ch.sum(p);  // >= 1: the largest term is exp(0)
    }
    if (source && source[u] >= 0) {
      // Eq. (6): normalize(alpha o p / sum + (1 - alpha) o p_prev), scaled by sum so that
      // one normalisation serves both equations.
      V q[Chunks::kArray];
      ch.load(f.prev + static_cast<std::size_t>(source[u]) * C, q);
      SEMFUSE_UNROLL
      for (int k = 0, n_k = ch.count(); k < n_k; ++k) q[k] = a[k] * p[k] + sum * (b[k] * q[k]);
      const float sum_q = ch.sum(q);
      if (sum_q > 0) {  // zero only for alphas of 0 and 1 on disjoint supports: keep the frame's
        SEMFUSE_UNROLL
        for (int k = 0, n_k = ch.count(); k < n_k; ++k) p[k] = q[k];
        sum = sum_q;
      }
      ++smoothed;
    }
    ch.scale(p, 1.0f / sum);
    ch.store(out + u * C, p);
  }
  return smoothed;
}

/// Pixels u and u + 1 of a row at once, from logits or log-probabilities: the arithmetic of
/// fuseEachPixelT with the horizontal reductions of both pixels shared. Where one of the two
/// has a correspondence both blend, the other with zeros at alpha = 1 (no branch per pixel).
/// Returns the number of smoothed pixels, or -1 (nothing written) where the soft-max needs
/// the shift by the maximum (fuseEachPixelT's form).
///
/// The pixel is latency-bound (loads, exp, reduction, division, store in one chain; the
/// core overlaps few pairs), so the chain is kept short. Eq. (2) is computed as exp(x) /
/// sum exp(x), without the shift by max x: that is exact up to rounding while max x lies
/// in [-60, 80] (no term overflows, and a term held at exp's floor e^-87.33 weighs less
/// than e^-27 against the largest), and the sum tells, for e^max <= sum <= C e^max. And
/// Eq. (6)'s normaliser comes from sums the reduction of Eq. (2) computes anyway:
/// sum (alpha o p + S beta o q) = sum alpha o p + S sum beta o q, with sum beta o q
/// reduced off the chain.
template <int W, int K>
SEMFUSE_INLINE int fusePairT(const Frame& f, const core::ClassChunks<W, K>& ch, const typename core::Simd<W>::F* alpha,
                             const typename core::Simd<W>::F* beta, const float* scores, const int* source, float* out) {
  using Chunks = core::ClassChunks<W, K>;
  using V = typename Chunks::V;
  using I = typename Chunks::I;
  constexpr int kB = W / 2;  // the lane of the second pixel's reductions
  const std::size_t C = static_cast<std::size_t>(f.C);
  const float lowest_sum = static_cast<float>(f.C) * 8.7565e-27f, highest_sum = 5.5406e34f;  // C e^-60, e^80
  auto exact = [&](const V& s) {  // both pixels' sums (lanes 0 and kB) in range
    return s[0] >= lowest_sum && s[0] <= highest_sum && s[kB] >= lowest_sum && s[kB] <= highest_sum;
  };
  V pa[Chunks::kArray], pb[Chunks::kArray];
  ch.load(scores, pa);
  ch.load(scores + C, pb);
  SEMFUSE_UNROLL
  for (int k = 0, n_k = ch.count(); k < n_k; ++k) pa[k] = core::expv(pa[k]), pb[k] = core::expv(pb[k]);
  const int src_a = source ? source[0] : -1, src_b = source ? source[1] : -1;
  if (src_a < 0 && src_b < 0) {  // neither pixel has a correspondence: Eq. (2) alone
    const V s = ch.sum2(pa, pb);
    if (!exact(s)) return -1;
    const V inv = 1.0f / s;
    ch.scale(pa, core::broadcastLane<0>(inv));
    ch.scale(pb, core::broadcastLane<kB>(inv));
    ch.store(out, pa);
    ch.store(out + C, pb);
    return 0;
  }
  // Eq. (6), scaled by the sum S: (alpha o p + S (1 - alpha) o p_prev) / (sum alpha o p + S
  // sum (1 - alpha) o p_prev).
  V qa[Chunks::kArray], qb[Chunks::kArray];
  ch.load(src_a >= 0 ? f.prev + static_cast<std::size_t>(src_a) * C : f.zeros, qa);
  ch.load(src_b >= 0 ? f.prev + static_cast<std::size_t>(src_b) * C : f.zeros, qb);
  SEMFUSE_UNROLL
  for (int k = 0, n_k = ch.count(); k < n_k; ++k) qa[k] *= beta[k], qb[k] *= beta[k];
  const V sum_q = ch.sum2(qa, qb);
  const I has_a = I{} - (src_a >= 0), has_b = I{} - (src_b >= 0);
  const V one = core::splat<V>(1.0f);
  V ea[Chunks::kArray], eb[Chunks::kArray];  // alpha o p
  SEMFUSE_UNROLL
  for (int k = 0, n_k = ch.count(); k < n_k; ++k) {
    ea[k] = (has_a ? alpha[k] : one) * pa[k];
    eb[k] = (has_b ? alpha[k] : one) * pb[k];
  }
  const V r = ch.sum4(pa, pb, ea, eb);  // S_a, S_b in lanes 0, kB; sum alpha o p in W / 4, 3W / 4
  if (!exact(r)) return -1;
  V sum_e;
  if constexpr (W == 8) {
    sum_e = __builtin_shuffle(r, I{2, 2, 2, 2, 6, 6, 6, 6});
  } else {
    sum_e = __builtin_shuffle(r, I{1, 1, 3, 3});
  }
  const V inv = 1.0f / (sum_e + r * sum_q);
  const V sa = core::broadcastLane<0>(r), sb = core::broadcastLane<kB>(r);
  const V inv_a = core::broadcastLane<0>(inv), inv_b = core::broadcastLane<kB>(inv);
  SEMFUSE_UNROLL
  for (int k = 0, n_k = ch.count(); k < n_k; ++k) {
    ea[k] = (ea[k] + sa * qa[k]) * inv_a;
    eb[k] = (eb[k] + sb * qb[k]) * inv_b;
  }
  ch.store(out, ea);
  ch.store(out + C, eb);
  return static_cast<int>(src_a >= 0) + static_cast<int>(src_b >= 0);
}

/// A row: pairs of pixels where the kernel has them, the rest one at a time.
template <int W, int K>
SEMFUSE_INLINE std::size_t fuseRowT(const Frame& f, int width, const float* scores, const int* source, float* out) {
  int u = 0;
  std::size_t smoothed = 0;
  if constexpr (W >= 4) {
    if (f.kind != core::ScoreKind::kProbabilities) {
      using Chunks = core::ClassChunks<W, K>;
      const Chunks ch(f.C);
      typename Chunks::V a[Chunks::kArray], b[Chunks::kArray];
      ch.load(f.alpha, a);
      ch.load(f.beta, b);
      const std::size_t C = static_cast<std::size_t>(f.C);
      for (; u + 2 <= width; u += 2) {
        const int n = fusePairT<W, K>(f, ch, a, b, scores + u * C, source ? source + u : nullptr, out + u * C);
        smoothed += n >= 0 ? static_cast<std::size_t>(n) : fuseEachPixelT<W, K>(f, u, u + 2, scores, source, out);
      }
    }
  }
  return smoothed + fuseEachPixelT<W, K>(f, u, width, scores, source, out);
}

/// Eq. (7) on n pixels of a row: p <- normalize(p o d) with d proportional to the
/// maximum-entropy completion, 1 for every class but the detected one and ratio[i] for it
/// (`onehot`: 1 at that class).
template <int W, int K>
SEMFUSE_INLINE void detectT(float* row, int classes, const float* onehot, const int* pixel, const float* ratio,
                            std::size_t n) {
  using Chunks = core::ClassChunks<W, K>;
  using V = typename Chunks::V;
  const Chunks ch(classes);
  V h[Chunks::kArray];
  ch.load(onehot, h);
  for (std::size_t i = 0; i < n; ++i) {
    float* p = row + static_cast<std::size_t>(pixel[i]) * static_cast<std::size_t>(classes);
    V v[Chunks::kArray];
    ch.load(p, v);
    SEMFUSE_UNROLL
    for (int k = 0, n_k = ch.count(); k < n_k; ++k) v[k] *= 1.0f + (ratio[i] - 1.0f) * h[k];
    ch.scale(v, 1.0f / ch.sum(v));
    ch.store(p, v);
  }
}

/// What a row's geometry needs: the warp of every pixel with depth into the previous frame
/// and its projection into the thermal camera.
struct Geometry {
  int w = 0, h = 0;
  const float* ray_x = nullptr;  ///< per pixel, the ray on the plane z = 1
  const float* ray_y = nullptr;
  const geometry::ProjectionKernel* warp = nullptr;  ///< into the previous frame; null: no smoothing
  const float* prev_depth = nullptr;                 ///< the previous depth image, w x h
  float max_relative_depth_error = 0;
  const geometry::ProjectionKernel* thermal = nullptr;  ///< null: no thermal detections
  core::Box2D thermal_boxes;                            ///< the union of the thermal boxes
};

/// Row v. With g.warp: source[u] = the previous pixel that corresponds to pixel u, or -1
/// (Eq. 6's correspondence by backward warping). With g.thermal: the pixels whose thermal
/// projection lies in the union of the thermal boxes, with that projection, in hit / hit_u /
/// hit_v; returns how many.
template <int W>
SEMFUSE_INLINE std::size_t geometryRowT(const Geometry& g, int v, const float* depth, int* source, int* hit, float* hit_u,
                                        float* hit_v) {
  using V = typename core::Simd<W>::F;
  using I = typename core::Simd<W>::I;
  const std::size_t row = static_cast<std::size_t>(v) * static_cast<std::size_t>(g.w);
  std::size_t n_hit = 0;
  for (int u = 0; u < g.w; u += W) {
    const int m = std::min(W, g.w - u);
    V d{}, rx{}, ry{};
    if (m == W) {
      d = core::loadv<V>(depth + u), rx = core::loadv<V>(g.ray_x + row + u), ry = core::loadv<V>(g.ray_y + row + u);
    } else {  // the row's tail, padded with no depth
      for (int l = 0; l < m; ++l) d[l] = depth[u + l], rx[l] = g.ray_x[row + u + l], ry[l] = g.ray_y[row + u + l];
    }
    d = d > 0 ? d : V{};  // 0 and NaN: no depth, never projected
    const V X = rx * d, Y = ry * d;
    if (g.warp) {
      V pu, pv, pz;
      g.warp->project(X, Y, d, pu, pv, pz);
      I ok = pu == pu;
      // The nearest previous pixel: pu, pv >= -0.5 in the image, so truncation rounds.
      I qu = __builtin_convertvector((ok ? pu : V{}) + 0.5f, I), qv = __builtin_convertvector((ok ? pv : V{}) + 0.5f, I);
      qu = qu < g.w - 1 ? qu : I{} + (g.w - 1);
      qv = qv < g.h - 1 ? qv : I{} + (g.h - 1);
      I at = qv * g.w + qu;
      at = ok ? at : I{};
      V dp;
      for (int l = 0; l < W; ++l) dp[l] = g.prev_depth[at[l]];
      const V tol = g.max_relative_depth_error * pz;
      ok &= (dp > 0) & (dp - pz <= tol) & (pz - dp <= tol);
      at = ok ? at : I{} - 1;
      if (m == W) {
        std::memcpy(source + u, &at, sizeof at);
      } else {
        for (int l = 0; l < m; ++l) source[u + l] = at[l];
      }
    }
    if (g.thermal) {
      V tu, tv, tz;
      g.thermal->project(X, Y, d, tu, tv, tz);
      const core::Box2D& b = g.thermal_boxes;
      const I in = (tu >= b.x_min) & (tu < b.x_max) & (tv >= b.y_min) & (tv < b.y_max);  // false for NaN
      if (!core::anyLane(in)) continue;
      for (int l = 0; l < m; ++l) {
        if (in[l]) hit[n_hit] = u + l, hit_u[n_hit] = tu[l], hit_v[n_hit++] = tv[l];
      }
    }
  }
  return n_hit;
}

struct Kernels {
  std::size_t (*row)(const Frame&, int, const float*, const int*, float*);
  void (*detect)(float*, int, const float*, const int*, const float*, std::size_t);
  std::size_t (*geometry)(const Geometry&, int, const float*, int*, int*, float*, float*);
};

template <int W, int K>
std::size_t rowBaseline(const Frame& f, int w, const float* s, const int* src, float* out) {
  return fuseRowT<W, K>(f, w, s, src, out);
}
template <int W, int K>
void detectBaseline(float* row, int c, const float* h, const int* px, const float* r, std::size_t n) {
  detectT<W, K>(row, c, h, px, r, n);
}
std::size_t geometryBaseline(const Geometry& g, int v, const float* d, int* src, int* hit, float* hu, float* hv) {
  return geometryRowT<4>(g, v, d, src, hit, hu, hv);
}
#if SEMFUSE_HAVE_AVX2_KERNELS
template <int W, int K>
SEMFUSE_TARGET_AVX2 std::size_t rowAvx2(const Frame& f, int w, const float* s, const int* src, float* out) {
  return fuseRowT<W, K>(f, w, s, src, out);
}
template <int W, int K>
SEMFUSE_TARGET_AVX2 void detectAvx2(float* row, int c, const float* h, const int* px, const float* r, std::size_t n) {
  detectT<W, K>(row, c, h, px, r, n);
}
SEMFUSE_TARGET_AVX2 std::size_t geometryAvx2(const Geometry& g, int v, const float* d, int* src, int* hit, float* hu,
                                             float* hv) {
  return geometryRowT<8>(g, v, d, src, hit, hu, hv);
}
#endif

struct KernelMaker {
  using Kernels = fusion::Kernels;
  template <int W, int K>
  static Kernels baseline() {
    return {rowBaseline<W, K>, detectBaseline<W, K>, geometryBaseline};
  }
#if SEMFUSE_HAVE_AVX2_KERNELS
  template <int W, int K>
  static Kernels avx2() {
    return {rowAvx2<W, K>, detectAvx2<W, K>, geometryAvx2};
  }
#endif
};

/// An RGB detection clipped to the image, with its Gaussian weight of Eq. (4) split into
/// factors along u and v (sigma: half the box's width and height), so that no pixel needs
/// an exp of its own.
struct RgbBox {
  const core::Detection2D* det;
  int u0, u1, v0, v1;
  std::vector<float> g_u, g_v;
};

}  // namespace

ImageFusion::ImageFusion(ImageFusionConfig config, const core::LabelSpace& space, geometry::PinholeCamera camera)
    : config_(config), camera_(std::move(camera)), classes_(space.size()) {
  config_.validate();
  for (std::size_t c = 0; c < classes_; ++c) {
    alpha_.push_back(space.isDynamic(static_cast<core::ClassId>(c)) ? config_.alpha_dynamic : config_.alpha_static);
    beta_.push_back(1.0f - alpha_.back());
  }
  alpha_.resize(256, 0.0f);  // the class-major kernels read whole vectors of classes
  beta_.resize(256, 0.0f);
  const std::size_t n = static_cast<std::size_t>(camera_.width()) * camera_.height();
  ray_x_.reserve(n);
  ray_y_.reserve(n);
  for (int v = 0; v < camera_.height(); ++v) {
    for (int u = 0; u < camera_.width(); ++u) {
      const Eigen::Vector3d ray = camera_.unproject({u, v});
      ray_x_.push_back(static_cast<float>(ray.x()));
      ray_y_.push_back(static_cast<float>(ray.y()));
    }
  }
}

void ImageFusion::reset() { has_prev_ = false; }

const core::ProbImage& ImageFusion::fuse(const core::ProbImage& scores, const cv::Mat& depth_m, const geometry::SE3& T_W_C,
                                         const std::vector<core::Detection2D>& rgb_dets,
                                         const std::optional<ThermalView>& thermal, ImageFusionStats* stats_out) {
  const int w = camera_.width(), h = camera_.height();
  const std::size_t C = classes_;
  if (scores.width() != w || scores.height() != h || static_cast<std::size_t>(scores.channels()) != C) {
    throw std::invalid_argument("ImageFusion: scores are " + std::to_string(scores.width()) + "x" + std::to_string(scores.height()) +
                                "x" + std::to_string(scores.channels()) + ", the camera needs " + std::to_string(w) + "x" +
                                std::to_string(h) + "x" + std::to_string(C));
  }
  if (!depth_m.empty() && (depth_m.cols != w || depth_m.rows != h || depth_m.type() != CV_32FC1)) {
    throw std::invalid_argument("ImageFusion: depth must be 32FC1 of the camera's size");
  }
  ImageFusionStats st;
  st.pixels = static_cast<std::size_t>(w) * h;
  if (cur_.width() != w || cur_.height() != h) cur_ = core::ProbImage(w, h, static_cast<int>(C), core::ScoreKind::kProbabilities);
  core::ProbImage& out = cur_;  // every pixel is written below

  // Eq. (6)'s correspondence by backward warping: every current pixel with depth goes into
  // the previous frame through T_prev_cur and takes the previous pixel it lands on. Unlike
  // forward warping this leaves no holes and needs no z-buffer (rows run in parallel);
  // occlusions and disocclusions fail the check of the landing point's depth against the
  // previous depth image.
  const bool smooth = has_prev_ && !depth_m.empty() && !prev_depth_.empty();
  const geometry::ProjectionKernel warp(camera_, (prev_T_W_C_.inverse() * T_W_C).matrix3x4().cast<float>(), 1e-3f);
  // Eq. (7): thermal detections reach RGB pixels through their depth.
  const bool use_thermal = thermal && thermal->camera && !thermal->detections.empty() && !depth_m.empty();
  std::optional<geometry::ProjectionKernel> to_thermal;
  core::Box2D thermal_boxes{std::numeric_limits<float>::max(), std::numeric_limits<float>::max(),
                            std::numeric_limits<float>::lowest(), std::numeric_limits<float>::lowest()};
  if (use_thermal) {
    to_thermal.emplace(*thermal->camera, thermal->T_C_T.inverse().matrix3x4().cast<float>(), 1e-3f);
    for (const auto& td : thermal->detections) {
      if (td.class_id >= C) continue;
      thermal_boxes = {std::min(thermal_boxes.x_min, td.box.x_min), std::min(thermal_boxes.y_min, td.box.y_min),
                       std::max(thermal_boxes.x_max, td.box.x_max), std::max(thermal_boxes.y_max, td.box.y_max)};
    }
  }
  const Geometry geo{w, h, ray_x_.data(), ray_y_.data(), smooth ? &warp : nullptr,
                     smooth ? prev_depth_.ptr<float>() : nullptr, config_.max_relative_depth_error,
                     use_thermal ? &*to_thermal : nullptr, thermal_boxes};
  std::vector<RgbBox> boxes;
  for (const auto& d : rgb_dets) {
    if (d.class_id >= C) continue;
    RgbBox b{&d, std::max(0, static_cast<int>(std::ceil(d.box.x_min - 0.5f))), std::min(w, static_cast<int>(std::ceil(d.box.x_max - 0.5f))),
             std::max(0, static_cast<int>(std::ceil(d.box.y_min - 0.5f))), std::min(h, static_cast<int>(std::ceil(d.box.y_max - 0.5f))), {}, {}};
    const double su = 0.5 * d.box.width(), sv = 0.5 * d.box.height();
    for (int u = b.u0; u < b.u1; ++u) b.g_u.push_back(static_cast<float>(std::exp(-0.5 * std::pow((u - d.box.centerX()) / su, 2))));
    for (int v = b.v0; v < b.v1; ++v) b.g_v.push_back(static_cast<float>(std::exp(-0.5 * std::pow((v - d.box.centerY()) / sv, 2))));
    boxes.push_back(std::move(b));
  }
  std::vector<float> onehot(C * C, 0.0f);
  for (std::size_t c = 0; c < C; ++c) onehot[c * C + c] = 1.0f;

  static const std::vector<float> zeros(256, 0.0f);
  const Frame frame{static_cast<int>(C), scores.kind(), alpha_.data(), beta_.data(), smooth ? prev_.data().data() : nullptr,
                    zeros.data()};
  const Kernels kernels = core::pickChunkKernels<KernelMaker>(static_cast<int>(C));
  std::atomic<std::size_t> smoothed{0}, rgb_pixels{0}, thermal_pixels{0};
  // Rows are independent: parallel on the calling TBB arena.
  tbb::parallel_for(tbb::blocked_range<int>(0, h, 16), [&](const tbb::blocked_range<int>& rows) {
    const std::size_t n = static_cast<std::size_t>(w);
    std::vector<float> ratio(n), hit_u(n), hit_v(n);
    std::vector<int> source(n), pixel(n), hit(n);
    std::size_t n_smoothed = 0, n_rgb = 0, n_thermal = 0;
    for (int v = rows.begin(); v != rows.end(); ++v) {
      const std::size_t n_hit = (smooth || use_thermal)
                                    ? kernels.geometry(geo, v, depth_m.ptr<float>(v), source.data(), hit.data(), hit_u.data(), hit_v.data())
                                    : 0;
      float* out_row = out.at(0, v);
      n_smoothed += kernels.row(frame, w, scores.at(0, v), smooth ? source.data() : nullptr, out_row);
      for (const RgbBox& b : boxes) {  // Eq. (7), RGB: detection probability score * Gaussian
        if (v < b.v0 || v >= b.v1) continue;
        const std::size_t m = static_cast<std::size_t>(b.u1 - b.u0);
        const float score_gv = b.det->score * b.g_v[static_cast<std::size_t>(v - b.v0)];
        for (std::size_t i = 0; i < m; ++i) {
          pixel[i] = b.u0 + static_cast<int>(i);
          ratio[i] = core::maxEntropyRatio(score_gv * b.g_u[i], C);
        }
        kernels.detect(out_row, static_cast<int>(C), onehot.data() + b.det->class_id * C, pixel.data(), ratio.data(), m);
        n_rgb += m;
      }
      if (!use_thermal) continue;
      for (const auto& td : thermal->detections) {  // Eq. (7), thermal, through the depth
        if (td.class_id >= C) continue;
        std::size_t m = 0;
        for (std::size_t i = 0; i < n_hit; ++i) {
          if (td.box.contains(hit_u[i], hit_v[i])) {
            pixel[m] = hit[i];
            ratio[m++] = core::maxEntropyRatio(detectionProbability(td, hit_u[i], hit_v[i]), C);
          }
        }
        kernels.detect(out_row, static_cast<int>(C), onehot.data() + td.class_id * C, pixel.data(), ratio.data(), m);
        n_thermal += m;
      }
    }
    smoothed += n_smoothed, rgb_pixels += n_rgb, thermal_pixels += n_thermal;
  });
  st.smoothed = smoothed;
  st.rgb_detection_pixels = rgb_pixels;
  st.thermal_detection_pixels = thermal_pixels;
  std::swap(cur_, prev_);  // the fused image is the next frame's previous one: no copy
  has_prev_ = true;
  depth_m.copyTo(prev_depth_);
  prev_T_W_C_ = T_W_C;
  if (stats_out) *stats_out = st;
  return prev_;
}

}  // namespace semfuse::fusion
