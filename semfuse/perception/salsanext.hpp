#pragma once
/// SalsaNext in LibTorch (Cortinhal, Tzelepis, Aksoy 2020; the LiDAR network of paper
/// Sec. 3.2). This header includes LibTorch: only the translation units that build, train
/// or run the network include it (perception/lidar_segmenter.cpp, learning/trainer.cpp).
///
///   x (C_in x H x W)
///   -> 3 contextual residual blocks (1x1, 3x3, 3x3 dilated 2)                      b
///   -> 4 dilated residual blocks with Dropout2d and 3x3 average pooling   2b 4b 8b 8b
///   -> 1 dilated residual block without pooling                                    8b
///   -> 4 up-blocks: PixelShuffle(2), concatenation with the encoder's skip,
///      3x3, 3x3 dilated, 2x2 dilated convolutions, 1x1 fusion      4b 4b 2b b
///   -> 1x1 convolution to the class logits
/// Every convolution is followed by LeakyReLU and (except the block inputs) BatchNorm, as
/// in the original. H and W must be multiples of 16.

#include <torch/script.h>
#include <torch/torch.h>

#include <filesystem>
#include <optional>
#include <string>

#include "semfuse/perception/lidar_segmenter.hpp"

namespace semfuse::perception {

/// Kernel, padding and dilation of one convolution: shared by the module constructors and
/// the TorchScript export, so both always describe the same network.
struct ConvSpec {
  int kernel, padding, dilation;
};

class ResContextBlockImpl : public torch::nn::Module {
 public:
  static constexpr ConvSpec kConv1{1, 0, 1}, kConv2{3, 1, 1}, kConv3{3, 2, 2};
  ResContextBlockImpl(int in, int out);
  torch::Tensor forward(const torch::Tensor& x);

 private:
  torch::nn::Conv2d conv1_{nullptr}, conv2_{nullptr}, conv3_{nullptr};
  torch::nn::BatchNorm2d bn1_{nullptr}, bn2_{nullptr};
};
TORCH_MODULE(ResContextBlock);

/// The encoder block; with pooling, forward returns {dropout + pool, pre-pool skip}.
class ResBlockImpl : public torch::nn::Module {
 public:
  static constexpr ConvSpec kConv1{1, 0, 1}, kConv2{3, 1, 1}, kConv3{3, 2, 2}, kConv4{2, 1, 2}, kConv5{1, 0, 1};
  ResBlockImpl(int in, int out, double dropout, bool pooling, bool use_dropout);
  std::pair<torch::Tensor, torch::Tensor> forward(const torch::Tensor& x);
  bool pooling() const { return pooling_; }

 private:
  bool pooling_, use_dropout_;
  torch::nn::Conv2d conv1_{nullptr}, conv2_{nullptr}, conv3_{nullptr}, conv4_{nullptr}, conv5_{nullptr};
  torch::nn::BatchNorm2d bn1_{nullptr}, bn2_{nullptr}, bn3_{nullptr}, bn4_{nullptr};
  torch::nn::Dropout2d dropout_{nullptr};
};
TORCH_MODULE(ResBlock);

class UpBlockImpl : public torch::nn::Module {
 public:
  static constexpr ConvSpec kConv1{3, 1, 1}, kConv2{3, 2, 2}, kConv3{2, 1, 2}, kConv4{1, 0, 1};
  UpBlockImpl(int in, int out, double dropout, bool use_dropout);
  torch::Tensor forward(const torch::Tensor& x, const torch::Tensor& skip);

 private:
  bool use_dropout_;
  torch::nn::Conv2d conv1_{nullptr}, conv2_{nullptr}, conv3_{nullptr}, conv4_{nullptr};
  torch::nn::BatchNorm2d bn1_{nullptr}, bn2_{nullptr}, bn3_{nullptr}, bn4_{nullptr};
  torch::nn::Dropout2d dropout_{nullptr};
};
TORCH_MODULE(UpBlock);

class SalsaNextImpl : public torch::nn::Module {
 public:
  explicit SalsaNextImpl(const SalsaNextConfig& config);
  /// N x C_in x H x W -> N x classes x H x W logits (the soft-max is left to the loss and
  /// the back-projection).
  torch::Tensor forward(const torch::Tensor& x);
  const SalsaNextConfig& config() const { return config_; }

 private:
  SalsaNextConfig config_;
  ResContextBlock cntx1_{nullptr}, cntx2_{nullptr}, cntx3_{nullptr};
  ResBlock res1_{nullptr}, res2_{nullptr}, res3_{nullptr}, res4_{nullptr}, res5_{nullptr};
  UpBlock up1_{nullptr}, up2_{nullptr}, up3_{nullptr}, up4_{nullptr};
  torch::nn::Conv2d logits_{nullptr};
};
TORCH_MODULE(SalsaNext);

/// The network's TorchScript source in eval mode (BatchNorm with running statistics, no
/// dropout), over parameters named as in named_parameters() with '.' replaced by '_'.
std::string salsaNextTorchScriptSource(const SalsaNextConfig& config);

/// Checkpoint I/O (a torch::serialize archive with keys "semfuse_checkpoint" = 1,
/// "config" (JSON), "model", and optionally "optimizer" and "train_state" (JSON)).
void writeCheckpoint(const std::filesystem::path& path, SalsaNext& net, const LidarModelConfig& config,
                     torch::optim::Optimizer* optimizer = nullptr, const std::string& train_state_json = "");
/// The configuration alone; throws core::FileError naming the file.
LidarModelConfig readCheckpointConfig(const std::filesystem::path& path);
/// Weights into `net` (built from the checkpoint's config), and the optimiser state and
/// training state when asked; throws core::FileError naming the file and the part.
void readCheckpoint(const std::filesystem::path& path, SalsaNext& net, torch::optim::Optimizer* optimizer = nullptr,
                    std::string* train_state_json = nullptr);

/// Fine-tuning's start: the weights of checkpoint `init` into `net` (built from `config`).
/// Width and classes must match. The input channels may differ (the paper retrains the
/// pretrained network without the intensity channel): the first layer's weights are copied
/// for each channel both have, matched by name, and a channel the checkpoint lacks keeps its
/// random initialisation; every other tensor is copied whole. Throws core::FileError naming
/// the file and the tensor that does not fit.
void initFromCheckpoint(const std::filesystem::path& init, const LidarModelConfig& config, SalsaNext& net);

struct LidarSegmenter::Impl {
  LidarModelConfig config;
  RangeImagePipeline pipeline;
  mutable SalsaNext net{nullptr};  ///< the C++ module (checkpoints, created models)
  mutable std::optional<torch::jit::Module> script;  ///< or a TorchScript module
  explicit Impl(LidarModelConfig c) : config(std::move(c)), pipeline(config.input) {}
  /// Runs the network on an N x C x H x W batch (eval mode, inference mode); the logits come
  /// back in channels-last memory (contiguous() before reading them as NCHW).
  torch::Tensor run(const torch::Tensor& batch) const;
};

/// The planar input as a 1 x C x H x W tensor that shares the memory of `input`.
torch::Tensor inputTensor(const RangeInput& input);

}  // namespace semfuse::perception
