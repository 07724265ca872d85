// `semfuse run` and `semfuse demo`: the online pipeline (paper Sec. 3, Table 2) over a
// sequence, with its outputs (fused clouds and images, the map), evaluation against the
// ground truth where the sequence has it, the timing table, and a report (report/index.html).
#include <iomanip>
#include <iostream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <thread>

#include "commands.hpp"
#include "info_command.hpp"
#include "progress.hpp"
#include "semfuse/core/log_prob.hpp"
#include "semfuse/eval/map_eval.hpp"
#include "semfuse/eval/pictures.hpp"
#include "semfuse/eval/report.hpp"
#include "semfuse/io/file_util.hpp"
#include "semfuse/io/image_io.hpp"
#include "semfuse/io/ply.hpp"
#include "semfuse/mapping/map_export.hpp"
#include "semfuse/pipeline/runtime.hpp"

namespace semfuse::apps {
namespace {

namespace fs = std::filesystem;

constexpr int kPixelStride = 4;  ///< fused images are evaluated on every 4th pixel in u and v

std::string fixed(double v, int digits) {
  std::ostringstream s;
  s << std::fixed << std::setprecision(digits) << v;
  return s.str();
}

std::string stem(const std::string& prefix, std::size_t index) {
  std::ostringstream s;
  s << prefix << std::setw(6) << std::setfill('0') << index;
  return s.str();
}

/// The sink: evaluation against the ground truth and the written outputs, on the pipeline's
/// output thread.
class RunSink {
 public:
  RunSink(const io::Sequence& seq, const core::LabelSpace& space, const RunOptions& o, const fs::path& out,
          const eval::GroundTruthMap* gt)
      : seq_(seq), space_(space), o_(o), out_(out), gt_(gt), C_(space.size()), lidar_all_(C_), lidar_fov_(C_), fused_all_(C_),
        fused_fov_(C_), pm_lidar_(C_), pm_fused_(C_), pm_fused_fov_(C_), cnn_(C_), fused_image_(C_) {
    fs::create_directories(out / "clouds");
    fs::create_directories(out / "images");
    fs::create_directories(out / "report" / "img");
  }

  void scan(const pipeline::ScanResult& r) {
    const std::vector<core::ClassId> pred = r.cloud.argmaxLabels();
    const eval::PointSelection fov{&r.in_camera};
    if (!r.cloud.labels.empty()) {
      has_point_gt_ = true;
      eval::addPointWise(fused_all_, r.cloud, pred);
      eval::addPointWise(fused_fov_, r.cloud, pred, fov);
      if (!r.lidar_labels.empty()) {
        eval::addPointWise(lidar_all_, r.cloud, r.lidar_labels);
        eval::addPointWise(lidar_fov_, r.cloud, r.lidar_labels, fov);
      }
    }
    if (gt_) {
      const std::vector<core::ClassId> truth = gt_->labelsAt(r.cloud, geometry::SE3());
      eval::addPointWise(pm_fused_, truth, pred);
      eval::addPointWise(pm_fused_fov_, truth, pred, fov);
      if (!r.lidar_labels.empty()) eval::addPointWise(pm_lidar_, truth, r.lidar_labels);
    }
    for (std::size_t c = 0; c < r.frames.size(); ++c) missing_frames_ += r.frames[c] == SIZE_MAX ? 1 : 0;
    if (o_.clouds_every == 0 || r.scan % o_.clouds_every != 0) return;
    const std::string name = stem("scan_", r.scan);
    written_.push_back(out_ / "clouds" / (name + "_fused.ply"));
    io::writePly(written_.back(), r.cloud, &space_, {true, true});
    const fs::path top = out_ / "report" / "img" / (name + "_top.png");
    io::writeImage(top, eval::topView(r.cloud.positions, pred, space_, 0.1, 900, 2));
    cloud_pictures_.push_back(top);
  }

