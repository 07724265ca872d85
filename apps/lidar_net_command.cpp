// The LiDAR network's commands (paper Sec. 3.2):
//   semfuse train              train SalsaNext from a YAML run description
//   semfuse eval-lidar         point-wise IoU of a model on labelled scans (a sequence or
//                              the SemanticKITTI layout), optionally with adapted normalisation
//   semfuse segment            one scan (KITTI .bin, Ouster .pcap, or a sequence's scan)
//                              through the network: class image PNG, PLY, class histogram
//   semfuse export-torchscript a checkpoint as TorchScript
#include <iomanip>
#include <optional>
#include <iostream>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "commands.hpp"
#include "info_command.hpp"
#include "progress.hpp"
#include "semfuse/eval/pictures.hpp"
#include "semfuse/eval/report.hpp"
#include "semfuse/io/file_util.hpp"
#include "semfuse/io/image_io.hpp"
#include "semfuse/io/ply.hpp"
#include "semfuse/io/sequence.hpp"
#include "semfuse/learning/train_config.hpp"
#include "semfuse/learning/trainer.hpp"

namespace semfuse::apps {
namespace {

namespace fs = std::filesystem;

learning::ScanDataset loadSet(const std::vector<learning::DatasetSource>& sources, const core::LabelSpace& space,
                              const std::string& what) {
  ProgressBar bar("reading " + what, 1);
  auto set = learning::ScanDataset::load(sources, space, [&](std::size_t done, std::size_t total) {
    if (done == 1) bar = ProgressBar("reading " + what, total);
    bar.update(done);
  });
  bar.finish();
  return set;
}

std::string describeInput(const perception::RangeInputConfig& in) {
  std::ostringstream s;
  const auto p = in.networkProjection();
  s << p.width << "x" << p.height << (p.beam_elevations_rad.empty() ? "" : " (beam table)") << ", norm";
  for (std::size_t c = 0; c < in.channels.size(); ++c) {
    s << " " << perception::lidarChannelName(in.channels[c]);
    if (!in.norm.empty()) s << " " << std::setprecision(3) << in.norm[c].mean << "±" << in.norm[c].std;
  }
  return s.str();
}

}  // namespace

std::string trainModel(learning::TrainSetup& setup, const core::LabelSpace& space, const std::string& title) {
  learning::TrainConfig& cfg = setup.train;
  const learning::ScanDataset train_set = loadSet(setup.train_data, space, "training scans");
  const learning::ScanDataset val_set = loadSet(setup.val_data, space, "validation scans");
  if (setup.norm_from_training_set) cfg.model.input.norm = learning::normFromDataset(train_set, cfg.model.input);
  std::cout << "training SalsaNext width " << cfg.model.net.width << " on " << train_set.size() << " scans ("
            << val_set.size() << " for validation), input " << describeInput(cfg.model.input) << "\n";
  const auto freq = train_set.classFrequencies();
  std::cout << "class shares of the training points:";
  for (std::size_t c = 0; c < freq.size(); ++c) {
    std::cout << " " << space.nameOf(static_cast<core::ClassId>(c)) << " " << std::fixed << std::setprecision(2)
              << 100.0 * freq[c] << "%";
  }
  std::cout << std::defaultfloat << std::endl;  // before the progress bars on stderr
  std::unique_ptr<ProgressBar> bar;
  int bar_epoch = 0;
  const learning::TrainResult result = learning::train(cfg, train_set, val_set.empty() ? nullptr : &val_set,
                                                       [&](const learning::TrainProgress& p) {
    if (p.epoch != bar_epoch) {
      if (bar) bar->finish();
      bar = std::make_unique<ProgressBar>("epoch " + std::to_string(p.epoch) + "/" + std::to_string(p.epochs), p.samples);
      bar_epoch = p.epoch;
    }
    bar->update(p.sample);
  });
  if (bar) bar->finish();
  std::ostringstream report;
  report << "# Training run " << title << "\n\n| epoch | loss | wCE | Lovász | lr | val mIoU | s |\n|---|---|---|---|---|---|---|\n";
  for (const auto& r : result.epochs) {
    report << "| " << r.epoch << " | " << std::setprecision(4) << r.loss << " | " << r.wce << " | " << r.lovasz << " | "
           << r.learning_rate << " | " << (r.val_miou ? std::to_string(100.0 * *r.val_miou).substr(0, 5) + " %" : "-")
           << " | " << std::setprecision(0) << std::fixed << r.seconds << std::defaultfloat << " |\n";
  }
  report << "\nBest epoch " << result.best_epoch << " (best.pt).\n";
  if (!val_set.empty()) {
    const auto best = perception::LidarSegmenter::load(cfg.out_dir / "best.pt");
    std::vector<eval::IouResult> res{{"validation", "point-wise", learning::evaluateSegmenter(best, val_set)}};
    report << "\n## Validation (best.pt), point-wise IoU %\n\n" << eval::iouTableMarkdown(res, space);
  }
  io::atomicWriteText(cfg.out_dir / "report.md", report.str());
  return report.str();
}

void addLidarModelOptions(CLI::App* cmd, LidarModelOptions& o) {
  cmd->add_option("--lidar-model", o.model, "LiDAR network (checkpoint or TorchScript) instead of the simulated LiDAR model");
  cmd->add_option("--lidar-norm", o.norm, "adapted input statistics for the network (semfuse lidar-stats YAML)");
  cmd->add_option("--adapt", o.adapt, "channels whose statistics --lidar-norm replaces")->capture_default_str();
}

void attachLidarModel(pipeline::ScanFusion& fusion, std::optional<perception::LidarSegmenter>& net, const LidarModelOptions& o) {
  if (o.model.empty()) {
    std::cout << "LiDAR distribution: the simulated LiDAR model (sim::SegmentationErrorConfig::lidar)\n";
    return;
  }
  const auto sensor = fusion.lidar().projection();
  net.emplace(perception::loadLidarNetwork(o.model, &sensor, o.norm, o.adapt));
  fusion.setLidarNetwork(&*net);
  std::cout << "LiDAR distribution: the network " << o.model << ", input " << describeInput(net->config().input) << "\n";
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
    const std::string report = trainModel(setup, space, "`" + o->config + "`");
    std::cout << report;
  });
}

