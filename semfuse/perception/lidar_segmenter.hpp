#pragma once
/// The LiDAR segmentation network for the pipeline (paper Sec. 3.2): SalsaNext in LibTorch
/// behind a header without LibTorch, so that only the few translation units that build or
/// run the network compile LibTorch's headers.
///
/// A model file is either a semfuse checkpoint (`semfuse train` writes them: weights,
/// network and input configuration, label names, optionally the optimiser state) or a
/// TorchScript module (`semfuse export-torchscript`, or one exported from PyTorch) that
/// carries the same configuration as its string attribute `semfuse_config`.

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "semfuse/core/point_cloud.hpp"
#include "semfuse/perception/range_image_input.hpp"

namespace semfuse::perception {

/// SalsaNext (Cortinhal et al. 2020) with a width multiplier: the base width 32 is scaled
/// (rounded to an even number, at least 4) and every stage keeps the original ratios
/// (32, 64, 128, 256, 256 in the encoder).
struct SalsaNextConfig {
  int in_channels = 5;
  int classes = 15;
  double width = 1.0;     ///< 1 = the original; 0.5 and 0.25 are the lighter variants
  double dropout = 0.2;   ///< Dropout2d rate of the encoder and decoder blocks
  int baseChannels() const;
  /// Throws std::invalid_argument naming the field.
  void validate() const;
};

/// Everything a model needs besides its weights.
struct LidarModelConfig {
  SalsaNextConfig net;
  RangeInputConfig input;
  std::vector<std::string> class_names;  ///< one per output class
  /// The soft-max temperature T of the outputs: a point's class distribution is
  /// softmax(z / T) of the logits z (Eq. 2 with T = 1). Temperature scaling (Guo, Pleiss, Sun,
  /// Weinberger, "On Calibration of Modern Neural Networks", 2017) fits T > 1 to a network
  /// that is more confident than it is right, so that Bayes' rule (Eq. 3) and the map's sum of
  /// log-probabilities (Eq. 14) weigh its evidence against the cameras' as it deserves. The
  /// arg-max of each point is unchanged. `semfuse calibrate-lidar` fits it.
  double temperature = 1.0;
  /// Throws std::invalid_argument when the parts disagree (channels, classes).
  void validate() const;
};

/// The configuration as JSON text (stored inside checkpoints and TorchScript files) and
/// back; fromJson throws std::invalid_argument naming the field.
std::string toJson(const LidarModelConfig& config);
LidarModelConfig lidarModelConfigFromJson(const std::string& json);

/// LibTorch runs on one thread unless told; glibc's malloc returns the large activation
/// buffers to the system after every forward pass and faults them in again, which makes
/// timings swing by 2x. Sets the thread count (0: the environment's SEMFUSE_TORCH_THREADS,
/// else all cores), OpenBLAS to one thread (LibTorch parallelises around it), and raises
/// glibc's mmap and trim thresholds once per process. LibTorch's OpenMP thread count holds
/// for the calling thread: call it on the thread that runs the network.
void configureTorchRuntime(int threads);

class LidarSegmenter;

/// A network ready for a sensor: loaded (LidarSegmenter::load), its input moved to `sensor`'s
/// projection (RangeInputConfig::forSensor; nullptr: the network's own) and, given
/// `norm_file` (a semfuse lidar-stats YAML), the statistics of the channels in `adapt`
/// ("z,intensity") replaced by the file's (the paper's adaptation to the OS0-128). Sets up
/// LibTorch's runtime with configureTorchRuntime(0) first.
LidarSegmenter loadLidarNetwork(const std::filesystem::path& path, const geometry::SphericalProjectionConfig* sensor,
                                const std::filesystem::path& norm_file = {}, const std::string& adapt = "z,intensity");

struct LidarSegmentStats {
  std::size_t points = 0;
  std::size_t without_pixel = 0;  ///< outside the FoV or range limits: uniform distribution
  double forward_ms = 0.0;        ///< the network alone
  double total_ms = 0.0;          ///< projection, network and back-projection
};

class LidarSegmenter {
 public:
  /// A randomly initialised network (benchmarks, tests, the start of training).
  static LidarSegmenter create(const LidarModelConfig& config, std::uint64_t seed = 0);
  /// A network of `config` that starts from the weights of checkpoint `init` (fine-tuning):
  /// same width and classes; the input channels may differ, see initFromCheckpoint.
  static LidarSegmenter createFrom(const LidarModelConfig& config, const std::filesystem::path& init, std::uint64_t seed = 0);
  /// A checkpoint or a TorchScript file. Throws core::FileError naming the file when it
  /// cannot be read or is neither, or when its configuration is invalid.
  static LidarSegmenter load(const std::filesystem::path& path);

  LidarSegmenter(LidarSegmenter&&) noexcept;
  LidarSegmenter& operator=(LidarSegmenter&&) noexcept;
  ~LidarSegmenter();

  const LidarModelConfig& config() const;
  const RangeImagePipeline& pipeline() const;
  bool isTorchScript() const;
  std::size_t numParameters() const;

  /// Runs the same network on another sensor or normalisation (the paper applies the
  /// source-trained network to the OS0-128 with adapted z and intensity statistics).
  /// Throws std::invalid_argument when the channels differ from the network's or the image
  /// is not a multiple of 16.
  void setInput(const RangeInputConfig& input);
  /// Sets LidarModelConfig::temperature (kept by save and exportTorchScript). Throws
  /// std::invalid_argument unless it is finite and positive.
  void setTemperature(double temperature);

  /// Network scores for one prepared input: C x H x W logits, planar. Throws
  /// std::invalid_argument when the input's channel count or size does not fit the model.
  std::vector<float> forward(const RangeInput& input) const;
  /// Segments a cloud in the sensor frame: every point gets the class log-probabilities of
  /// the network (initLogProbs + back-projection, optionally kNN-refined).
  /// views > 1: test-time augmentation. The cloud is segmented also as the training's flips
  /// showed it (2: mirrored in y; 4: and in x, and in both, a half turn), and each point's
  /// class probabilities are averaged over the views. Throws std::invalid_argument for a
  /// views other than 1, 2 or 4. with_pixel (if given): per point, whether it had a pixel.
  LidarSegmentStats segment(core::PointCloud& cloud_L, const KnnConfig& knn = {}, int views = 1,
                            std::vector<bool>* with_pixel = nullptr) const;

  /// Writes the weights and configuration as a semfuse checkpoint (atomically).
  void save(const std::filesystem::path& path) const;
  /// Writes an eval-mode TorchScript module with the same outputs (atomically); loadable
  /// here and by PyTorch's torch.jit.load. Not available for a TorchScript-loaded model.
  void exportTorchScript(const std::filesystem::path& path) const;

  /// The LibTorch side (perception/salsanext.hpp): training builds segmenters that share
  /// the network it trains, for validation.
  struct Impl;
  explicit LidarSegmenter(std::unique_ptr<Impl> impl);
  Impl& impl() const { return *impl_; }

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace semfuse::perception