  void image(const pipeline::ImageResult& r) {
    const pipeline::CameraFrame& f = *r.frame;
    const io::CameraStream& stream = seq_.manifest().cameras.at(f.camera);
    if (!f.label.empty()) {
      // Every kPixelStride-th pixel in both directions: 25,000 samples of an 848x480 frame,
      // plenty for IoU over a flight, at a sixteenth of the evaluation's CPU.
      has_pixel_gt_ = true;
      const std::size_t C = space_.size();
      for (int v = kPixelStride / 2; v < f.label.rows; v += kPixelStride) {
        const auto* gt = f.label.ptr<std::uint8_t>(v);
        for (int u = kPixelStride / 2; u < f.label.cols; u += kPixelStride) {
          fused_image_.add(gt[u], r.labels.at<std::uint8_t>(v, u));
          cnn_.add(gt[u], core::argmax(f.scores->at(u, v), C));
        }
      }
    }
    if (!r.fused) return;  // only the images that wantProbabilities() asked for carry them
    const cv::Mat rgb = seq_.readCameraImage(stream, "rgb", f.index);
    const auto files = eval::writeSemanticImage(out_ / "images" / stem(stream.name + "_", f.index), *r.fused, space_, rgb, o_.image_probs);
    written_.insert(written_.end(), files.begin(), files.end());
    if (picture_cameras_[stream.name]++ < 3) image_pictures_.push_back(files.back());
  }

  /// The images written: every images_every-th frame.
  bool wantProbabilities(std::size_t, std::size_t frame) const { return o_.images_every > 0 && frame % o_.images_every == 0; }

  std::vector<eval::IouResult> pointWise() const {
    if (!has_point_gt_) return {};
    return {{"LiDAR-only, all points", "point-wise", lidar_all_},
            {"LiDAR-only, camera FoV", "point-wise", lidar_fov_},
            {"fused, all points", "point-wise", fused_all_},
            {"fused, camera FoV", "point-wise", fused_fov_}};
  }
  std::vector<eval::IouResult> pointVsMap() const {
    if (!gt_) return {};
    return {{"LiDAR-only, all points", "point-vs-map", pm_lidar_},
            {"fused, all points", "point-vs-map", pm_fused_},
            {"fused, camera FoV", "point-vs-map", pm_fused_fov_}};
  }
  std::vector<eval::IouResult> pixelWise() const {
    if (!has_pixel_gt_) return {};
    return {{cnn_name_, "pixel-wise", cnn_}, {"fused image", "pixel-wise", fused_image_}};
  }
  void setCnnName(std::string name) { cnn_name_ = std::move(name); }
  const std::vector<fs::path>& written() const { return written_; }
  const std::vector<fs::path>& cloudPictures() const { return cloud_pictures_; }
  const std::vector<fs::path>& imagePictures() const { return image_pictures_; }
  std::size_t missingFrames() const { return missing_frames_; }

