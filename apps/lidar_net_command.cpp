// The LiDAR network's commands (paper Sec. 3.2; workflows/lidar_network.hpp):
//   semfuse train              train SalsaNext from a YAML run description
//   semfuse eval-lidar         point-wise IoU of a model on labelled scans
//   semfuse adapt-bn           AdaBN: BatchNorm statistics from unlabelled target scans
//   semfuse calibrate-lidar    temperature scaling of the network's class distribution
//   semfuse segment            one scan through the network: class image PNG, PLY, class histogram
//   semfuse export-torchscript a checkpoint as TorchScript
#include <iostream>

#include "commands.hpp"
#include "info_command.hpp"
#include "progress.hpp"
#include "semfuse/learning/train_config.hpp"
#include "semfuse/workflows/lidar_network.hpp"

namespace semfuse::apps {

namespace fs = std::filesystem;

void addLidarModelOptions(CLI::App* cmd, workflows::LidarModelChoice& o) {
  cmd->add_option("--lidar-model", o.model, "LiDAR network (checkpoint or TorchScript) instead of the simulated LiDAR model");
  cmd->add_option("--lidar-norm", o.norm, "adapted input statistics for the network (semfuse lidar-stats YAML)");
  cmd->add_option("--adapt", o.adapt, "channels whose statistics --lidar-norm replaces")->capture_default_str();
}

namespace {

void addTrain(CLI::App& app, const GlobalOptions& global) {
  auto* cmd = app.add_subcommand("train", "Train the LiDAR network (SalsaNext) from a YAML run description");
  struct Opts {
    std::string config, out, init;
    bool resume = false;
    int epochs = 0, threads = -1;
    double width = 0;
  };
  auto o = std::make_shared<Opts>();
  cmd->add_option("--config", o->config, "training YAML (config/train/*.yaml)")->required();
  cmd->add_option("--out", o->out, "output folder: best.pt, last.pt, train_log.csv, report.md")->required();
  cmd->add_flag("--resume", o->resume, "continue from OUT/last.pt");
  cmd->add_option("--init", o->init, "start from the weights of this checkpoint (fine-tuning)");
  cmd->add_option("--epochs", o->epochs, "override the configuration's epochs");
  cmd->add_option("--threads", o->threads, "override the configuration's LibTorch threads");
  cmd->add_option("--width", o->width, "override the configuration's network width");
  cmd->callback([o, &global] {
    const core::LabelSpace space = loadLabelSpace(global);
    learning::TrainSetup setup = learning::loadTrainSetup(o->config, space);
    learning::TrainConfig& cfg = setup.train;
    if (o->epochs > 0) cfg.epochs = o->epochs;
    if (o->threads >= 0) cfg.threads = o->threads;
    if (o->width > 0) cfg.model.net.width = o->width;
    cfg.out_dir = o->out;
    if (o->resume) cfg.resume = fs::path(o->out) / "last.pt";
    cfg.init_weights = o->init;
    ConsoleFeedback feedback;
    const std::string report = workflows::trainLidarNetwork(setup, space, "`" + o->config + "`", feedback);
    feedback.finish();
    std::cout << report;
  });
}

/// The scans a command reads: --data and the options that choose among them.
struct ScanDataOptions {
  std::vector<std::string> data, sequences;
  std::string encoding = "semfuse";
  std::size_t every = 1, first = 0, last = 0;

