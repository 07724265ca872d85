#pragma once
/// ESPNetv2 semantic segmentation (Mehta, Rastegari, Shapiro, Hajishirzi, "ESPNetv2: A
/// Light-weight, Power Efficient, and General Purpose Convolutional Neural Network", CVPR
/// 2019) on LibTorch, built from the authors' Cityscapes weights (legacy torch.save state
/// dicts, io/torch_pickle.hpp). The encoder is the EESPNet: a strided 3x3 convolution, then
/// down-sampling units (an EESP unit of stride 2 beside an average pool, plus the input image
/// pooled to the same size: "input reinforcement") and EESP units at 1/8 and 1/16. An EESP
/// unit reduces with a grouped 1x1 convolution, splits into K = 4 depth-wise dilated 3x3
/// branches whose outputs are added hierarchically (HFF: branch k gets the sum of branches
/// < k, against gridding), merges with a grouped 1x1 convolution and adds its input. The
/// decoder climbs back to 1/2 through efficient pyramid pooling (depth-wise convolutions at
/// 2, 1.5, 1, 0.5 and 0.1 times the resolution) and gated projections of the encoder levels.
/// The network gives class scores at half the input resolution: the last 2x up-sampling of
/// the reference is left to the caller, which maps to its label space first.
///
/// At load time every batch normalisation that follows a convolution is folded into it
/// (w' = w g / sqrt(v + eps), b' = beta - mean g / sqrt(v + eps)); the arithmetic is the
/// reference's up to float rounding.

#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "semfuse/io/torch_pickle.hpp"
#include "semfuse/perception/image_models.hpp"

namespace semfuse::perception {

/// The encoder's channels at its four levels (1/2, 1/4, 1/8, 1/16) for width multiplier s:
/// the reference's table for s = 0.5, 1.0, 1.25, 1.5, 2.0. std::invalid_argument for others.
std::vector<int> espNetV2Channels(double width);
/// The width s whose channel table a state dict's encoder has (from the shapes of
/// base_net.level1 and base_net.level2_0), or std::nullopt when it is no ESPNetv2 of a known
/// width: what `semfuse info` reports for a .pth file.
std::optional<double> espNetV2WidthOf(const io::StateDict& weights);
/// Input sides must be multiples of this (the encoder's total stride).
constexpr int kEspNetV2Stride = 16;

/// How the network runs on LibTorch (docs/perception.md measures each).
struct EspNetV2Options {
  /// Every layer through LibTorch's own operators on NCHW tensors, as the reference
  /// implementation computes it (about 2x slower): the yardstick the fast path is tested
  /// against. The fast path runs channels-last (NHWC) with semfuse's kernels
  /// (perception/nhwc_kernels.hpp) for every layer but the depth-wise 3x3s whose channels
  /// fill whole vectors and the reinforcement's 3 -> 3 (LibTorch's).
  bool reference_ops = false;
  /// LibTorch intra-op threads in forward(); <= 0 leaves the calling thread's setting alone.
  /// The backend uses 1: the pipeline runs one network call per camera thread, and more
  /// threads per call oversubscribe the cores the LiDAR network needs.
  int threads = 0;
};

/// The network built from a state dict: every tensor is taken by name with its shape checked
/// against width `width` and `classes` output classes; a missing tensor, one of another
/// shape (a file of another width), or one the network does not use is a core::FileError
/// naming the file and the tensor.
class EspNetV2 {
 public:
  EspNetV2(const io::StateDict& weights, double width, int classes, EspNetV2Options options = {});
  ~EspNetV2();
  EspNetV2(EspNetV2&&) noexcept;
  EspNetV2& operator=(EspNetV2&&) noexcept;

  /// Class scores (logits), 1 x classes x H/2 x W/2, row-major floats, for a 1 x 3 x H x W
  /// normalised RGB input (H, W multiples of kEspNetV2Stride; std::invalid_argument otherwise).
  std::vector<float> forward(const float* input, int height, int width) const;
  /// The same into `out` (classes * H/2 * W/2 floats).
  void forward(const float* input, int height, int width, float* out) const;
  double width() const;
  int classes() const;
  /// Tensors read from the state dict (526 for every width of the Cityscapes files).
  int tensorsLoaded() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// One stride-1 EESP unit (residual, PReLU at the end) alone on a 1 x C x H x W input, its
/// tensors under `prefix` in `weights` (e.g. "base_net.level3.0"), receptive-field limit
/// `r_lim`: for checking the block against hand arithmetic.
std::vector<float> runEespUnit(const io::StateDict& weights, const std::string& prefix, int channels, int r_lim,
                               const std::vector<float>& input, int height, int width);

/// The InferenceBackend of an ESPNetv2 state-dict file (ModelFormat::kEspNetV2): reads and
/// checks the file (core::FileError naming it and the tensor at fault).
std::unique_ptr<InferenceBackend> openEspNetV2Backend(const std::filesystem::path& weights, double width, int classes,
                                                      EspNetV2Options options = {});

}  // namespace semfuse::perception
