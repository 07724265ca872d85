#include "semfuse/workflows/run_and_evaluate.hpp"

#include <chrono>
#include <cstdio>
#include <iomanip>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "semfuse/core/log_prob.hpp"
#include "semfuse/eval/pictures.hpp"
#include "semfuse/eval/viewer.hpp"
#include "semfuse/io/file_util.hpp"
#include "semfuse/io/image_io.hpp"
#include "semfuse/io/ply.hpp"
#include "semfuse/mapping/map_export.hpp"
#include "semfuse/perception/lidar_segmenter.hpp"
#include "semfuse/pipeline/runtime.hpp"
#include "semfuse/sim/error_models.hpp"
#include "semfuse/workflows/bag_io.hpp"
#include "semfuse/workflows/text.hpp"
#include "semfuse/workflows/view.hpp"

namespace semfuse::workflows {

namespace fs = std::filesystem;

std::vector<eval::IouResult> RunEvaluation::pointWiseRows() const {
  if (!fused.has_point_truth) return {};
  return {{"LiDAR-only, all points", "point-wise", lidar.point_all},
          {"LiDAR-only, camera FoV", "point-wise", lidar.point_fov},
          {"fused, all points", "point-wise", fused.point_all},
          {"fused, camera FoV", "point-wise", fused.point_fov}};
}

std::vector<eval::IouResult> RunEvaluation::pointVsMapRows() const {
  if (!fused.has_map_truth) return {};
  return {{"LiDAR-only, all points", "point-vs-map", lidar.map_all},
          {"fused, all points", "point-vs-map", fused.map_all},
          {"fused, camera FoV", "point-vs-map", fused.map_fov}};
}

std::vector<eval::IouResult> RunEvaluation::voxelWiseRows() const {
  if (!map) return {};
  return {{"fused map", "voxel-wise", map->cm}};
}

std::vector<eval::IouResult> RunEvaluation::pixelWiseRows() const {
  if (!has_pixel_truth) return {};
  return {{cnn_name, "pixel-wise", cnn}, {"fused image", "pixel-wise", fused_image}};
}

std::vector<eval::IouResult> RunEvaluation::allRows() const {
  std::vector<eval::IouResult> all;
  for (auto rows : {pointWiseRows(), pointVsMapRows(), voxelWiseRows(), pixelWiseRows()}) all.insert(all.end(), rows.begin(), rows.end());
  return all;
}

namespace {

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
          const eval::GroundTruthMap* gt, RunEvaluation& evaluation)
      : seq_(seq), space_(space), o_(o), out_(out), gt_(gt), ev_(evaluation) {
    fs::create_directories(out / "clouds");
    fs::create_directories(out / "images");
    fs::create_directories(out / "report" / "img");
  }

  void scan(const pipeline::ScanResult& r) {
    const std::vector<core::ClassId> pred = r.cloud.argmaxLabels();
    std::optional<std::vector<core::ClassId>> map_truth;
    if (gt_) map_truth = gt_->labelsAt(r.cloud, geometry::SE3());
    ev_.fused.add(r.cloud.labels, map_truth ? &*map_truth : nullptr, pred, r.in_camera);
    if (!r.lidar_labels.empty()) ev_.lidar.add(r.cloud.labels, map_truth ? &*map_truth : nullptr, r.lidar_labels, r.in_camera);
    for (std::size_t c = 0; c < r.frames.size(); ++c) ev_.camera_frames_missing += r.frames[c] == SIZE_MAX ? 1 : 0;
    if (const auto T_W_B = seq_.trajectory().tryPoseAt(r.cloud.stamp_s); T_W_B && (poses_.empty() || r.cloud.stamp_s > poses_.endTime()))
      poses_.append(r.cloud.stamp_s, *T_W_B);
    if (o_.clouds_every == 0 || r.scan % o_.clouds_every != 0) return;
    const std::string name = stem("scan_", r.scan);
    written_.push_back(out_ / "clouds" / (name + "_fused.ply"));
    io::writePly(written_.back(), r.cloud, &space_, {true, true});
    viewer_scans_.push_back(eval::viewerLayerFromCloud(r.cloud, written_.back().stem().string()));
    const fs::path top = out_ / "report" / "img" / (name + "_top.png");
    io::writeImage(top, eval::topView(r.cloud.positions, pred, space_, 0.1, 900, 2));
    cloud_pictures_.push_back(top);
  }