 private:
  const io::Sequence& seq_;
  const core::LabelSpace& space_;
  const RunOptions& o_;
  fs::path out_;
  const eval::GroundTruthMap* gt_;
  std::size_t C_;
  eval::ConfusionMatrix lidar_all_, lidar_fov_, fused_all_, fused_fov_, pm_lidar_, pm_fused_, pm_fused_fov_, cnn_, fused_image_;
  bool has_point_gt_ = false, has_pixel_gt_ = false;
  std::size_t missing_frames_ = 0;
  std::string cnn_name_ = "image CNN (simulated)";
  std::vector<fs::path> written_, cloud_pictures_, image_pictures_;
  std::map<std::string, int> picture_cameras_;
};

/// A picture's path relative to the report folder (pictures live below it).
std::string rel(const fs::path& p, const fs::path& report_dir) { return fs::relative(p, report_dir).generic_string(); }

std::string syncLine(const std::map<std::string, pipeline::FrameSyncStats>& m) {
  std::ostringstream s;
  bool first = true;
  for (const auto& [name, st] : m) {
    s << (first ? "" : "; ") << name << ": " << st.matched << " found, " << st.too_old << " too old, " << st.none_yet << " none yet";
    first = false;
  }
  return s.str();
}

}  // namespace

RunSummary runPipeline(const RunOptions& o, const core::LabelSpace& space) {
  const io::Sequence seq = io::Sequence::open(o.sequence);
  pipeline::PipelineConfig cfg = o.config.empty() ? pipeline::PipelineConfig() : pipeline::loadPipelineConfig(o.config);
  if (!o.playback.empty()) {
    try {
      cfg.playback = pipeline::parsePlayback(o.playback);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(std::string("--playback: ") + e.what());
    }
  }
  if (o.speed > 0) cfg.speed = o.speed;
  if (o.duration_s >= 0) cfg.duration_s = o.duration_s;
  if (o.adjust) o.adjust(cfg);
  if (!o.lidar.model.empty()) {
    cfg.lidar_backend = pipeline::Backend::kNetwork;
    cfg.lidar_model = o.lidar.model;
    if (!o.lidar.norm.empty()) cfg.lidar_norm = o.lidar.norm;
    cfg.lidar_adapt = o.lidar.adapt;
  }
  cfg.validate();
  const fs::path out(o.out), report_dir = out / "report";
  fs::create_directories(out);
  io::atomicWriteText(out / "config.yaml", pipeline::pipelineConfigYaml(cfg));

  pipeline::Runtime runtime(seq, space, cfg);
  const perception::LidarSegmenter* net = runtime.lidarNetwork();
  const std::optional<eval::GroundTruthMap> gt = eval::loadGroundTruthMap(seq);
  RunSink sink(seq, space, o, out, gt ? &*gt : nullptr);
  const bool real_cameras = cfg.camera_backend == pipeline::Backend::kNetwork;
  if (real_cameras) sink.setCnnName("image CNN (" + fs::path(cfg.camera_segmenter).stem().string() + ")");
  pipeline::SequenceSource source = runtime.sequenceSource();
  std::size_t scans = 0;
  {
    pipeline::SequenceSource count = runtime.sequenceSource();
    while (const auto e = count.next()) scans += e->kind == pipeline::SensorEvent::Kind::kLidar ? 1 : 0;
  }
  const auto& lidar = runtime.scanFusion().lidar();
  std::cout << o.title << ": " << o.sequence << ", " << scans << " scans of " << lidar.name << ", "
            << seq.manifest().cameras.size() << " cameras; "
            << (cfg.playback == pipeline::Playback::kRealTime ? "real-time playback at " + fixed(cfg.speed, 2) + "x" : std::string("as fast as possible"))
            << "; LiDAR: " << (net ? "network " + cfg.lidar_model : std::string("the simulator's LiDAR model")) << "; "
            << std::thread::hardware_concurrency() << " cores\n";
  ProgressBar bar("pipeline", scans);
  const pipeline::PipelineReport rep = runtime.run(
      source,
      {[&](const pipeline::ScanResult& r) { sink.scan(r); }, [&](const pipeline::ImageResult& r) { sink.image(r); },
       [&](std::size_t camera, std::size_t frame) { return sink.wantProbabilities(camera, frame); }},
      [&](std::size_t done, double) { bar.update(done); });
  bar.finish();

  // The map, its pictures and its evaluation.
  const mapping::SemanticMap& map = runtime.map();
  std::vector<fs::path> written = sink.written();
  written.push_back(out / "map.sfmap");
  map.save(written.back());
  written.push_back(out / "map.ply");
  mapping::writeMapPly(written.back(), map, space);
  {
    std::vector<Eigen::Vector3f> means;
    std::vector<core::ClassId> labels;
    for (std::size_t i = 0; i < map.size(); ++i) {
      const mapping::Voxel v = map.voxel(i);
      means.push_back(v.mean);
      labels.push_back(v.label);
    }
    io::writeImage(report_dir / "img" / "map_top.png", eval::topView(means, labels, space, map.config().voxel_size_m, 1400));
  }
  std::vector<eval::IouResult> voxel_wise;
  std::optional<eval::MapVsMap> mvm;
  if (gt) {
    mvm = eval::mapVsMap(map, *gt);
    voxel_wise.push_back({"fused map", "voxel-wise", mvm->cm});
  }
  const auto point_wise = sink.pointWise(), point_vs_map = sink.pointVsMap(), pixel_wise = sink.pixelWise();
  std::vector<eval::IouResult> all = point_wise;
  for (const std::vector<eval::IouResult>* v : {&point_vs_map, &std::as_const(voxel_wise), &pixel_wise}) all.insert(all.end(), v->begin(), v->end());
  const auto chart = [&](const std::string& name, const std::vector<eval::IouResult>& r, const std::string& title) -> std::string {
    if (r.empty()) return "";
    const fs::path p = report_dir / "img" / name;
    eval::writeIouBarChart(p, r, space, title);
    return "![" + title + "](" + rel(p, report_dir) + ")\n";
  };

  // The report.
  std::ostringstream md;
  md << "# " << o.title << ": " << seq.manifest().name << "\n\n"
     << "Sequence `" << o.sequence << "`: " << rep.scans_out << " scans and " << rep.images_out << " fused images over "
     << fixed(rep.data_s, 1) << " s of sensor data in " << fixed(rep.wall_s, 1) << " s ("
     << (cfg.playback == pipeline::Playback::kRealTime ? "real-time playback at " + fixed(cfg.speed, 2) + "x" : std::string("as fast as possible"))
     << ") on " << std::thread::hardware_concurrency() << " cores. LiDAR distribution: "
     << (net ? "the network `" + cfg.lidar_model + "` at " + std::to_string(net->config().input.networkProjection().width) + "x" +
                   std::to_string(net->config().input.networkProjection().height) + (cfg.lidar_norm.empty() ? "" : ", input statistics `" + cfg.lidar_norm + "`")
            : std::string("the simulator's LiDAR error model"))
     << ". Camera semantics: "
     << (real_cameras ? "the image networks `" + cfg.camera_segmenter + "`, `" + cfg.camera_detector + "` and, on the thermal images after AGC, `" +
                            cfg.thermal_detector + "` (an RGB-trained person detector standing in for a thermal one)"
                      : std::string("the simulator's error models (stand-ins for the image CNNs)"))
     << ". Fusion mode: "
     << fusion::fusionModeName(cfg.cloud.mode) << ". The effective config is `config.yaml`.\n\n";
  if (!o.note.empty()) md << o.note << "\n\n";
  if (!o.inputs.empty()) {
    md << "## Sensor inputs\n\n";
    for (const auto& p : o.inputs) md << "![" << p.filename().string() << "](" << rel(p, report_dir) << ")\n";
    md << "\n";
  }
  md << "## Timing (the paper's Table 2)\n\nPer stage: inputs offered, processed, lost to drop-oldest queues, left out by the "
        "configured rate, unreadable; processing time per input; CPU time of the stage's thread over the run's wall time; "
        "outputs per second. The last row is the whole process (every thread, LibTorch's and TBB's included).\n\n"
     << rep.table() << "\n"
     << "- LiDAR output: **" << fixed(rep.cloud_hz, 2) << " Hz** (scans fused and mapped per second); fused images: "
     << fixed(rep.image_hz, 2) << " Hz per RGB-D camera\n"
     << "- latency from a scan's release to the end of mapping: median " << fixed(rep.scan_latency_median_ms, 1) << " ms, p95 "
     << fixed(rep.scan_latency_p95_ms, 1) << " ms; image: median " << fixed(rep.image_latency_median_ms, 1) << " ms, p95 "
     << fixed(rep.image_latency_p95_ms, 1) << " ms\n"
     << "- CPU load of the whole process: **" << fixed(100 * rep.cpu_load, 1) << " %** (100 % = one core)\n"
     << "- memory: resident " << (rep.memory.empty() ? std::string("-") : fixed(rep.memory.front().rss_mb, 0) + " MiB after the first scan, " +
                                                                           fixed(rep.memory.back().rss_mb, 0) + " MiB after the last")
     << ", peak " << fixed(rep.peak_rss_mb, 0) << " MiB; the map holds " << map.size() << " voxels (bounded: crop radius "
     << fixed(cfg.map.crop_radius_m, 0) << " m, at most " << cfg.map.max_voxels << ")\n"
     << "- camera frames for scans: " << syncLine(rep.scan_sync) << "\n";
  if (!rep.image_sync.empty()) md << "- thermal frames for fused images: " << syncLine(rep.image_sync) << "\n";
  md << "- the paper (Table 2, Intel i7-8559U with an EdgeTPU and the iGPU for the CNNs): all modules at 204.3 % CPU, "
        "8.9 Hz image and 9.5 Hz cloud output\n\n";
  if (!point_wise.empty()) {
    md << "## Point-wise IoU (each point against its ground-truth label)\n\n" << eval::iouTableMarkdown(point_wise, space) << "\n"
       << chart("iou_point_wise.png", point_wise, "point-wise IoU") << "\n";
  }
  if (!point_vs_map.empty()) {
    md << "## Point-vs-map IoU (each point against the ground-truth voxel map, static classes)\n\n"
       << eval::iouTableMarkdown(point_vs_map, space) << "\n";
  }
  if (mvm) {
    md << "## Voxel-wise IoU of the semantic map\n\nThe map observed " << mvm->observed << " of " << mvm->gt_voxels
       << " ground-truth voxels (" << fixed(100 * mvm->coverage(), 1) << " %).\n\n" << eval::iouTableMarkdown(voxel_wise, space) << "\n";
  }
  if (!pixel_wise.empty()) {
    md << "## Pixel-wise IoU of the fused semantic images (RGB-D cameras, every " << kPixelStride << "th pixel in u and v)\n\n" << eval::iouTableMarkdown(pixel_wise, space) << "\n"
       << chart("iou_pixel_wise.png", pixel_wise, "pixel-wise IoU") << "\n";
  }
  md << "## Pictures\n\nFused semantic images over RGB (every " << o.images_every << "th frame is in `images/`):\n\n";
  for (const auto& p : sink.imagePictures()) {
    const fs::path copy = report_dir / "img" / p.filename();
    fs::copy_file(p, copy, fs::copy_options::overwrite_existing);
    md << "![" << p.filename().string() << "](" << rel(copy, report_dir) << ")\n";
  }
  md << "\nFused point clouds from above (class colours, brighter is higher; every " << o.clouds_every
     << "th scan is in `clouds/` as PLY):\n\n";
  const auto& clouds = sink.cloudPictures();
  for (std::size_t k = 0; k < clouds.size(); k += std::max<std::size_t>(1, clouds.size() / 3)) {
    md << "![" << clouds[k].filename().string() << "](" << rel(clouds[k], report_dir) << ")\n";
  }
  md << "\nThe semantic map from above (" << map.size() << " voxels of " << map.config().voxel_size_m << " m; `map.ply`, `map.sfmap`):\n\n"
     << "![map](img/map_top.png)\n\n## Files\n\n"
     << "- [metrics.json](../metrics.json), [timing.csv](../timing.csv), [memory.csv](../memory.csv), [iou.csv](../iou.csv), "
        "[config.yaml](../config.yaml)\n";

  written.push_back(out / "timing.csv");
  io::atomicWriteText(written.back(), rep.stagesCsv());
  written.push_back(out / "memory.csv");
  io::atomicWriteText(written.back(), rep.memoryCsv());
  written.push_back(out / "iou.csv");
  io::atomicWriteText(written.back(), eval::iouTableCsv(all, space));
  nlohmann::json metrics = {{"sequence", o.sequence},
                            {"lidar", net ? cfg.lidar_model : std::string("sim")},
                            {"camera_frames_missing_for_scans", sink.missingFrames()},
                            {"timing", nlohmann::json::parse(rep.json())},
                            {"map", {{"voxels", map.size()}, {"gt_coverage", mvm ? mvm->coverage() : 0.0}}},
                            {"results", nlohmann::json::parse(eval::iouJson(all, space))}};
  written.push_back(out / "metrics.json");
  io::atomicWriteText(written.back(), metrics.dump(2) + "\n");
  written.push_back(report_dir / "report.md");
  io::atomicWriteText(written.back(), md.str());
  written.push_back(report_dir / "index.html");
  io::atomicWriteText(written.back(), eval::markdownToHtml(md.str(), o.title + ": " + seq.manifest().name));

  if (o.quiet) return {all, mvm, rep};
  std::cout << "\n" << rep.table() << "\nLiDAR output " << fixed(rep.cloud_hz, 2) << " Hz, images " << fixed(rep.image_hz, 2)
            << " Hz per camera, CPU load " << fixed(100 * rep.cpu_load, 1) << " %, peak memory " << fixed(rep.peak_rss_mb, 0) << " MiB\n";
  for (const auto& r : all) {
    std::cout << r.kind << " mIoU, " << r.name << ": " << fixed(100 * r.cm.meanIou(), 1) << " %\n";
  }
  std::cout << written.size() << " files in " << out.string() << "\nreport: " << (report_dir / "index.html").string() << "\n";
  return {all, mvm, rep};
}

namespace {

void addOutputOptions(CLI::App* cmd, RunOptions& o) {
  cmd->add_option("--config", o.config, "pipeline config YAML (docs/pipeline.md; default: the built-in defaults)");
  cmd->add_option("--playback", o.playback, "realtime or fast (overrides the config)");
  cmd->add_option("--speed", o.speed, "real-time playback speed (overrides the config)");
  cmd->add_option("--duration", o.duration_s, "seconds of the sequence to run (0: all; overrides the config)");
  cmd->add_option("--clouds-every", o.clouds_every, "write every n-th fused scan as PLY (0: none)")->capture_default_str();
  cmd->add_option("--images-every", o.images_every, "write every n-th fused image (0: none)")->capture_default_str();
  cmd->add_flag("--image-probs", o.image_probs, "also write the fused images' probabilities (.npz, 24 MB each at 848x480)");
}

}  // namespace

void addRunCommands(CLI::App& app, const GlobalOptions& global) {
  {
    auto* cmd = app.add_subcommand("run", "Run the online pipeline over a sequence: fused clouds and images, the map, timing (Table 2), evaluation, report");
    auto o = std::make_shared<RunOptions>();
    cmd->add_option("--sequence", o->sequence, "sequence folder")->required();
    cmd->add_option("--out", o->out, "output folder")->required();
    addOutputOptions(cmd, *o);
    addLidarModelOptions(cmd, o->lidar);
    cmd->callback([o, &global] { runPipeline(*o, loadLabelSpace(global)); });
  }
  {
    auto* cmd = app.add_subcommand("demo", "Simulate the default campus flight (cached), run the whole pipeline on it and write report/index.html");
    auto o = std::make_shared<RunOptions>();
    auto sim_duration = std::make_shared<double>(10.0);
    o->out = "demo-out";
    o->lidar.model = kAdaptedModel;
    cmd->add_option("--out", o->out, "output folder (the simulation is cached in it)")->capture_default_str();
    cmd->add_option("--flight-duration", *sim_duration, "seconds of flight to simulate")->capture_default_str();
    addOutputOptions(cmd, *o);
    cmd->add_option("--lidar-model", o->lidar.model, "LiDAR network; the simulator's LiDAR model when the file is absent")
        ->capture_default_str();
    cmd->callback([o, sim_duration, &global] {
      const core::LabelSpace space = loadLabelSpace(global);
      const fs::path out(o->out);
      std::ostringstream name;
      name << "campus-" << *sim_duration << "s";
      const fs::path seq_dir = out / name.str();
      if (!fs::exists(seq_dir / "sequence.yaml")) {
        SimulateOptions sim;
        sim.world = "campus";
        sim.seed = 1;
        sim.duration_s = *sim_duration;
        sim.out = seq_dir.string();
        runSimulate(sim, global);
      } else {
        std::cout << "using the cached simulation in " << seq_dir.string() << "\n";
      }
      RunOptions run = *o;
      run.sequence = seq_dir.string();
      run.out = (out / "run").string();
      run.title = "semfuse demo";
      const io::Sequence seq = io::Sequence::open(seq_dir);
      const std::size_t frame = seq.manifest().lidars.at(0).stamps_s.size() / 2;
      fs::create_directories(fs::path(run.out) / "report" / "img" / "inputs");
      run.inputs = writePreview(seq, frame, fs::path(run.out) / "report" / "img" / "inputs", space);
      if (!fs::exists(run.lidar.model)) {
        std::cout << "no LiDAR network at " << run.lidar.model << ": the simulator's LiDAR model stands in\n";
        run.lidar.model.clear();
      } else if (run.lidar.model == kAdaptedModel) {
        run.note = "The LiDAR network was adapted to the OS0-128 by label propagation (docs/labelprop.md): "
                   "pseudo-labels from the camera-only maps of two other flights, virtual scans of a tilted car drive, "
                   "and the source drives; this flight was not among them. `semfuse demo --lidar-model " +
                   std::string(kSourceModel) + "` shows the source model and its domain gap instead.";
      } else if (run.lidar.model == kSourceModel) {
        run.note = "The LiDAR network is the source model, trained on simulated car drives with an HDL-64E-like "
                   "sensor: on the UAV's OS0-128 it suffers the domain gap of the paper's Sec. 3.5 (docs/lidar.md), "
                   "which is why LiDAR-only IoU is low and the fused cloud is good only inside the cameras' view. "
                   "Label propagation adapts it: the demo's default network (docs/labelprop.md).";
      }
      // A network trained for another sensor gets the OS0-128's own input statistics (no
      // labels needed: the adapted normalisation of Sec. 3.2); the adapted network was
      // trained with this sensor's projection and statistics already.
      if (!run.lidar.model.empty() && run.lidar.model != kAdaptedModel && run.lidar.norm.empty()) {
        run.lidar.norm = (out / "os0_norm.yaml").string();
        if (!fs::exists(run.lidar.norm)) lidarStatsYaml(seq_dir.string(), 5, 2, run.lidar.norm);
      }
      runPipeline(run, space);
    });
  }
}

}  // namespace semfuse::apps
