// ESPNetv2 on LibTorch: the network's layers as folded tensors and functional calls (no
// nn::Module: inference only, and the folding changes what a layer holds). The second
// translation unit of perception that compiles LibTorch.
#include "semfuse/perception/espnetv2.hpp"

#include <ATen/EmptyTensor.h>
#include <ATen/core/dispatch/Dispatcher.h>
#include <c10/core/CPUAllocator.h>
#include <torch/torch.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <mutex>
#include <numeric>
#include <set>
#include <stdexcept>

#include "semfuse/core/error.hpp"
#include "semfuse/core/logging.hpp"
#include "semfuse/perception/lidar_segmenter.hpp"
#include "semfuse/perception/nhwc_kernels.hpp"

namespace semfuse::perception {
namespace {

namespace fs = std::filesystem;
using torch::Tensor;
constexpr double kBnEps = 1e-5;  // nn.BatchNorm2d's default, which the reference keeps
constexpr int kBranches = 4;     // K, the EESP unit's parallel branches (the reference's config)

// ---------------------------------------------------------------- NHWC tensors
// The memory-bound layers run semfuse's kernels (perception/nhwc_kernels.hpp) on the
// channels-last memory of these tensors.

nhwc::View view(const Tensor& t) {
  if (t.dim() != 4 || t.size(0) != 1 || !t.is_contiguous(torch::MemoryFormat::ChannelsLast)) {
    throw std::logic_error("ESPNetv2: an NHWC kernel got a tensor that is not 1 x C x H x W channels-last");
  }
  return {t.data_ptr<float>(), t.size(2), t.size(3), t.size(1)};
}

Tensor emptyNhwc(std::int64_t c, std::int64_t h, std::int64_t w) {
  return torch::empty({1, c, h, w}, torch::TensorOptions().memory_format(torch::MemoryFormat::ChannelsLast));
}

/// Scratch memory for the kernels on this thread, kept between calls (not zeroed: every
/// kernel writes what it reads); valid until the next call.
float* scratch(std::int64_t floats) {
  thread_local std::unique_ptr<float[]> buffer;
  thread_local std::int64_t size = 0;
  if (floats > size) {
    buffer.reset(new float[static_cast<std::size_t>(floats)]);
    size = floats;
  }
  return buffer.get();
}

/// EspNetV2Options::reference_ops for the forward pass running on this thread: every layer
/// through LibTorch's own operators instead of the NHWC kernels, as the reference computes it.
thread_local bool t_reference_ops = false;

/// A depth-wise 3x3 layer: weights C x 1 x 3 x 3 as taps channel-innermost.
struct Depthwise {
  Tensor weight;  // C x 1 x 3 x 3, for the reference path
  Tensor taps;    // 9 x C
  int dil = 1, stride = 1;
  Depthwise() = default;
  Depthwise(const Tensor& w, int d, int s) : weight(w.contiguous()), taps(w.reshape({w.size(0), 9}).t().contiguous()), dil(d), stride(s) {}
  /// `after`: applied to the output (fast path only).
  Tensor operator()(const Tensor& x_in, const nhwc::Affine* after = nullptr) const {
    if (t_reference_ops) {
      if (after) throw std::logic_error("ESPNetv2: an affine after a depth-wise layer on the reference path");
      return torch::conv2d(x_in, weight, {}, stride, dil, dil, weight.size(0));
    }
    const Tensor x = x_in.contiguous(torch::MemoryFormat::ChannelsLast);
    if (x.size(1) % 8 == 0 && !after) {
      // LibTorch's own channels-last depth-wise kernel is the faster where the channels fill
      // whole vectors (measured 0.9 against 1.8 ms at 32 channels, 424 x 240; 0.08 against
      // 0.22 ms for a stride-2 branch); semfuse's is where they do not (the decoder's 10:
      // 2.2 against 4.0 ms at 848 x 480) and where an affine follows.
      return torch::conv2d(x, weight, {}, stride, dil, dil, weight.size(0));
    }
    Tensor y = emptyNhwc(x.size(1), (x.size(2) - 1) / stride + 1, (x.size(3) - 1) / stride + 1);
    float* tiled = stride == 1 ? scratch(nhwc::depthwiseScratch(x.size(1), y.size(3))) : nullptr;
    nhwc::depthwise(view(x), taps.data_ptr<float>(), dil, stride, nullptr, tiled, view(y), after);
    return y;
  }
};

/// `after`: applied to the output (fast path only).
Tensor resizeAligned(const Tensor& x_in, std::int64_t h, std::int64_t w, const nhwc::Affine* after = nullptr) {
  if (t_reference_ops) {
    if (after) throw std::logic_error("ESPNetv2: an affine after resizing on the reference path");
    return torch::upsample_bilinear2d(x_in, {h, w}, /*align_corners=*/true);
  }
  const Tensor x = x_in.contiguous(torch::MemoryFormat::ChannelsLast);
  Tensor y = emptyNhwc(x.size(1), h, w);
  nhwc::resize(view(x), scratch(x.size(3) * x.size(1)), view(y), after);
  return y;
}

Tensor averagePool(const Tensor& x_in, std::int64_t h, std::int64_t w) {
  if (t_reference_ops) return torch::adaptive_avg_pool2d(x_in, {h, w});
  const Tensor x = x_in.contiguous(torch::MemoryFormat::ChannelsLast);
  Tensor y = emptyNhwc(x.size(1), h, w);
  nhwc::adaptivePool(view(x), scratch(x.size(3) * x.size(1)), view(y));
  return y;
}

Tensor avgPool3s2(const Tensor& x_in) {
  if (t_reference_ops) return torch::avg_pool2d(x_in, 3, 2, 1);
  const Tensor x = x_in.contiguous(torch::MemoryFormat::ChannelsLast);
  Tensor y = emptyNhwc(x.size(1), (x.size(2) - 1) / 2 + 1, (x.size(3) - 1) / 2 + 1);
  nhwc::avgPool3s2(view(x), scratch(x.size(3) * x.size(1)), view(y));
  return y;
}

/// The mean over H and W, 1 x C x 1 x 1. LibTorch's mean over a channels-last tensor took
/// 0.57 ms at 64 channels and 212 x 120, this 0.18 (at 32 channels and 424 x 240 both take
/// 0.5 ms, the time to read the tensor from memory).
Tensor channelMean(const Tensor& x_in) {
  if (t_reference_ops) return x_in.mean({2, 3}, true);
  const Tensor x = x_in.contiguous(torch::MemoryFormat::ChannelsLast);
  Tensor m = torch::empty({1, x.size(1), 1, 1});
  nhwc::channelMean(view(x), scratch(x.size(1)), m.data_ptr<float>());
  return m;
}

/// y = PReLU((concat(parts) [+ add]) * scale + shift) per channel, in one pass over
/// channels-last memory: the concatenation along C is written by this pass, never on its
/// own. LibTorch's own prelu makes its input contiguous NCHW and returns NCHW, which sent
/// every following grouped convolution down a slow path (30-50 ms a call on the decoder at
/// 848x480). Any of add, scale, shift and alpha may be undefined (identity).
/// `cumulative`: part k stands for the sum of parts 0..k (nhwc::Parts::cumulative).
/// `mean`: where given, set to y's mean over H and W (1 x C x 1 x 1), taken while y is written.
Tensor affinePrelu(const std::vector<Tensor>& parts_in, const Tensor& add_in, const Tensor& scale, const Tensor& shift, const Tensor& alpha,
                   bool cumulative = false, Tensor* mean = nullptr) {
  if (t_reference_ops) {
    std::vector<Tensor> sums = parts_in;
    for (std::size_t k = 1; cumulative && k < sums.size(); ++k) sums[k] = sums[k] + sums[k - 1];
    Tensor v = sums.size() == 1 ? sums[0] : torch::cat(sums, 1);
    if (add_in.defined()) v = v + add_in;
    const std::int64_t C = v.size(1);
    if (scale.defined()) v = v * scale.view({1, C, 1, 1});
    if (shift.defined()) v = v + shift.view({1, C, 1, 1});
    v = alpha.defined() ? torch::prelu(v, alpha) : v;
    if (mean) *mean = v.mean({2, 3}, true);
    return v;
  }
  if (parts_in.empty() || parts_in.size() > static_cast<std::size_t>(nhwc::Parts::kMax)) throw std::logic_error("affinePrelu: parts");
  std::vector<Tensor> parts;
  nhwc::Parts p;
  p.cumulative = cumulative;
  std::int64_t C = 0;
  for (const Tensor& t : parts_in) {
    parts.push_back(t.contiguous(torch::MemoryFormat::ChannelsLast));
    if (t.size(0) != 1 || t.size(2) != parts_in[0].size(2) || t.size(3) != parts_in[0].size(3)) throw std::logic_error("affinePrelu: sizes differ");
    p.p[p.n] = parts.back().data_ptr<float>();
    p.channels[p.n++] = t.size(1);
    if (cumulative && t.size(1) != parts_in[0].size(1)) throw std::logic_error("affinePrelu: cumulative parts of different widths");
    C += t.size(1);
  }
  Tensor y = emptyNhwc(C, parts_in[0].size(2), parts_in[0].size(3));
  const Tensor add = add_in.defined() ? add_in.contiguous(torch::MemoryFormat::ChannelsLast) : add_in;
  if (add.defined() && add.sizes() != y.sizes()) throw std::logic_error("affinePrelu: sizes differ");
  std::vector<float> one(static_cast<std::size_t>(C), 1.0f), zero(static_cast<std::size_t>(C), 0.0f);
  Tensor sums = mean ? torch::empty({1, C, 1, 1}) : Tensor();
  nhwc::affinePrelu(p, add.defined() ? add.data_ptr<float>() : nullptr, scale.defined() ? scale.data_ptr<float>() : one.data(),
                   shift.defined() ? shift.data_ptr<float>() : zero.data(), alpha.defined() ? alpha.data_ptr<float>() : one.data(),
                   y.size(2) * y.size(3), y.data_ptr<float>(), mean ? sums.data_ptr<float>() : nullptr);
  if (mean) *mean = sums / static_cast<double>(y.size(2) * y.size(3));
  return y;
}

Tensor affinePrelu(const Tensor& x, const Tensor& add, const Tensor& scale, const Tensor& shift, const Tensor& alpha, Tensor* mean = nullptr) {
  return affinePrelu(std::vector<Tensor>{x}, add, scale, shift, alpha, false, mean);
}

/// Takes tensors from a state dict by name with their shapes checked, and remembers which
/// were taken so that a tensor the network does not use is an error too.
class Loader {
 public:
  Loader(const io::StateDict& sd, double width) : sd_(sd), width_(width) {}

