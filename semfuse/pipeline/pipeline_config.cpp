// The pipeline's settings: one table of keys (forEachKey) that the YAML reader, the YAML
// writer and validate() all walk, so a setting is spelled once.
#include "semfuse/pipeline/pipeline_config.hpp"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <optional>
#include <stdexcept>
#include <type_traits>

#include "semfuse/io/file_util.hpp"
#include "semfuse/io/yaml_reader.hpp"

namespace semfuse::pipeline {

const char* playbackName(Playback playback) { return playback == Playback::kRealTime ? "realtime" : "fast"; }

Playback parsePlayback(const std::string& name) {
  if (name == "realtime") return Playback::kRealTime;
  if (name == "fast") return Playback::kFast;
  throw std::invalid_argument("'" + name + "' is not one of realtime, fast");
}

const char* backendName(Backend backend) { return backend == Backend::kSim ? "sim" : "network"; }

Backend parseBackend(const std::string& name) {
  if (name == "sim") return Backend::kSim;
  if (name == "network") return Backend::kNetwork;
  throw std::invalid_argument("'" + name + "' is not one of sim, network");
}

namespace {

/// A named choice: the field (E may be const, for the writer) and its enum's name/parse pair.
template <typename E>
struct Named {
  using Enum = std::remove_const_t<E>;
  E& value;
  const char* (*name)(Enum);
  Enum (*parse)(const std::string&);
};
template <typename E>
Named<E> named(E& value, const char* (*name)(std::remove_const_t<E>), std::remove_const_t<E> (*parse)(const std::string&)) {
  return {value, name, parse};
}

/// A range a number must lie in, with the words of the error.
struct Range {
  double lo = -INFINITY, hi = INFINITY;
  bool lo_open = false;
  const char* words = nullptr;  ///< nullptr: no check
  bool holds(double x) const { return (lo_open ? x > lo : x >= lo) && x <= hi && !std::isnan(x); }
};
const Range kAny{};
const Range kPositive{0, INFINITY, true, "must be positive"};
const Range kNonNegative{0, INFINITY, false, "must be >= 0"};
const Range kAtLeastOne{1, INFINITY, false, "must be >= 1"};
const Range kNiceness{0, 19, false, "must be in 0..19"};
const Range kImageScale{0, 8, true, "must be in (0, 8]"};

/// The table of keys: every setting's section, key, field and range, in the order the YAML
/// file is written. `C` is PipelineConfig or const PipelineConfig; the visitor gets
/// section(name), key(name, field, range) and end().
template <typename C, typename V>
void forEachKey(C& c, V& v) {
  v.section("playback");
  v.key("mode", named(c.playback, playbackName, parsePlayback));
  v.key("speed", c.speed, kPositive);
  v.key("start_s", c.start_s, kNonNegative);
  v.key("duration_s", c.duration_s, kNonNegative);
  v.section("lidar");
  v.key("stream", c.lidar);
  v.key("backend", named(c.lidar_backend, backendName, parseBackend));
  v.key("model", c.lidar_model);
  v.key("norm", c.lidar_norm);
  v.key("adapt", c.lidar_adapt);
  v.key("torch_threads", c.torch_threads, kAtLeastOne);
  v.key("knn", c.lidar_knn);
  v.key("rate_hz", c.lidar_rate_hz, kNonNegative);
  v.section("cameras");
  v.key("backend", named(c.camera_backend, backendName, parseBackend));
  v.key("segmenter", c.camera_segmenter);
  v.key("detector", c.camera_detector);
  v.key("thermal_detector", c.thermal_detector);
  v.key("rate_hz", c.camera_rate_hz, kNonNegative);
  v.key("rates_hz", c.camera_rates_hz, kNonNegative);
  v.key("image_scales", c.camera_image_scales, kImageScale);
  v.section("sync");
  v.key("max_frame_age_s", c.max_frame_age_s, kNonNegative);
  v.key("queue_capacity", c.queue_capacity, kAtLeastOne);
  v.section("threads");
  v.key("stage", c.stage_threads, kAtLeastOne);
  v.key("camera_nice", c.camera_nice, kNiceness);
  // The sections below check themselves (CloudFusionConfig::validate() and the like).
  v.section("cloud_fusion");
  v.key("mode", named(c.cloud.mode, fusion::fusionModeName, fusion::parseFusionMode));
  v.key("clustering", named(c.cloud.clustering, fusion::boxClusteringName, fusion::parseBoxClustering));
  v.key("min_depth_m", c.cloud.min_depth_m);
  v.key("seed_quantile", c.cloud.seed_quantile);
  v.key("tolerance_scale", c.cloud.tolerance_scale);
  v.key("depth_band_m", c.cloud.depth_band_m);
  v.section("image_fusion");
  v.key("enabled", c.image_fusion);
  v.key("alpha_dynamic", c.image.alpha_dynamic);
  v.key("alpha_static", c.image.alpha_static);
  v.key("max_relative_depth_error", c.image.max_relative_depth_error);
  v.section("map");
  v.key("voxel_m", c.map.voxel_size_m);
  v.key("horizon_scans", c.map.horizon_scans);
  v.key("horizon_mode", named(c.map.horizon_mode, mapping::horizonModeName, mapping::parseHorizonMode));
  v.key("crop_radius_m", c.map.crop_radius_m);
  v.key("max_voxels", c.map.max_voxels);
  v.end();
}

/// Reads the keys of each section; an unknown key is an error naming it.
class Reader {
 public:
  Reader(const YAML::Node& root, const std::filesystem::path& path) : top_(root, "", path), path_(path) {}
  void section(const std::string& name) {
    if (r_) r_->finish();
    r_.emplace(top_.child(name), name, path_);
  }
  template <typename T>
  void key(const std::string& k, T& field, const Range& = kAny) {
    r_->read(k, field);
  }
  template <typename E>
  void key(const std::string& k, Named<E> n) {
    std::string name;
    r_->read(k, name);
    if (name.empty()) return;
    try {
      n.value = n.parse(name);
    } catch (const std::invalid_argument& e) {
      r_->fail(k, e.what());
    }
  }
  void end() {
    r_->finish();
    top_.finish();
  }

