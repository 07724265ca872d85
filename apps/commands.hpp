#pragma once
/// Subcommands of the `semfuse` command. Each adds itself to the CLI11 app and runs in its
/// callback; errors propagate as exceptions to main(), which prints them.

#include <CLI/CLI.hpp>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "semfuse/core/label_space.hpp"
#include "semfuse/eval/map_eval.hpp"
#include "semfuse/eval/report.hpp"
#include "semfuse/learning/train_config.hpp"
#include "semfuse/pipeline/runtime.hpp"
#include "semfuse/perception/lidar_segmenter.hpp"
#include "semfuse/pipeline/scan_fusion.hpp"
#include "semfuse/workflows/run_and_evaluate.hpp"

namespace semfuse::apps {

struct GlobalOptions {
  std::string log_level = "info";
  std::string labels_path;  ///< empty: built-in semfuse15
};

void addInfoCommand(CLI::App& app, const GlobalOptions& global);
void addSimulateCommand(CLI::App& app, const GlobalOptions& global);
void addRunCommands(CLI::App& app, const GlobalOptions& global);
void addLabelpropCommand(CLI::App& app, const GlobalOptions& global);
void addVirtualScansCommand(CLI::App& app, const GlobalOptions& global);
/// `semfuse experiment labelprop`: the paper's Table 5 ablation with Tables 4 and 6.
void addExperimentCommand(CLI::App& app, const GlobalOptions& global);
/// `semfuse kitti-frame`, `semfuse thermal-detect`: real networks on real data.
void addRealDataCommands(CLI::App& app, const GlobalOptions& global);

/// `semfuse simulate`'s settings and the simulation itself (also run by `semfuse demo`).
struct SimulateOptions {
  std::string world = "campus";
  std::uint64_t seed = 1;
  std::string flight = "default";
  bool drive = false;
  double duration_s = 30.0;
  int lidar_columns = 1024;
  std::string out;
  bool no_gt_map = false;
  int threads = 0;
  int rgb_jpeg_quality = 95;
  bool rgb_png = false;
  std::size_t eval_stride = 10;
  double lidar_tilt_deg = 0;  ///< drives: the LiDAR rolled about the driving direction (Paris-CARLA-3D's tilted sensor)
};
void runSimulate(const SimulateOptions& o, const GlobalOptions& global);
/// `semfuse preview`: pictures of one frame of every sensor into `dir`; returns the files.
std::vector<std::filesystem::path> writePreview(const io::Sequence& seq, std::size_t frame, const std::filesystem::path& dir,
                                                const core::LabelSpace& space);
/// `semfuse lidar-stats`: the input statistics of a sequence's first LiDAR over every
/// `every`-th scan as normalisation YAML, written to `out` when given; returns the YAML.
std::string lidarStatsYaml(const std::string& sequence, std::size_t every, int subsample, const std::string& out);
void addPreviewCommand(CLI::App& app, const GlobalOptions& global);
void addExportKittiCommand(CLI::App& app, const GlobalOptions& global);
void addFuseCommand(CLI::App& app, const GlobalOptions& global);
void addEvalCommand(CLI::App& app, const GlobalOptions& global);
void addLidarStatsCommand(CLI::App& app, const GlobalOptions& global);
void addRangeImageCommand(CLI::App& app, const GlobalOptions& global);
/// A real scan file: a KITTI .bin (with its SemanticKITTI .label mapped to the label space
/// when `labels` is given; no projection, the format stores none) or an Ouster .pcap with
/// its metadata JSON (the first complete frame, and the sensor's projection).
struct ScanFile {
  core::PointCloud cloud;
  std::optional<geometry::SphericalProjectionConfig> projection;
};
ScanFile loadScanFile(const std::filesystem::path& input, const std::string& metadata, const std::string& labels,
                      const core::LabelSpace& space);

/// train, eval-lidar, segment, export-torchscript
void addLidarNetCommands(CLI::App& app, const GlobalOptions& global);
/// `semfuse train`'s run: reads the data (progress bars), fills `norm: auto`, trains with a
/// bar per epoch, writes OUT/report.md; returns the report (Markdown).
std::string trainModel(learning::TrainSetup& setup, const core::LabelSpace& space, const std::string& title);

/// --lidar-model, --lidar-norm, --adapt of the commands that fuse (fuse, eval).
using LidarModelOptions = workflows::LidarModelChoice;

/// The committed LiDAR networks, relative to the repository: trained on the source domain
/// (docs/lidar.md), and adapted to the OS0-128 by label propagation (docs/labelprop.md).
constexpr const char* kSourceModel = "models/lidar/source_hdl64/best.pt";
constexpr const char* kAdaptedModel = "models/lidar/labelprop_os0/last.ts";

/// `semfuse run`'s settings (also run by `semfuse demo`).
struct RunOptions {
  workflows::RunOptions run;
  std::string playback;  ///< "" (the config's), realtime or fast
};
/// Runs the pipeline over a sequence and writes its outputs, evaluation and report.
workflows::RunSummary runPipeline(const RunOptions& options, const core::LabelSpace& space);
void addLidarModelOptions(CLI::App* cmd, LidarModelOptions& o);
/// Loads the model into `net` for the fusion's LiDAR and makes the fusion use it (nothing
/// without --lidar-model); says on stdout which LiDAR distribution is used.
void attachLidarModel(pipeline::ScanFusion& fusion, std::optional<perception::LidarSegmenter>& net, const LidarModelOptions& o);

}  // namespace semfuse::apps