  Tensor take(const std::string& name, const std::vector<std::int64_t>& shape) {
    const io::StoredTensor* t = sd_.find(name);
    if (!t) throw core::FileError(sd_.file, "tensor '" + name + "' missing (" + what() + ")");
    if (t->shape != shape) {
      io::StoredTensor want;
      want.shape = shape;
      throw core::FileError(sd_.file, "tensor '" + name + "' is " + t->shapeString() + ", " + what() + " expects " +
                                          want.shapeString() + " (a weights file of another width or class count?)");
    }
    used_.insert(name);
    const bool counter = name.size() >= 19 && name.compare(name.size() - 19, 19, "num_batches_tracked") == 0;
    if (counter && t->dtype == io::TorchDType::kInt64) return torch::zeros(shape, torch::kInt64);  // unused in eval mode
    if (t->dtype != io::TorchDType::kFloat32 && t->dtype != io::TorchDType::kFloat64) {
      throw core::FileError(sd_.file, "tensor '" + name + "' is " + io::torchDTypeName(t->dtype) + ", not floating point");
    }
    std::vector<float> v = t->toFloats();
    return torch::from_blob(v.data(), shape, torch::kFloat32).clone();
  }

  /// Every tensor of the file was taken.
  void finish() const {
    for (const auto& t : sd_.tensors) {
      if (!used_.count(t.name)) throw core::FileError(sd_.file, "tensor '" + t.name + "' is not part of " + what());
    }
  }
  int used() const { return static_cast<int>(used_.size()); }