  void image(const pipeline::ImageResult& r) {
    const pipeline::CameraFrame& f = *r.frame;
    const io::CameraStream& stream = seq_.manifest().cameras.at(f.camera);
    if (!f.label.empty()) {
      ev_.has_pixel_truth = true;
      const std::size_t C = space_.size();
      for (int v = kPixelStride / 2; v < f.label.rows; v += kPixelStride) {
        const auto* gt = f.label.ptr<std::uint8_t>(v);
        for (int u = kPixelStride / 2; u < f.label.cols; u += kPixelStride) {
          ev_.fused_image.add(gt[u], r.labels.at<std::uint8_t>(v, u));
          ev_.cnn.add(gt[u], core::argmax(f.scores->at(u, v), C));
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
  const std::vector<fs::path>& written() const { return written_; }
  const std::vector<fs::path>& cloudPictures() const { return cloud_pictures_; }
  const std::vector<fs::path>& imagePictures() const { return image_pictures_; }
  /// The body's poses at the scans, and the written clouds as the viewer draws them.
  const geometry::Trajectory& poses() const { return poses_; }
  std::vector<eval::ViewerLayer>& viewerScans() { return viewer_scans_; }

 private:
  const io::Sequence& seq_;
  const core::LabelSpace& space_;
  const RunOptions& o_;
  fs::path out_;
  const eval::GroundTruthMap* gt_;
  RunEvaluation& ev_;
  std::vector<fs::path> written_, cloud_pictures_, image_pictures_;
  std::map<std::string, int> picture_cameras_;
  geometry::Trajectory poses_;
  std::vector<eval::ViewerLayer> viewer_scans_;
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

/// The report's head: what ran on what.
std::string describeRun(const RunOptions& o, const io::Sequence& seq, const pipeline::Runtime& runtime, const pipeline::PipelineReport& rep) {
  const pipeline::PipelineConfig& cfg = runtime.config();
  const perception::LidarSegmenter* net = runtime.lidarNetwork();
  std::ostringstream md;
  md << "# " << o.title << ": " << seq.manifest().name << "\n\n"
     << (o.bag.empty() ? "Sequence `" + o.sequence : "Bag `" + o.bag) << "`: " << rep.scans_out << " scans and " << rep.images_out << " fused images over "
     << fixed(rep.data_s, 1) << " s of sensor data in " << fixed(rep.wall_s, 1) << " s (" << playbackWords(cfg) << ") on "
     << std::thread::hardware_concurrency() << " cores. LiDAR distribution: "
     << (net ? "the network `" + cfg.lidar_model + "` at " + std::to_string(net->config().input.networkProjection().width) + "x" +
                   std::to_string(net->config().input.networkProjection().height) + (cfg.lidar_norm.empty() ? "" : ", input statistics `" + cfg.lidar_norm + "`")
            : std::string("the simulator's LiDAR error model"))
     << ". Camera semantics: "
     << (cfg.camera_backend == pipeline::Backend::kNetwork
             ? "the image networks `" + cfg.camera_segmenter + "`, `" + cfg.camera_detector + "` and, on the thermal images after AGC, `" +
                   cfg.thermal_detector + "` (an RGB-trained person detector standing in for a thermal one)"
             : std::string("the simulator's error models (stand-ins for the image CNNs)"))
     << ". Fusion mode: " << fusion::fusionModeName(cfg.cloud.mode) << ". The effective config is `config.yaml`.\n\n";
  if (!o.note.empty()) md << o.note << "\n\n";
  return md.str();
}

/// The report's timing section (the paper's Table 2).
std::string timingSection(const pipeline::PipelineReport& rep, const pipeline::PipelineConfig& cfg, std::size_t map_voxels) {
  std::ostringstream md;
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
     << ", peak " << fixed(rep.peak_rss_mb, 0) << " MiB; the map holds " << map_voxels << " voxels (bounded: crop radius "
     << fixed(cfg.map.crop_radius_m, 0) << " m, at most " << cfg.map.max_voxels << ")\n"
     << "- camera frames for scans: " << syncLine(rep.scan_sync) << "\n";
  if (!rep.image_sync.empty()) md << "- thermal frames for fused images: " << syncLine(rep.image_sync) << "\n";
  md << "- the paper (Table 2, Intel i7-8559U with an EdgeTPU and the iGPU for the CNNs): all modules at 204.3 % CPU, "
        "8.9 Hz image and 9.5 Hz cloud output\n\n";
  return md.str();
}

/// The report's IoU sections, with their bar charts.
std::string iouSections(const RunEvaluation& ev, const core::LabelSpace& space, const fs::path& report_dir) {
  const auto chart = [&](const std::string& name, const std::vector<eval::IouResult>& r, const std::string& title) -> std::string {
    const fs::path p = report_dir / "img" / name;
    eval::writeIouBarChart(p, r, space, title);
    return "![" + title + "](" + rel(p, report_dir) + ")\n";
  };
  std::ostringstream md;
  if (const auto rows = ev.pointWiseRows(); !rows.empty()) {
    md << "## Point-wise IoU (each point against its ground-truth label)\n\n" << eval::iouTableMarkdown(rows, space) << "\n"
       << chart("iou_point_wise.png", rows, "point-wise IoU") << "\n";
  }
  if (const auto rows = ev.pointVsMapRows(); !rows.empty()) {
    md << "## Point-vs-map IoU (each point against the ground-truth voxel map, static classes)\n\n"
       << eval::iouTableMarkdown(rows, space) << "\n";
  }
  if (ev.map) {
    md << "## Voxel-wise IoU of the semantic map\n\nThe map observed " << ev.map->observed << " of " << ev.map->gt_voxels
       << " ground-truth voxels (" << fixed(100 * ev.map->coverage(), 1) << " %).\n\n" << eval::iouTableMarkdown(ev.voxelWiseRows(), space) << "\n";
  }
  if (const auto rows = ev.pixelWiseRows(); !rows.empty()) {
    md << "## Pixel-wise IoU of the fused semantic images (RGB-D cameras, every " << kPixelStride << "th pixel in u and v)\n\n"
       << eval::iouTableMarkdown(rows, space) << "\n" << chart("iou_pixel_wise.png", rows, "pixel-wise IoU") << "\n";
  }
  return md.str();
}

/// The report's pictures and files sections.
std::string pictureSections(const RunOptions& o, const RunSink& sink, const mapping::SemanticMap& map, const fs::path& report_dir) {
  std::ostringstream md;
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
  md << "\n" << (eval::viewerAvailable() ? "[The 3D view](viewer/index.html): the map, the fused clouds written, the trajectory "
                                             "and the camera frusta (offline; drag to turn, a slider over the scans).\n"
                                           : "No 3D view: this semfuse was built without three.js (scripts/install-npm-deps.sh).\n")
     << "\nThe semantic map from above (" << map.size() << " voxels of " << map.config().voxel_size_m << " m; `map.ply`, `map.sfmap`):\n\n"
     << "![map](img/map_top.png)\n\n## Files\n\n"
     << "- [metrics.json](../metrics.json), [timing.csv](../timing.csv), [memory.csv](../memory.csv), [iou.csv](../iou.csv), "
        "[config.yaml](../config.yaml)\n";
  return md.str();
}

/// The map, its picture and its evaluation.
void writeMap(const mapping::SemanticMap& map, const core::LabelSpace& space, const fs::path& out, const eval::GroundTruthMap* gt,
              RunSummary& s) {
  s.written.push_back(out / "map.sfmap");  // the whole state: a run can resume from it
  map.save(s.written.back());
  s.written.push_back(out / "map_compact.sfmap");  // the distribution only, 40 B a voxel
  map.saveCompact(s.written.back());
  s.written.push_back(out / "map.ply");
  mapping::writeMapPly(s.written.back(), map, space);
  std::vector<Eigen::Vector3f> means;
  std::vector<core::ClassId> labels;
  for (std::size_t i = 0; i < map.size(); ++i) {
    const mapping::Voxel v = map.voxel(i);
    means.push_back(v.mean);
    labels.push_back(v.label);
  }
  io::writeImage(out / "report" / "img" / "map_top.png", eval::topView(means, labels, space, map.config().voxel_size_m, 1400));
  if (gt) s.evaluation.map = eval::mapVsMap(map, *gt);
}

/// The body's poses at the scans and the cameras (what `semfuse view RUN` reads besides the
/// map and the clouds), and the report's 3D view, from what is in memory.
void writeRunView(const RunOptions& o, const io::Sequence& seq, const mapping::SemanticMap& map, const core::LabelSpace& space,
                  RunSink& sink, RunSummary& s, const Feedback& feedback) {
  const auto start = std::chrono::steady_clock::now();
  const fs::path out(o.out);
  if (!sink.poses().empty()) {
    s.written.push_back(out / kRunTrajectoryFile);
    io::writeTumTrajectory(s.written.back(), sink.poses());
  }
  const std::vector<eval::ViewerCamera> cameras = viewerCameras(seq.manifest());
  s.written.push_back(out / kRunCamerasFile);
  writeViewerCameras(s.written.back(), cameras);
  if (!eval::viewerAvailable()) return;
  const eval::ViewerScene scene =
      runScene(o.title + ": " + seq.manifest().name, eval::viewerLayerFromMap(map), std::move(sink.viewerScans()), sink.poses(), cameras);
  const auto files = eval::writeViewer(out / "report" / "viewer", scene, space);
  s.written.insert(s.written.end(), files.begin(), files.end());
  std::uintmax_t bytes = 0;
  for (const auto& f : files) bytes += fs::file_size(f);
  char line[160];
  std::snprintf(line, sizeof line, "3D view: %zu map voxels and %zu clouds, %.1f MB in %.2f s", map.size(), scene.scans.size(), bytes / 1e6,
                std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
  feedback.line(line);
}

}  // namespace

pipeline::PipelineConfig effectiveConfig(const RunOptions& o) {
  pipeline::PipelineConfig cfg = o.config.empty() ? pipeline::PipelineConfig() : pipeline::loadPipelineConfig(o.config);
  if (o.playback) cfg.playback = *o.playback;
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
  return cfg;
}

std::string playbackWords(const pipeline::PipelineConfig& cfg) {
  return cfg.playback == pipeline::Playback::kRealTime ? "real-time playback at " + fixed(cfg.speed, 2) + "x" : std::string("as fast as possible");
}

io::Sequence openRunInput(const RunOptions& o) {
  if (o.bag.empty()) return io::Sequence::open(o.sequence);
  const fs::path bag(o.bag);
  const fs::path topics = o.topics.empty() ? bag.parent_path() / (bag.stem().string() + ".topics.yaml") : fs::path(o.topics);
  return io::openBag(bag, io::readBagTopics(topics));
}

RunSummary runAndEvaluate(const RunOptions& o, const core::LabelSpace& space, const Feedback& feedback) {
  const io::Sequence seq = openRunInput(o);
  const pipeline::PipelineConfig cfg = effectiveConfig(o);
  const fs::path out(o.out), report_dir = out / "report";
  fs::create_directories(out);
  io::atomicWriteText(out / "config.yaml", pipeline::pipelineConfigYaml(cfg));
  const sim::SimulatedPerception simulated({}, space);  // what the "sim" backends stand for
  pipeline::Runtime runtime(seq, space, cfg, &simulated);
  const std::optional<eval::GroundTruthMap> gt = eval::loadGroundTruthMap(seq);
  RunSummary s{RunEvaluation(space.size()), {}, {}, {}};
  if (cfg.camera_backend == pipeline::Backend::kNetwork) s.evaluation.cnn_name = "image CNN (" + fs::path(cfg.camera_segmenter).stem().string() + ")";
  RunSink sink(seq, space, o, out, gt ? &*gt : nullptr, s.evaluation);
  pipeline::SequenceSource source = runtime.sequenceSource();
  std::optional<BagRecorder> recorder;
  if (!o.record.empty()) recorder.emplace(o.record, seq, space, o.record_log_probs);
  std::size_t scans = 0;
  {
    pipeline::SequenceSource count = runtime.sequenceSource();
    while (const auto e = count.next()) scans += e->kind == pipeline::SensorEvent::Kind::kLidar ? 1 : 0;
    const perception::LidarSegmenter* net = runtime.lidarNetwork();
    feedback.line(o.title + ": " + (o.bag.empty() ? o.sequence : o.bag) + ", " + std::to_string(scans) + " scans of " + runtime.scanFusion().lidar().name + ", " +
                          std::to_string(seq.manifest().cameras.size()) + " cameras; " + playbackWords(cfg) + "; LiDAR: " +
                          (net ? "network " + cfg.lidar_model : std::string("the simulator's LiDAR model")) + "; " +
                  std::to_string(std::thread::hardware_concurrency()) + " cores");
  }
  s.timing = runtime.run(source,
                         {[&](const pipeline::ScanResult& r) {
                            sink.scan(r);
                            if (recorder) recorder->scan(r);
                          },
                          [&](const pipeline::ImageResult& r) {
                            sink.image(r);
                            if (recorder) recorder->image(r);
                          },
                          [&](std::size_t camera, std::size_t frame) { return sink.wantProbabilities(camera, frame); }},
                         [&](std::size_t done, double) { feedback.step(done, scans, "pipeline"); });
  s.written = sink.written();
  writeMap(runtime.map(), space, out, gt ? &*gt : nullptr, s);
  writeRunView(o, seq, runtime.map(), space, sink, s, feedback);
  if (recorder) {
    recorder->finish(runtime.map(), seq.trajectory().startTime() + s.timing.data_s);
    feedback.line("recorded " + std::to_string(recorder->messages()) + " messages in " + o.record);
    s.written.insert(s.written.begin(), o.record);
  }

  std::ostringstream md;
  md << describeRun(o, seq, runtime, s.timing);
  if (!o.inputs.empty()) {
    md << "## Sensor inputs\n\n";
    for (const auto& p : o.inputs) md << "![" << p.filename().string() << "](" << rel(p, report_dir) << ")\n";
    md << "\n";
  }
  md << timingSection(s.timing, runtime.config(), runtime.map().size()) << iouSections(s.evaluation, space, report_dir)
     << pictureSections(o, sink, runtime.map(), report_dir);
  s.report_md = md.str();

  const std::vector<eval::IouResult> all = s.evaluation.allRows();
  const auto write = [&](const fs::path& p, const std::string& text) {
    s.written.push_back(p);
    io::atomicWriteText(p, text);
  };
  write(out / "timing.csv", s.timing.stagesCsv());
  write(out / "memory.csv", s.timing.memoryCsv());
  write(out / "iou.csv", eval::iouTableCsv(all, space));
  const nlohmann::json metrics = {{"sequence", o.bag.empty() ? o.sequence : o.bag},
                                  {"lidar", runtime.lidarNetwork() ? cfg.lidar_model : std::string("sim")},
                                  {"camera_frames_missing_for_scans", s.evaluation.camera_frames_missing},
                                  {"timing", nlohmann::json::parse(s.timing.json())},
                                  {"map", {{"voxels", runtime.map().size()}, {"gt_coverage", s.evaluation.map ? s.evaluation.map->coverage() : 0.0}}},
                                  {"results", nlohmann::json::parse(eval::iouJson(all, space))}};
  write(out / "metrics.json", metrics.dump(2) + "\n");
  write(report_dir / "report.md", s.report_md);
  write(report_dir / "index.html", eval::markdownToHtml(s.report_md, o.title + ": " + seq.manifest().name));
  return s;
}

}  // namespace semfuse::workflows
