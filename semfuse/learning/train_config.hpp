#pragma once
/// A training run as a YAML file (`semfuse train --config FILE`). Every key is optional
/// except `train`; an unknown key is an error naming it. Paths are relative to the current
/// folder. config/train/*.yaml are the runs behind the committed models.
///
///   model:   {width: 0.25, dropout: 0.2, channels: [range, x, y, z, intensity]}
///   input:
///     projection: {width: 512, height: 64, fov_up_deg: 2.0, fov_down_deg: 24.9,
///                  min_range_m: 0, max_range_m: 120}     # or  sequence: DIR (its beam table)
///     subsample: 1
///     norm: auto            # statistics of the training set, or a `semfuse lidar-stats` YAML
///   train:   [{root: DIR, sequences: ["00", "01"], encoding: semfuse, every: 1, first: 0, last: 0,
///              scans: 0}]   # scans: at most this many, evenly spaced (the proportions of a mix)
///   val:     [...]          # the same form; optional
///   epochs: 30, batch_size: 8, accumulate: 1, optimizer: adam, learning_rate: 0.002,
///   momentum: 0.9, weight_decay: 0.0001, warmup_epochs: 1, min_lr_ratio: 0.01,
///   class_weight_epsilon: 0.001, lovasz_weight: 1, seed: 1, threads: 0
///   augment: {rotation_deg: 180, flip_probability: 0.5, translate_xy_m: 0.5,
///             translate_z_m: 0.1, scale: 0.05, dropout_max: 0.1}

#include <filesystem>
#include <string>
#include <vector>

#include "semfuse/core/label_space.hpp"
#include "semfuse/learning/dataset.hpp"
#include "semfuse/learning/trainer.hpp"

namespace YAML {
class Node;
}

namespace semfuse::learning {

struct TrainSetup {
  TrainConfig train;                    ///< out_dir and resume are the caller's
  std::vector<DatasetSource> train_data, val_data;
  bool norm_from_training_set = false;  ///< `norm: auto`: fill train.model.input.norm with normFromDataset
};

/// Reads and validates a training YAML; core::FileError naming the file and the key.
TrainSetup loadTrainSetup(const std::filesystem::path& path, const core::LabelSpace& space);

/// Reads an `augment:` map (rotation_deg, flip_probability, translate_xy_m, translate_z_m,
/// scale, dropout_max; keys not given keep `out`'s values) at `where` of `file`; an unknown key
/// or a bad value is a core::FileError naming it. Other YAML files with an augmentation
/// (the experiment's recipe) read it here too.
void readAugmentConfig(const YAML::Node& node, const std::string& where, const std::filesystem::path& file, AugmentConfig& out);
/// The same fields as a JSON object with the same keys (a cached training's record of its
/// recipe).
std::string augmentJson(const AugmentConfig& config);

/// Channel statistics over every `every`-th scan of a set (the source-domain normalisation).
std::vector<perception::ChannelNorm> normFromDataset(const ScanDataset& set, const perception::RangeInputConfig& input,
                                                     std::size_t every = 10);

}  // namespace semfuse::learning