 private:
  std::string what() const {
    char buf[64];
    std::snprintf(buf, sizeof buf, "ESPNetv2 at width s = %g", width_);
    return buf;
  }
  const io::StateDict& sd_;
  double width_;
  std::set<std::string> used_;
};

/// A batch normalisation as the per-channel affine y = x * scale + shift (eval mode).
struct Affine {
  Tensor scale, shift;  // C, contiguous
};

Affine loadBn(Loader& l, const std::string& p, std::int64_t c) {
  const Tensor g = l.take(p + ".weight", {c}), b = l.take(p + ".bias", {c});
  const Tensor mean = l.take(p + ".running_mean", {c}), var = l.take(p + ".running_var", {c});
  l.take(p + ".num_batches_tracked", {});
  const Tensor scale = g / torch::sqrt(var + kBnEps);
  return {scale.contiguous(), (b - mean * scale).contiguous()};
}

Tensor loadPrelu(Loader& l, const std::string& name, std::int64_t c) { return l.take(name, {c}); }

struct Conv {
  Tensor w, b;  // b undefined for none
  int stride = 1, pad = 0, dil = 1, groups = 1;
  /// semfuse's packing (pack()) of a stride-1 1x1 or of a dense stride-2 3x3 (strided3x3),
  /// with the PReLU after it where pack() got one; pw.in_c == 0: none (LibTorch's conv2d).
  nhwc::Pointwise pw;
  bool strided3x3 = false;
  /// conv(x): on the fast path by semfuse's kernel where packed without a PReLU.
  Tensor operator()(const Tensor& x) const {
    if (!t_reference_ops && pw.in_c && pw.alpha.empty()) return pointwise(x);
    return torch::conv2d(x, w, b, stride, pad, dil, groups);
  }
  /// Packs the weights for semfuse's kernels, once they are final (after the folding): the
  /// 1x1s (dense and grouped; stride 1 in ESPNetv2) and the first layer's stride-2 3x3.
  /// `alpha`: the PReLU after the convolution, applied by the kernel (then only pointwise()
  /// runs it on the fast path). The 1x1s ran on XNNPACK before (LibTorch's prepacked
  /// operators), each followed by a pass for its PReLU or residual; semfuse's, with those in
  /// the epilogue and 16-lane tiles at AVX-512, took the network at s = 1.0, 848 x 480 from
  /// 40.9 to 36.2 ms (one binary, interleaved; docs/perception.md). The other 3x3s have
  /// kernels of their own (Depthwise, GatedProjection) or stay LibTorch's (the
  /// reinforcement's 3 -> 3).
  void pack(const Tensor& alpha = {}) {
    const Tensor wc = w.contiguous();
    const float* bp = b.defined() ? b.data_ptr<float>() : nullptr;
    const float* ap = alpha.defined() ? alpha.data_ptr<float>() : nullptr;
    if (w.size(2) == 3 && w.size(3) == 3 && stride == 2 && dil == 1 && groups == 1) {
      // The first layer's: LibTorch's (oneDNN's) and the BN + PReLU pass after it took
      // 36.2 -> 35.3 ms as one kernel.
      pw = nhwc::packConv3x3(wc.data_ptr<float>(), bp, ap, w.size(1), w.size(0));
      strided3x3 = true;
    } else if (w.size(2) == 1 && w.size(3) == 1 && stride == 1) {
      pw = nhwc::packPointwise(wc.data_ptr<float>(), bp, ap, w.size(1) * groups, w.size(0), groups);
    }
  }
  /// The packed convolution by semfuse's kernels: PReLU(conv(x) + b [+ add]), the PReLU where
  /// packed with one. `mean`: where given, set to the output's mean over H and W.
  Tensor pointwise(const Tensor& x_in, const Tensor& add_in = {}, Tensor* mean = nullptr) const {
    const Tensor x = x_in.contiguous(torch::MemoryFormat::ChannelsLast);
    Tensor y = strided3x3 ? emptyNhwc(pw.out_c, (x.size(2) - 1) / 2 + 1, (x.size(3) - 1) / 2 + 1) : emptyNhwc(pw.out_c, x.size(2), x.size(3));
    const Tensor add = add_in.defined() ? add_in.contiguous(torch::MemoryFormat::ChannelsLast) : add_in;
    if (add.defined() && (add.sizes() != y.sizes() || strided3x3)) throw std::logic_error("ESPNetv2: a convolution's addend of another size");
    Tensor sums = mean ? torch::empty({1, pw.out_c, 1, 1}) : Tensor();
    if (strided3x3) {
      nhwc::conv3x3s2(view(x), pw, view(y), mean ? sums.data_ptr<float>() : nullptr);
    } else {
      nhwc::pointwise(view(x), pw, add.defined() ? add.data_ptr<float>() : nullptr, view(y), mean ? sums.data_ptr<float>() : nullptr);
    }
    if (mean) *mean = sums / static_cast<double>(y.size(2) * y.size(3));
    return y;
  }
};

struct ConvSpec {
  std::int64_t in, out, k;
  int stride = 1, groups = 1, dil = 1;
};

Conv loadConv(Loader& l, const std::string& name, const ConvSpec& s, bool bias) {
  Conv c;
  c.w = l.take(name + ".weight", {s.out, s.in / s.groups, s.k, s.k});
  if (bias) c.b = l.take(name + ".bias", {s.out});
  c.stride = s.stride;
  c.pad = static_cast<int>((s.k - 1) / 2) * s.dil;
  c.dil = s.dil;
  c.groups = s.groups;
  return c;
}

/// A convolution with the batch normalisation after it folded in (not packed: the caller
/// packs it with the PReLU that follows).
Conv foldBn(Conv c, const Affine& bn) {
  c.w = c.w * bn.scale.view({-1, 1, 1, 1});
  c.b = c.b.defined() ? c.b * bn.scale + bn.shift : bn.shift.clone();
  return c;
}

/// Convolution, batch normalisation (folded), PReLU; `names` the three sub-module names
/// ({"conv", "bn", "act"} in the encoder, {"cbr.0", "cbr.1", "cbr.2"} in the decoder).
struct Cbr {
  Conv conv;
  Tensor alpha;  // undefined: no activation (a "CB")
  /// `mean`: where given (and there is an activation), set to the output's mean over H and W.
  Tensor operator()(const Tensor& x, Tensor* mean = nullptr) const {
    if (!t_reference_ops && alpha.defined() && conv.pw.in_c) return conv.pointwise(x, {}, mean);
    return alpha.defined() ? affinePrelu(conv(x), {}, {}, {}, alpha, mean) : conv(x);
  }
};

struct Names { const char *conv, *bn, *act; };
constexpr Names kEncoderNames{"conv", "bn", "act"};
constexpr Names kDecoderNames{"cbr.0", "cbr.1", "cbr.2"};

Cbr loadCbr(Loader& l, const std::string& p, const ConvSpec& s, const Names& n = kEncoderNames, bool act = true) {
  Cbr c;
  const Conv conv = loadConv(l, p + "." + n.conv, s, false);  // the file's order: conv, bn, act
  c.conv = foldBn(conv, loadBn(l, p + "." + n.bn, s.out));
  if (act) c.alpha = loadPrelu(l, p + "." + n.act + ".weight", s.out);
  c.conv.pack(c.alpha);
  return c;
}

/// Batch normalisation and PReLU (a "BR").
struct Br {
  Affine bn;
  Tensor alpha;
  /// BR(x [+ add]).
  Tensor operator()(const Tensor& x, const Tensor& add = {}) const { return affinePrelu(x, add, bn.scale, bn.shift, alpha); }
  /// BR(concat(parts)), part k summed over parts 0..k where `cumulative`.
  Tensor operator()(const std::vector<Tensor>& parts, bool cumulative = false) const {
    return affinePrelu(parts, {}, bn.scale, bn.shift, alpha, cumulative);
  }
};

Br loadBr(Loader& l, const std::string& bn, const std::string& act, std::int64_t c) { return {loadBn(l, bn, c), loadPrelu(l, act, c)}; }

/// EESP unit: REDUCE (grouped 1x1) -> SPLIT into K depth-wise dilated 3x3 branches ->
/// HFF (branch k += branch k-1) -> concatenate -> BR -> MERGE (grouped 1x1) [+ input] -> PReLU.
struct Eesp {
  Cbr proj;
  std::vector<Depthwise> branches;
  Br after_cat;
  Conv expand;
  Tensor act;
  Tensor ones, zeros;  // the identity affine (eespBranches' `act`: REDUCE's PReLU is made by the 1x1)
  int stride = 1;

