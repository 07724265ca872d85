// `semfuse experiment labelprop`: the label-propagation ablation of the paper's Table 5 in
// the simulator, with its Tables 4 and 6, end to end and resumable:
//   1. data: UAV flights for label propagation, held-out flights of other seeds with their
//      ground-truth voxel maps, a tilted car drive for the virtual scans, the source drives;
//   2. pseudo-labels of the label-propagation flights from the camera-only map, the fused
//      map and single scans (workflows::propagateLabels), and virtual scans of the target
//      sensor (labelprop::writeVirtualScans, the Paris-CARLA-3D step);
//   3. one retraining of the source network per arm (learning::train), from the source
//      weights, with and without the intensity channel;
//   4. every network in the online pipeline over the held-out flights (runPipeline): the
//      point-vs-map IoU of its LiDAR-only and fused clouds, and its map against the map.
// Every step's output is cached in OUT: a run that stops goes on where it stopped (a
// training from its last epoch).
#include <chrono>
#include <iomanip>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "commands.hpp"
#include "semfuse/workflows/lidar_stats.hpp"
#include "info_command.hpp"
#include "progress.hpp"
#include "semfuse/core/error.hpp"
#include "semfuse/io/file_util.hpp"
#include "semfuse/io/kitti_export.hpp"
#include "semfuse/labelprop/virtual_scan.hpp"
#include "semfuse/workflows/label_propagation.hpp"