void addEvalLidar(CLI::App& app, const GlobalOptions& global) {
  auto* cmd = app.add_subcommand("eval-lidar", "Point-wise IoU of a LiDAR model on labelled scans (a sequence or a SemanticKITTI-layout folder)");
  struct Opts {
    std::string model, norm, adapt = "z,intensity", out, encoding = "semfuse", name = "model";
    std::vector<std::string> data, sequences;
    std::size_t every = 1, first = 0, last = 0;
    bool knn = false;
  };
  auto o = std::make_shared<Opts>();
  cmd->add_option("--model", o->model, "checkpoint or TorchScript file")->required();
  cmd->add_option("--data", o->data, "semfuse sequence folders or SemanticKITTI dataset roots")->required();
  cmd->add_option("--sequences", o->sequences, "SemanticKITTI sequence ids (default: all)");
  cmd->add_option("--encoding", o->encoding, "SemanticKITTI-layout labels: semfuse or semantickitti")->capture_default_str();
  cmd->add_option("--every", o->every, "every n-th scan")->capture_default_str();
  cmd->add_option("--first", o->first, "first scan of each sequence")->capture_default_str();
  cmd->add_option("--last", o->last, "one past the last scan (0: to the end)")->capture_default_str();
  cmd->add_option("--norm", o->norm, "adapted statistics (semfuse lidar-stats YAML) for the --adapt channels");
  cmd->add_option("--adapt", o->adapt, "channels whose statistics --norm replaces")->capture_default_str();
  cmd->add_flag("--knn", o->knn, "RangeNet++ kNN refinement of the back-projection");
  cmd->add_option("--name", o->name, "column name in the report")->capture_default_str();
  cmd->add_option("--out", o->out, "write iou.md, iou.csv and metrics.json here");
  cmd->callback([o, &global] {
    const core::LabelSpace space = loadLabelSpace(global);
    std::vector<learning::DatasetSource> sources;
    for (const auto& d : o->data) {
      learning::DatasetSource s;
      s.root = d;
      s.sequences = o->sequences;
      s.encoding = learning::parseLabelEncoding(o->encoding);
      s.every = o->every;
      s.first = o->first;
      s.last = o->last;
      sources.push_back(s);
    }
    const learning::ScanDataset set = loadSet(sources, space, "scans");
    const auto seg = perception::loadLidarNetwork(o->model, set.sensorProjection() ? &*set.sensorProjection() : nullptr, o->norm, o->adapt);
    std::cout << o->model << " on " << set.size() << " scans" << (set.sensorModel().empty() ? "" : " of " + set.sensorModel())
              << ", input " << describeInput(seg.config().input) << "\n";
    perception::KnnConfig knn;
    knn.enabled = o->knn;
    ProgressBar bar("segmenting", set.size());
    std::vector<eval::IouResult> res{
        {o->name, "point-wise", learning::evaluateSegmenter(seg, set, knn, [&](std::size_t d, std::size_t) { bar.update(d); })}};
    bar.finish();
    std::cout << eval::iouTableMarkdown(res, space);
    if (!o->out.empty()) {
      const fs::path out(o->out);
      io::atomicWriteText(out / "iou.md", eval::iouTableMarkdown(res, space));
      io::atomicWriteText(out / "iou.csv", eval::iouTableCsv(res, space));
      io::atomicWriteText(out / "metrics.json", eval::iouJson(res, space));
    }
  });
}