  Eesp(Loader& l, const std::string& p, std::int64_t in, std::int64_t out, int stride_, int r_lim) : stride(stride_) {
    const std::int64_t n = out / kBranches;
    if (n * kBranches != out) throw std::logic_error("EESP: output channels not divisible by K");
    proj = loadCbr(l, p + ".proj_1x1", {in, n, 1, 1, kBranches});
    // Kernel sizes 3, 5, 7, ... up to the receptive-field limit (then 3 again), sorted so that
    // equal receptive fields sit together; a 3x3 kernel with dilation d covers 2d + 1.
    std::vector<int> ksize;
    for (int i = 0; i < kBranches; ++i) ksize.push_back(3 + 2 * i <= r_lim ? 3 + 2 * i : 3);
    std::sort(ksize.begin(), ksize.end());
    for (int i = 0; i < kBranches; ++i) {
      const std::string name = p + ".spp_dw." + std::to_string(i) + ".conv.weight";
      branches.emplace_back(l.take(name, {n, 1, 3, 3}), (ksize[i] - 1) / 2, stride);
    }
    const Conv merge = loadConv(l, p + ".conv_1x1_exp.conv", {out, out, 1, 1, kBranches}, false);
    expand = foldBn(merge, loadBn(l, p + ".conv_1x1_exp.bn", out));
    after_cat = loadBr(l, p + ".br_after_cat.bn", p + ".br_after_cat.act.weight", out);
    act = loadPrelu(l, p + ".module_act.weight", out);  // also in the stride-2 units, which do not use it
    expand.pack(stride == 1 ? act : Tensor());  // the stride-1 unit's residual and PReLU by the kernel
    ones = torch::ones({n});
    zeros = torch::zeros({n});
  }

  /// `last_act`: the stride-1 unit's residual and PReLU (a down-sampler adds its own).
  /// `mean`: where given, set to the output's mean over H and W (the stride-1 unit's).
  Tensor operator()(const Tensor& x, bool last_act = true, Tensor* mean = nullptr) const {
    if (stride == 1 && !t_reference_ops) {
      // REDUCE with its PReLU by semfuse's 1x1; the branches, HFF, the concatenation and BR
      // in one pass, which took the network at s = 1.0 and 848 x 480 from 40.5-40.9 to
      // 39.8-40.1 ms (same binary, interleaved; no change at s = 2.0, whose 64 and 128
      // channels LibTorch's depth-wise kernel handles well); MERGE with the residual and the
      // PReLU by the 1x1 again. The down-samplers' stride-2 units through the same pass
      // measured no faster, and keep LibTorch's depth-wise kernel.
      const Tensor r = proj(x);
      const std::int64_t n = r.size(1);
      Tensor cat = emptyNhwc(4 * n, r.size(2), r.size(3));
      const float* taps[4];
      int dil[4], dmax = 1;
      for (int k = 0; k < 4; ++k) {
        taps[k] = branches[k].taps.data_ptr<float>();
        dil[k] = branches[k].dil;
        dmax = std::max(dmax, dil[k]);
      }
      const nhwc::View in = view(r);
      const nhwc::Affine identity{ones.data_ptr<float>(), zeros.data_ptr<float>(), ones.data_ptr<float>()};  // REDUCE's PReLU is done
      const nhwc::Affine br{after_cat.bn.scale.data_ptr<float>(), after_cat.bn.shift.data_ptr<float>(), after_cat.alpha.data_ptr<float>()};
      nhwc::eespBranches(in, identity, taps, dil, br, scratch(nhwc::eespBranchesScratch(in, dmax)), view(cat));
      if (!last_act) return expand(cat);  // (expand is packed with the PReLU: LibTorch's conv2d then)
      return expand.pointwise(cat, cat.sizes() == x.sizes() ? x : Tensor(), mean);  // residual, PReLU
    }
    const Tensor reduced = proj(x);
    std::vector<Tensor> out;
    for (const Depthwise& b : branches) out.push_back(b(reduced));
    // HFF (branch k plus the sum of the branches before it), concatenation and BR in one pass.
    Tensor y = expand(after_cat(out, /*cumulative=*/true));
    if (!last_act) return y;
    return affinePrelu(y, y.sizes() == x.sizes() ? x : Tensor(), {}, {}, act, mean);  // residual, PReLU
  }
};

/// Down-sampling unit: [avg-pool(x), EESP_stride2(x)] + reinforcement from the pooled image.
struct DownSampler {
  std::unique_ptr<Eesp> eesp;
  Cbr reinf_a, reinf_b;
  Tensor act;

