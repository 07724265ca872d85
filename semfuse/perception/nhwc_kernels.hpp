#pragma once
/// Kernels for ESPNetv2's layers on channels-last (NHWC) float memory, without LibTorch:
/// 1x1 convolutions and the first layer's stride-2 3x3 as matrix products with their PReLU,
/// residual and channel sums in the epilogue, depth-wise and grouped 3x3 convolutions,
/// align-corners bilinear resizing, average pooling, per-channel affine + PReLU with an
/// optional addend, and fused passes of several of these (the EESP unit's middle, the
/// pyramid's up-scaled stages, the decoder's step up a level with its merge and the next
/// level's projection) that keep intermediate rows in cache instead of writing whole tensors.
/// LibTorch 1.13's own versions are slow on NHWC with few channels (the decoder's 10): its 2x
/// up-sampling at 1/2 resolution took 5 ms and a depth-wise 3x3 on NCHW 6 ms where these take
/// a fraction; its prelu returns NCHW. Each kernel is compiled for the baseline and for AVX2,
/// the convolutions' tiles and the up-scaled stages also for AVX-512 (core/simd.hpp), and
/// picked at run time; all give the same results up to float rounding.
/// tests/perception/test_espnetv2.cpp holds each to its definition or to the steps it fuses,
/// and the network to LibTorch's operators (EspNetV2Options::reference_ops).

#include <cstdint>
#include <vector>

