#pragma once
/// The LiDAR network's jobs (paper Sec. 3.2): training from a run description, point-wise
/// evaluation on labelled scans, one scan through the network, and the perception of an
/// offline job on a sequence. Real scan files (KITTI .bin with SemanticKITTI labels, Ouster pcap)
/// are read here too.

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "semfuse/eval/report.hpp"
#include "semfuse/learning/calibration.hpp"
#include "semfuse/learning/train_config.hpp"
#include "semfuse/learning/trainer.hpp"
#include "semfuse/perception/lidar_segmenter.hpp"
#include "semfuse/perception/sequence_perception.hpp"
#include "semfuse/sim/error_models.hpp"
#include "semfuse/workflows/feedback.hpp"
#include "semfuse/workflows/run_and_evaluate.hpp"

namespace semfuse::workflows {

/// "512x64 (beam table), norm range 12.3±8.1 ...": the input a network runs with.
std::string describeLidarInput(const perception::RangeInputConfig& input);

/// Reads the scans of `sources` ("reading <what>" progress).
learning::ScanDataset loadScanSet(const std::vector<learning::DatasetSource>& sources, const core::LabelSpace& space,
                                  const std::string& what, const Feedback& feedback = {});

/// `semfuse train`: reads the data, fills `norm: auto`, trains ("epoch i/n" progress),
/// writes OUT/report.md and returns it (Markdown; `title` names the run in it).
std::string trainLidarNetwork(learning::TrainSetup& setup, const core::LabelSpace& space, const std::string& title,
                              const Feedback& feedback = {});

/// The perception of an offline job on a sequence: the simulator's error models, with the
/// LiDAR network `choice` names (if any) in place of the simulated LiDAR model, its input set
/// to the sequence's LiDAR `lidar` (empty: the first). Says which LiDAR distribution is used.
class OfflinePerception {
 public:
  OfflinePerception(const io::Sequence& sequence, const core::LabelSpace& space, const LidarModelChoice& choice,
                    const Feedback& feedback = {}, const std::string& lidar = "");
  OfflinePerception(const OfflinePerception&) = delete;
  OfflinePerception& operator=(const OfflinePerception&) = delete;
  const perception::SequencePerception& get() const;

 private:
  sim::SimulatedPerception simulated_;
  std::optional<perception::LidarSegmenter> network_;
  std::optional<perception::NetworkPerception> networks_;
};

/// A real scan file: a KITTI .bin (with its SemanticKITTI .label mapped to the label space
/// when `labels` is given; no projection, the format stores none) or an Ouster .pcap with
/// its metadata JSON (the first complete frame, and the sensor's projection).
struct ScanFile {
  core::PointCloud cloud;
  std::optional<geometry::SphericalProjectionConfig> projection;
};
ScanFile loadScanFile(const std::filesystem::path& input, const std::string& metadata, const std::string& labels,
                      const core::LabelSpace& space);

struct LidarEvalOptions {
  LidarModelChoice model;
  std::vector<learning::DatasetSource> data;
  bool knn = false;           ///< RangeNet++ kNN refinement of the back-projection
  int views = 1;              ///< test-time augmentation: LidarSegmenter::segment's views
  std::string name = "model";  ///< the column in the report
  std::string out;            ///< iou.md, iou.csv and metrics.json here (empty: none)
};
/// `semfuse eval-lidar`: point-wise IoU of a network on labelled scans ("segmenting" progress).
eval::IouResult evaluateLidarNetwork(const LidarEvalOptions& options, const core::LabelSpace& space, const Feedback& feedback = {});

struct BatchNormAdaptOptions {
  /// A checkpoint (a TorchScript file has its BatchNorm folded away); with `norm`, the adapted
  /// input statistics are applied first and kept in the adapted checkpoint.
  LidarModelChoice model;
  std::vector<learning::DatasetSource> data;  ///< unlabelled scans of the target domain (their labels are not read)
  std::string out;    ///< the adapted checkpoint; must not be the model itself
  int threads = 0;    ///< LibTorch threads (0: all cores)
};

/// `semfuse adapt-bn`: learning::adaptBatchNorm on the scans of `data` ("adapting" progress).
learning::BatchNormAdaptation adaptLidarBatchNorm(const BatchNormAdaptOptions& options, const core::LabelSpace& space,
                                                  const Feedback& feedback = {});

struct CalibrateOptions {
  /// A checkpoint; with `norm`, the adapted input statistics are applied first and kept in
  /// the calibrated checkpoint.
  LidarModelChoice model;
  /// Labelled scans the network was not trained on: pseudo-labels do (a held-out flight's
  /// camera-only map, Sec. 3.5), no ground truth is needed.
  std::vector<learning::DatasetSource> data;
  std::size_t max_samples = 500'000;   ///< labelled points used, spread over the scans
  double temperature = 0.0;            ///< > 0: written as it is, nothing fitted (`data` must be empty)
  std::string out;                     ///< the calibrated checkpoint; must not be the model itself
};

/// `semfuse calibrate-lidar`: learning::fitTemperature on the network's output on `data`,
/// the temperature written into a copy of the checkpoint ("calibrating" progress). With a
/// given temperature, only the copy is written (TemperatureFit::samples 0).
learning::TemperatureFit calibrateLidarNetwork(const CalibrateOptions& options, const core::LabelSpace& space,
                                               const Feedback& feedback = {});

struct SegmentOptions {
  LidarModelChoice model;
  std::string input, metadata, labels;  ///< a scan file (loadScanFile) ...
  std::string sequence;                 ///< ... or a sequence's scan
  std::size_t scan = 0;
  bool knn = false;
  int views = 1;  ///< as LidarEvalOptions
  std::string out;
};
/// The network for real scan files (a KITTI .bin, an Ouster pcap): `semfuse segment`'s
/// default (docs/lidar.md, "Label propagation from real camera images").
constexpr const char* kRealScanModel = "models/lidar/real_labelprop_hdl64/best.pt";

struct SegmentResult {
  std::size_t points = 0, without_pixel = 0;
  std::vector<double> predicted_share;  ///< per class, of the points with a pixel
  std::optional<eval::ConfusionMatrix> truth;  ///< against the scan's labels, when it has them
  std::vector<std::filesystem::path> written;  ///< OUT/STEM_pred.{png,ply,json}
};
/// `semfuse segment`: one scan through the network; the class image, the PLY with
/// probabilities and a JSON summary. Without a model, a real scan file takes kRealScanModel
/// (a sequence's scan needs one named).
SegmentResult segmentScan(const SegmentOptions& options, const core::LabelSpace& space, const Feedback& feedback = {});

}  // namespace semfuse::workflows
