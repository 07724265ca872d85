#include "semfuse/learning/train_config.hpp"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <cstdio>
#include <map>
#include <set>
#include <utility>

#include "semfuse/core/error.hpp"
#include "semfuse/io/file_util.hpp"
#include "semfuse/io/sequence.hpp"
#include "semfuse/io/yaml_reader.hpp"

namespace semfuse::learning {

namespace {

using io::YamlMapReader;
using io::yamlPresent;

std::vector<DatasetSource> readSources(const YAML::Node& list, const std::string& where, const std::filesystem::path& file) {
  std::vector<DatasetSource> out;
  if (!yamlPresent(list)) return out;
  if (!list.IsSequence()) throw core::FileError(file, "'" + where + "': must be a list of {root: DIR, ...}");
  for (std::size_t k = 0; k < list.size(); ++k) {
    const std::string at = where + "[" + std::to_string(k) + "]";
    YamlMapReader r(list[k], at, file);
    DatasetSource src;
    std::string root, encoding = "semfuse";
    r.read("root", root);
    r.read("sequences", src.sequences);
    r.read("encoding", encoding);
    r.read("every", src.every);
    r.read("first", src.first);
    r.read("last", src.last);
    r.read("scans", src.scans);
    r.read("repeat", src.repeat);
    r.finish();
    if (root.empty()) r.fail("root", "required");
    src.root = root;
    try {
      src.encoding = parseLabelEncoding(encoding);
    } catch (const std::invalid_argument& e) {
      r.fail("encoding", e.what());
    }
    if (src.every == 0) r.fail("every", "must be positive");
    if (src.repeat == 0) r.fail("repeat", "must be positive");
    out.push_back(std::move(src));
  }
  return out;
}

/// The keys of an `augment:` map and the fields they set, for the reader and the writer.
constexpr std::pair<const char*, double AugmentConfig::*> kAugmentKeys[] = {
    {"rotation_deg", &AugmentConfig::rotation_deg},
    {"flip_probability", &AugmentConfig::flip_probability},
    {"translate_xy_m", &AugmentConfig::translate_xy_m},
    {"translate_z_m", &AugmentConfig::translate_z_m},
    {"scale", &AugmentConfig::scale},
    {"dropout_max", &AugmentConfig::dropout_max},
    {"tilt_deg", &AugmentConfig::tilt_deg},
    {"intensity_gain", &AugmentConfig::intensity_gain},
    {"missing_intensity_probability", &AugmentConfig::missing_intensity_probability},
    {"missing_rings_probability", &AugmentConfig::missing_rings_probability},
};

}  // namespace

void readAugmentConfig(const YAML::Node& node, const std::string& where, const std::filesystem::path& file, AugmentConfig& a) {
  YamlMapReader r(node, where, file);
  for (const auto& [key, field] : kAugmentKeys) r.read(key, a.*field);
  r.finish();
}

std::string augmentJson(const AugmentConfig& a) {
  std::string json = "{";
  for (const auto& [key, field] : kAugmentKeys) {
    char value[32];
    std::snprintf(value, sizeof value, "%.17g", a.*field);
    json += std::string(json.size() > 1 ? ", " : "") + "\"" + key + "\": " + value;
  }
  return json + "}";
}

TrainSetup loadTrainSetup(const std::filesystem::path& path, const core::LabelSpace& space) {
  YAML::Node root;
  try {
    root = YAML::Load(io::readTextFile(path));
  } catch (const YAML::Exception& e) {
    throw core::FileError(path, std::string("invalid YAML: ") + e.what());
  }
  if (!root.IsMap()) throw core::FileError(path, "a training configuration is a YAML map");
  TrainSetup s;
  TrainConfig& t = s.train;
  auto& m = t.model;
  m.net.classes = static_cast<int>(space.size());
  m.class_names.clear();
  for (std::size_t c = 0; c < space.size(); ++c) m.class_names.push_back(space.nameOf(static_cast<core::ClassId>(c)));

  YamlMapReader top(root, "", path);
  {
    YamlMapReader r(top.child("model"), "model", path);
    std::vector<std::string> channels;
    r.read("width", m.net.width);
    r.read("dropout", m.net.dropout);
    r.read("channels", channels);
    r.finish();
    if (!channels.empty()) {
      m.input.channels.clear();
      for (const auto& c : channels) {
        try {
          m.input.channels.push_back(perception::parseLidarChannel(c));
        } catch (const std::invalid_argument& e) {
          r.fail("channels", e.what());
        }
      }
    }
    m.net.in_channels = static_cast<int>(m.input.channels.size());
  }
  {
    YamlMapReader r(top.child("input"), "input", path);
    YamlMapReader p(r.child("projection"), "input.projection", path);
    auto& q = m.input.projection;
    double up_deg = q.fov_up_rad * 180.0 / M_PI, down_deg = q.fov_down_rad * 180.0 / M_PI;
    std::string sequence;
    std::vector<double> beams_deg;
    p.read("width", q.width);
    p.read("beam_elevations_deg", beams_deg);
    p.read("height", q.height);
    p.read("fov_up_deg", up_deg);
    p.read("fov_down_deg", down_deg);
    p.read("min_range_m", q.min_range_m);
    p.read("max_range_m", q.max_range_m);
    p.read("sequence", sequence);
    p.finish();
    q.fov_up_rad = up_deg * M_PI / 180.0;
    q.fov_down_rad = down_deg * M_PI / 180.0;
    if (!beams_deg.empty()) {  // a beam table (top beam first): one row a beam, the FoV its ends
      if (!sequence.empty()) p.fail("beam_elevations_deg", "give a beam table or a sequence, not both");
      q.beam_elevations_rad.clear();
      for (const double b : beams_deg) q.beam_elevations_rad.push_back(b * M_PI / 180.0);
      q.height = static_cast<int>(beams_deg.size());
      q.fov_up_rad = q.beam_elevations_rad.front();
      q.fov_down_rad = -q.beam_elevations_rad.back();
    }
    if (!sequence.empty()) {
      // The sequence's sensor (its rows and beam table); `width`, when given, keeps its value.
      const io::Sequence seq = io::Sequence::open(sequence);
      if (seq.manifest().lidars.empty()) p.fail("sequence", sequence + " has no LiDAR");
      const double min_r = q.min_range_m, max_r = q.max_range_m;
      const int width = q.width;
      q = seq.manifest().lidars.front().projection();
      q.min_range_m = min_r;
      q.max_range_m = max_r;
      if (p.has("width")) q.width = width;
    }
    r.read("subsample", m.input.subsample);
    // A named choice, parsed when present; a bad name fails naming the key.
    auto readChoice = [&r](const char* key, auto& out, auto parse) {
      std::string name;
      r.read(key, name);
      try {
        if (!name.empty()) out = parse(name);
      } catch (const std::invalid_argument& e) {
        r.fail(key, e.what());
      }
    };
    readChoice("rows", m.input.rows_from_rings, perception::parseRowSource);
    readChoice("intensity", m.input.intensity, perception::parseIntensityMode);
    std::string norm;
    r.read("norm", norm);
    r.finish();
    if (norm == "auto") {
      s.norm_from_training_set = true;
    } else if (!norm.empty()) {
      try {
        m.input.norm = perception::adaptNorm(m.input, perception::readNormYaml(norm), m.input.channels);
      } catch (const std::invalid_argument& e) {
        r.fail("norm", e.what());
      }
    }
  }
  s.train_data = readSources(top.child("train"), "train", path);
  s.val_data = readSources(top.child("val"), "val", path);
  if (s.train_data.empty()) top.fail("train", "required: at least one {root: DIR}");
  top.read("epochs", t.epochs);
  top.read("batch_size", t.batch_size);
  top.read("accumulate", t.accumulate);
  top.read("optimizer", t.optimizer);
  top.read("learning_rate", t.learning_rate);
  top.read("momentum", t.momentum);
  top.read("weight_decay", t.weight_decay);
  top.read("warmup_epochs", t.warmup_epochs);
  top.read("min_lr_ratio", t.min_lr_ratio);
  top.read("class_weight_epsilon", t.class_weight_epsilon);
  top.read("lovasz_weight", t.lovasz_weight);
  top.read("seed", t.seed);
  top.read("threads", t.threads);
  readAugmentConfig(top.child("augment"), "augment", path, t.augment);
  top.finish();
  try {
    perception::LidarModelConfig check = m;
    check.input.norm.clear();  // `norm: auto` is filled later
    TrainConfig tc = t;
    tc.model = check;
    tc.validate();
  } catch (const std::invalid_argument& e) {
    throw core::FileError(path, e.what());
  }
  return s;
}

std::vector<perception::ChannelNorm> normFromDataset(const ScanDataset& set, const perception::RangeInputConfig& input,
                                                     std::size_t every) {
  std::vector<core::PointCloud> clouds;
  for (std::size_t i = 0; i < set.size(); i += std::max<std::size_t>(1, every)) clouds.push_back(set[i].cloud);
  perception::RangeInputConfig raw = input;
  raw.norm.clear();
  return perception::channelStatistics(clouds, raw);
}

}  // namespace semfuse::learning
