#include "semfuse/workflows/lidar_network.hpp"

#include <iomanip>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "semfuse/core/error.hpp"
#include "semfuse/eval/pictures.hpp"
#include "semfuse/io/file_util.hpp"
#include "semfuse/io/image_io.hpp"
#include "semfuse/io/kitti.hpp"
#include "semfuse/io/ouster.hpp"
#include "semfuse/io/ply.hpp"
#include "semfuse/io/sequence.hpp"
#include "semfuse/learning/trainer.hpp"
#include "semfuse/pipeline/scan_fusion.hpp"

namespace semfuse::workflows {

namespace fs = std::filesystem;

std::string describeLidarInput(const perception::RangeInputConfig& in) {
  std::ostringstream s;
  const auto p = in.networkProjection();
  s << p.width << "x" << p.height << (p.beam_elevations_rad.empty() ? "" : " (beam table)") << (in.rows_from_rings ? ", rows from beams" : "")
    << (in.intensity == perception::IntensityInput::kRank      ? ", intensity ranked in the scan"
        : in.intensity == perception::IntensityInput::kRowRank ? ", intensity ranked in its row"
                                                                : "")
    << ", norm";
  for (std::size_t c = 0; c < in.channels.size(); ++c) {
    s << " " << perception::lidarChannelName(in.channels[c]);
    if (!in.norm.empty()) s << " " << std::setprecision(3) << in.norm[c].mean << "±" << in.norm[c].std;
  }
  return s.str();
}

learning::ScanDataset loadScanSet(const std::vector<learning::DatasetSource>& sources, const core::LabelSpace& space,
                                  const std::string& what, const Feedback& feedback) {
  const std::string phase = "reading " + what;
  return learning::ScanDataset::load(sources, space, [&](std::size_t done, std::size_t total) { feedback.step(done, total, phase.c_str()); });
}

std::string trainLidarNetwork(learning::TrainSetup& setup, const core::LabelSpace& space, const std::string& title, const Feedback& feedback) {
  learning::TrainConfig& cfg = setup.train;
  const learning::ScanDataset train_set = loadScanSet(setup.train_data, space, "training scans", feedback);
  const learning::ScanDataset val_set = loadScanSet(setup.val_data, space, "validation scans", feedback);
  if (setup.norm_from_training_set) cfg.model.input.norm = learning::normFromDataset(train_set, cfg.model.input);
  std::ostringstream head;
  head << "training SalsaNext width " << cfg.model.net.width << " on " << train_set.size() << " scans (" << val_set.size()
       << " for validation), input " << describeLidarInput(cfg.model.input)
       << (cfg.init_weights.empty() || !cfg.resume.empty() ? "" : ", starting from " + cfg.init_weights.string())
       << "\nclass shares of the training points:";
  const auto freq = train_set.classFrequencies();
  for (std::size_t c = 0; c < freq.size(); ++c) {
    head << " " << space.nameOf(static_cast<core::ClassId>(c)) << " " << std::fixed << std::setprecision(2) << 100.0 * freq[c] << "%";
  }
  feedback.line(head.str());
  std::string phase;
  const learning::TrainResult result = learning::train(cfg, train_set, val_set.empty() ? nullptr : &val_set, [&](const learning::TrainProgress& p) {
    phase = "epoch " + std::to_string(p.epoch) + "/" + std::to_string(p.epochs);
    feedback.step(p.sample, p.samples, phase.c_str());
  });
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

OfflinePerception::OfflinePerception(const io::Sequence& sequence, const core::LabelSpace& space, const LidarModelChoice& choice,
                                     const Feedback& feedback, const std::string& lidar)
    : simulated_({}, space) {
  if (choice.model.empty()) {
    feedback.line("LiDAR distribution: the simulated LiDAR model (sim::SegmentationErrorConfig::lidar)");
    return;
  }
  const auto sensor = pipeline::ScanFusion::pickLidar(sequence, lidar).projection();
  network_.emplace(perception::loadLidarNetwork(choice.model, &sensor, choice.norm, choice.adapt));
  perception::NetworkPerception::Networks nets;
  nets.lidar = &*network_;
  networks_.emplace(nets, space.size(), space.name(), &simulated_);
  feedback.line("LiDAR distribution: the network " + choice.model + ", input " + describeLidarInput(network_->config().input));
}

const perception::SequencePerception& OfflinePerception::get() const {
  if (networks_) return *networks_;
  return simulated_;
}

ScanFile loadScanFile(const fs::path& in, const std::string& metadata, const std::string& labels, const core::LabelSpace& space) {
  ScanFile f;
  if (in.extension() == ".pcap") {
    if (metadata.empty()) throw std::invalid_argument("--metadata is needed with an Ouster .pcap");
    const io::OusterMetadata meta = io::OusterMetadata::read(metadata);
    const auto frames = io::readOusterPcap(in, meta);
    if (frames.empty()) throw std::invalid_argument(in.string() + ": no complete frame");
    f.cloud = io::ousterToCloud(frames.front(), meta);
    f.projection = meta.projectionConfig();
    return f;
  }
  f.cloud = io::readKittiBin(in);
  if (!labels.empty()) {
    const auto& mapping = space.mapping("semantickitti");
    for (const auto& l : io::readKittiLabels(labels, f.cloud.size())) f.cloud.labels.push_back(mapping.map(l.semantic));
  }
  return f;
}

eval::IouResult evaluateLidarNetwork(const LidarEvalOptions& o, const core::LabelSpace& space, const Feedback& feedback) {
  const learning::ScanDataset set = loadScanSet(o.data, space, "scans", feedback);
  const auto seg = perception::loadLidarNetwork(o.model.model, set.sensorProjection() ? &*set.sensorProjection() : nullptr, o.model.norm,
                                                o.model.adapt);
  feedback.line(o.model.model + " on " + std::to_string(set.size()) + " scans" + (set.sensorModel().empty() ? "" : " of " + set.sensorModel()) +
                ", input " + describeLidarInput(seg.config().input));
  perception::KnnConfig knn;
  knn.enabled = o.knn;
  std::vector<eval::IouResult> res{
      {o.name, "point-wise", learning::evaluateSegmenter(seg, set, knn, [&](std::size_t d, std::size_t n) { feedback.step(d, n, "segmenting"); }, o.views)}};
  if (!o.out.empty()) {
    const fs::path out(o.out);
    io::atomicWriteText(out / "iou.md", eval::iouTableMarkdown(res, space));
    io::atomicWriteText(out / "iou.csv", eval::iouTableCsv(res, space));
    io::atomicWriteText(out / "metrics.json", eval::iouJson(res, space));
  }
  return res.front();
}

namespace {

/// The commands that write a changed copy of a checkpoint (adapt-bn, calibrate-lidar): an
/// output that is not the model, and the model's input with the adapted statistics applied
/// (kept in the copy).
perception::RangeInputConfig rewrittenModelInput(const LidarModelChoice& m, const std::string& out, const std::string& command,
                                                 const std::string& what) {
  if (out.empty()) throw std::invalid_argument(command + ": no output file");
  std::error_code ec;
  if (fs::equivalent(m.model, out, ec)) throw core::FileError(out, "is the model itself: the " + what + " network goes to another file");
  perception::RangeInputConfig input = perception::LidarSegmenter::load(m.model).config().input;
  if (!m.norm.empty()) input.norm = perception::adaptNorm(input, perception::readNormYaml(m.norm), perception::parseLidarChannels(m.adapt));
  return input;
}

}  // namespace

learning::BatchNormAdaptation adaptLidarBatchNorm(const BatchNormAdaptOptions& o, const core::LabelSpace& space, const Feedback& feedback) {
  const perception::RangeInputConfig input = rewrittenModelInput(o.model, o.out, "adapt-bn", "adapted");
  std::vector<learning::DatasetSource> data = o.data;
  for (auto& d : data) d.labelled = false;
  const learning::ScanDataset set = loadScanSet(data, space, "scans", feedback);
  feedback.line(o.model.model + ": BatchNorm statistics from " + std::to_string(set.size()) + " unlabelled scans" +
                (set.sensorModel().empty() ? "" : " of " + set.sensorModel()) + ", input " + describeLidarInput(input));
  const learning::BatchNormAdaptation r = learning::adaptBatchNorm(o.model.model, set, o.out, &input, o.threads,
                                                                   [&](std::size_t d, std::size_t n) { feedback.step(d, n, "adapting"); });
  std::ostringstream line;
  line << std::fixed << std::setprecision(2) << r.layers << " BatchNorm layers adapted: means moved by " << r.mean_shift
       << " source standard deviations on average, deviations scaled by " << r.std_ratio << "; wrote " << o.out;
  feedback.line(line.str());
  return r;
}

namespace {

/// calibrateLidarNetwork's fit: the network at T = 1 on the labelled scans.
learning::TemperatureFit fitOnScans(const CalibrateOptions& o, const core::LabelSpace& space, const Feedback& feedback) {
  const learning::ScanDataset set = loadScanSet(o.data, space, "scans", feedback);
  perception::LidarSegmenter raw = perception::loadLidarNetwork(o.model.model, set.sensorProjection() ? &*set.sensorProjection() : nullptr,
                                                                o.model.norm, o.model.adapt);
  if (raw.config().temperature != 1.0) {
    feedback.line(o.model.model + " has temperature " + std::to_string(raw.config().temperature) + " already: fitted anew from T = 1");
    raw.setTemperature(1.0);
  }
  feedback.line(o.model.model + ": temperature from " + std::to_string(set.size()) + " labelled scans" +
                (set.sensorModel().empty() ? "" : " of " + set.sensorModel()) + ", input " + describeLidarInput(raw.config().input));
  const learning::CalibrationSamples samples = learning::collectCalibrationSamples(
      raw, set, o.max_samples, [&](std::size_t d, std::size_t n) { feedback.step(d, n, "calibrating"); });
  return learning::fitTemperature(samples);
}

}  // namespace

learning::TemperatureFit calibrateLidarNetwork(const CalibrateOptions& o, const core::LabelSpace& space, const Feedback& feedback) {
  const perception::RangeInputConfig input = rewrittenModelInput(o.model, o.out, "calibrate-lidar", "calibrated");
  perception::LidarSegmenter keep = perception::LidarSegmenter::load(o.model.model);
  if (keep.isTorchScript()) throw core::FileError(o.model.model, "a TorchScript file: calibrate its semfuse checkpoint, then export it");
  if (o.temperature > 0.0) {
    if (!o.data.empty()) throw std::invalid_argument("calibrate-lidar: give scans to fit the temperature on, or a temperature, not both");
  } else if (o.data.empty()) {
    throw std::invalid_argument("calibrate-lidar: no scans to fit the temperature on (--data), and no --temperature");
  }
  learning::TemperatureFit fit;
  fit.temperature = o.temperature;
  if (o.temperature <= 0.0) fit = fitOnScans(o, space, feedback);
  keep.setInput(input);
  keep.setTemperature(fit.temperature);
  keep.save(o.out);
  std::ostringstream line;
  if (fit.samples == 0) {
    line << "temperature " << fit.temperature << " (given); wrote " << o.out;
    feedback.line(line.str());
    return fit;
  }
  line << std::fixed << std::setprecision(3) << "temperature " << fit.temperature << " from " << fit.samples << " labelled points (accuracy "
       << std::setprecision(1) << 100 * fit.before.accuracy << " %): NLL " << std::setprecision(3) << fit.before.nll << " -> " << fit.after.nll
       << " nats, ECE " << std::setprecision(1) << 100 * fit.before.ece << " -> " << 100 * fit.after.ece << " %, mean confidence "
       << 100 * fit.before.confidence << " -> " << 100 * fit.after.confidence << " %; wrote " << o.out;
  feedback.line(line.str());
  return fit;
}

namespace {

/// The scan of a segment job: from a sequence or a file, with the sensor's projection when known.
ScanFile segmentInput(const SegmentOptions& o, const core::LabelSpace& space, std::string& stem) {
  if (!o.sequence.empty()) {
    const io::Sequence seq = io::Sequence::open(o.sequence);
    if (seq.manifest().lidars.empty()) throw std::invalid_argument(o.sequence + ": the sequence has no LiDAR");
    const io::LidarStream& lidar = seq.manifest().lidars.front();
    stem = lidar.name + "-" + std::to_string(o.scan);
    return {io::rangeScanToCloud(seq.readScan(lidar, o.scan), lidar), lidar.projection()};
  }
  if (o.input.empty()) throw std::invalid_argument("give --input or --sequence");
  stem = fs::path(o.input).stem().string();
  return loadScanFile(o.input, o.metadata, o.labels, space);  // a KITTI .bin stores no projection: the model's own
}

}  // namespace

SegmentResult segmentScan(const SegmentOptions& o, const core::LabelSpace& space, const Feedback& feedback) {
  std::string stem;
  ScanFile scan = segmentInput(o, space, stem);
  core::PointCloud& cloud = scan.cloud;
  std::string model = o.model.model;
  if (model.empty()) {
    if (!o.sequence.empty()) throw std::invalid_argument("--model is needed with --sequence (the default is for real scan files)");
    model = kRealScanModel;
    feedback.line(std::string("model: ") + kRealScanModel + " (the default for real scans)");
  }
  const auto seg = perception::loadLidarNetwork(model, scan.projection ? &*scan.projection : nullptr, o.model.norm, o.model.adapt);
  perception::KnnConfig knn;
  knn.enabled = o.knn;
  const perception::RangeInput ri = seg.pipeline().prepare(cloud);  // the class image's pixels
  const std::size_t C = static_cast<std::size_t>(seg.config().net.classes);
  SegmentResult r;
  r.points = cloud.size();
  r.without_pixel = seg.segment(cloud, knn, o.views).without_pixel;
  // The network's answer; a point outside its field of view has none (255).
  std::vector<core::ClassId> pred = cloud.argmaxLabels();
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    if (ri.image.point_pixel[i].u < 0) pred[i] = core::kUnknownClass;
  }

  const fs::path dir(o.out);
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
  r.written = {dir / (stem + "_pred.png"), dir / (stem + "_pred.ply"), dir / (stem + "_pred.json")};
  io::writeImage(r.written[0], img);
  {
    // The PLY holds the answer (class, colour, probabilities), never the scan's own labels:
    // they are swapped out for the write and back.
    io::CloudColumnsOptions columns;
    columns.probabilities = true;
    std::swap(cloud.labels, pred);
    io::writePly(r.written[1], cloud, &space, columns);
    std::swap(cloud.labels, pred);
  }

  std::vector<std::size_t> hist(C, 0);
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    if (pred[i] != core::kUnknownClass) ++hist[pred[i]];
  }
  nlohmann::json j = {{"model", model}, {"points", cloud.size()}, {"without_pixel", r.without_pixel},
                      {"input", describeLidarInput(seg.config().input)}};
  std::ostringstream line;
  line << stem << ": " << cloud.size() << " points (" << r.without_pixel << " outside the network's FoV), input "
       << describeLidarInput(seg.config().input) << "\npredicted classes:";
  for (std::size_t c = 0; c < C; ++c) {
    const double share = 100.0 * static_cast<double>(hist[c]) / std::max<std::size_t>(1, cloud.size() - r.without_pixel);
    r.predicted_share.push_back(share / 100);
    j["predicted_share_percent"][space.nameOf(static_cast<core::ClassId>(c))] = share;
    if (hist[c]) line << " " << space.nameOf(static_cast<core::ClassId>(c)) << " " << std::fixed << std::setprecision(1) << share << "%";
  }
  if (seg.config().input.rows_from_rings && !ri.rows_from_rings) {
    line << "\nrows by elevation: the scan does not know its points' beams (a file not in the sensor's order)";
  }
  j["rows_from_beams"] = ri.rows_from_rings;
  feedback.line(line.str());
  if (!cloud.labels.empty()) {
    eval::ConfusionMatrix cm(C);
    for (std::size_t i = 0; i < cloud.size(); ++i) cm.add(cloud.labels[i], pred[i]);
    j["miou"] = cm.meanIou();
    j["accuracy"] = cm.accuracy();
    r.truth = cm;
  }
  io::atomicWriteText(r.written[2], j.dump(2) + "\n");
  return r;
}

}  // namespace semfuse::workflows
