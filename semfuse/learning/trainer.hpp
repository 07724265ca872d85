#pragma once
/// Training of the LiDAR network (paper Sec. 3.2; SalsaNext's recipe): weighted
/// cross-entropy plus the Lovász-softmax loss, Adam or SGD with linear warm-up and a cosine
/// schedule, 3D augmentation, mini-batches with gradient accumulation, class weights from
/// the class frequencies, validation mIoU after every epoch, checkpoints with resume,
/// deterministic seeds, and a CSV log. Header without LibTorch.

#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "semfuse/eval/confusion_matrix.hpp"
#include "semfuse/learning/dataset.hpp"
#include "semfuse/perception/lidar_segmenter.hpp"

namespace semfuse::learning {

struct TrainConfig {
  perception::LidarModelConfig model;
  int epochs = 30;
  int batch_size = 8;          ///< samples per forward/backward pass
  int accumulate = 1;          ///< passes per optimiser step (effective batch = batch_size * accumulate <= 64)
  std::string optimizer = "adam";  ///< "adam" or "sgd"
  double learning_rate = 2e-3;     ///< peak, after warm-up
  double momentum = 0.9;           ///< SGD momentum (Adam: beta1)
  double weight_decay = 1e-4;
  double warmup_epochs = 1.0;      ///< linear warm-up from 0, then cosine decay to min_lr_ratio * peak
  double min_lr_ratio = 0.01;
  double class_weight_epsilon = 1e-3;  ///< w_c = 1 / (f_c + eps), SalsaNext's weighting
  double lovasz_weight = 1.0;          ///< loss = wCE + lovasz_weight * Lovász-softmax
  AugmentConfig augment;
  std::uint64_t seed = 1;
  int threads = 0;                     ///< LibTorch threads (0: all cores)
  std::filesystem::path out_dir;       ///< checkpoints (last.pt, best.pt) and train_log.csv
  std::filesystem::path resume;        ///< a last.pt to continue from (same config)
  std::filesystem::path init_weights;  ///< a checkpoint whose weights start the training (fine-tuning)
  int stop_after_epoch = 0;            ///< > 0: stop after this epoch (a time-boxed session; resume later)
  /// Throws std::invalid_argument naming the field.
  void validate() const;
};

struct EpochRecord {
  int epoch = 0;                 ///< 1-based
  std::int64_t steps = 0;        ///< optimiser steps so far
  double learning_rate = 0.0;    ///< at the end of the epoch
  double loss = 0.0, wce = 0.0, lovasz = 0.0;  ///< means over the epoch's passes
  std::optional<double> val_miou, val_accuracy;  ///< point-wise, when a validation set is given
  double seconds = 0.0;
};

struct TrainProgress {
  int epoch = 0, epochs = 0;
  std::size_t sample = 0, samples = 0;
  double loss = 0.0;  ///< running mean over the epoch
};

struct TrainResult {
  std::vector<EpochRecord> epochs;  ///< including those of a resumed run's earlier part
  int best_epoch = 0;
  double best_val_miou = 0.0;
};

/// Trains; writes out_dir/last.pt after every epoch, out_dir/best.pt when validation mIoU
/// improves (or every epoch without a validation set) and appends to out_dir/train_log.csv.
TrainResult train(const TrainConfig& config, const ScanDataset& train_set, const ScanDataset* val_set,
                  const std::function<void(const TrainProgress&)>& progress = {});

/// The loss on one batch and one optimiser step (tests: a step lowers the loss).
struct StepLosses {
  double before = 0.0, after = 0.0;
};
StepLosses trainStepProbe(const TrainConfig& config, const ScanDataset& set, int steps);

/// What adaptBatchNorm changed.
struct BatchNormAdaptation {
  std::size_t scans = 0, layers = 0;
  double mean_shift = 0;  ///< the running means' mean |change|, in units of the source's standard deviation
  double std_ratio = 0;   ///< the running standard deviations' mean ratio, target / source
};

/// AdaBN (Li, Wang, Shi, Liu, Hou, "Revisiting Batch Normalization for Practical Domain
/// Adaptation", 2016): every BatchNorm layer's running mean and variance recomputed on
/// unlabelled scans of the target domain, every weight kept. It carries the paper's adapted
/// input statistics (Sec. 3.2: the target sensor's mean and deviation of z and intensity, no
/// label needed) from the input to every layer. Each scan is one forward pass as the network
/// sees it at inference (no augmentation, dropout off); the statistics are the mean over the
/// scans. `input`, when given, replaces the checkpoint's input (its adapted normalisation,
/// say) for the passes and in `out`. Writes `out` (no training state, atomically). Throws
/// std::invalid_argument for an empty set or one of another label space, core::FileError
/// naming an unreadable model.
BatchNormAdaptation adaptBatchNorm(const std::filesystem::path& model, const ScanDataset& scans, const std::filesystem::path& out,
                                   const perception::RangeInputConfig* input = nullptr, int threads = 0,
                                   const std::function<void(std::size_t, std::size_t)>& progress = {});

/// The Lovász-softmax loss (Berman et al. 2018) of probabilities P x C against labels
/// (-1 ignored), over the classes present; exposed for its closed-form test.
double lovaszSoftmax(const std::vector<float>& probs, const std::vector<std::int64_t>& labels, std::size_t classes);

/// Point-wise confusion of a segmenter on a labelled set: every point of every scan (also
/// those that lost the z-buffer) against its label; points without a pixel (outside the
/// network's FoV or range limits) count as misses. views: LidarSegmenter::segment's.
eval::ConfusionMatrix evaluateSegmenter(const perception::LidarSegmenter& segmenter, const ScanDataset& set,
                                        const perception::KnnConfig& knn = {},
                                        const std::function<void(std::size_t, std::size_t)>& progress = {}, int views = 1);

}  // namespace semfuse::learning