void addSegment(CLI::App& app, const GlobalOptions& global) {
  auto* cmd = app.add_subcommand("segment", "One scan through the LiDAR network: class image PNG, PLY with probabilities");
  struct Opts {
    std::string model, input, metadata, labels, sequence, out, norm, adapt = "z,intensity";
    std::size_t scan = 0;
    bool knn = false;
  };
  auto o = std::make_shared<Opts>();
  cmd->add_option("--model", o->model, "checkpoint or TorchScript file")->required();
  cmd->add_option("--input", o->input, "KITTI .bin or Ouster .pcap");
  cmd->add_option("--metadata", o->metadata, "Ouster metadata JSON (with .pcap)");
  cmd->add_option("--labels", o->labels, "SemanticKITTI .label of the .bin (raw ids): prints IoU");
  cmd->add_option("--sequence", o->sequence, "or a semfuse sequence ...");
  cmd->add_option("--scan", o->scan, "... and its scan index")->capture_default_str();
  cmd->add_option("--norm", o->norm, "adapted statistics (semfuse lidar-stats YAML)");
  cmd->add_option("--adapt", o->adapt, "channels whose statistics --norm replaces")->capture_default_str();
  cmd->add_flag("--knn", o->knn, "RangeNet++ kNN refinement of the back-projection");
  cmd->add_option("--out", o->out, "output folder")->required();
  cmd->callback([o, &global] {
    const core::LabelSpace space = loadLabelSpace(global);
    core::PointCloud cloud;
    std::optional<geometry::SphericalProjectionConfig> sensor;
    std::string stem;
    if (!o->sequence.empty()) {
      const io::Sequence seq = io::Sequence::open(o->sequence);
      if (seq.manifest().lidars.empty()) throw std::invalid_argument(o->sequence + ": the sequence has no LiDAR");
      const io::LidarStream& lidar = seq.manifest().lidars.front();
      cloud = io::rangeScanToCloud(seq.readScan(lidar, o->scan), lidar);
      sensor = lidar.projection();
      stem = lidar.name + "-" + std::to_string(o->scan);
    } else if (!o->input.empty()) {
      ScanFile f = loadScanFile(o->input, o->metadata, o->labels, space);
      cloud = std::move(f.cloud);
      sensor = f.projection;  // a KITTI .bin stores none: the model's own projection
      stem = fs::path(o->input).stem().string();
    } else {
      throw std::invalid_argument("give --input or --sequence");
    }
    const auto seg = perception::loadLidarNetwork(o->model, sensor ? &*sensor : nullptr, o->norm, o->adapt);
    perception::KnnConfig knn;
    knn.enabled = o->knn;
    const perception::RangeInput ri = seg.pipeline().prepare(cloud);
    const std::vector<float> logits = seg.forward(ri);
    const std::size_t C = static_cast<std::size_t>(seg.config().net.classes);
    const std::size_t without = seg.pipeline().backProject(ri, logits, C, cloud, knn);
    const auto pred = cloud.argmaxLabels();

    const fs::path dir(o->out);
    fs::create_directories(dir);
    // The class image at the network's resolution, rows stretched to be readable.
    cv::Mat pix(ri.height, ri.width, CV_8UC1, cv::Scalar(core::kUnknownClass));
    for (int p = 0; p < ri.width * ri.height; ++p) {
      if (ri.image.index[static_cast<std::size_t>(p)] >= 0) {
        pix.at<std::uint8_t>(p / ri.width, p % ri.width) = pred[static_cast<std::size_t>(ri.image.index[static_cast<std::size_t>(p)])];
      }
    }
    cv::Mat img = eval::colorizeLabels(pix, space);
    const int scale = std::max(1, 256 / ri.height);
    cv::resize(img, img, cv::Size(ri.width, ri.height * scale), 0, 0, cv::INTER_NEAREST);
    io::writeImage(dir / (stem + "_pred.png"), img);
    io::writePly(dir / (stem + "_pred.ply"), cloud, &space);

    std::vector<std::size_t> hist(C, 0);
    for (std::size_t i = 0; i < cloud.size(); ++i) {
      if (ri.image.point_pixel[i].u >= 0) ++hist[pred[i]];
    }
    nlohmann::json j = {{"model", o->model}, {"points", cloud.size()}, {"without_pixel", without},
                        {"input", describeInput(seg.config().input)}};
    std::cout << stem << ": " << cloud.size() << " points (" << without << " outside the network's FoV), input "
              << describeInput(seg.config().input) << "\npredicted classes:";
    for (std::size_t c = 0; c < C; ++c) {
      const double share = 100.0 * static_cast<double>(hist[c]) / std::max<std::size_t>(1, cloud.size() - without);
      j["predicted_share_percent"][space.nameOf(static_cast<core::ClassId>(c))] = share;
      if (hist[c]) std::cout << " " << space.nameOf(static_cast<core::ClassId>(c)) << " " << std::fixed << std::setprecision(1) << share << "%";
    }
    std::cout << std::defaultfloat << "\n";
    if (!cloud.labels.empty()) {
      eval::ConfusionMatrix cm(C);
      for (std::size_t i = 0; i < cloud.size(); ++i) cm.add(cloud.labels[i], ri.image.point_pixel[i].u < 0 ? core::kUnknownClass : pred[i]);
      std::vector<eval::IouResult> res{{stem, "point-wise", cm}};
      std::cout << eval::iouTableMarkdown(res, space);
      j["miou"] = cm.meanIou();
      j["accuracy"] = cm.accuracy();
    }
    io::atomicWriteText(dir / (stem + "_pred.json"), j.dump(2) + "\n");
    std::cout << "wrote " << (dir / (stem + "_pred.png")).string() << ", " << (dir / (stem + "_pred.ply")).string() << "\n";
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
  addSegment(app, global);
  addExportTorchScript(app);
}

}  // namespace semfuse::apps