namespace semfuse::apps {
namespace {

namespace fs = std::filesystem;
using workflows::PseudoLabelSource;
using Clock = std::chrono::steady_clock;

struct WorldSeed {
  std::string world;
  std::uint64_t seed;
  std::string name() const { return world + "-" + std::to_string(seed); }
};

/// The sizes of a mode. The full mode is what docs/results.md reports; the quick mode runs
/// every step on tiny data (CI).
struct Sizes {
  double flight_s, drive_s, source_drive_s;
  std::vector<WorldSeed> lp_flights, held_out, source_drives;
  std::size_t virtual_every, stats_every;
  int epochs;
  std::size_t source_scans, virtual_scans, pseudo_scans;  ///< per part of the mix (per flight for pseudo)
};

Sizes fullSizes() {
  return {30, 30, 30, {{"campus", 6}, {"disaster", 5}}, {{"campus", 1}, {"disaster", 1}},
          {{"campus", 2}, {"campus", 3}, {"disaster", 2}}, 2, 5, 5, 200, 150, 200};
}

Sizes quickSizes() {
  return {1, 1, 1, {{"campus", 6}, {"disaster", 5}}, {{"campus", 1}}, {{"campus", 2}}, 1, 1, 1, 8, 8, 8};
}

/// One row of Table 5: what the network is trained on.
struct Arm {
  std::string id;
  std::optional<PseudoLabelSource> pseudo;  ///< none: no label propagation
  bool virtual_scans, intensity, trained;
  double paper_miou;  ///< the paper's Table 5, for the row it stands for
};

const std::vector<Arm>& allArms() {
  static const std::vector<Arm> arms = {
      {"source", std::nullopt, false, true, false, 27.8},
      {"source+virtual", std::nullopt, true, true, true, 32.7},
      {"source+virtual-nointensity", std::nullopt, true, false, true, 41.2},
      {"fused-map", PseudoLabelSource::kFusedMap, true, true, true, 37.5},
      {"fused-map-nointensity", PseudoLabelSource::kFusedMap, true, false, true, 38.5},
      {"single-scan", PseudoLabelSource::kSingleScan, true, true, true, 49.4},
      {"single-scan-nointensity", PseudoLabelSource::kSingleScan, true, false, true, 57.0},
      {"camera-map-novirtual", PseudoLabelSource::kCameraMap, false, true, true, 57.6},
      {"camera-map-novirtual-nointensity", PseudoLabelSource::kCameraMap, false, false, true, 60.4},
      {"camera-map", PseudoLabelSource::kCameraMap, true, true, true, 57.8},
      {"camera-map-nointensity", PseudoLabelSource::kCameraMap, true, false, true, 63.2},
  };
  return arms;
}

std::string datasetsOf(const Arm& a) {
  return a.trained ? (a.virtual_scans ? "source + virtual" : "source") : "source (pretrained)";
}

struct Options {
  std::string out = "data/experiment-labelprop";
  bool quick = false;
  std::string source_model = kSourceModel;
  std::string source_data;  ///< empty: simulated into OUT/source
  std::vector<std::string> arms;
  int epochs = 0;
  int threads = 0;
};

std::string fixed(double v, int digits = 1) {
  std::ostringstream s;
  s << std::fixed << std::setprecision(digits) << v;
  return s.str();
}

std::string pct(double v) { return fixed(100 * v); }

double secondsSince(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

/// A step of the experiment on stdout, with its time.
class Steps {
 public:
  Steps() = default;
  template <class F>
  void run(const std::string& name, F&& f) {
    std::cout << "[" << fixed(secondsSince(start_), 0) << " s] " << name << std::endl;
    const auto t = Clock::now();
    f();
    seconds_[name] = secondsSince(t);
  }
  double total() const { return secondsSince(start_); }
  const nlohmann::ordered_json& seconds() const { return seconds_; }

 private:
  nlohmann::ordered_json seconds_ = nlohmann::ordered_json::object();
  Clock::time_point start_ = Clock::now();
};

bool done(const fs::path& kitti_root, const std::string& id) { return fs::exists(kitti_root / "sequences" / id / "poses.txt"); }

std::string sequenceId(std::size_t k) { return (k < 10 ? "0" : "") + std::to_string(k); }

void simulateOnce(const fs::path& dir, const WorldSeed& w, double duration_s, bool drive, double tilt_deg, bool gt_map,
                  const GlobalOptions& global) {
  if (fs::exists(dir / "sequence.yaml")) return;
  SimulateOptions s;
  s.world = w.world;
  s.seed = w.seed;
  s.drive = drive;
  s.duration_s = duration_s;
  s.out = dir.string();
  s.no_gt_map = !gt_map;
  s.lidar_tilt_deg = tilt_deg;
  runSimulate(s, global);
}

/// The pseudo-labels' own figures, kept beside them for a resumed run.
nlohmann::ordered_json pseudoLabelJson(const workflows::LabelPropagationStats& st) {
  return {{"labelled", st.labels.points ? static_cast<double>(st.labels.labelled) / st.labels.points : 0.0},
          {"coverage", st.coverage()},
          {"accuracy", st.quality.accuracy()},
          {"miou", st.quality.meanIou()},
          {"scans", st.scans_written}};
}

/// The seconds of a training run: the sum of train_log.csv's last column (over resumes).
double trainingSeconds(const fs::path& csv) {
  std::istringstream in(io::readTextFile(csv));
  double total = 0;
  std::string line;
  std::getline(in, line);  // header
  while (std::getline(in, line)) {
    const auto comma = line.rfind(',');
    if (comma != std::string::npos) total += std::atof(line.c_str() + comma + 1);
  }
  return total;
}

/// An arm's results over the held-out flights (summed, as the paper averages over its data).
struct ArmResult {
  explicit ArmResult(std::size_t C) : lidar_pvm(C), fused_pvm(C), lidar_pw(C), map(C) {}
  eval::ConfusionMatrix lidar_pvm, fused_pvm, lidar_pw, map;
  std::vector<double> lidar_pvm_per_flight;
};

void mergeRun(ArmResult& a, const workflows::RunSummary& r, const std::string& where) {
  const workflows::RunEvaluation& ev = r.evaluation;
  if (!ev.fused.has_map_truth || !ev.fused.has_point_truth || !ev.map) {
    throw std::runtime_error(where + ": the run has no point labels or no ground-truth map");
  }
  a.lidar_pvm.merge(ev.lidar.map_all);
  a.fused_pvm.merge(ev.fused.map_all);
  a.lidar_pw.merge(ev.lidar.point_all);
  a.map.merge(ev.map->cm);
  a.lidar_pvm_per_flight.push_back(ev.lidar.map_all.meanIou());
}

/// A map's labels over the ground-truth voxels `reference` observed, the voxels it missed
/// counted as misses (the paper's Table 6 counts the camera-only map over the full FoV so).
void addOverReference(eval::ConfusionMatrix& cm, const eval::MapVsMap& map, const eval::MapVsMap& reference,
                      const eval::GroundTruthMap& gt) {
  for (std::size_t i = 0; i < gt.size(); ++i) {
    if (reference.predicted[i] != core::kUnknownClass) cm.add(gt.labels()[i], map.predicted[i]);
  }
}

void runExperiment(const Options& o, const GlobalOptions& global) {
  const core::LabelSpace space = loadLabelSpace(global);
  const std::size_t C = space.size();
  Sizes sz = o.quick ? quickSizes() : fullSizes();
  if (o.epochs > 0) sz.epochs = o.epochs;
  std::vector<Arm> arms;
  if (o.arms.empty()) {
    arms = allArms();
  } else {
    for (const auto& id : o.arms) {
      const auto it = std::find_if(allArms().begin(), allArms().end(), [&](const Arm& a) { return a.id == id; });
      if (it == allArms().end()) {
        std::string known;
        for (const auto& a : allArms()) known += (known.empty() ? "" : ", ") + a.id;
        throw std::invalid_argument("--arms: unknown arm '" + id + "' (one of " + known + ")");
      }
      arms.push_back(*it);
    }
    // The source arm is every table's reference.
    if (arms.front().id != "source") arms.insert(arms.begin(), allArms().front());
  }
  // Trained in the order given; the tables list the arms in the paper's order.
  std::vector<Arm> table_arms;
  for (const auto& a : allArms()) {
    if (std::any_of(arms.begin(), arms.end(), [&](const Arm& b) { return b.id == a.id; })) table_arms.push_back(a);
  }
  if (!fs::exists(o.source_model)) throw core::FileError(o.source_model, "no such file (the source network, --source-model)");
  const fs::path out(o.out);
  fs::create_directories(out);
  nlohmann::ordered_json metrics = {{"mode", o.quick ? "quick" : "full"}, {"source_model", o.source_model}};
  // Parts of metrics.json are built apart and joined at the end: an ordered_json's members
  // move when another is added, so no reference into it may be kept.
  Steps steps;

  // 1. Data.
  std::vector<fs::path> lp_dirs, held_dirs;
  fs::path source_root = o.source_data.empty() ? out / "source" : fs::path(o.source_data);
  const fs::path drive_dir = out / "drive-tilt-campus-6";
  steps.run("simulate", [&] {
    for (const auto& w : sz.lp_flights) {
      lp_dirs.push_back(out / "flights" / w.name());
      simulateOnce(lp_dirs.back(), w, sz.flight_s, false, 0, false, global);
    }
    for (const auto& w : sz.held_out) {
      held_dirs.push_back(out / "held-out" / w.name());
      simulateOnce(held_dirs.back(), w, sz.flight_s, false, 0, true, global);
      if (!fs::exists(held_dirs.back() / "gt" / "voxels.npz")) {
        throw core::FileError(held_dirs.back(), "held-out flight without gt/voxels.npz (simulated with --no-gt-map?)");
      }
    }
    simulateOnce(drive_dir, {"campus", 6}, sz.drive_s, true, 30, false, global);
    if (o.source_data.empty()) {
      for (std::size_t k = 0; k < sz.source_drives.size(); ++k) {
        if (done(source_root, sequenceId(k))) continue;
        const fs::path dir = out / "sim" / ("drive-" + sz.source_drives[k].name());
        simulateOnce(dir, sz.source_drives[k], sz.source_drive_s, true, 0, false, global);
        const io::Sequence seq = io::Sequence::open(dir);
        io::exportSemanticKitti(seq, seq.manifest().lidars.at(0).name, space, source_root, sequenceId(k));
        fs::remove_all(dir);  // only the exported layout is trained on
      }
    } else if (!fs::is_directory(source_root / "sequences")) {
      throw core::FileError(source_root, "no sequences/ folder (--source-data: a SemanticKITTI-layout root)");
    }
  });
  const io::Sequence target = io::Sequence::open(lp_dirs.front());
  if (target.manifest().lidars.empty()) throw std::invalid_argument(lp_dirs.front().string() + ": no LiDAR");
  const io::LidarStream target_lidar = target.manifest().lidars.front();

  // The source network's adapted input statistics on the target sensor (no labels: Sec. 3.2).
  const fs::path norm = out / "os0_norm.yaml";
  steps.run("target statistics", [&] {
    if (!fs::exists(norm)) workflows::lidarStatsYaml(lp_dirs.front().string(), sz.stats_every, 2, norm.string());
  });
  const LidarModelOptions source_net{o.source_model, norm.string(), "z,intensity"};

  // 2. Pseudo-labels and virtual scans.
  nlohmann::ordered_json pseudo_json = nlohmann::ordered_json::object();
  std::vector<PseudoLabelSource> sources;
  for (const auto& a : arms) {
    if (a.pseudo && std::find(sources.begin(), sources.end(), *a.pseudo) == sources.end()) sources.push_back(*a.pseudo);
  }
  for (const PseudoLabelSource src : sources) {
    const std::string name = workflows::pseudoLabelSourceName(src);
    steps.run(std::string("pseudo-labels: ") + name, [&] {
      for (std::size_t k = 0; k < lp_dirs.size(); ++k) {
        const fs::path root = out / "pseudo" / name, stats = root / ("stats-" + sequenceId(k) + ".json");
        if (!done(root, sequenceId(k)) || !fs::exists(stats)) {
          const io::Sequence seq = io::Sequence::open(lp_dirs[k]);
          pipeline::ScanFusion sf(seq, space);
          std::optional<perception::LidarSegmenter> net;
          if (src == PseudoLabelSource::kFusedMap) attachLidarModel(sf, net, source_net);
          workflows::LabelPropagationConfig cfg;
          cfg.source = src;
          cfg.sequence_id = sequenceId(k);
          PhasedProgress progress;
          const auto st = workflows::propagateLabels(sf, space, cfg, root, std::ref(progress));
          progress.finish();
          io::atomicWriteText(stats, pseudoLabelJson(st).dump(2) + "\n");
        }
        pseudo_json[name][sz.lp_flights[k].name()] = nlohmann::ordered_json::parse(io::readTextFile(stats));
      }
    });
  }
  bool any_virtual = false;
  for (const auto& a : arms) any_virtual = any_virtual || a.virtual_scans;
  if (any_virtual) {
    steps.run("virtual scans", [&] {
      if (done(out / "virtual", "00")) return;
      labelprop::VirtualScanSetup setup;
      setup.every = sz.virtual_every;
      PhasedProgress progress;
      labelprop::writeVirtualScans(io::Sequence::open(drive_dir), target_lidar, space, setup, out / "virtual", std::ref(progress));
      progress.finish();
    });
  }

  // 3. Retraining, one network per arm.
  const perception::LidarModelConfig source_cfg = perception::LidarSegmenter::load(o.source_model).config();
  const auto modelOf = [&](const Arm& a) { return a.trained ? (out / "arms" / a.id / "last.pt").string() : o.source_model; };
  for (const auto& a : arms) {
    if (!a.trained) continue;
    const fs::path dir = out / "arms" / a.id;
    steps.run("train " + a.id, [&] {
      if (fs::exists(dir / "done")) return;
      learning::TrainSetup setup;
      learning::TrainConfig& t = setup.train;
      // The recipe of config/train/labelprop_os0.yaml: the target sensor's projection
      // subsampled to 512 x 64, fine-tuned from the source weights, strong augmentation.
      t.model.net = source_cfg.net;
      t.model.class_names = source_cfg.class_names;
      t.model.input.projection = target_lidar.projection();
      t.model.input.subsample = 2;
      using perception::LidarChannel;
      t.model.input.channels = {LidarChannel::kRange, LidarChannel::kX, LidarChannel::kY, LidarChannel::kZ};
      if (a.intensity) t.model.input.channels.push_back(LidarChannel::kIntensity);
      t.model.net.in_channels = static_cast<int>(t.model.input.channels.size());
      setup.norm_from_training_set = true;
      t.epochs = sz.epochs;
      t.batch_size = 8;
      t.learning_rate = 2e-3;
      t.warmup_epochs = 0.5;
      t.threads = o.threads;
      t.augment = {180, 0.5, 2.0, 0.5, 0.15, 0.2};
      t.init_weights = o.source_model;
      t.out_dir = dir;
      if (fs::exists(dir / "last.pt")) t.resume = dir / "last.pt";
      setup.train_data.push_back({source_root, {}, learning::LabelEncoding::kSemfuse, 1, 0, 0, sz.source_scans});
      if (a.virtual_scans) setup.train_data.push_back({out / "virtual", {}, learning::LabelEncoding::kSemfuse, 1, 0, 0, sz.virtual_scans});
      if (a.pseudo) {
        const fs::path root = out / "pseudo" / workflows::pseudoLabelSourceName(*a.pseudo);
        for (std::size_t k = 0; k < lp_dirs.size(); ++k) {
          setup.train_data.push_back({root, {sequenceId(k)}, learning::LabelEncoding::kSemfuse, 1, 0, 0, sz.pseudo_scans});
        }
      }
      ConsoleFeedback feedback;
      workflows::trainLidarNetwork(setup, space, "experiment arm " + a.id, feedback);
      io::atomicWriteText(dir / "done", "trained\n");
    });
  }

  // 4. Evaluation on the held-out flights.
  std::map<std::string, ArmResult> results;
  std::vector<eval::MapVsMap> reference_maps, camera_maps;
  eval::ConfusionMatrix camera_fov_points(C), camera_map_full(C), camera_map_fov(C), source_map_full(C);
  std::vector<eval::GroundTruthMap> gts;
  for (const auto& dir : held_dirs) gts.push_back(*eval::loadGroundTruthMap(io::Sequence::open(dir)));
  const auto evalRun = [&](const fs::path& seq, const std::string& model, const std::string& norm_file, const fs::path& dir,
                           bool camera_only) {
    workflows::RunOptions r;
    r.sequence = seq.string();
    r.out = dir.string();
    r.playback = pipeline::Playback::kFast;
    r.clouds_every = 0;
    r.images_every = 0;
    r.title = "semfuse experiment labelprop";
    if (!model.empty()) r.lidar = {model, norm_file, "z,intensity"};
    r.adjust = [camera_only](pipeline::PipelineConfig& cfg) {
      cfg.image_fusion = false;  // the tables are of clouds and maps
      if (camera_only) cfg.cloud.mode = fusion::FusionMode::kCameraOnly;
    };
    return workflows::runAndEvaluate(r, space);
  };
  steps.run("evaluate the camera-only map", [&] {
    for (std::size_t f = 0; f < held_dirs.size(); ++f) {
      const workflows::RunSummary r = evalRun(held_dirs[f], "", "", out / "eval" / "camera-only" / held_dirs[f].filename(), true);
      if (!r.evaluation.map || !r.evaluation.fused.has_map_truth) throw std::runtime_error(held_dirs[f].string() + ": no ground-truth map");
      camera_maps.push_back(*r.evaluation.map);
      camera_map_fov.merge(r.evaluation.map->cm);
      camera_fov_points.merge(r.evaluation.fused.map_fov);
    }
  });
  for (const auto& a : arms) {
    steps.run("evaluate " + a.id, [&] {
      ArmResult res(C);
      for (std::size_t f = 0; f < held_dirs.size(); ++f) {
        const workflows::RunSummary r = evalRun(held_dirs[f], modelOf(a), a.trained ? "" : norm.string(), out / "eval" / a.id / held_dirs[f].filename(), false);
        mergeRun(res, r, (out / "eval" / a.id / held_dirs[f].filename()).string());
        if (a.id == "source") {
          reference_maps.push_back(*r.evaluation.map);
          source_map_full.merge(r.evaluation.map->cm);
          addOverReference(camera_map_full, camera_maps[f], *r.evaluation.map, gts[f]);
        }
      }
      results.emplace(a.id, std::move(res));
    });
  }

  // 5. Tables.
  const auto miou = [](const eval::ConfusionMatrix& cm) { return pct(cm.meanIou()); };
  std::string held;
  for (const auto& w : sz.held_out) held += (held.empty() ? "" : ", ") + w.name();
  std::ostringstream md;
  md << "# Label propagation: the ablation of the paper's Table 5, with Tables 4 and 6\n\n"
     << "`semfuse experiment labelprop" << (o.quick ? " --quick" : "") << "` in " << fixed(steps.total() / 60, 1) << " min"
     << " (" << (o.quick ? "quick mode: tiny sizes, the figures mean nothing" : "full mode") << "). Label propagation on "
     << lp_dirs.size() << " flights of " << sz.flight_s << " s (";
  for (std::size_t k = 0; k < sz.lp_flights.size(); ++k) md << (k ? ", " : "") << sz.lp_flights[k].name();
  md << "); every network evaluated on the held-out flights " << held << " (" << sz.flight_s
     << " s each, never used for label propagation) in the online pipeline. Training: " << sz.epochs << " epochs, batch 8, from the source "
     << "weights (`" << o.source_model << "`), at most " << sz.source_scans << " source, " << sz.virtual_scans << " virtual and "
     << sz.pseudo_scans << " pseudo-labelled scans per flight; the final weights, no model selection. The paper's "
     << "'Sem.KITTI' is our source domain (simulated car drives, HDL-64E-like), 'Paris' our virtual scans of a tilted drive.\n\n";
  md << "## Table 5: training data and pseudo-label source\n\nLiDAR-only mIoU %: point-vs-map (each point of each scan "
        "against the ground-truth voxel map, the paper's measure), per held-out flight and summed; point-wise (against the "
        "simulator's point labels); the map of the fused clouds against the ground-truth map (voxel-wise).\n\n"
     << "| training data | LP | intensity |";
  for (const auto& w : sz.held_out) md << " " << w.name() << " |";
  md << " point-vs-map | point-wise | fused map | paper | training |\n|---|---|---|";
  for (std::size_t f = 0; f < held_dirs.size(); ++f) md << "---|";
  md << "---|---|---|---|---|\n";
  nlohmann::ordered_json arms_json = nlohmann::ordered_json::object();
  std::ostringstream csv;
  csv << "arm,datasets,pseudo_labels,intensity,point_vs_map_miou,point_wise_miou,fused_point_vs_map_miou,map_miou,paper_miou\n";
  for (const auto& a : table_arms) {
    const ArmResult& r = results.at(a.id);
    const std::string lp = a.pseudo ? workflows::pseudoLabelSourceName(*a.pseudo) : "-";
    md << "| " << datasetsOf(a) << " | " << lp << " | " << (a.intensity ? "yes" : "-") << " |";
    for (double v : r.lidar_pvm_per_flight) md << " " << pct(v) << " |";
    const double train_min = a.trained ? trainingSeconds(out / "arms" / a.id / "train_log.csv") / 60 : 0.0;
    md << " **" << miou(r.lidar_pvm) << "** | " << miou(r.lidar_pw) << " | " << miou(r.map) << " | " << fixed(a.paper_miou) << " | "
       << (a.trained ? fixed(train_min) + " min" : std::string("-")) << " |\n";
    csv << a.id << "," << datasetsOf(a) << "," << lp << "," << a.intensity << "," << r.lidar_pvm.meanIou() << "," << r.lidar_pw.meanIou()
        << "," << r.fused_pvm.meanIou() << "," << r.map.meanIou() << "," << a.paper_miou / 100 << "\n";
    arms_json[a.id] = {{"datasets", datasetsOf(a)}, {"pseudo_labels", lp}, {"intensity", a.intensity},
                       {"point_vs_map_miou", r.lidar_pvm.meanIou()}, {"point_vs_map_miou_per_flight", r.lidar_pvm_per_flight},
                       {"point_wise_miou", r.lidar_pw.meanIou()}, {"fused_point_vs_map_miou", r.fused_pvm.meanIou()},
                       {"map_miou", r.map.meanIou()}, {"paper_miou", a.paper_miou / 100}, {"model", modelOf(a)},
                       {"training_seconds", a.trained ? trainingSeconds(out / "arms" / a.id / "train_log.csv") : 0.0}};
  }
  md << "\nThe image projection (camera-only fusion), point-vs-map in the camera FoV: " << miou(camera_fov_points)
     << " % (the paper: 55.1 %).\n\n";

  // The paper's expectations, checked on these figures.
  const auto has = [&](const std::string& id) { return results.count(id) > 0; };
  const auto val = [&](const std::string& id) { return results.at(id).lidar_pvm.meanIou(); };
  md << "## The paper's findings, checked\n\n";
  // The label-propagation network: the better of the camera-only-map arms with all the data.
  std::string best_lp;
  for (const char* id : {"camera-map", "camera-map-nointensity"}) {
    if (has(id) && (best_lp.empty() || val(id) > val(best_lp))) best_lp = id;
  }
  if (!best_lp.empty()) {
    const double gain = 100 * (val(best_lp) - val("source"));
    md << "- label propagation (" << best_lp << ") over the source network: " << (gain >= 0 ? "+" : "") << fixed(gain)
       << " points (expected: at least +20): " << (gain >= 20 ? "holds" : "does not hold") << "\n"
       << "- above the image projection's camera-FoV mIoU (" << miou(camera_fov_points) << " %): "
       << (val(best_lp) > camera_fov_points.meanIou() ? "holds" : "does not hold") << "\n";
    for (const char* other : {"fused-map", "single-scan"}) {
      const std::string x = std::string(other) + (best_lp == "camera-map" ? "" : "-nointensity");
      if (has(x)) {
        md << "- camera-only map better than " << other << " pseudo-labels (" << pct(val(best_lp)) << " against " << pct(val(x))
           << "): " << (val(best_lp) > val(x) ? "holds" : "does not hold") << "\n";
      }
    }
  }
  for (const auto& a : table_arms) {
    if (!a.trained || !a.intensity || !has(a.id + "-nointensity")) continue;
    const bool holds = val(a.id + "-nointensity") > val(a.id);
    md << "- " << a.id << ": without intensity better (" << pct(val(a.id + "-nointensity")) << " against " << pct(val(a.id))
       << "): " << (holds ? "holds" : "does not hold") << "\n";
  }

  // Table 4: the retrained networks per class, LiDAR-only ("single") and fused.
  std::vector<eval::IouResult> t4;
  for (const char* id : {"camera-map", "camera-map-nointensity"}) {
    if (!has(id)) continue;
    const std::string tag = std::string(has(id) && std::string(id).find("nointensity") != std::string::npos ? "without" : "with") + " intensity";
    t4.push_back({"single, " + tag, "point-vs-map", results.at(id).lidar_pvm});
    t4.push_back({"fused, " + tag, "point-vs-map", results.at(id).fused_pvm});
  }
  if (!t4.empty()) {
    md << "\n## Table 4: after label propagation (camera-only-map pseudo-labels), per class\n\nThe paper (512 columns): single "
          "57.8 / 63.2 %, fused 57.8 / 62.3 % with / without intensity.\n\n"
       << eval::iouTableMarkdown(t4, space);
  }

  // Table 6: maps against the ground-truth map.
  md << "\n## Table 6: semantic maps against the ground-truth map (voxel-wise mIoU %)\n\n"
     << "Over the ground-truth voxels the fused map observed (the LiDAR's view); 'camera FoV' counts only the voxels the "
        "camera-only map observed.\n\n| | fused cloud | camera-only | camera-only (camera FoV) | fused cloud w/ LP |\n|---|---|---|---|---|\n"
     << "| semfuse | " << miou(source_map_full) << " | " << miou(camera_map_full) << " | " << miou(camera_map_fov) << " | "
     << (best_lp.empty() ? std::string("-") : miou(results.at(best_lp).map)) << " |\n| paper | 29.5 | 41.8 | 60.3 | 68.0 |\n";
  if (!best_lp.empty()) md << "\n'w/ LP': the " << best_lp << " network.\n";
  metrics["maps"] = {{"fused_cloud", source_map_full.meanIou()},
                     {"camera_only", camera_map_full.meanIou()},
                     {"camera_only_camera_fov", camera_map_fov.meanIou()},
                     {"image_projection_camera_fov_points", camera_fov_points.meanIou()}};

  // Pseudo-labels.
  md << "\n## Pseudo-labels (against the simulator's point labels, labelled points only)\n\n"
        "| source | flight | labelled points | accuracy | mIoU |\n|---|---|---|---|---|\n";
  for (const auto& [name, flights] : pseudo_json.items()) {
    for (const auto& [flight, j] : flights.items()) {
      md << "| " << name << " | " << flight << " | " << pct(j.at("labelled").get<double>()) << " % | "
         << pct(j.at("accuracy").get<double>()) << " % | " << pct(j.at("miou").get<double>()) << " % |\n";
    }
  }
  md << "\nSteps run by this invocation (s; the others were cached in `" << out.string() << "`): ";
  bool first = true;
  for (const auto& [name, s] : steps.seconds().items()) {
    if (s.get<double>() < 0.5) continue;
    md << (first ? "" : ", ") << name << " " << fixed(s.get<double>(), 0);
    first = false;
  }
  md << ".\n";
  metrics["pseudo_labels"] = pseudo_json;
  metrics["arms"] = arms_json;
  metrics["seconds"] = steps.seconds();
  metrics["total_seconds"] = steps.total();
  io::atomicWriteText(out / "results.md", md.str());
  io::atomicWriteText(out / "results.csv", csv.str());
  io::atomicWriteText(out / "metrics.json", metrics.dump(2) + "\n");
  std::cout << "\n" << md.str() << "\n" << (out / "results.md").string() << "\n";
}

}  // namespace

void addExperimentCommand(CLI::App& app, const GlobalOptions& global) {
  auto* exp = app.add_subcommand("experiment", "Experiments of the paper in the simulator");
  exp->require_subcommand(1);
  auto* cmd = exp->add_subcommand("labelprop", "The label-propagation ablation (paper Tables 4-6): data, pseudo-labels, one retraining per arm, evaluation on held-out flights");
  auto o = std::make_shared<Options>();
  cmd->add_option("--out", o->out, "experiment folder (every step is cached in it: a second run resumes)")->capture_default_str();
  cmd->add_flag("--quick", o->quick, "tiny sizes: every step in a few minutes (CI); the figures mean nothing");
  cmd->add_option("--source-model", o->source_model, "the source-domain network")->capture_default_str();
  cmd->add_option("--source-data", o->source_data, "source-domain scans, SemanticKITTI layout (default: simulated into OUT/source)");
  cmd->add_option("--arms", o->arms, "rows of Table 5 to run (default: all; the source row always)")->delimiter(',');
  cmd->add_option("--epochs", o->epochs, "training epochs per arm (default: 5, quick 1)");
  cmd->add_option("--threads", o->threads, "LibTorch threads for training (0: all cores)")->capture_default_str();
  cmd->callback([o, &global] { runExperiment(*o, global); });
}

}  // namespace semfuse::apps