 private:
  io::YamlMapReader top_;
  std::filesystem::path path_;
  std::optional<io::YamlMapReader> r_;
};

/// Writes every key: the effective config of a run.
class Writer {
 public:
  Writer() {
    y_.SetFloatPrecision(7);  // 0.8f as 0.8, not 0.800000012
    y_.SetDoublePrecision(12);
    y_ << YAML::BeginMap;
  }
  void section(const std::string& name) {
    if (open_) y_ << YAML::EndMap;
    y_ << YAML::Key << name << YAML::Value << YAML::BeginMap;
    open_ = true;
  }
  template <typename T>
  void key(const std::string& k, const T& field, const Range& = kAny) {
    y_ << YAML::Key << k << YAML::Value << field;
  }
  void key(const std::string& k, const std::map<std::string, double>& m, const Range& = kAny) {
    y_ << YAML::Key << k << YAML::Value << YAML::BeginMap;
    for (const auto& [name, x] : m) y_ << YAML::Key << name << YAML::Value << x;
    y_ << YAML::EndMap;
  }
  template <typename E>
  void key(const std::string& k, Named<E> n) {
    y_ << YAML::Key << k << YAML::Value << n.name(n.value);
  }
  void end() { y_ << YAML::EndMap << YAML::EndMap; }
  std::string text() const { return std::string(y_.c_str()) + "\n"; }

 private:
  YAML::Emitter y_;
  bool open_ = false;
};

/// Checks every number against its range, naming the key.
class Checker {
 public:
  void section(const std::string& name) { section_ = name; }
  template <typename T>
  void key(const std::string& k, const T& field, const Range& range = kAny) {
    if constexpr (std::is_arithmetic_v<T>) check(k, static_cast<double>(field), range);
  }
  void key(const std::string& k, const std::map<std::string, double>& m, const Range& range) {
    for (const auto& [name, x] : m) check(k + "." + name, x, range);
  }
  template <typename E>
  void key(const std::string&, Named<E>) {}
  void end() {}
  [[noreturn]] void fail(const std::string& key, const std::string& why) const {
    throw std::invalid_argument("pipeline config: '" + key + "' " + why);
  }

 private:
  void check(const std::string& k, double x, const Range& range) const {
    if (range.words && !range.holds(x)) fail(section_ + "." + k, range.words);
  }
  std::string section_;
};

}  // namespace

PipelineConfig::PipelineConfig() {
  // A bounded map for long runs: the paper's local map around the UAV.
  map.horizon_scans = 10;
  map.crop_radius_m = 80.0;
  map.max_voxels = 1'000'000;
}

void PipelineConfig::validate() const {
  Checker check;
  forEachKey(*this, check);
  if (lidar_backend == Backend::kNetwork && lidar_model.empty()) check.fail("lidar.model", "is required with the network backend");
  if (camera_backend == Backend::kNetwork) {
    for (const auto& [key, file] : {std::pair{"cameras.segmenter", &camera_segmenter}, std::pair{"cameras.detector", &camera_detector},
                                    std::pair{"cameras.thermal_detector", &thermal_detector}}) {
      if (file->empty()) check.fail(key, "is required with the network backend (a model YAML)");
    }
  }
  cloud.validate();
  image.validate();
  map.validate();
}

double PipelineConfig::cameraRate(const std::string& name) const {
  const auto it = camera_rates_hz.find(name);
  return it == camera_rates_hz.end() ? camera_rate_hz : it->second;
}

PipelineConfig loadPipelineConfig(const std::filesystem::path& path) {
  YAML::Node root;
  try {
    root = YAML::Load(io::readTextFile(path));
  } catch (const YAML::Exception& e) {
    throw core::FileError(path, std::string("not valid YAML: ") + e.what());
  }
  PipelineConfig c;
  Reader reader(root, path);
  forEachKey(c, reader);
  try {
    c.validate();
  } catch (const std::invalid_argument& e) {
    throw core::FileError(path, e.what());
  }
  return c;
}

std::string pipelineConfigYaml(const PipelineConfig& c) {
  Writer writer;
  forEachKey(c, writer);
  return writer.text();
}

}  // namespace semfuse::pipeline
