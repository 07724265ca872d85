// The pipeline's YAML config (docs/pipeline.md): read strictly, written in full.
#include <yaml-cpp/yaml.h>

#include "semfuse/io/file_util.hpp"
#include "semfuse/io/yaml_reader.hpp"
#include "semfuse/pipeline/runtime.hpp"

namespace semfuse::pipeline {

namespace {

/// Applies a name parser to a config string, turning its error into one naming the field.
template <typename T, typename Parse>
void readNamed(io::YamlMapReader& r, const std::string& key, T& out, Parse parse) {
  std::string name;
  r.read(key, name);
  if (name.empty()) return;
  try {
    out = parse(name);
  } catch (const std::invalid_argument& e) {
    r.fail(key, e.what());
  }
}

Playback parsePlayback(const std::string& s) {
  if (s == "realtime") return Playback::kRealTime;
  if (s == "fast") return Playback::kFast;
  throw std::invalid_argument("'" + s + "' is not one of realtime, fast");
}

mapping::HorizonMode parseHorizonMode(const std::string& s) {
  if (s == "drop") return mapping::HorizonMode::kDrop;
  if (s == "fold") return mapping::HorizonMode::kFold;
  throw std::invalid_argument("'" + s + "' is not one of drop, fold");
}

}  // namespace

PipelineConfig loadPipelineConfig(const std::filesystem::path& path) {
  YAML::Node root;
  try {
    root = YAML::Load(io::readTextFile(path));
  } catch (const YAML::Exception& e) {
    throw core::FileError(path, std::string("not valid YAML: ") + e.what());
  }
  PipelineConfig c;
  io::YamlMapReader top(root, "", path);
  {
    io::YamlMapReader r(top.child("playback"), "playback", path);
    readNamed(r, "mode", c.playback, parsePlayback);
    r.read("speed", c.speed);
    r.read("start_s", c.start_s);
    r.read("duration_s", c.duration_s);
    r.finish();
  }
  {
    io::YamlMapReader r(top.child("lidar"), "lidar", path);
    r.read("stream", c.lidar);
    r.read("backend", c.lidar_backend);
    r.read("model", c.lidar_model);
    r.read("norm", c.lidar_norm);
    r.read("adapt", c.lidar_adapt);
    r.read("torch_threads", c.torch_threads);
    r.read("rate_hz", c.lidar_rate_hz);
    r.finish();
  }
  {
    io::YamlMapReader r(top.child("cameras"), "cameras", path);
    r.read("backend", c.camera_backend);
    r.read("segmenter", c.camera_segmenter);
    r.read("detector", c.camera_detector);
    r.read("thermal_detector", c.thermal_detector);
    r.read("rate_hz", c.camera_rate_hz);
    r.read("rates_hz", c.camera_rates_hz);
    r.read("image_scales", c.camera_image_scales);
    r.finish();
  }
  {
    io::YamlMapReader r(top.child("sync"), "sync", path);
    r.read("max_frame_age_s", c.max_frame_age_s);
    r.read("queue_capacity", c.queue_capacity);
    r.finish();
  }
  {
    io::YamlMapReader r(top.child("threads"), "threads", path);
    r.read("stage", c.stage_threads);
    r.read("camera_nice", c.camera_nice);
    r.finish();
  }
  {
    io::YamlMapReader r(top.child("cloud_fusion"), "cloud_fusion", path);
    readNamed(r, "mode", c.cloud.mode, fusion::parseFusionMode);
    readNamed(r, "clustering", c.cloud.clustering, fusion::parseBoxClustering);
    r.read("min_depth_m", c.cloud.min_depth_m);
    r.read("seed_quantile", c.cloud.seed_quantile);
    r.read("tolerance_scale", c.cloud.tolerance_scale);
    r.read("depth_band_m", c.cloud.depth_band_m);
    r.finish();
  }
  {
    io::YamlMapReader r(top.child("image_fusion"), "image_fusion", path);
    r.read("enabled", c.image_fusion);
    r.read("alpha_dynamic", c.image.alpha_dynamic);
    r.read("alpha_static", c.image.alpha_static);
    r.read("max_relative_depth_error", c.image.max_relative_depth_error);
    r.finish();
  }
  {
    io::YamlMapReader r(top.child("map"), "map", path);
    r.read("voxel_m", c.map.voxel_size_m);
    r.read("horizon_scans", c.map.horizon_scans);
    readNamed(r, "horizon_mode", c.map.horizon_mode, parseHorizonMode);
    r.read("crop_radius_m", c.map.crop_radius_m);
    r.read("max_voxels", c.map.max_voxels);
    r.finish();
  }
  top.finish();
  try {
    c.validate();
  } catch (const std::invalid_argument& e) {
    throw core::FileError(path, e.what());
  }
  return c;
}

std::string pipelineConfigYaml(const PipelineConfig& c) {
  YAML::Emitter y;
  y.SetFloatPrecision(7);  // 0.8f as 0.8, not 0.800000012
  y.SetDoublePrecision(12);
  y << YAML::BeginMap;
  y << YAML::Key << "playback" << YAML::Value << YAML::BeginMap << YAML::Key << "mode" << YAML::Value
    << (c.playback == Playback::kRealTime ? "realtime" : "fast") << YAML::Key << "speed" << YAML::Value << c.speed
    << YAML::Key << "start_s" << YAML::Value << c.start_s << YAML::Key << "duration_s" << YAML::Value << c.duration_s << YAML::EndMap;
  y << YAML::Key << "lidar" << YAML::Value << YAML::BeginMap << YAML::Key << "stream" << YAML::Value << c.lidar << YAML::Key
    << "backend" << YAML::Value << c.lidar_backend << YAML::Key << "model" << YAML::Value << c.lidar_model << YAML::Key << "norm"
    << YAML::Value << c.lidar_norm << YAML::Key << "adapt" << YAML::Value << c.lidar_adapt << YAML::Key << "torch_threads"
    << YAML::Value << c.torch_threads << YAML::Key << "rate_hz" << YAML::Value << c.lidar_rate_hz << YAML::EndMap;
  y << YAML::Key << "cameras" << YAML::Value << YAML::BeginMap << YAML::Key << "backend" << YAML::Value << c.camera_backend
    << YAML::Key << "segmenter" << YAML::Value << c.camera_segmenter << YAML::Key << "detector" << YAML::Value << c.camera_detector
    << YAML::Key << "thermal_detector" << YAML::Value << c.thermal_detector << YAML::Key << "rate_hz" << YAML::Value << c.camera_rate_hz << YAML::Key << "rates_hz" << YAML::Value << YAML::BeginMap;
  for (const auto& [name, r] : c.camera_rates_hz) y << YAML::Key << name << YAML::Value << r;
  y << YAML::EndMap << YAML::Key << "image_scales" << YAML::Value << YAML::BeginMap;
  for (const auto& [name, r] : c.camera_image_scales) y << YAML::Key << name << YAML::Value << r;
  y << YAML::EndMap << YAML::EndMap;
  y << YAML::Key << "sync" << YAML::Value << YAML::BeginMap << YAML::Key << "max_frame_age_s" << YAML::Value << c.max_frame_age_s
    << YAML::Key << "queue_capacity" << YAML::Value << c.queue_capacity << YAML::EndMap;
  y << YAML::Key << "threads" << YAML::Value << YAML::BeginMap << YAML::Key << "stage" << YAML::Value << c.stage_threads
    << YAML::Key << "camera_nice" << YAML::Value << c.camera_nice << YAML::EndMap;
  y << YAML::Key << "cloud_fusion" << YAML::Value << YAML::BeginMap << YAML::Key << "mode" << YAML::Value
    << fusion::fusionModeName(c.cloud.mode) << YAML::Key << "clustering" << YAML::Value << fusion::boxClusteringName(c.cloud.clustering)
    << YAML::Key << "min_depth_m" << YAML::Value << c.cloud.min_depth_m << YAML::Key << "seed_quantile" << YAML::Value
    << c.cloud.seed_quantile << YAML::Key << "tolerance_scale" << YAML::Value << c.cloud.tolerance_scale << YAML::Key
    << "depth_band_m" << YAML::Value << c.cloud.depth_band_m << YAML::EndMap;
  y << YAML::Key << "image_fusion" << YAML::Value << YAML::BeginMap << YAML::Key << "enabled" << YAML::Value << c.image_fusion
    << YAML::Key << "alpha_dynamic" << YAML::Value << c.image.alpha_dynamic << YAML::Key << "alpha_static" << YAML::Value
    << c.image.alpha_static << YAML::Key << "max_relative_depth_error" << YAML::Value << c.image.max_relative_depth_error << YAML::EndMap;
  y << YAML::Key << "map" << YAML::Value << YAML::BeginMap << YAML::Key << "voxel_m" << YAML::Value << c.map.voxel_size_m << YAML::Key
    << "horizon_scans" << YAML::Value << c.map.horizon_scans << YAML::Key << "horizon_mode" << YAML::Value
    << (c.map.horizon_mode == mapping::HorizonMode::kDrop ? "drop" : "fold") << YAML::Key << "crop_radius_m" << YAML::Value
    << c.map.crop_radius_m << YAML::Key << "max_voxels" << YAML::Value << c.map.max_voxels << YAML::EndMap;
  y << YAML::EndMap;
  return std::string(y.c_str()) + "\n";
}

}  // namespace semfuse::pipeline