  DownSampler(Loader& l, const std::string& p, std::int64_t in, std::int64_t out, int r_lim) {
    eesp = std::make_unique<Eesp>(l, p + ".eesp", in, out - in, 2, r_lim);
    reinf_a = loadCbr(l, p + ".inp_reinf.0", {3, 3, 3});
    reinf_b = loadCbr(l, p + ".inp_reinf.1", {3, out, 1}, kEncoderNames, false);
    act = loadPrelu(l, p + ".act.weight", out);
  }
  /// `image`: the input image average-pooled to this unit's output size.
  /// `mean`: where given, set to the output's mean over H and W.
  Tensor operator()(const Tensor& x, const Tensor& image, Tensor* mean = nullptr) const {
    return affinePrelu({avgPool3s2(x), (*eesp)(x, false)}, reinf_b(reinf_a(image)), {}, {}, act, false, mean);
  }
};

/// Efficient pyramid pooling: project to P channels, a depth-wise 3x3 at each of five
/// scales (up-sampled then pooled back, or pooled then up-sampled), concatenate, BR,
/// shuffle the channels, a grouped 3x3 back to P (group o takes channel o of every scale),
/// PReLU, and a 1x1 to the output. The concatenation, shuffle and grouped convolution are
/// computed as what they are, a sum over the scales of a depth-wise 3x3 of each scale's BR
/// output (the grouped kernel's slice for that scale), which needs neither the 5P-channel
/// tensor nor its shuffled copy.
struct PyramidPool {
  static constexpr double kScales[5] = {2.0, 1.5, 1.0, 0.5, 0.1};
  Cbr project;
  std::vector<Depthwise> stages, merge;  // merge[g]: the grouped 3x3's weights on scale g
  std::vector<Br> stage_br;              // the concatenation's BR, scale g's P channels
  Br cat_br;                             // the same BR whole, and the grouped 3x3: the reference path
  Cbr grouped;
  Tensor merge_bias, merge_alpha, merge_one;  // the grouped CBR's bias and PReLU (scale one: the BN is folded)
  Conv out_conv;
  std::optional<Br> out_br;

  PyramidPool(Loader& l, const std::string& p, std::int64_t in, std::int64_t proj, std::int64_t out, bool last_br) {
    project = loadCbr(l, p + ".projection_layer", {in, proj, 1}, kDecoderNames);
    for (int i = 0; i < 5; ++i) stages.emplace_back(l.take(p + ".stages." + std::to_string(i) + ".weight", {proj, 1, 3, 3}), 1, 1);
    cat_br = loadBr(l, p + ".merge_layer.0.br.0", p + ".merge_layer.0.br.1.weight", 5 * proj);
    grouped = loadCbr(l, p + ".merge_layer.2", {5 * proj, proj, 3, 1, static_cast<int>(proj)}, kDecoderNames);
    const Br& br = cat_br;
    for (int g = 0; g < 5; ++g) {
      const auto slice = [&](const Tensor& t) { return t.narrow(0, g * proj, proj).contiguous(); };
      stage_br.push_back({{slice(br.bn.scale), slice(br.bn.shift)}, slice(br.alpha)});
      // Shuffle(groups = 5) puts channel g * P + o at o * 5 + g: input g of group o.
      merge.emplace_back(grouped.conv.w.narrow(1, g, 1), 1, 1);
    }
    merge_bias = grouped.conv.b;
    merge_alpha = grouped.alpha;
    merge_one = torch::ones_like(merge_bias);
    out_conv = loadConv(l, p + ".merge_layer.3", {proj, out, 1}, !last_br);
    out_conv.pack();
    if (last_br) out_br = loadBr(l, p + ".br.br.0", p + ".br.br.1.weight", out);
  }

