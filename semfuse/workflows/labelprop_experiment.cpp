#include "semfuse/workflows/labelprop_experiment.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <nlohmann/json.hpp>
#include <sstream>

#include "semfuse/core/error.hpp"
#include "semfuse/core/logging.hpp"
#include "semfuse/eval/map_eval.hpp"
#include "semfuse/eval/report.hpp"
#include "semfuse/io/file_util.hpp"
#include "semfuse/io/kitti_export.hpp"
#include "semfuse/io/yaml_reader.hpp"
#include "semfuse/labelprop/virtual_scan.hpp"
#include "semfuse/learning/train_config.hpp"
#include "semfuse/workflows/lidar_network.hpp"
#include "semfuse/workflows/lidar_stats.hpp"
#include "semfuse/workflows/run_and_evaluate.hpp"
#include "semfuse/workflows/simulate.hpp"
#include "semfuse/workflows/text.hpp"

namespace semfuse::workflows {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

// ---------------------------------------------------------------------------------------
// The config

namespace {

WorldSeed parseWorldSeed(const std::string& name) {
  const auto dash = name.rfind('-');
  if (dash == std::string::npos || dash == 0 || dash + 1 == name.size() ||
      name.find_first_not_of("0123456789", dash + 1) != std::string::npos) {
    throw std::invalid_argument("'" + name + "' is not a world and a seed (campus-6)");
  }
  return {name.substr(0, dash), std::stoull(name.substr(dash + 1))};
}

template <typename T>
void readWorlds(io::YamlMapReader& r, const std::string& key, T& out) {
  std::vector<std::string> names;
  r.read(key, names);
  try {
    for (const auto& n : names) out.push_back(parseWorldSeed(n));
  } catch (const std::invalid_argument& e) {
    r.fail(key, e.what());
  }
}

ExperimentSizes readSizes(const YAML::Node& node, const std::string& where, const fs::path& path) {
  io::YamlMapReader r(node, where, path);
  ExperimentSizes s;
  r.read("flight_s", s.flight_s);
  r.read("drive_s", s.drive_s);
  r.read("source_drive_s", s.source_drive_s);
  readWorlds(r, "lp_flights", s.lp_flights);
  readWorlds(r, "held_out", s.held_out);
  readWorlds(r, "source_drives", s.source_drives);
  r.read("virtual_every", s.virtual_every);
  r.read("stats_every", s.stats_every);
  r.read("epochs", s.epochs);
  r.read("repeats", s.repeats);
  r.read("source_scans", s.source_scans);
  r.read("virtual_scans", s.virtual_scans);
  r.read("pseudo_scans", s.pseudo_scans);
  r.finish();
  if (s.lp_flights.empty() || s.held_out.empty()) r.fail("", "needs lp_flights and held_out");
  if (s.virtual_every == 0 || s.stats_every == 0 || s.epochs < 1 || s.repeats < 1) {
    r.fail("", "virtual_every, stats_every, epochs and repeats must be positive");
  }
  return s;
}

ExperimentArm readArm(const YAML::Node& node, const std::string& where, const fs::path& path) {
  io::YamlMapReader r(node, where, path);
  ExperimentArm a;
  std::string pseudo;
  r.read("id", a.id);
  r.read("pseudo", pseudo);
  r.read("virtual", a.virtual_scans);
  r.read("intensity", a.intensity);
  r.read("trained", a.trained);
  r.read("repeated", a.repeated);
  r.read("adabn", a.adabn);
  r.read("init", a.init);
  r.read("epochs", a.epochs);
  r.read("subsample", a.subsample);
  r.read("min_confidence", a.min_confidence);
  r.read("paper_miou", a.paper_miou);
  r.finish();
  if (!(a.min_confidence > 0 && a.min_confidence <= 1)) r.fail("min_confidence", "must be in (0, 1]");
  if (a.subsample < 0) r.fail("subsample", "must be 1 or more (0 or left out: the recipe's)");
  if (a.id.empty()) r.fail("id", "is required");
  if (a.id.find_first_of("/\\") != std::string::npos || a.id.find(".seed") != std::string::npos) {
    r.fail("id", "'" + a.id + "' names a folder: no slash, no '.seed'");
  }
  if (a.repeated && !a.trained) r.fail("repeated", "only a trained arm has training seeds to repeat");
  if (a.adabn && a.trained) r.fail("adabn", "is an arm without training (the source network adapted): trained must be false");
  if (!a.init.empty() && !a.trained) r.fail("init", "starts a training: the arm must be trained");
  if (a.epochs < 0) r.fail("epochs", "must be positive (0 or left out: the mode's)");
  if (pseudo != "none") {
    try {
      a.pseudo = parsePseudoLabelSource(pseudo);
    } catch (const std::invalid_argument& e) {
      r.fail("pseudo", std::string(e.what()) + " or none");
    }
  }
  return a;
}

}  // namespace

ExperimentConfig loadExperimentConfig(const fs::path& path) {
  YAML::Node root;
  try {
    root = YAML::Load(io::readTextFile(path));
  } catch (const YAML::Exception& e) {
    throw core::FileError(path, std::string("not valid YAML: ") + e.what());
  }
  ExperimentConfig c;
  io::YamlMapReader top(root, "", path);
  const YAML::Node arms = top.child("arms");
  if (!arms.IsSequence() || arms.size() == 0) top.fail("arms", "must be a list of arms");
  for (std::size_t k = 0; k < arms.size(); ++k) c.arms.push_back(readArm(arms[k], "arms[" + std::to_string(k) + "]", path));
  if (c.arms.front().trained || c.arms.front().pseudo || c.arms.front().adabn) {
    top.fail("arms[0]", "must be the source arm (not trained, no pseudo-labels, no AdaBN)");
  }
  for (std::size_t k = 0; k < c.arms.size(); ++k) {
    const std::string& init = c.arms[k].init;
    if (init.empty()) continue;
    const auto it = std::find_if(c.arms.begin(), c.arms.begin() + static_cast<std::ptrdiff_t>(k), [&](const ExperimentArm& a) { return a.id == init; });
    if (it == c.arms.begin() + static_cast<std::ptrdiff_t>(k) || !it->trained) {
      top.fail("arms[" + std::to_string(k) + "].init", "'" + init + "' is not a trained arm listed before it");
    }
  }
  {
    io::YamlMapReader r(top.child("modes"), "modes", path);
    for (const char* mode : {"full", "quick"}) c.modes[mode] = readSizes(r.child(mode), std::string("modes.") + mode, path);
    r.finish();
  }
  {
    io::YamlMapReader r(top.child("virtual_drive"), "virtual_drive", path);
    std::string world = c.virtual_drive.name();
    r.read("world", world);
    r.read("lidar_tilt_deg", c.virtual_drive_tilt_deg);
    r.finish();
    try {
      c.virtual_drive = parseWorldSeed(world);
    } catch (const std::invalid_argument& e) {
      r.fail("world", e.what());
    }
  }
  {
    io::YamlMapReader r(top.child("training"), "training", path);
    ExperimentTraining& t = c.training;
    r.read("subsample", t.subsample);
    r.read("batch_size", t.batch_size);
    r.read("learning_rate", t.learning_rate);
    r.read("warmup_epochs", t.warmup_epochs);
    learning::readAugmentConfig(r.child("augment"), "training.augment", path, t.augment);
    r.finish();
    try {
      t.augment.validate();
    } catch (const std::invalid_argument& e) {
      r.fail("augment", e.what());
    }
  }
  top.finish();
  return c;
}

MeanSpread meanSpread(const std::vector<double>& v) {
  MeanSpread m;
  m.n = v.size();
  if (v.empty()) return m;
  m.min = *std::min_element(v.begin(), v.end());
  m.max = *std::max_element(v.begin(), v.end());
  for (double x : v) m.mean += x / static_cast<double>(v.size());
  if (v.size() > 1) {
    double ss = 0;
    for (double x : v) ss += (x - m.mean) * (x - m.mean);
    m.sd = std::sqrt(ss / static_cast<double>(v.size() - 1));
  }
  return m;
}

eval::ConfusionMatrix ArmResult::pooled(eval::ConfusionMatrix ArmRun::*which) const {
  if (runs.empty()) throw std::logic_error("ArmResult::pooled: no runs");
  eval::ConfusionMatrix cm((runs.front().*which).numClasses());
  for (const auto& r : runs) cm.merge(r.*which);
  return cm;
}

// ---------------------------------------------------------------------------------------
// The run

namespace {

double secondsSince(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

/// A step of the experiment, said with its time.
class Steps {
 public:
  explicit Steps(const Feedback& feedback) : feedback_(feedback) {}
  template <class F>
  void run(const std::string& name, F&& f) {
    feedback_.line("[" + fixed(secondsSince(start_), 0) + " s] " + name);
    const auto t = Clock::now();
    f();
    seconds_[name] = secondsSince(t);
  }
  double total() const { return secondsSince(start_); }
  const nlohmann::ordered_json& seconds() const { return seconds_; }

 private:
  const Feedback& feedback_;
  nlohmann::ordered_json seconds_ = nlohmann::ordered_json::object();
  Clock::time_point start_ = Clock::now();
};

bool done(const fs::path& kitti_root, const std::string& id) { return fs::exists(kitti_root / "sequences" / id / "poses.txt"); }

std::string sequenceId(std::size_t k) { return (k < 10 ? "0" : "") + std::to_string(k); }

/// An arm's run with one training seed: its folder under arms/ and eval/. Seed 1 keeps the
/// arm's own name, so that a run made before repeats existed is reused as the first.
std::string runName(const ExperimentArm& a, int seed) { return seed == 1 ? a.id : a.id + ".seed" + std::to_string(seed); }

/// "34.3 ± 0.8" over several runs (mean ± sample standard deviation, in %), "34.3" over one.
std::string pctSpread(const MeanSpread& m) { return pct(m.mean) + (m.n > 1 ? " ± " + pct(m.sd) : std::string()); }

nlohmann::ordered_json spreadJson(const MeanSpread& m) {
  return {{"mean", m.mean}, {"sd", m.sd}, {"min", m.min}, {"max", m.max}, {"n", m.n}};
}

/// Self-training: the fused map that labels the arm's scans is the network's it starts from.
bool selfTrained(const ExperimentArm& a) { return !a.init.empty() && a.pseudo == PseudoLabelSource::kFusedMap; }

/// An arm's pseudo-labels: their folder under pseudo/ and their name in the tables, the
/// source's name ("camera-map"), with the confidence threshold where it is not the paper's
/// ("camera-map-c0.5").
std::string pseudoName(const ExperimentArm& a) {
  if (!a.pseudo) return "-";
  std::string name = pseudoLabelSourceName(*a.pseudo);
  if (selfTrained(a)) name += "-of-" + a.init;
  if (a.min_confidence != LabelPropagationConfig{}.min_confidence) {
    std::ostringstream c;
    c << a.min_confidence;
    name += "-c" + c.str();
  }
  return name;
}

std::string datasetsOf(const ExperimentArm& a) {
  if (!a.trained) return a.adabn ? "source (pretrained), AdaBN" : "source (pretrained)";
  return std::string(a.virtual_scans ? "source + virtual" : "source") + (a.init.empty() ? "" : " (from " + a.init + ")");
}

/// The pseudo-labels' own figures, kept beside them for a resumed run.
nlohmann::ordered_json pseudoLabelJson(const LabelPropagationStats& st) {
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

/// A setting's value in an error message, shortened.
std::string shortJson(const nlohmann::ordered_json& v) {
  std::string s = v.dump();
  return s.size() <= 60 ? s : s.substr(0, 57) + "...";
}

/// The experiment's cache: a result made earlier (a trained network, a set of pseudo-labels)
/// is reused when its folder holds it. `settings` is what decides it, recorded beside it in
/// `file` when it is made. A result made with other settings (a larger --epochs, another
/// source network, a start network trained again) is an error naming the settings that
/// differ, rather than an old result reported under the new settings. `cached`: a result (or a
/// resumable part of one) is there; one made before settings were recorded is reused with a
/// warning.
void checkCache(const fs::path& file, const nlohmann::ordered_json& settings, bool cached, const std::string& what) {
  if (!cached) {
    io::atomicWriteText(file, settings.dump(2) + "\n");
    return;
  }
  if (!fs::exists(file)) {
    core::logWarn(file.parent_path().string() + ": " + what + " made before its settings were recorded (no " + file.filename().string() +
                  "); reused unchecked");
    return;
  }
  nlohmann::ordered_json had;
  try {
    had = nlohmann::ordered_json::parse(io::readTextFile(file));
  } catch (const nlohmann::json::exception& e) {
    throw core::FileError(file, std::string("unreadable: ") + e.what());
  }
  if (had == settings) return;
  std::string diff;
  const auto note = [&](const std::string& key, const nlohmann::ordered_json* then, const nlohmann::ordered_json* now) {
    diff += (diff.empty() ? "" : "; ") + key + ": " + (then ? shortJson(*then) : "absent") + " then, " + (now ? shortJson(*now) : "absent") + " now";
  };
  for (const auto& [key, value] : settings.items()) {
    const auto it = had.find(key);
    if (it == had.end()) note(key, nullptr, &value);
    else if (*it != value) note(key, &*it, &value);
  }
  for (const auto& [key, value] : had.items()) {
    if (!settings.contains(key)) note(key, &value, nullptr);
  }
  throw core::FileError(file, what + " was made with other settings (" + diff + "): remove " + file.parent_path().string() +
                                  " to make it anew, or choose another --out");
}

/// A network file as the cache knows it: the digest of its bytes (a copy is the same network,
/// one trained again under the same name is not); "" for none.
std::string networkDigest(const std::string& path) { return path.empty() ? "" : io::contentDigest(path); }

/// A data folder as the cache knows it, whatever the current folder or a link on the way.
std::string folderIdentity(const fs::path& dir) { return fs::weakly_canonical(dir).string(); }

/// What decides a trained arm's network: the recipe, the weights it starts from and its data.
nlohmann::ordered_json trainingSettings(const learning::TrainSetup& s) {
  const learning::TrainConfig& t = s.train;
  nlohmann::ordered_json data = nlohmann::ordered_json::array();
  for (const auto& d : s.train_data) data.push_back({{"root", folderIdentity(d.root)}, {"sequences", d.sequences}, {"scans", d.scans}});
  return {{"model", nlohmann::ordered_json::parse(perception::toJson(t.model))},
          {"epochs", t.epochs},
          {"batch_size", t.batch_size},
          {"learning_rate", t.learning_rate},
          {"warmup_epochs", t.warmup_epochs},
          {"seed", t.seed},
          {"augment", nlohmann::ordered_json::parse(learning::augmentJson(t.augment))},
          {"init_digest", networkDigest(t.init_weights.string())},
          {"data", data}};
}

void mergeRun(ArmRun& a, const RunSummary& r, const std::string& where) {
  const RunEvaluation& ev = r.evaluation;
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

/// The arms to run: the asked ones in the order given, the source arm first.
std::vector<ExperimentArm> chooseArms(const ExperimentConfig& cfg, const std::vector<std::string>& ids) {
  if (ids.empty()) return cfg.arms;
  std::vector<ExperimentArm> arms;
  for (const auto& id : ids) {
    const auto it = std::find_if(cfg.arms.begin(), cfg.arms.end(), [&](const ExperimentArm& a) { return a.id == id; });
    if (it == cfg.arms.end()) {
      std::string known;
      for (const auto& a : cfg.arms) known += (known.empty() ? "" : ", ") + a.id;
      throw std::invalid_argument("--arms: unknown arm '" + id + "' (one of " + known + ")");
    }
    arms.push_back(*it);
  }
  // The source arm is every table's reference.
  if (arms.front().id != cfg.arms.front().id) arms.insert(arms.begin(), cfg.arms.front());
  // An arm that starts from another's network needs that one trained first.
  for (std::size_t k = 0; k < arms.size(); ++k) {
    const std::string init = arms[k].init;
    if (init.empty() || std::any_of(arms.begin(), arms.begin() + static_cast<std::ptrdiff_t>(k), [&](const ExperimentArm& a) { return a.id == init; })) {
      continue;
    }
    arms.insert(arms.begin() + static_cast<std::ptrdiff_t>(k), *std::find_if(cfg.arms.begin(), cfg.arms.end(), [&](const ExperimentArm& a) { return a.id == init; }));
    k = 0;  // the inserted arm may need its own start
  }
  return arms;
}

/// One run of the experiment: its settings, folders and steps.
class Experiment {
 public:
  Experiment(const ExperimentOptions& o, const core::LabelSpace& space, const Feedback& feedback);
  ExperimentResults run();

 private:
  void simulateOnce(const fs::path& dir, const WorldSeed& w, double duration_s, bool drive, double tilt_deg, bool gt_map) const;
  void simulateData();
  void pseudoLabels();
  /// One set of pseudo-labels of the label-propagation flights into `root` (cached), the
  /// fused map's from `net`; their figures under `name` in the tables.
  void makePseudoLabels(const ExperimentArm& a, const fs::path& root, const std::string& name, const LidarModelChoice& net);
  /// The arm whose network an arm starts from (ExperimentArm::init), and the training seed of
  /// that network: the same, or 1 for an arm trained once.
  const ExperimentArm& initArm(const ExperimentArm& a) const {
    return *std::find_if(cfg_.arms.begin(), cfg_.arms.end(), [&](const ExperimentArm& b) { return b.id == a.init; });
  }
  int initSeed(const ExperimentArm& a, int seed) const { return initArm(a).repeated ? seed : 1; }
  /// The folder of the pseudo-labels an arm's run trains on: a self-trained arm's are its start
  /// network's, one set per seed of it.
  fs::path pseudoRoot(const ExperimentArm& a, int seed) const {
    const int s = selfTrained(a) ? initSeed(a, seed) : 1;
    return out_ / "pseudo" / (pseudoName(a) + (s == 1 ? "" : ".seed" + std::to_string(s)));
  }
  /// Self-training's pseudo-labels: the fused map of the network the arm starts from.
  void selfTrainingLabels(const ExperimentArm& a, int seed) {
    const fs::path root = pseudoRoot(a, seed);
    makePseudoLabels(a, root, root.filename().string(), {modelOf(initArm(a), initSeed(a, seed)), normOf(initArm(a)), "z,intensity"});
  }
  void virtualScans();
  void trainArm(const ExperimentArm& a, int seed, const perception::LidarModelConfig& source);
  RunSummary evalRun(const fs::path& seq, const std::string& model, const std::string& norm_file, const fs::path& dir, bool camera_only) const;
  void evaluate(ExperimentResults& res);
  /// The training seeds of an arm: 1..repeats when it is repeated, 1 otherwise.
  std::vector<int> seedsOf(const ExperimentArm& a) const {
    std::vector<int> seeds{1};
    for (int k = 2; a.repeated && k <= sz_.repeats; ++k) seeds.push_back(k);
    return seeds;
  }
  int subsampleOf(const ExperimentArm& a) const { return a.subsample > 0 ? a.subsample : cfg_.training.subsample; }
  /// The columns of the arm's network input (the paper's 'Res': 512 or 1024 of the OS0-128).
  int columnsOf(const ExperimentArm& a) const {
    if (!a.trained) return source_columns_;
    perception::RangeInputConfig in;
    in.projection = target_lidar_->projection();
    in.subsample = subsampleOf(a);
    return in.networkProjection().width;
  }
  fs::path evalDir() const { return out_ / (o_.knn ? "eval-knn" : "eval"); }
  /// results.md, .csv, metrics.json; with the kNN vote results-knn.md and so on, so that
  /// neither run's tables overwrite the other's.
  fs::path resultsFile(const std::string& stem, const std::string& ext) const { return out_ / (stem + (o_.knn ? "-knn" : "") + ext); }
  std::string modelOf(const ExperimentArm& a, int seed) const {
    if (a.trained) return (out_ / "arms" / runName(a, seed) / "last.pt").string();
    return a.adabn ? (out_ / "arms" / a.id / "adapted.pt").string() : o_.source_model;
  }
  /// The adapted input statistics an arm's network is run with: the source network's own
  /// replaced by the target's (an AdaBN arm keeps them in its checkpoint, a trained one has
  /// its own).
  std::string normOf(const ExperimentArm& a) const { return a.trained || a.adabn ? "" : norm_.string(); }
  void adaptArm(const ExperimentArm& a) const;
  std::string table5(const ExperimentResults& res, std::string& csv, nlohmann::ordered_json& arms_json) const;
  std::string findings(const ExperimentResults& res, std::string& best_lp) const;
  std::string tables4And6(const ExperimentResults& res, const std::string& best_lp) const;
  std::string pseudoLabelTable() const;
  void writeResults(ExperimentResults& res);

  const ExperimentOptions& o_;
  const core::LabelSpace& space_;
  const Feedback& feedback_;
  ExperimentConfig cfg_;
  ExperimentSizes sz_;
  std::vector<ExperimentArm> arms_, table_arms_;
  fs::path out_, source_root_, drive_dir_, norm_;
  std::vector<fs::path> lp_dirs_, held_dirs_;
  std::optional<io::LidarStream> target_lidar_;
  int source_columns_ = 0;  ///< the source network's input columns
  nlohmann::ordered_json pseudo_json_ = nlohmann::ordered_json::object();
  Steps steps_;
};

Experiment::Experiment(const ExperimentOptions& o, const core::LabelSpace& space, const Feedback& feedback)
    : o_(o), space_(space), feedback_(feedback), cfg_(loadExperimentConfig(o.config)), steps_(feedback) {
  sz_ = cfg_.modes.at(o.quick ? "quick" : "full");
  if (o.epochs > 0) sz_.epochs = o.epochs;
  if (o.repeats > 0) sz_.repeats = o.repeats;
  arms_ = chooseArms(cfg_, o.arms);
  // Trained in the order given; the tables list the arms in the config's (the paper's) order.
  for (const auto& a : cfg_.arms) {
    if (std::any_of(arms_.begin(), arms_.end(), [&](const ExperimentArm& b) { return b.id == a.id; })) table_arms_.push_back(a);
  }
  if (!fs::exists(o.source_model)) throw core::FileError(o.source_model, "no such file (the source network, --source-model)");
  out_ = o.out;
  source_root_ = o.source_data.empty() ? out_ / "source" : fs::path(o.source_data);
  drive_dir_ = out_ / ("drive-tilt-" + cfg_.virtual_drive.name());
  norm_ = out_ / "os0_norm.yaml";
}

void Experiment::simulateOnce(const fs::path& dir, const WorldSeed& w, double duration_s, bool drive, double tilt_deg, bool gt_map) const {
  if (fs::exists(dir / "sequence.yaml")) return;
  SimulateOptions s;
  s.world = w.world;
  s.seed = w.seed;
  s.drive = drive;
  s.duration_s = duration_s;
  s.out = dir.string();
  s.no_gt_map = !gt_map;
  s.lidar_tilt_deg = tilt_deg;
  simulate(s, space_, feedback_);
}

void Experiment::simulateData() {
  for (const auto& w : sz_.lp_flights) {
    lp_dirs_.push_back(out_ / "flights" / w.name());
    simulateOnce(lp_dirs_.back(), w, sz_.flight_s, false, 0, false);
  }
  for (const auto& w : sz_.held_out) {
    held_dirs_.push_back(out_ / "held-out" / w.name());
    simulateOnce(held_dirs_.back(), w, sz_.flight_s, false, 0, true);
    if (!fs::exists(held_dirs_.back() / "gt" / "voxels.npz")) {
      throw core::FileError(held_dirs_.back(), "held-out flight without gt/voxels.npz (simulated with --no-gt-map?)");
    }
  }
  simulateOnce(drive_dir_, cfg_.virtual_drive, sz_.drive_s, true, cfg_.virtual_drive_tilt_deg, false);
  if (!o_.source_data.empty()) {
    if (!fs::is_directory(source_root_ / "sequences")) {
      throw core::FileError(source_root_, "no sequences/ folder (--source-data: a SemanticKITTI-layout root)");
    }
    return;
  }
  for (std::size_t k = 0; k < sz_.source_drives.size(); ++k) {
    if (done(source_root_, sequenceId(k))) continue;
    const fs::path dir = out_ / "sim" / ("drive-" + sz_.source_drives[k].name());
    simulateOnce(dir, sz_.source_drives[k], sz_.source_drive_s, true, 0, false);
    const io::Sequence seq = io::Sequence::open(dir);
    io::exportSemanticKitti(seq, seq.manifest().lidars.at(0).name, space_, source_root_, sequenceId(k));
    fs::remove_all(dir);  // only the exported layout is trained on
  }
}

void Experiment::pseudoLabels() {
  // One set of pseudo-labels per source and confidence threshold the arms use.
  std::vector<const ExperimentArm*> kinds;
  for (const auto& a : arms_) {
    if (selfTrained(a)) continue;  // made before its training, from the network it starts from
    if (a.pseudo && std::none_of(kinds.begin(), kinds.end(), [&](const ExperimentArm* k) { return pseudoName(*k) == pseudoName(a); })) {
      kinds.push_back(&a);
    }
  }
  const LidarModelChoice source_net{o_.source_model, norm_.string(), "z,intensity"};
  for (const ExperimentArm* kind : kinds) {
    const std::string name = pseudoName(*kind);
    steps_.run(std::string("pseudo-labels: ") + name, [&] { makePseudoLabels(*kind, out_ / "pseudo" / name, name, source_net); });
  }
}

void Experiment::makePseudoLabels(const ExperimentArm& a, const fs::path& root, const std::string& name, const LidarModelChoice& net) {
  nlohmann::ordered_json flights = nlohmann::ordered_json::array();
  bool cached = false;
  for (std::size_t k = 0; k < lp_dirs_.size(); ++k) {
    flights.push_back(folderIdentity(lp_dirs_[k]));
    cached = cached || done(root, sequenceId(k));
  }
  const bool fused = a.pseudo == PseudoLabelSource::kFusedMap;
  checkCache(root / "settings.json",
             {{"source", pseudoLabelSourceName(*a.pseudo)}, {"min_confidence", a.min_confidence},
              {"network_digest", fused ? networkDigest(net.model) : ""},
              {"network_norm", fused && !net.norm.empty() ? io::readTextFile(net.norm) : ""}, {"flights", flights}, {"flight_s", sz_.flight_s}},
             cached, "the pseudo-labels " + name);
  for (std::size_t k = 0; k < lp_dirs_.size(); ++k) {
    const fs::path stats = root / ("stats-" + sequenceId(k) + ".json");
    if (!done(root, sequenceId(k)) || !fs::exists(stats)) {
      const io::Sequence seq = io::Sequence::open(lp_dirs_[k]);
      const OfflinePerception perception(seq, space_, fused ? net : LidarModelChoice{}, feedback_);
      const pipeline::ScanFusion sf(seq, space_, perception.get());
      LabelPropagationConfig cfg;
      cfg.source = *a.pseudo;
      cfg.min_confidence = a.min_confidence;
      cfg.sequence_id = sequenceId(k);
      const auto st = propagateLabels(sf, space_, cfg, root, feedback_.progress);
      io::atomicWriteText(stats, pseudoLabelJson(st).dump(2) + "\n");
    }
    pseudo_json_[name][sz_.lp_flights[k].name()] = nlohmann::ordered_json::parse(io::readTextFile(stats));
  }
}

void Experiment::virtualScans() {
  if (std::none_of(arms_.begin(), arms_.end(), [](const ExperimentArm& a) { return a.virtual_scans; })) return;
  steps_.run("virtual scans", [&] {
    if (done(out_ / "virtual", "00")) return;
    labelprop::VirtualScanSetup setup;
    setup.every = sz_.virtual_every;
    labelprop::writeVirtualScans(io::Sequence::open(drive_dir_), *target_lidar_, space_, setup, out_ / "virtual", feedback_.progress);
  });
}

void Experiment::trainArm(const ExperimentArm& a, int seed, const perception::LidarModelConfig& source_cfg) {
  const fs::path dir = out_ / "arms" / runName(a, seed);
  learning::TrainSetup setup;
  learning::TrainConfig& t = setup.train;
  t.model.net = source_cfg.net;
  t.model.class_names = source_cfg.class_names;
  t.model.input.projection = target_lidar_->projection();
  t.model.input.subsample = subsampleOf(a);
  using perception::LidarChannel;
  t.model.input.channels = {LidarChannel::kRange, LidarChannel::kX, LidarChannel::kY, LidarChannel::kZ};
  if (a.intensity) t.model.input.channels.push_back(LidarChannel::kIntensity);
  t.model.net.in_channels = static_cast<int>(t.model.input.channels.size());
  setup.norm_from_training_set = true;
  t.epochs = a.epochs > 0 && !o_.quick ? a.epochs : sz_.epochs;  // the quick mode trains every arm alike
  t.batch_size = cfg_.training.batch_size;
  t.learning_rate = cfg_.training.learning_rate;
  t.warmup_epochs = cfg_.training.warmup_epochs;
  t.threads = o_.threads;
  t.seed = static_cast<std::uint64_t>(seed);  // the sampling order, augmentation and dropout of this run
  t.augment = cfg_.training.augment;
  t.init_weights = o_.source_model;
  if (!a.init.empty()) t.init_weights = modelOf(initArm(a), initSeed(a, seed));
  t.out_dir = dir;
  if (fs::exists(dir / "last.pt")) t.resume = dir / "last.pt";
  setup.train_data.push_back({source_root_, {}, learning::LabelEncoding::kSemfuse, 1, 0, 0, sz_.source_scans});
  if (a.virtual_scans) setup.train_data.push_back({out_ / "virtual", {}, learning::LabelEncoding::kSemfuse, 1, 0, 0, sz_.virtual_scans});
  if (a.pseudo) {
    const fs::path root = pseudoRoot(a, seed);
    for (std::size_t k = 0; k < lp_dirs_.size(); ++k) {
      setup.train_data.push_back({root, {sequenceId(k)}, learning::LabelEncoding::kSemfuse, 1, 0, 0, sz_.pseudo_scans});
    }
  }
  // A trained network is reused, and a run cut short (last.pt) goes on, only under the
  // settings it began with.
  const bool trained = fs::exists(dir / "done");
  fs::create_directories(dir);
  checkCache(dir / "recipe.json", trainingSettings(setup), trained || !t.resume.empty(), "the network of arm " + runName(a, seed));
  if (trained) return;
  trainLidarNetwork(setup, space_, "experiment arm " + runName(a, seed), feedback_);
  io::atomicWriteText(dir / "done", "trained\n");
}

void Experiment::adaptArm(const ExperimentArm& a) const {
  const fs::path model = modelOf(a, 1);
  BatchNormAdaptOptions o;
  o.model = {o_.source_model, norm_.string(), "z,intensity"};  // as the source arm runs, then every layer
  nlohmann::ordered_json data = nlohmann::ordered_json::array();
  for (const auto& dir : lp_dirs_) {
    learning::DatasetSource d;
    d.root = dir;
    d.every = sz_.stats_every;  // as the input statistics are taken
    o.data.push_back(d);
    data.push_back(folderIdentity(dir));
  }
  fs::create_directories(model.parent_path());
  checkCache(model.parent_path() / "recipe.json",
             {{"source_digest", networkDigest(o_.source_model)}, {"norm", io::readTextFile(norm_)}, {"data", data}, {"every", sz_.stats_every}},
             fs::exists(model), "the adapted network of arm " + a.id);
  if (fs::exists(model)) return;
  o.out = model.string();
  o.threads = o_.threads;
  adaptLidarBatchNorm(o, space_, feedback_);
}

RunSummary Experiment::evalRun(const fs::path& seq, const std::string& model, const std::string& norm_file, const fs::path& dir,
                               bool camera_only) const {
  RunOptions r;
  r.sequence = seq.string();
  r.out = dir.string();
  r.playback = pipeline::Playback::kFast;
  r.clouds_every = 0;
  r.images_every = 0;
  r.title = "semfuse experiment labelprop";
  if (!model.empty()) r.lidar = {model, norm_file, "z,intensity"};
  r.adjust = [camera_only, knn = o_.knn](pipeline::PipelineConfig& cfg) {
    cfg.image_fusion = false;  // the tables are of clouds and maps
    cfg.lidar_knn = knn;
    if (camera_only) cfg.cloud.mode = fusion::FusionMode::kCameraOnly;
  };
  return runAndEvaluate(r, space_);
}

void Experiment::evaluate(ExperimentResults& res) {
  std::vector<eval::MapVsMap> camera_maps;
  std::vector<eval::GroundTruthMap> gts;
  for (const auto& dir : held_dirs_) gts.push_back(*eval::loadGroundTruthMap(io::Sequence::open(dir)));
  steps_.run("evaluate the camera-only map", [&] {
    for (std::size_t f = 0; f < held_dirs_.size(); ++f) {
      const RunSummary r = evalRun(held_dirs_[f], "", "", evalDir() / "camera-only" / held_dirs_[f].filename(), true);
      if (!r.evaluation.map || !r.evaluation.fused.has_map_truth) throw std::runtime_error(held_dirs_[f].string() + ": no ground-truth map");
      camera_maps.push_back(*r.evaluation.map);
      res.camera_map_fov.merge(r.evaluation.map->cm);
      res.camera_fov_points.merge(r.evaluation.fused.map_fov);
    }
  });
  for (const auto& a : arms_) {
    ArmResult arm;
    for (const int seed : seedsOf(a)) {
      steps_.run("evaluate " + runName(a, seed), [&] {
        ArmRun run(space_.size(), seed);
        for (std::size_t f = 0; f < held_dirs_.size(); ++f) {
          const fs::path dir = evalDir() / runName(a, seed) / held_dirs_[f].filename();
          const RunSummary r = evalRun(held_dirs_[f], modelOf(a, seed), normOf(a), dir, false);
          mergeRun(run, r, dir.string());
          if (a.id == cfg_.arms.front().id) {
            res.source_map_full.merge(r.evaluation.map->cm);
            addOverReference(res.camera_map_full, camera_maps[f], *r.evaluation.map, gts[f]);
          }
        }
        arm.runs.push_back(std::move(run));
      });
    }
    res.arms.emplace(a.id, std::move(arm));
  }
}

std::string Experiment::table5(const ExperimentResults& res, std::string& csv_text, nlohmann::ordered_json& arms_json) const {
  const auto miou = [](const eval::ConfusionMatrix& cm) { return pct(cm.meanIou()); };
  std::ostringstream md, csv;
  md << "## Table 5: training data and pseudo-label source\n\nLiDAR-only mIoU %: point-vs-map (each point of each scan "
        "against the ground-truth voxel map, the paper's measure), per held-out flight and summed; point-wise (against the "
        "simulator's point labels); the map of the fused clouds against the ground-truth map (voxel-wise). An arm trained "
        "with several training seeds (runs) gives the mean ± the sample standard deviation over them; its other columns "
        "are means.\n\n"
     << "| training data | LP | intensity | columns |";
  for (const auto& w : sz_.held_out) md << " " << w.name() << " |";
  md << " point-vs-map | point-wise | fused map | paper | runs | training |\n|---|---|---|---|";
  for (std::size_t f = 0; f < held_dirs_.size(); ++f) md << "---|";
  md << "---|---|---|---|---|---|\n";
  csv << "arm,seed,datasets,pseudo_labels,intensity,columns,point_vs_map_miou,point_wise_miou,fused_point_vs_map_miou,map_miou,paper_miou\n";
  for (const auto& a : table_arms_) {
    const ArmResult& r = res.arms.at(a.id);
    const std::string lp = pseudoName(a);
    md << "| " << datasetsOf(a) << " | " << lp << " | " << (a.intensity ? "yes" : "-") << " | " << columnsOf(a) << " |";
    for (std::size_t f = 0; f < held_dirs_.size(); ++f) {
      md << " " << pct(r.over([f](const ArmRun& x) { return x.lidar_pvm_per_flight.at(f); }).mean) << " |";
    }
    nlohmann::ordered_json runs = nlohmann::ordered_json::array();
    std::vector<double> train_s;
    for (const ArmRun& x : r.runs) {
      const std::string model = modelOf(a, x.seed);
      train_s.push_back(a.trained ? trainingSeconds(out_ / "arms" / runName(a, x.seed) / "train_log.csv") : 0.0);
      csv << a.id << "," << x.seed << "," << eval::csvField(datasetsOf(a)) << "," << eval::csvField(lp) << "," << a.intensity << "," << columnsOf(a) << ","
          << x.lidar_pvm.meanIou() << ","
          << x.lidar_pw.meanIou() << "," << x.fused_pvm.meanIou() << "," << x.map.meanIou() << "," << a.paper_miou / 100 << "\n";
      runs.push_back({{"seed", x.seed}, {"point_vs_map_miou", x.lidar_pvm.meanIou()}, {"point_vs_map_miou_per_flight", x.lidar_pvm_per_flight},
                      {"point_wise_miou", x.lidar_pw.meanIou()}, {"fused_point_vs_map_miou", x.fused_pvm.meanIou()},
                      {"map_miou", x.map.meanIou()}, {"model", model}, {"training_seconds", train_s.back()}});
    }
    const MeanSpread pvm = r.lidarPvm(), map = r.map(), train = meanSpread(train_s);
    const double pw = r.over([](const ArmRun& x) { return x.lidar_pw.meanIou(); }).mean;
    const double fused = r.over([](const ArmRun& x) { return x.fused_pvm.meanIou(); }).mean;
    md << " **" << pctSpread(pvm) << "** | " << pct(pw) << " | " << pctSpread(map) << " | " << (a.paper_miou > 0 ? fixed(a.paper_miou) : std::string("-")) << " | "
       << r.runs.size() << " | " << (a.trained ? fixed(train.mean / 60) + " min" + (r.runs.size() > 1 ? " each" : "") : std::string("-"))
       << " |\n";
    // The means under the names a single run had, the runs and the spreads beside them.
    arms_json[a.id] = {{"datasets", datasetsOf(a)}, {"pseudo_labels", lp}, {"intensity", a.intensity}, {"columns", columnsOf(a)},
                       {"point_vs_map_miou", pvm.mean}, {"point_vs_map_miou_spread", spreadJson(pvm)},
                       {"point_wise_miou", pw}, {"fused_point_vs_map_miou", fused},
                       {"map_miou", map.mean}, {"map_miou_spread", spreadJson(map)}, {"paper_miou", a.paper_miou / 100},
                       {"training_seconds", train.mean * static_cast<double>(train_s.size())}, {"runs", runs}};
  }
  md << "\nThe image projection (camera-only fusion), point-vs-map in the camera FoV: " << miou(res.camera_fov_points)
     << " % (the paper: 55.1 %).\n\n";
  csv_text = csv.str();
  return md.str();
}

std::string Experiment::findings(const ExperimentResults& res, std::string& best_lp) const {
  const auto has = [&](const std::string& id) { return res.arms.count(id) > 0; };
  const auto val = [&](const std::string& id) { return res.arms.at(id).lidarPvm().mean; };  // over the training seeds
  const std::string source = cfg_.arms.front().id;
  std::ostringstream md;
  md << "## The paper's findings, checked\n\n";
  // The label-propagation network: the better of the camera-only-map arms with all the data.
  for (const char* id : {"camera-map", "camera-map-nointensity"}) {
    if (has(id) && (best_lp.empty() || val(id) > val(best_lp))) best_lp = id;
  }
  if (!best_lp.empty()) {
    const double gain = 100 * (val(best_lp) - val(source));
    const MeanSpread lp = res.arms.at(best_lp).lidarPvm();
    md << "- label propagation (" << best_lp << ", " << pctSpread(lp) << " over " << lp.n << " run" << (lp.n > 1 ? "s" : "")
       << ") over the source network: " << (gain >= 0 ? "+" : "") << fixed(gain)
       << " points (expected: at least +20): " << (gain >= 20 ? "holds" : "does not hold") << "\n"
       << "- above the image projection's camera-FoV mIoU (" << pct(res.camera_fov_points.meanIou()) << " %): "
       << (val(best_lp) > res.camera_fov_points.meanIou() ? "holds" : "does not hold") << "\n";
    for (const char* other : {"fused-map", "single-scan"}) {
      const std::string x = std::string(other) + (best_lp == "camera-map" ? "" : "-nointensity");
      if (has(x)) {
        md << "- camera-only map better than " << other << " pseudo-labels (" << pct(val(best_lp)) << " against " << pct(val(x))
           << "): " << (val(best_lp) > val(x) ? "holds" : "does not hold") << "\n";
      }
    }
  }
  for (const auto& a : table_arms_) {
    if (!a.trained || !a.intensity || !has(a.id + "-nointensity")) continue;
    const MeanSpread with = res.arms.at(a.id).lidarPvm(), without = res.arms.at(a.id + "-nointensity").lidarPvm();
    const bool holds = without.mean > with.mean;
    md << "- " << a.id << ": without intensity better (" << pctSpread(without) << " against " << pctSpread(with)
       << "): " << (holds ? "holds" : "does not hold");
    // A difference inside the seeds' spread is no finding either way.
    if (with.n > 1 && without.n > 1) {
      const double diff = std::abs(without.mean - with.mean), spread = std::max(with.sd, without.sd);
      md << " (the difference, " << pct(diff) << " points, is " << (diff > 2 * spread ? "more" : "less") << " than twice the larger sd)";
    }
    md << "\n";
  }
  return md.str();
}

std::string Experiment::tables4And6(const ExperimentResults& res, const std::string& best_lp) const {
  const auto miou = [](const eval::ConfusionMatrix& cm) { return pct(cm.meanIou()); };
  std::ostringstream md;
  // Table 4: the retrained networks per class, LiDAR-only ("single") and fused.
  std::vector<eval::IouResult> t4;
  // Every arm of the camera-only-map pseudo-labels with all the data, at either input width.
  for (const auto& a : table_arms_) {
    if (pseudoName(a) != "camera-map" || !a.virtual_scans || !res.arms.count(a.id)) continue;
    const std::string tag = std::to_string(columnsOf(a)) + ", " + (a.intensity ? "with" : "without") + " intensity";
    t4.push_back({"single, " + tag, "point-vs-map", res.arms.at(a.id).pooled(&ArmRun::lidar_pvm)});
    t4.push_back({"fused, " + tag, "point-vs-map", res.arms.at(a.id).pooled(&ArmRun::fused_pvm)});
  }
  if (!t4.empty()) {
    md << "\n## Table 4: after label propagation (camera-only-map pseudo-labels), per class\n\nThe paper: single "
          "57.8 / 63.2 %, fused 57.8 / 62.3 % with / without intensity at 512 columns; single 60.7 %, fused 60.5 % without "
          "intensity at 1024. An arm trained with several seeds: its confusion "
          "matrices summed over them.\n\n"
       << eval::iouTableMarkdown(t4, space_);
  }
  // Table 6: maps against the ground-truth map.
  md << "\n## Table 6: semantic maps against the ground-truth map (voxel-wise mIoU %)\n\n"
     << "Over the ground-truth voxels the fused map observed (the LiDAR's view); 'camera FoV' counts only the voxels the "
        "camera-only map observed.\n\n| | fused cloud | camera-only | camera-only (camera FoV) | fused cloud w/ LP |\n|---|---|---|---|---|\n"
     << "| semfuse | " << miou(res.source_map_full) << " | " << miou(res.camera_map_full) << " | " << miou(res.camera_map_fov) << " | "
     << (best_lp.empty() ? std::string("-") : pctSpread(res.arms.at(best_lp).map())) << " |\n| paper | 29.5 | 41.8 | 60.3 | 68.0 |\n";
  if (!best_lp.empty()) md << "\n'w/ LP': the " << best_lp << " network.\n";
  return md.str();
}

std::string Experiment::pseudoLabelTable() const {
  std::ostringstream md;
  md << "\n## Pseudo-labels (against the simulator's point labels, labelled points only)\n\n"
        "| source | flight | labelled points | accuracy | mIoU |\n|---|---|---|---|---|\n";
  for (const auto& [name, flights] : pseudo_json_.items()) {
    for (const auto& [flight, j] : flights.items()) {
      md << "| " << name << " | " << flight << " | " << pct(j.at("labelled").get<double>()) << " % | "
         << pct(j.at("accuracy").get<double>()) << " % | " << pct(j.at("miou").get<double>()) << " % |\n";
    }
  }
  return md.str();
}

void Experiment::writeResults(ExperimentResults& res) {
  std::string held;
  for (const auto& w : sz_.held_out) held += (held.empty() ? "" : ", ") + w.name();
  std::ostringstream md;
  md << "# Label propagation: the ablation of the paper's Table 5, with Tables 4 and 6\n\n"
     << "`semfuse experiment labelprop" << (o_.quick ? " --quick" : "") << "` in " << fixed(steps_.total() / 60, 1) << " min"
     << " (" << (o_.quick ? "quick mode: tiny sizes, the figures mean nothing" : "full mode") << "). Label propagation on "
     << lp_dirs_.size() << " flights of " << sz_.flight_s << " s (";
  for (std::size_t k = 0; k < sz_.lp_flights.size(); ++k) md << (k ? ", " : "") << sz_.lp_flights[k].name();
  md << "); every network evaluated on the held-out flights " << held << " (" << sz_.flight_s
     << " s each, never used for label propagation) in the online pipeline. Training: " << sz_.epochs << " epochs, batch "
     << cfg_.training.batch_size << ", from the source weights (`" << o_.source_model << "`), at most " << sz_.source_scans << " source, "
     << sz_.virtual_scans << " virtual and " << sz_.pseudo_scans << " pseudo-labelled scans per flight; the final weights, no model "
     << "selection; the repeated arms with training seeds 1-" << sz_.repeats << "."
     << (o_.knn ? " Every network's labels are refined by RangeNet++'s kNN vote in the back-projection (`--knn`)." : "")
     << " The paper's 'Sem.KITTI' is our source domain (simulated car drives, HDL-64E-like), 'Paris' our virtual scans of a "
     << "tilted drive.\n\n";
  std::string csv, best_lp;
  nlohmann::ordered_json arms_json = nlohmann::ordered_json::object();
  md << table5(res, csv, arms_json) << findings(res, best_lp) << tables4And6(res, best_lp) << pseudoLabelTable();
  md << "\nSteps run by this invocation (s; the others were cached in `" << out_.string() << "`): ";
  bool first = true;
  for (const auto& [name, s] : steps_.seconds().items()) {
    if (s.get<double>() < 0.5) continue;
    md << (first ? "" : ", ") << name << " " << fixed(s.get<double>(), 0);
    first = false;
  }
  md << ".\n";
  // Parts of metrics.json are built apart and joined here: an ordered_json's members move
  // when another is added, so no reference into it may be kept.
  nlohmann::ordered_json metrics = {{"mode", o_.quick ? "quick" : "full"}, {"source_model", o_.source_model}, {"knn", o_.knn}};
  metrics["maps"] = {{"fused_cloud", res.source_map_full.meanIou()},
                     {"camera_only", res.camera_map_full.meanIou()},
                     {"camera_only_camera_fov", res.camera_map_fov.meanIou()},
                     {"image_projection_camera_fov_points", res.camera_fov_points.meanIou()}};
  metrics["pseudo_labels"] = pseudo_json_;
  metrics["arms"] = arms_json;
  metrics["seconds"] = steps_.seconds();
  metrics["total_seconds"] = steps_.total();
  res.results_md = md.str();
  io::atomicWriteText(resultsFile("results", ".md"), res.results_md);
  io::atomicWriteText(resultsFile("results", ".csv"), csv);
  io::atomicWriteText(resultsFile("metrics", ".json"), metrics.dump(2) + "\n");
}

ExperimentResults Experiment::run() {
  fs::create_directories(out_);
  steps_.run("simulate", [&] { simulateData(); });
  const io::Sequence target = io::Sequence::open(lp_dirs_.front());
  if (target.manifest().lidars.empty()) throw std::invalid_argument(lp_dirs_.front().string() + ": no LiDAR");
  target_lidar_ = target.manifest().lidars.front();
  // The source network's adapted input statistics on the target sensor (no labels: Sec. 3.2).
  steps_.run("target statistics", [&] {
    if (!fs::exists(norm_)) lidarStatsYaml(lp_dirs_.front().string(), sz_.stats_every, 2, norm_.string(), feedback_);
  });
  pseudoLabels();
  virtualScans();
  const perception::LidarModelConfig source_cfg = perception::LidarSegmenter::load(o_.source_model).config();
  // On the target sensor the source network keeps its rows: 512 of the OS0-128's 1024 columns.
  source_columns_ = source_cfg.input.forSensor(target_lidar_->projection()).networkProjection().width;
  for (const auto& a : arms_) {
    if (a.adabn) steps_.run("adapt " + a.id, [&] { adaptArm(a); });
    if (!a.trained) continue;
    for (const int seed : seedsOf(a)) {
      if (selfTrained(a)) {
        steps_.run("pseudo-labels: " + pseudoRoot(a, seed).filename().string(), [&] { selfTrainingLabels(a, seed); });
      }
      steps_.run("train " + runName(a, seed), [&] { trainArm(a, seed, source_cfg); });
    }
  }
  ExperimentResults res(space_.size());
  evaluate(res);
  writeResults(res);
  return res;
}

}  // namespace

ExperimentResults runLabelpropExperiment(const ExperimentOptions& options, const core::LabelSpace& space, const Feedback& feedback) {
  return Experiment(options, space, feedback).run();
}

}  // namespace semfuse::workflows