  void add(CLI::App* cmd, const std::string& what, bool required = true) {
    cmd->add_option("--data", data, what + ": semfuse sequence folders, SemanticKITTI dataset roots or KITTI folders with velodyne/")
        ->required(required);
    cmd->add_option("--sequences", sequences, "SemanticKITTI sequence ids (default: all)");
    cmd->add_option("--encoding", encoding, "SemanticKITTI-layout labels: semfuse or semantickitti")->capture_default_str();
    cmd->add_option("--every", every, "every n-th scan")->capture_default_str();
    cmd->add_option("--first", first, "first scan of each sequence")->capture_default_str();
    cmd->add_option("--last", last, "one past the last scan (0: to the end)")->capture_default_str();
  }
  std::vector<learning::DatasetSource> sources() const {
    std::vector<learning::DatasetSource> out;
    for (const auto& d : data) {
      learning::DatasetSource s;
      s.root = d;
      s.sequences = sequences;
      s.encoding = learning::parseLabelEncoding(encoding);
      s.every = every;
      s.first = first;
      s.last = last;
      out.push_back(s);
    }
    return out;
  }
};

void addEvalLidar(CLI::App& app, const GlobalOptions& global) {
  auto* cmd = app.add_subcommand("eval-lidar", "Point-wise IoU of a LiDAR model on labelled scans (a sequence or a SemanticKITTI-layout folder)");
  struct Opts {
    std::string model, norm, adapt = "z,intensity", out, name = "model";
    ScanDataOptions data;
    bool knn = false;
    int views = 1;
  };
  auto o = std::make_shared<Opts>();
  cmd->add_option("--model", o->model, "checkpoint or TorchScript file")->required();
  o->data.add(cmd, "the labelled scans");
  cmd->add_option("--norm", o->norm, "adapted statistics (semfuse lidar-stats YAML) for the --adapt channels");
  cmd->add_option("--adapt", o->adapt, "channels whose statistics --norm replaces")->capture_default_str();
  cmd->add_flag("--knn", o->knn, "RangeNet++ kNN refinement of the back-projection");
  cmd->add_option("--views", o->views, "test-time augmentation: 1, 2 (and mirrored in y) or 4 (and in x, and both) views averaged")
      ->check(CLI::IsMember({1, 2, 4}))
      ->capture_default_str();
  cmd->add_option("--name", o->name, "column name in the report")->capture_default_str();
  cmd->add_option("--out", o->out, "write iou.md, iou.csv and metrics.json here");
  cmd->callback([o, &global] {
    const core::LabelSpace space = loadLabelSpace(global);
    workflows::LidarEvalOptions e;
    e.model = {o->model, o->norm, o->adapt};
    e.data = o->data.sources();
    e.knn = o->knn;
    e.views = o->views;
    e.name = o->name;
    e.out = o->out;
    ConsoleFeedback feedback;
    const eval::IouResult r = workflows::evaluateLidarNetwork(e, space, feedback);
    feedback.finish();
    std::cout << eval::iouTableMarkdown({r}, space);
  });
}

/// The checkpoint a command writes a changed copy of (adapt-bn, calibrate-lidar), and the
/// adapted input statistics kept in the copy.
void addRewrittenModelOptions(CLI::App* cmd, workflows::LidarModelChoice& m) {
  cmd->add_option("--model", m.model, "the network's checkpoint")->required();
  cmd->add_option("--norm", m.norm, "adapted statistics (semfuse lidar-stats YAML) for the --adapt channels, kept in OUT");
  cmd->add_option("--adapt", m.adapt, "channels whose statistics --norm replaces")->capture_default_str();
}

void addAdaptBn(CLI::App& app, const GlobalOptions& global) {
  auto* cmd = app.add_subcommand("adapt-bn", "AdaBN: a LiDAR network's BatchNorm statistics recomputed on unlabelled scans of the target domain");
  struct Opts {
    workflows::BatchNormAdaptOptions adapt;
    ScanDataOptions data;
  };
  auto o = std::make_shared<Opts>();
  addRewrittenModelOptions(cmd, o->adapt.model);
  o->data.add(cmd, "the unlabelled scans (labels are not read)");
  cmd->add_option("--out", o->adapt.out, "the adapted checkpoint")->required();
  cmd->add_option("--threads", o->adapt.threads, "LibTorch threads (0: all cores)")->capture_default_str();
  cmd->callback([o, &global] {
    o->adapt.data = o->data.sources();
    ConsoleFeedback feedback;
    workflows::adaptLidarBatchNorm(o->adapt, loadLabelSpace(global), feedback);
    feedback.finish();
  });
}

void addCalibrate(CLI::App& app, const GlobalOptions& global) {
  auto* cmd = app.add_subcommand("calibrate-lidar",
                                 "Temperature scaling: fit the soft-max temperature of a LiDAR network on labelled scans it was not trained on");
  struct Opts {
    workflows::CalibrateOptions calibrate;
    ScanDataOptions data;
  };
  auto o = std::make_shared<Opts>();
  addRewrittenModelOptions(cmd, o->calibrate.model);
  o->data.add(cmd, "labelled scans held out of the training (pseudo-labels do)", false);
  cmd->add_option("--temperature", o->calibrate.temperature, "write this temperature instead of fitting one (no --data)")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--max-samples", o->calibrate.max_samples, "labelled points used, spread over the scans")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--out", o->calibrate.out, "the calibrated checkpoint")->required();
  cmd->callback([o, &global] {
    o->calibrate.data = o->data.sources();
    ConsoleFeedback feedback;
    workflows::calibrateLidarNetwork(o->calibrate, loadLabelSpace(global), feedback);
    feedback.finish();
  });
}

void addSegment(CLI::App& app, const GlobalOptions& global) {
  auto* cmd = app.add_subcommand("segment", "One scan through the LiDAR network: class image PNG, PLY with probabilities");
  struct Opts {
    std::string model, input, metadata, labels, sequence, out, norm, adapt = "z,intensity";
    std::size_t scan = 0;
    bool knn = false;
    int views = 1;
  };
  auto o = std::make_shared<Opts>();
  cmd->add_option("--model", o->model, std::string("checkpoint or TorchScript file (default for --input: ") + workflows::kRealScanModel + ")");
  cmd->add_option("--input", o->input, "KITTI .bin or Ouster .pcap");
  cmd->add_option("--metadata", o->metadata, "Ouster metadata JSON (with .pcap)");
  cmd->add_option("--labels", o->labels, "SemanticKITTI .label of the .bin (raw ids): prints IoU");
  cmd->add_option("--sequence", o->sequence, "or a semfuse sequence ...");
  cmd->add_option("--scan", o->scan, "... and its scan index")->capture_default_str();
  cmd->add_option("--norm", o->norm, "adapted statistics (semfuse lidar-stats YAML)");
  cmd->add_option("--adapt", o->adapt, "channels whose statistics --norm replaces")->capture_default_str();
  cmd->add_flag("--knn", o->knn, "RangeNet++ kNN refinement of the back-projection");
  cmd->add_option("--views", o->views, "test-time augmentation: 1, 2 (and mirrored in y) or 4 (and in x, and both) views averaged")
      ->check(CLI::IsMember({1, 2, 4}))
      ->capture_default_str();
  cmd->add_option("--out", o->out, "output folder")->required();
  cmd->callback([o, &global] {
    const core::LabelSpace space = loadLabelSpace(global);
    workflows::SegmentOptions s;
    s.model = {o->model, o->norm, o->adapt};
    s.input = o->input, s.metadata = o->metadata, s.labels = o->labels, s.sequence = o->sequence, s.scan = o->scan;
    s.knn = o->knn;
    s.views = o->views;
    s.out = o->out;
    ConsoleFeedback feedback;
    const workflows::SegmentResult r = workflows::segmentScan(s, space, feedback);
    if (r.truth) std::cout << eval::iouTableMarkdown({{r.written[0].stem().string(), "point-wise", *r.truth}}, space);
    std::cout << "wrote " << r.written[0].string() << ", " << r.written[1].string() << "\n";
  });
}

void addExportTorchScript(CLI::App& app) {
  auto* cmd = app.add_subcommand("export-torchscript", "Write a checkpoint as a TorchScript module (for PyTorch or LibTorch)");
  auto model = std::make_shared<std::string>();
  auto out = std::make_shared<std::string>();
  cmd->add_option("--model", *model, "semfuse checkpoint")->required();
  cmd->add_option("--out", *out, "TorchScript file")->required();
  cmd->callback([model, out] {
    const auto seg = perception::LidarSegmenter::load(*model);
    seg.exportTorchScript(*out);
    std::cout << "wrote " << *out << " (" << seg.numParameters() << " parameters)\n";
  });
}

}  // namespace

void addLidarNetCommands(CLI::App& app, const GlobalOptions& global) {
  addTrain(app, global);
  addEvalLidar(app, global);
  addAdaptBn(app, global);
  addCalibrate(app, global);
  addSegment(app, global);
  addExportTorchScript(app);
}

}  // namespace semfuse::apps