namespace semfuse::perception::nhwc {

/// An NHWC view of a 1 x C x H x W channels-last tensor.
struct View {
  float* p;
  std::int64_t h, w, c;
  float* at(std::int64_t y, std::int64_t x) const { return p + (y * w + x) * c; }
};

/// A per-channel affine and PReLU, y = PReLU(x * scale + shift) with slopes alpha (each C
/// floats): a batch normalisation and activation that a kernel applies to each output row
/// while it is in cache ("after"; null: none).
struct Affine {
  const float* scale;
  const float* shift;
  const float* alpha;
};

/// Channel-wise parts of an NHWC tensor, each contiguous (pixels x channels[k] floats):
/// what a concatenation along C takes.
struct Parts {
  static constexpr int kMax = 4;
  const float* p[kMax];
  std::int64_t channels[kMax];
  int n = 0;
  /// Part k stands for the sum of parts 0..k (all of one channel count): the EESP unit's
  /// hierarchical feature fusion, summed by the pass that concatenates.
  bool cumulative = false;
};

/// A 1x1 convolution's weights as nhwc::pointwise reads them (packPointwise): per group, ig
/// rows (its inputs) of ogp floats (its outputs, padded with zeros to whole 16-float panels);
/// the bias and PReLU slopes padded alike (alpha empty: no PReLU).
struct Pointwise {
  std::int64_t in_c = 0, out_c = 0, groups = 1, ig = 0, og = 0, ogp = 0;
  std::vector<float> w, bias, alpha;
};
/// Packs a 1x1 convolution of `groups` groups, weights out_c x (in_c / groups) (PyTorch's
/// layout), bias and alpha out_c floats each or null (zero bias; no PReLU).
Pointwise packPointwise(const float* weights, const float* bias, const float* alpha, std::int64_t in_c, std::int64_t out_c,
                        std::int64_t groups);

/// Depth-wise 3x3 convolution, dilation d, stride s, padding d (zero outside): out = init +
/// conv(in), where init is null (zero), another tensor of out's shape, or out.p (added to
/// out). taps9c: the 9 taps channel-innermost ([ky * 3 + kx][c]); tiled: scratch of
/// depthwiseScratch(c, out.w) floats (stride 1 only); after: stride 1 only.
void depthwise(const View& in, const float* taps9c, int d, int s, const float* init, float* tiled, const View& out,
               const Affine* after = nullptr);
std::int64_t depthwiseScratch(std::int64_t channels, std::int64_t out_w);
/// out = the sum over g < n of the stride-1, undilated depth-wise 3x3 of ins[g] (each of
/// out's shape) with taps[g]; scratch: n * depthwiseScratch(c, out.w) floats.
void depthwiseSum(const View* ins, const float* const* taps, int n, float* scratch, const View& out, const Affine* after = nullptr);
/// Bilinear resizing with align_corners = true; tmp: scratch of in.w * c floats.
void resize(const View& in, float* tmp, const View& out, const Affine* after = nullptr);
/// adaptivePool(depthwise(resize(in to hs x ws)), out's size), a stride-1 undilated
/// depth-wise 3x3, for hs >= in.h and ws >= in.w (the pyramid's up-scaled stages), computed
/// at the source's resolution without the hs x ws tensors; scratch: resizeDwPoolScratch(in)
/// floats.
void resizeDwPool(const View& in, std::int64_t hs, std::int64_t ws, const float* taps9c, float* scratch, const View& out,
                  const Affine* after = nullptr);
std::int64_t resizeDwPoolScratch(const View& in);
/// out = PReLU((resize(in) + add) * scale + shift) per channel, the resizing with
/// align_corners = true, add of out's shape; tmp: in.w * c floats. `then` (null: none): out
/// = then(that) instead, the packed 1x1 applied to each row as it is finished, which saves
/// writing and reading back the tensor where the 1x1 is its only use (out.c = then->out_c).
void resizeAffinePrelu(const View& in, const float* add, const float* scale, const float* shift, const float* alpha, float* tmp,
                       const View& out, const Pointwise* then = nullptr);
/// The same with add = gate(depthwise(x)) (a stride-1 undilated depth-wise 3x3 of x, of
/// out's shape, then the affine and PReLU `gate`), made row by row within the pass; scratch:
/// resizeDepthwiseAffinePreluScratch(in, x) floats; `then` as there.
void resizeDepthwiseAffinePrelu(const View& in, const View& x, const float* taps9c, const Affine& gate, const float* scale, const float* shift,
                                const float* alpha, float* scratch, const View& out, const Pointwise* then = nullptr);
std::int64_t resizeDepthwiseAffinePreluScratch(const View& in, const View& x);
/// Row y of the segmentation's post-processing: the soft-max over K score planes (planes[k]:
/// plane k's row, w floats), each class's probability added into its label-space class
/// target[k] (-1: none, the rest renormalised; a pixel with nothing left is uniform),
/// written pixel-major: out[x * classes + c], with 16 floats of room after the row.
/// scratch: (classes + 2) * w floats.
void softmaxRow(const float* const* planes, const int* target, int K, int classes, std::int64_t w, float* scratch, float* out);
/// out_w pixels of `channels` floats: the rows r0 + fy (r1 - r0) sampled at columns x0[i],
/// x1[i] blended by fx[i] (bilinear resizing of pixel-major rows with any taps); tmp: a row
/// of the input's width.
void blendResample(const float* r0, const float* r1, float fy, std::int64_t channels, const std::int64_t* x0, const std::int64_t* x1,
                   const float* fx, std::int64_t out_w, float* tmp, float* out);
/// Adaptive average pooling to out's size (PyTorch's bins); tmp: in.w * c floats.
void adaptivePool(const View& in, float* tmp, const View& out);
/// Average pooling 3x3, stride 2, padding 1, counting the padding (PyTorch's default); tmp:
/// in.w * c floats.
void avgPool3s2(const View& in, float* tmp, const View& out);
/// out = PReLU(conv(in) * scale + shift) per output channel, conv a grouped 3x3 (stride 1,
/// padding 1, `groups` groups) with weights out.c x (in.c / groups) x 3 x 3 (PyTorch's
/// layout); scratch: groupedConv3x3Scratch(in, out.c) floats.
void groupedConv3x3(const View& in, const float* weights, std::int64_t groups, const float* scale, const float* shift, const float* alpha,
                    float* scratch, const View& out);
std::int64_t groupedConv3x3Scratch(const View& in, std::int64_t out_c);
/// A 1x1 convolution written planar (NCHW): out[k * h * w + pixel] = bias[k] + sum over c of
/// weights[k * in.c + c] * in(pixel, c), for k < out_c; scratch: pointwisePlanarScratch(in)
/// floats.
void pointwisePlanar(const View& in, const float* weights, const float* bias, std::int64_t out_c, float* scratch, float* out);
std::int64_t pointwisePlanarScratch(const View& in);
/// The EESP unit's stride-1 middle: a = act(reduced); branch k = the depth-wise 3x3 of a with
/// taps[k] and dilation dilations[k] (k < 4); out = br(concat over k of the sum of branches
/// 0..k), 4 x reduced.c channels. Row by row: neither the activated input nor a branch goes to
/// memory. scratch: eespBranchesScratch(reduced, the largest dilation) floats.
void eespBranches(const View& reduced, const Affine& act, const float* const* taps, const int* dilations, const Affine& br, float* scratch,
                  const View& out);
std::int64_t eespBranchesScratch(const View& reduced, int max_dilation);
/// out = PReLU(conv(in) + bias [+ add]) per output channel, conv the packed 1x1 (the PReLU
/// where packed with one), add of out's shape or null. channel_sum (null: none): out's sum
/// over the pixels per channel, taken while out is written.
void pointwise(const View& in, const Pointwise& pw, const float* add, const View& out, float* channel_sum = nullptr);
/// A dense 3x3 convolution's weights (out_c x in_c x 3 x 3, PyTorch's layout) packed for
/// conv3x3s2, bias and alpha as packPointwise's.
Pointwise packConv3x3(const float* weights, const float* bias, const float* alpha, std::int64_t in_c, std::int64_t out_c);
/// out = PReLU(conv(in) + bias) per output channel, conv the packed 3x3 with stride 2 and
/// padding 1 (ESPNetv2's first layer), the PReLU where packed with one; channel_sum as
/// pointwise's.
void conv3x3s2(const View& in, const Pointwise& pw, const View& out, float* channel_sum = nullptr);
/// The tensor planar (NCHW): out[c * h * w + pixel] = channel c of the pixel.
void toPlanar(const View& in, float* out);
/// mean[c]: channel c's mean over all pixels; tmp: c floats.
void channelMean(const View& in, float* tmp, float* mean);
/// y = PReLU((concat(x) [+ add]) * scale + shift) per channel over `pixels` pixels, y and add
/// of the parts' summed channels; add may be null, scale, shift and alpha are per channel.
/// channel_sum (null: none): y's sum over the pixels per channel, taken while y is written.
void affinePrelu(const Parts& x, const float* add, const float* scale, const float* shift, const float* alpha, std::int64_t pixels,
                 float* y, float* channel_sum = nullptr);

}  // namespace semfuse::perception::nhwc