  /// The output, or with `planar` (the last level, no BR after it) written there as NCHW
  /// floats instead, an undefined tensor returned.
  Tensor operator()(const Tensor& x_in, float* planar = nullptr) const { return fromProjected(project(x_in), planar); }
  /// The same from project(input), which the pass before may make (upBr's `then`).
  Tensor fromProjected(const Tensor& x, float* planar = nullptr) const {
    const std::int64_t h = x.size(2), w = x.size(3);
    Tensor acc;
    std::vector<Tensor> stages_out;
    for (int i = 0; i < 5; ++i) {
      const double s = kScales[i];
      const std::int64_t hs = std::max<std::int64_t>(5, static_cast<std::int64_t>(std::ceil(h * s)));
      const std::int64_t ws = std::max<std::int64_t>(5, static_cast<std::int64_t>(std::ceil(w * s)));
      if (t_reference_ops) {
        stages_out.push_back(s < 1.0   ? resizeAligned(stages[i](averagePool(x, hs, ws)), h, w)
                             : s > 1.0 ? averagePool(stages[i](resizeAligned(x, hs, ws)), h, w)
                                       : stages[i](x));
        continue;
      }
      // The concatenation's BR, scale i's part of it, applied by the stage's last kernel.
      const Br& br = stage_br[i];
      const nhwc::Affine after{br.bn.scale.data_ptr<float>(), br.bn.shift.data_ptr<float>(), br.alpha.data_ptr<float>()};
      if (s < 1.0) {
        stages_out.push_back(resizeAligned(stages[i](averagePool(x, hs, ws)), h, w, &after));
      } else if (s > 1.0) {
        Tensor stage = emptyNhwc(x.size(1), h, w);
        const nhwc::View in = view(x);
        nhwc::resizeDwPool(in, hs, ws, stages[i].taps.data_ptr<float>(), scratch(nhwc::resizeDwPoolScratch(in)), view(stage), &after);
        stages_out.push_back(stage);
      } else {
        stages_out.push_back(stages[i](x, &after));
      }
    }
    if (!t_reference_ops) {
      // The grouped 3x3 over the shuffled concatenation: the five scales' depth-wise 3x3s
      // summed in one pass over the output.
      nhwc::View ins[5];
      const float* taps[5];
      for (int i = 0; i < 5; ++i) {
        ins[i] = view(stages_out[i]);
        taps[i] = merge[i].taps.data_ptr<float>();
      }
      acc = emptyNhwc(x.size(1), h, w);
      const nhwc::View out = view(acc);
      const nhwc::Affine after{merge_one.data_ptr<float>(), merge_bias.data_ptr<float>(), merge_alpha.data_ptr<float>()};
      nhwc::depthwiseSum(ins, taps, 5, scratch(5 * nhwc::depthwiseScratch(x.size(1), w)), out, &after);
    } else {
      // BR over the concatenation, Shuffle(groups = 5), the grouped CBR.
      const Tensor cat = cat_br(torch::cat(stages_out, 1));
      const Tensor shuffled = cat.view({1, 5, -1, h, w}).transpose(1, 2).contiguous().view({1, -1, h, w});
      acc = torch::conv2d(shuffled, grouped.conv.w, {}, 1, 1, 1, grouped.conv.groups);
    }
    if (planar && !out_br && !t_reference_ops) {
      // The classifier's 1x1 written planar: no channels-last scores and no copy of them
      // (XNNPACK's 10 -> 20 and the transpose after it took 1.8 ms at s = 1.0, 848 x 480).
      const nhwc::View in = view(acc);
      nhwc::pointwisePlanar(in, out_conv.w.data_ptr<float>(), out_conv.b.data_ptr<float>(), out_conv.w.size(0),
                            scratch(nhwc::pointwisePlanarScratch(in)), planar);
      return {};
    }
    Tensor y = out_conv(t_reference_ops ? affinePrelu(acc, {}, {}, merge_bias, merge_alpha) : acc);
    y = out_br ? (*out_br)(y) : y;
    if (!planar) return y;
    if (y.is_contiguous(torch::MemoryFormat::ChannelsLast) && !y.is_contiguous()) {
      nhwc::toPlanar(view(y), planar);  // LibTorch's copy from channels-last: 1.5-1.7 ms of the 20 x 424 x 240 scores
    } else {
      torch::from_blob(planar, y.sizes(), torch::kFloat32).copy_(y);
    }
    return {};
  }
};

/// Efficient projection of an encoder level into the decoder: a grouped 3x3 CBR gated per
/// channel by sigmoid(1x1(global average)).
struct GatedProjection {
  Tensor gate;  // out x in x 1 x 1
  Cbr expand;
  std::optional<Depthwise> depthwise;  // the expansion where it is depth-wise (in = out), its bias moved into the PReLU pass
  GatedProjection(Loader& l, const std::string& p, std::int64_t in, std::int64_t out) {
    gate = l.take(p + ".wt_layer.1.weight", {out, in, 1, 1});
    expand = loadCbr(l, p + ".expansion_layer", {in, out, 3, 1, static_cast<int>(std::gcd(in, out))}, kDecoderNames);
    if (in == out) depthwise.emplace(expand.conv.w, 1, 1);
  }
  /// The gate, sigmoid(1x1(global average)), one value per output channel.
  /// `mean`: x's mean over H and W where its producer took it (undefined: taken here).
  Tensor gateOf(const Tensor& x, const Tensor& mean = {}) const {
    return torch::sigmoid(torch::conv2d(mean.defined() ? mean : channelMean(x), gate)).reshape({-1}).contiguous();
  }
  Tensor operator()(const Tensor& x, const Tensor& x_mean = {}) const {
    const Tensor g = gateOf(x, x_mean);
    // The gate g > 0 commutes with the PReLU: PReLU(v) * g = PReLU(v * g), one pass; with
    // the convolution's bias b outside it, PReLU((v + b) g) = PReLU(v g + b g).
    if (t_reference_ops) return affinePrelu(expand.conv(x), {}, g, {}, expand.alpha);
    const Tensor shift = (expand.conv.b * g).contiguous();
    if (depthwise) return affinePrelu((*depthwise)(x), {}, g, shift, expand.alpha);
    // LibTorch's grouped 3x3 on channels-last memory ran at 5-15 GMAC/s here, XNNPACK's
    // slower still; semfuse's (planar rows, whole vectors along the pixels) took the network
    // at 848 x 480 from 46 to 43.4 ms for s = 1.0 and from 75-76 to 72-73 ms for s = 2.0.
    const Tensor xc = x.contiguous(torch::MemoryFormat::ChannelsLast);
    Tensor y = emptyNhwc(expand.conv.w.size(0), x.size(2), x.size(3));
    const nhwc::View in = view(xc), out = view(y);
    nhwc::groupedConv3x3(in, expand.conv.w.data_ptr<float>(), expand.conv.groups, g.data_ptr<float>(), shift.data_ptr<float>(),
                         expand.alpha.data_ptr<float>(), scratch(nhwc::groupedConv3x3Scratch(in, out.c)), out);
    return y;
  }
};

}  // namespace

std::vector<int> espNetV2Channels(double s) {
  static const std::map<double, std::vector<int>> kChannels = {
      {0.5, {16, 32, 64, 128}}, {1.0, {32, 64, 128, 256}}, {1.25, {32, 80, 160, 320}}, {1.5, {32, 96, 192, 384}}, {2.0, {32, 128, 256, 512}}};
  for (const auto& [k, v] : kChannels) {
    if (std::abs(k - s) < 1e-9) return v;
  }
  throw std::invalid_argument("ESPNetv2 width s = " + std::to_string(s) + " is not one of 0.5, 1.0, 1.25, 1.5, 2.0");
}

std::optional<double> espNetV2WidthOf(const io::StateDict& sd) {
  const io::StoredTensor* l1 = sd.find("base_net.level1.conv.weight");
  const io::StoredTensor* l2 = sd.find("base_net.level2_0.act.weight");
  if (!l1 || !l2 || l1->shape.size() != 4 || l2->shape.size() != 1) return std::nullopt;
  for (const double s : {0.5, 1.0, 1.25, 1.5, 2.0}) {
    const std::vector<int> ch = espNetV2Channels(s);
    if (l1->shape[0] == ch[0] && l2->shape[0] == ch[1]) return s;
  }
  return std::nullopt;
}

namespace {

/// The packed 1x1 (with its PReLU) of `then` that a pass may apply to each row it finishes
/// (nhwc's `then`), or null where it is not packed so.
const nhwc::Pointwise* fusedThen(const Cbr* then) {
  return then && then->conv.pw.in_c && !then->conv.pw.alpha.empty() ? &then->conv.pw : nullptr;
}

/// then(BR(up-sampled 2x (y) + add)), the decoder's step up a level in one pass on the fast
/// path; `then` (null: none) the next level's projection, made row by row in the same pass
/// (its input never goes to memory: 32 channels at half the image's resolution at the last
/// level).
Tensor upBr(const Br& br, const Tensor& y_in, const Tensor& add_in, const Cbr* then = nullptr) {
  const std::int64_t h = 2 * y_in.size(2), w = 2 * y_in.size(3);
  if (t_reference_ops) return then ? (*then)(br(resizeAligned(y_in, h, w), add_in)) : br(resizeAligned(y_in, h, w), add_in);
  const Tensor y = y_in.contiguous(torch::MemoryFormat::ChannelsLast), add = add_in.contiguous(torch::MemoryFormat::ChannelsLast);
  if (add.size(1) != y.size(1) || add.size(2) != h || add.size(3) != w) throw std::logic_error("upBr: sizes differ");
  const nhwc::Pointwise* pw = fusedThen(then);
  Tensor out = emptyNhwc(pw ? pw->out_c : y.size(1), h, w);
  nhwc::resizeAffinePrelu(view(y), add.data_ptr<float>(), br.bn.scale.data_ptr<float>(), br.bn.shift.data_ptr<float>(),
                          br.alpha.data_ptr<float>(), scratch(y.size(3) * y.size(1)), view(out), pw);
  return then && !pw ? (*then)(out) : out;
}

/// then(BR(up-sampled 2x (y) + merge(x))), x_mean x's mean where its producer took it. Where
/// the merge is depth-wise (the last level's), its convolution and gate run row by row inside
/// the up-sampling's pass (3.8 -> 2.5 ms at s = 1.0, 848 x 480: the merge's tensor is never
/// written, nor its PReLU pass made).
Tensor upBr(const Br& br, const Tensor& y_in, const GatedProjection& merge, const Tensor& x_in, const Tensor& x_mean, const Cbr* then) {
  if (t_reference_ops || !merge.depthwise) return upBr(br, y_in, merge(x_in, x_mean), then);
  const Tensor y = y_in.contiguous(torch::MemoryFormat::ChannelsLast), x = x_in.contiguous(torch::MemoryFormat::ChannelsLast);
  const Tensor g = merge.gateOf(x, x_mean), shift = (merge.expand.conv.b * g).contiguous();
  const nhwc::Pointwise* pw = fusedThen(then);
  Tensor out = emptyNhwc(pw ? pw->out_c : y.size(1), 2 * y.size(2), 2 * y.size(3));
  const nhwc::View in = view(y), xv = view(x);
  const nhwc::Affine gate{g.data_ptr<float>(), shift.data_ptr<float>(), merge.expand.alpha.data_ptr<float>()};
  nhwc::resizeDepthwiseAffinePrelu(in, xv, merge.depthwise->taps.data_ptr<float>(), gate, br.bn.scale.data_ptr<float>(),
                                   br.bn.shift.data_ptr<float>(), br.alpha.data_ptr<float>(),
                                   scratch(nhwc::resizeDepthwiseAffinePreluScratch(in, xv)), view(out), pw);
  return then && !pw ? (*then)(out) : out;
}

}  // namespace

struct EspNetV2::Impl {
  double width;
  int classes;
  EspNetV2Options options;
  int loaded = 0;
  Cbr level1;
  std::unique_ptr<DownSampler> level2_0, level3_0, level4_0;
  std::vector<Eesp> level3, level4;
  std::unique_ptr<PyramidPool> dec1, dec2, dec3, dec4;
  std::unique_ptr<GatedProjection> merge2, merge3, merge4;
  Br br2, br3, br4;

