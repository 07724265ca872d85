#pragma once
/// The label-propagation ablation of the paper's Table 5 in the simulator, with its Tables 4
/// and 6 (`semfuse experiment labelprop`), end to end and resumable:
///   1. data: UAV flights for label propagation, held-out flights of other seeds with their
///      ground-truth voxel maps, a tilted car drive for the virtual scans, the source drives;
///   2. pseudo-labels of the label-propagation flights from the camera-only map, the fused
///      map and single scans (propagateLabels), and virtual scans of the target sensor
///      (labelprop::writeVirtualScans, the Paris-CARLA-3D step);
///   3. one retraining of the source network per arm (learning::train), from the source
///      weights, with and without the intensity channel (or, for an AdaBN arm, the source
///      network's BatchNorm statistics from the target scans);
///   4. every network in the online pipeline over the held-out flights (runAndEvaluate): the
///      point-vs-map IoU of its LiDAR-only and fused clouds, and its map against the map.
/// Every step's output is cached in OUT: a run that stops goes on where it stopped (a
/// training from its last epoch). The arms, the sizes of each mode and the retraining recipe
/// come from a YAML file (config/experiments/labelprop.yaml).

#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "semfuse/eval/confusion_matrix.hpp"
#include "semfuse/learning/dataset.hpp"
#include "semfuse/workflows/feedback.hpp"
#include "semfuse/workflows/label_propagation.hpp"

namespace semfuse::workflows {

/// A simulated world and its seed, written "campus-6".
struct WorldSeed {
  std::string world;
  std::uint64_t seed = 1;
  std::string name() const { return world + "-" + std::to_string(seed); }
};

/// The sizes of one mode.
struct ExperimentSizes {
  double flight_s = 30, drive_s = 30, source_drive_s = 30;
  std::vector<WorldSeed> lp_flights, held_out, source_drives;
  std::size_t virtual_every = 2, stats_every = 5;
  int epochs = 5;
  int repeats = 1;  ///< trainings of each repeated arm, training seeds 1..repeats (mean ± spread)
  std::size_t source_scans = 200, virtual_scans = 150, pseudo_scans = 200;  ///< per part of the mix (pseudo: per flight)
};

/// One row of Table 5: what the network is trained on.
struct ExperimentArm {
  std::string id;
  std::optional<PseudoLabelSource> pseudo;  ///< none: no label propagation
  bool virtual_scans = false, intensity = true, trained = true;
  bool repeated = false;  ///< trained once per training seed (the mode's repeats), reported as mean ± spread
  /// Not trained: the source network with its BatchNorm statistics recomputed on the
  /// label-propagation flights' scans (learning::adaptBatchNorm, AdaBN; no label used), after
  /// the adapted input statistics. Not in the paper.
  bool adabn = false;
  /// Another trained arm whose network (of the same training seed, or its only one) this arm
  /// starts from instead of the source weights. With fused-map pseudo-labels, the fused map
  /// is that network's (with the cameras): a round of self-training. Not in the paper.
  std::string init;
  int epochs = 0;  ///< > 0: this arm's schedule instead of the full mode's (and --epochs); the quick mode's stays
  double min_confidence = 0.8;  ///< of the pseudo-labels (the paper's 80 %; Sec. 3.5)
  int subsample = 0;      ///< columns of the target projection kept (1: 1024 of the OS0-128's); 0: the recipe's
  double paper_miou = 0;  ///< the paper's Table 5 (or Table 4), for the row it stands for
};

/// The retraining recipe shared by the arms.
struct ExperimentTraining {
  int subsample = 2;
  int batch_size = 8;
  double learning_rate = 2e-3, warmup_epochs = 0.5;
  learning::AugmentConfig augment;
};

struct ExperimentConfig {
  std::vector<ExperimentArm> arms;  ///< in the paper's order; the first is the source arm
  std::map<std::string, ExperimentSizes> modes;  ///< "full", "quick"
  WorldSeed virtual_drive{"campus", 6};
  double virtual_drive_tilt_deg = 30;
  ExperimentTraining training;
};

/// Reads and checks the YAML; a core::FileError names the file and the key.
ExperimentConfig loadExperimentConfig(const std::filesystem::path& path);

struct ExperimentOptions {
  std::string out = "data/experiment-labelprop";
  std::string config = "config/experiments/labelprop.yaml";
  bool quick = false;
  std::string source_model;
  std::string source_data;        ///< empty: simulated into OUT/source
  std::vector<std::string> arms;  ///< empty: all; the source arm always
  int epochs = 0;                 ///< > 0: instead of the mode's
  int repeats = 0;                ///< > 0: instead of the mode's repeats
  int threads = 0;                ///< LibTorch threads for training (0: all cores)
  /// RangeNet++'s kNN vote in every network's back-projection on the held-out flights. The
  /// trainings are shared with the run without it; its evaluations go to OUT/eval-knn and its
  /// tables to results-knn.md (.csv, metrics-knn.json), beside the plain run's.
  bool knn = false;
};

/// One trained network's results over the held-out flights (summed, as the paper averages
/// over its data).
struct ArmRun {
  explicit ArmRun(std::size_t classes, int seed = 1) : seed(seed), lidar_pvm(classes), fused_pvm(classes), lidar_pw(classes), map(classes) {}
  int seed = 1;  ///< the training seed
  eval::ConfusionMatrix lidar_pvm, fused_pvm, lidar_pw, map;  ///< point-vs-map LiDAR-only and fused, point-wise, map vs map
  std::vector<double> lidar_pvm_per_flight;
};

/// A mean over an arm's training seeds, with its spread.
struct MeanSpread {
  double mean = 0, sd = 0, min = 0, max = 0;  ///< sd: the sample standard deviation (0 for one run)
  std::size_t n = 0;
};
MeanSpread meanSpread(const std::vector<double>& values);

/// An arm's runs, one per training seed (one for an arm that is not repeated).
struct ArmResult {
  std::vector<ArmRun> runs;
  template <class F>
  MeanSpread over(F&& measure) const {
    std::vector<double> v;
    for (const auto& r : runs) v.push_back(measure(r));
    return meanSpread(v);
  }
  MeanSpread lidarPvm() const { return over([](const ArmRun& r) { return r.lidar_pvm.meanIou(); }); }
  MeanSpread map() const { return over([](const ArmRun& r) { return r.map.meanIou(); }); }
  /// The confusion matrices of every run summed (Table 4's per-class figures).
  eval::ConfusionMatrix pooled(eval::ConfusionMatrix ArmRun::*which) const;
};

struct ExperimentResults {
  explicit ExperimentResults(std::size_t classes)
      : camera_fov_points(classes), camera_map_full(classes), camera_map_fov(classes), source_map_full(classes) {}
  std::map<std::string, ArmResult> arms;
  eval::ConfusionMatrix camera_fov_points;  ///< the image projection, point-vs-map in the cameras' view
  eval::ConfusionMatrix camera_map_full, camera_map_fov, source_map_full;  ///< Table 6's maps
  std::string results_md;  ///< OUT/results.md (also results.csv, metrics.json)
};

/// Runs (or resumes) the experiment; says each step with its time.
ExperimentResults runLabelpropExperiment(const ExperimentOptions& options, const core::LabelSpace& space, const Feedback& feedback = {});

}  // namespace semfuse::workflows
