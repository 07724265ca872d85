#pragma once
/// Labelled LiDAR scans for training and validating the LiDAR network (paper Sec. 3.2 and
/// 3.5), read from the SemanticKITTI layout (`ROOT/sequences/NN/velodyne/*.bin` and
/// `labels/*.label`), and their augmentation.
///
/// Label encodings: "semfuse" (what `semfuse export-kitti` writes: semantic = class id + 1,
/// 0 = unlabelled) or "semantickitti" (raw SemanticKITTI ids, mapped by the label space's
/// "semantickitti" table). Points without a class are ignored by the loss and the metrics.

#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "semfuse/core/label_space.hpp"
#include "semfuse/core/point_cloud.hpp"
#include "semfuse/perception/range_image_input.hpp"

namespace semfuse::learning {

enum class LabelEncoding { kSemfuse, kSemanticKitti };
/// "semfuse" or "semantickitti"; std::invalid_argument otherwise.
LabelEncoding parseLabelEncoding(const std::string& name);

/// One part of a dataset: some sequences of one SemanticKITTI-layout folder, or a semfuse
/// sequence (a folder with sequence.yaml: its first LiDAR's scans with their ground truth).
struct DatasetSource {
  std::filesystem::path root;
  std::vector<std::string> sequences;  ///< e.g. {"00", "01"}; empty: every folder in root/sequences
  LabelEncoding encoding = LabelEncoding::kSemfuse;  ///< SemanticKITTI layout only
  std::size_t every = 1;               ///< use every n-th scan
  std::size_t first = 0, last = 0;     ///< scan index range within each sequence, last 0 = to the end
  /// At most this many scans of the source (after first, last and every), evenly spaced
  /// over them; 0: all. Sets the proportions of a dataset mix (the paper retrains on source,
  /// virtual and pseudo-labelled scans in comparable amounts).
  std::size_t scans = 0;
  /// Each scan of the source this many times an epoch (each time augmented anew): a few
  /// precious scans, such as pseudo-labelled real ones among thousands of simulated ones,
  /// weigh more without being copied in memory.
  std::size_t repeat = 1;
  /// false: the scans alone, their labels neither read nor needed (a real recording without
  /// ground truth, for adaptBatchNorm); the scans come without labels.
  bool labelled = true;
};

/// The `scans` limit: `count` evenly spaced indices into n items (all when count is 0 or >= n).
std::vector<std::size_t> evenlySpaced(std::size_t n, std::size_t count);

/// A scan in the sensor frame with one class per point in cloud.labels (kUnknownClass:
/// ignored).
struct LabelledScan {
  core::PointCloud cloud;
  std::string name;  ///< "root/sequences/NN/velodyne/NNNNNN.bin", for messages
  std::size_t repeat = 1;  ///< draws an epoch (DatasetSource::repeat)
};

class ScanDataset {
 public:
  /// Reads every scan and its labels. Throws core::FileError naming the file for a missing
  /// or malformed one (a scan without its .label, sizes that differ, an id the mapping does
  /// not know), so that a training run never silently learns from a broken set.
  static ScanDataset load(const std::vector<DatasetSource>& sources, const core::LabelSpace& space,
                          const std::function<void(std::size_t, std::size_t)>& progress = {});
  ScanDataset() = default;
  explicit ScanDataset(std::vector<LabelledScan> scans, std::size_t num_classes);

  std::size_t size() const { return scans_.size(); }
  bool empty() const { return scans_.empty(); }
  const LabelledScan& operator[](std::size_t i) const { return scans_[i]; }
  std::size_t numClasses() const { return num_classes_; }
  /// An epoch's draws, unshuffled: every scan's index `repeat` times.
  std::vector<std::size_t> draws() const;
  /// Share of the labelled points in each class, over an epoch's draws.
  std::vector<double> classFrequencies() const;
  /// The LiDAR's projection (with its beam table) when the scans come from semfuse
  /// sequences of one sensor model; empty for the SemanticKITTI layout, which stores none.
  const std::optional<geometry::SphericalProjectionConfig>& sensorProjection() const { return sensor_projection_; }
  std::string sensorModel() const { return sensor_model_; }

 private:
  std::vector<LabelledScan> scans_;
  std::size_t num_classes_ = 0;
  std::optional<geometry::SphericalProjectionConfig> sensor_projection_;
  std::string sensor_model_;
};

/// Augmentation of a scan in 3D before projection, as SalsaNext trains: rotation about the
/// sensor's z axis, mirror flips, translation, scaling and point dropout. Magnitudes are
/// limits of uniform draws; 0 switches a part off.
struct AugmentConfig {
  double rotation_deg = 180.0;     ///< yaw in [-r, r]
  double flip_probability = 0.5;   ///< mirror y (left-right), independently x (front-back)
  double translate_xy_m = 0.5;     ///< each of x, y in [-t, t]
  double translate_z_m = 0.1;
  double scale = 0.05;             ///< factor in [1 - s, 1 + s]
  double dropout_max = 0.1;        ///< a share in [0, d] of the points is dropped
  /// Domain randomisation for real sensors (off by default): roll and pitch each in [-t, t]
  /// (a real car's LiDAR rides tilted, and real roads slope), and the intensity scaled by
  /// a factor in [1 - g, 1 + g] (a real sensor's remission calibration is not the simulator's).
  double tilt_deg = 0.0;
  double intensity_gain = 0.0;
  /// Fields a real file may lack, each dropped from a whole scan with this probability (off
  /// by default): the remission (SemanticKITTI samples without it store 0 for every point)
  /// and the beams (a file whose point order does not give them: rows then come by
  /// elevation, with the empty and doubled rows of a real sensor's laser offsets).
  double missing_intensity_probability = 0.0;
  double missing_rings_probability = 0.0;
  /// Throws std::invalid_argument naming the field.
  void validate() const;
  static AugmentConfig none();
};

/// Augments a copy of `scan` (positions, intensity, labels stay aligned).
core::PointCloud augment(const core::PointCloud& scan, const AugmentConfig& config, std::mt19937_64& rng);

/// A network input with its label image: the class of the point that won each pixel,
/// -1 where there is none or it is unlabelled.
struct TrainingSample {
  perception::RangeInput input;
  std::vector<std::int64_t> labels;  ///< H x W
};
TrainingSample makeSample(const core::PointCloud& cloud, const perception::RangeImagePipeline& pipeline);

}  // namespace semfuse::learning