  Impl(const io::StateDict& sd, double s, int k, EspNetV2Options o) : width(s), classes(k), options(o) {
    const std::vector<int> ch64 = espNetV2Channels(s);
    const std::vector<std::int64_t> ch(ch64.begin(), ch64.end());
    Loader l(sd, s);
    // Encoder: receptive-field limits 13, 11, 9, 7 and 3 / 7 repeated units at 1/8 and 1/16.
    level1 = loadCbr(l, "base_net.level1", {3, ch[0], 3, 2});
    level2_0 = std::make_unique<DownSampler>(l, "base_net.level2_0", ch[0], ch[1], 13);
    level3_0 = std::make_unique<DownSampler>(l, "base_net.level3_0", ch[1], ch[2], 11);
    for (int i = 0; i < 3; ++i) level3.emplace_back(l, "base_net.level3." + std::to_string(i), ch[2], ch[2], 1, 9);
    level4_0 = std::make_unique<DownSampler>(l, "base_net.level4_0", ch[2], ch[3], 9);
    for (int i = 0; i < 7; ++i) level4.emplace_back(l, "base_net.level4." + std::to_string(i), ch[3], ch[3], 1, 7);
    // Decoder (Cityscapes: 16 base planes): 64, 48, 32 channels, then the classes.
    const std::int64_t proj = std::min<std::int64_t>(k / 2, 16);
    dec1 = std::make_unique<PyramidPool>(l, "bu_dec_l1", ch[3], proj, 64, true);
    dec2 = std::make_unique<PyramidPool>(l, "bu_dec_l2", 64, proj, 48, true);
    dec3 = std::make_unique<PyramidPool>(l, "bu_dec_l3", 48, proj, 32, true);
    dec4 = std::make_unique<PyramidPool>(l, "bu_dec_l4", 32, proj, k, false);
    merge2 = std::make_unique<GatedProjection>(l, "merge_enc_dec_l2", ch[2], 64);
    merge3 = std::make_unique<GatedProjection>(l, "merge_enc_dec_l3", ch[1], 48);
    merge4 = std::make_unique<GatedProjection>(l, "merge_enc_dec_l4", ch[0], 32);
    br2 = loadBr(l, "bu_br_l2.0", "bu_br_l2.1.weight", 64);
    br3 = loadBr(l, "bu_br_l3.0", "bu_br_l3.1.weight", 48);
    br4 = loadBr(l, "bu_br_l4.0", "bu_br_l4.1.weight", 32);
    l.finish();
    loaded = l.used();
  }

  /// The class scores into `out`, K x H/2 x W/2 floats.
  void run(const Tensor& x, float* out) const {
    // The input image pooled to 1/2 ... 1/16 for the down-samplers' reinforcement.
    std::vector<Tensor> image{x};
    for (int i = 0; i < 4; ++i) image.push_back(avgPool3s2(image.back()));
    // m1..m3: the levels' means over H and W for the gated projections, taken by the passes
    // that write the levels (a pass of their own over the first level took 0.5 ms).
    Tensor m1, m2, m3;
    const Tensor l1 = level1(x, &m1);
    const Tensor l2 = (*level2_0)(l1, image[2], &m2);
    Tensor l3 = (*level3_0)(l2, image[3]);
    for (std::size_t i = 0; i < level3.size(); ++i) l3 = level3[i](l3, true, i + 1 == level3.size() ? &m3 : nullptr);
    Tensor l4 = (*level4_0)(l3, image[4]);
    for (const auto& u : level4) l4 = u(l4);
    // Bottom-up decoding: up 2x, add the gated encoder level, BR, pyramid pooling.
    Tensor y = (*dec1)(l4);
    // Each level's projection made by the pass that makes its input (upBr's `then`).
    y = dec2->fromProjected(upBr(br2, y, *merge2, l3, m3, &dec2->project));
    y = dec3->fromProjected(upBr(br3, y, *merge3, l2, m2, &dec3->project));
    dec4->fromProjected(upBr(br4, y, *merge4, l1, m1, &dec4->project), out);
  }
};

EspNetV2::EspNetV2(const io::StateDict& weights, double width, int classes, EspNetV2Options options)
    : impl_(std::make_unique<Impl>(weights, width, classes, options)) {}
EspNetV2::~EspNetV2() = default;
EspNetV2::EspNetV2(EspNetV2&&) noexcept = default;
EspNetV2& EspNetV2::operator=(EspNetV2&&) noexcept = default;
double EspNetV2::width() const { return impl_->width; }
int EspNetV2::classes() const { return impl_->classes; }
int EspNetV2::tensorsLoaded() const { return impl_->loaded; }

std::vector<float> EspNetV2::forward(const float* input, int height, int width) const {
  std::vector<float> out(static_cast<std::size_t>(impl_->classes) * (height / 2) * (width / 2));
  forward(input, height, width, out.data());
  return out;
}

void EspNetV2::forward(const float* input, int height, int width, float* out) const {
  if (height <= 0 || width <= 0 || height % kEspNetV2Stride || width % kEspNetV2Stride) {
    throw std::invalid_argument("ESPNetv2: input " + std::to_string(width) + "x" + std::to_string(height) + " is not a multiple of " +
                                std::to_string(kEspNetV2Stride) + " on both sides");
  }
  if (impl_->options.threads > 0) configureTorchRuntime(impl_->options.threads);
  c10::InferenceMode guard;
  t_reference_ops = impl_->options.reference_ops;
  struct Reset { ~Reset() { t_reference_ops = false; } } reset;
  Tensor x = torch::from_blob(const_cast<float*>(input), {1, 3, height, width}, torch::kFloat32);
  if (!impl_->options.reference_ops) x = x.contiguous(torch::MemoryFormat::ChannelsLast);
  impl_->run(x, out);  // straight into the caller's memory in NCHW order
}

std::vector<float> runEespUnit(const io::StateDict& weights, const std::string& prefix, int channels, int r_lim,
                               const std::vector<float>& input, int height, int width) {
  if (input.size() != static_cast<std::size_t>(channels) * height * width) throw std::invalid_argument("runEespUnit: input size");
  Loader l(weights, 0);
  const Eesp unit(l, prefix, channels, channels, 1, r_lim);
  c10::InferenceMode guard;
  const Tensor x = torch::from_blob(const_cast<float*>(input.data()), {1, channels, height, width}, torch::kFloat32);
  const Tensor y = unit(x).contiguous();
  return std::vector<float>(y.data_ptr<float>(), y.data_ptr<float>() + y.numel());
}

namespace {

class EspNetV2Backend : public InferenceBackend {
 public:
  EspNetV2Backend(const fs::path& file, double width, int classes, EspNetV2Options o)
      : file_(file), net_(io::readLegacyTorchStateDict(file), width, classes, o) {}

  std::vector<cv::Mat> forward(const cv::Mat& blob) override {
    if (blob.dims != 4 || blob.size[0] != 1 || blob.size[1] != 3 || blob.type() != CV_32F) {
      throw std::invalid_argument(file_.string() + ": the input must be a 1 x 3 x H x W float blob");
    }
    const int h = blob.size[2], w = blob.size[3];
    const int sizes[4] = {1, net_.classes(), h / 2, w / 2};
    cv::Mat out(4, sizes, CV_32F);
    net_.forward(blob.ptr<float>(), h, w, out.ptr<float>());
    return {out};
  }
  std::string describe() const override {
    char buf[64];
    std::snprintf(buf, sizeof buf, "ESPNetv2 s = %g on LibTorch ", net_.width());
    return buf + file_.string();
  }

 private:
  fs::path file_;
  EspNetV2 net_;
};

}  // namespace

std::unique_ptr<InferenceBackend> openEspNetV2Backend(const fs::path& weights, double width, int classes, EspNetV2Options options) {
  if (!fs::is_regular_file(weights)) throw core::FileError(weights, "no such ESPNetv2 weights file");
  return std::make_unique<EspNetV2Backend>(weights, width, classes, options);
}

}  // namespace semfuse::perception
