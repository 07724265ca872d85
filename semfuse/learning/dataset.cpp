#include "semfuse/learning/dataset.hpp"

#include <algorithm>
#include <Eigen/Geometry>
#include <cmath>
#include <stdexcept>

#include "semfuse/core/error.hpp"
#include "semfuse/io/kitti.hpp"
#include "semfuse/io/sequence.hpp"

namespace semfuse::learning {

namespace fs = std::filesystem;

LabelEncoding parseLabelEncoding(const std::string& name) {
  if (name == "semfuse") return LabelEncoding::kSemfuse;
  if (name == "semantickitti") return LabelEncoding::kSemanticKitti;
  throw std::invalid_argument("label encoding '" + name + "' is not one of semfuse, semantickitti");
}

namespace {

/// The SemanticKITTI sequence folders of a source: ROOT/sequences/NN, or ROOT itself when
/// it holds velodyne/ (one sequence on its own).
std::vector<fs::path> sequenceDirsOf(const DatasetSource& src) {
  if (fs::is_directory(src.root / "velodyne") && !fs::is_directory(src.root / "sequences")) {
    if (!src.sequences.empty()) throw core::FileError(src.root, "a single sequence folder (velodyne/ in it) takes no sequence ids");
    return {src.root};
  }
  const fs::path dir = src.root / "sequences";
  if (!fs::is_directory(dir)) {
    throw core::FileError(dir, "no such folder (expected the SemanticKITTI layout ROOT/sequences/NN, or a sequence folder with velodyne/)");
  }
  std::vector<std::string> seqs = src.sequences;
  if (seqs.empty()) {
    for (const auto& e : fs::directory_iterator(dir)) {
      if (e.is_directory()) seqs.push_back(e.path().filename().string());
    }
    std::sort(seqs.begin(), seqs.end());
  }
  if (seqs.empty()) throw core::FileError(dir, "no sequence folders");
  std::vector<fs::path> dirs;
  for (const auto& s : seqs) dirs.push_back(dir / s);
  return dirs;
}

std::vector<fs::path> scansOf(const fs::path& velodyne) {
  if (!fs::is_directory(velodyne)) throw core::FileError(velodyne, "no such folder");
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(velodyne)) {
    if (e.path().extension() == ".bin") files.push_back(e.path());
  }
  std::sort(files.begin(), files.end());
  return files;
}

core::ClassId decode(std::uint16_t semantic, LabelEncoding enc, const core::LabelMapping* mapping, std::size_t classes,
                     const fs::path& file, std::size_t index) {
  if (enc == LabelEncoding::kSemfuse) {
    if (semantic == 0) return core::kUnknownClass;
    if (semantic > classes) {
      throw core::FileError(file, "entry " + std::to_string(index) + ": semantic id " + std::to_string(semantic) +
                                      " is beyond the label space's " + std::to_string(classes) + " classes (+1 encoding)");
    }
    return static_cast<core::ClassId>(semantic - 1);
  }
  const auto c = mapping->tryMap(semantic);
  if (!c) {
    throw core::FileError(file, "entry " + std::to_string(index) + ": SemanticKITTI id " + std::to_string(semantic) +
                                    " is not in the label space's semantickitti table");
  }
  return *c;
}

}  // namespace

std::vector<std::size_t> evenlySpaced(std::size_t n, std::size_t count) {
  std::vector<std::size_t> out;
  if (count == 0 || count >= n) {
    for (std::size_t k = 0; k < n; ++k) out.push_back(k);
    return out;
  }
  for (std::size_t j = 0; j < count; ++j) out.push_back(j * n / count);
  return out;
}

ScanDataset ScanDataset::load(const std::vector<DatasetSource>& sources, const core::LabelSpace& space,
                              const std::function<void(std::size_t, std::size_t)>& progress) {
  struct Item {
    fs::path bin, label;            // SemanticKITTI layout
    std::size_t sequence = 0, scan = 0;  // or scan `scan` of opened sequence `sequence` - 1
    const DatasetSource* src;
  };
  std::vector<Item> items;
  std::vector<io::Sequence> sequences;
  ScanDataset set;
  set.num_classes_ = space.size();
  for (const DatasetSource& src : sources) {
    if (src.every == 0) throw std::invalid_argument("DatasetSource.every must be positive");
    if (src.repeat == 0) throw std::invalid_argument("DatasetSource.repeat must be positive");
    const std::size_t first_item = items.size();
    if (fs::exists(src.root / "sequence.yaml")) {
      sequences.push_back(io::Sequence::open(src.root));
      const auto& lidars = sequences.back().manifest().lidars;
      if (lidars.empty()) throw core::FileError(src.root, "the sequence has no LiDAR");
      const io::LidarStream& lidar = lidars.front();
      if (!set.sensor_projection_) {
        set.sensor_projection_ = lidar.projection();
        set.sensor_model_ = lidar.model;
      } else if (set.sensor_model_ != lidar.model) {
        set.sensor_projection_.reset();  // mixed sensors: no single projection
        set.sensor_model_ = "mixed";
      }
      const std::size_t last = src.last == 0 ? lidar.stamps_s.size() : std::min(src.last, lidar.stamps_s.size());
      for (std::size_t i = src.first; i < last; i += src.every) items.push_back({{}, {}, sequences.size(), i, &src});
    } else {
      for (const fs::path& dir : sequenceDirsOf(src)) {
        const auto bins = scansOf(dir / "velodyne");
        const std::size_t last = src.last == 0 ? bins.size() : std::min(src.last, bins.size());
        for (std::size_t i = src.first; i < last; i += src.every) {
          items.push_back({bins[i], dir / "labels" / bins[i].filename().replace_extension(".label"), 0, 0, &src});
        }
      }
    }
    if (src.scans > 0) {  // at most `scans` of this source's items, evenly spaced
      std::vector<Item> kept;
      for (const std::size_t k : evenlySpaced(items.size() - first_item, src.scans)) kept.push_back(items[first_item + k]);
      items.erase(items.begin() + static_cast<std::ptrdiff_t>(first_item), items.end());
      items.insert(items.end(), kept.begin(), kept.end());
    }
  }
  const core::LabelMapping* kitti = nullptr;
  for (const Item& it : items) {
    if (it.sequence == 0 && it.src->encoding == LabelEncoding::kSemanticKitti) kitti = &space.mapping("semantickitti");
  }
  set.scans_.reserve(items.size());
  for (std::size_t k = 0; k < items.size(); ++k) {
    const Item& it = items[k];
    LabelledScan s;
    if (it.sequence > 0) {
      const io::Sequence& seq = sequences[it.sequence - 1];
      const io::LidarStream& lidar = seq.manifest().lidars.front();
      s.name = (it.src->root / "lidar" / lidar.name).string() + " scan " + std::to_string(it.scan);
      s.cloud = io::rangeScanToCloud(seq.readScan(lidar, it.scan), lidar);
      if (!it.src->labelled) s.cloud.labels.clear();
    } else {
      s.name = it.bin.string();
      s.cloud = io::readKittiBin(it.bin);
      s.cloud.labels.clear();
      if (it.src->labelled) {
        if (!fs::is_regular_file(it.label)) throw core::FileError(it.label, "the scan " + s.name + " has no label file");
        const auto labels = io::readKittiLabels(it.label, s.cloud.size());
        s.cloud.labels.resize(labels.size());
        for (std::size_t i = 0; i < labels.size(); ++i) {
          s.cloud.labels[i] = decode(labels[i].semantic, it.src->encoding, kitti, space.size(), it.label, i);
        }
      }
    }
    s.repeat = it.src->repeat;
    set.scans_.push_back(std::move(s));
    if (progress) progress(k + 1, items.size());
  }
  return set;
}

ScanDataset::ScanDataset(std::vector<LabelledScan> scans, std::size_t num_classes)
    : scans_(std::move(scans)), num_classes_(num_classes) {}

std::vector<std::size_t> ScanDataset::draws() const {
  std::vector<std::size_t> out;
  for (std::size_t i = 0; i < scans_.size(); ++i) out.insert(out.end(), scans_[i].repeat, i);
  return out;
}

std::vector<double> ScanDataset::classFrequencies() const {
  std::vector<double> f(num_classes_, 0.0);
  double total = 0.0;
  for (const auto& s : scans_) {
    for (core::ClassId c : s.cloud.labels) {
      if (c < num_classes_) {  // as often as an epoch draws the scan
        f[c] += static_cast<double>(s.repeat);
        total += static_cast<double>(s.repeat);
      }
    }
  }
  for (double& x : f) x = total > 0 ? x / total : 0.0;
  return f;
}

void AugmentConfig::validate() const {
  auto bad = [](const std::string& f, const std::string& why) { throw std::invalid_argument("AugmentConfig." + f + ": " + why); };
  if (!(rotation_deg >= 0 && rotation_deg <= 180)) bad("rotation_deg", "must be in [0, 180]");
  if (!(flip_probability >= 0 && flip_probability <= 1)) bad("flip_probability", "must be in [0, 1]");
  if (!(translate_xy_m >= 0) || !(translate_z_m >= 0)) bad("translate", "must be non-negative");
  if (!(scale >= 0 && scale < 1)) bad("scale", "must be in [0, 1)");
  if (!(dropout_max >= 0 && dropout_max < 1)) bad("dropout_max", "must be in [0, 1)");
  if (!(tilt_deg >= 0 && tilt_deg <= 30)) bad("tilt_deg", "must be in [0, 30]");
  if (!(intensity_gain >= 0 && intensity_gain < 1)) bad("intensity_gain", "must be in [0, 1)");
  if (!(missing_intensity_probability >= 0 && missing_intensity_probability <= 1)) bad("missing_intensity_probability", "must be in [0, 1]");
  if (!(missing_rings_probability >= 0 && missing_rings_probability <= 1)) bad("missing_rings_probability", "must be in [0, 1]");
}

AugmentConfig AugmentConfig::none() { return {0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0}; }

core::PointCloud augment(const core::PointCloud& scan, const AugmentConfig& a, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(-1.0, 1.0), u01(0.0, 1.0);
  const double yaw = a.rotation_deg * M_PI / 180.0 * u(rng);
  const bool flip_y = u01(rng) < a.flip_probability, flip_x = u01(rng) < a.flip_probability;
  const Eigen::Vector3f t(static_cast<float>(a.translate_xy_m * u(rng)), static_cast<float>(a.translate_xy_m * u(rng)),
                          static_cast<float>(a.translate_z_m * u(rng)));
  const float s = static_cast<float>(1.0 + a.scale * u(rng));
  const double drop = a.dropout_max * u01(rng);
  const float c = static_cast<float>(std::cos(yaw)), sn = static_cast<float>(std::sin(yaw));
  // Drawn after the others, and only when on: the configs without them augment as before.
  Eigen::Matrix3f tilt = Eigen::Matrix3f::Identity();
  if (a.tilt_deg > 0) {
    const double roll = a.tilt_deg * M_PI / 180.0 * u(rng), pitch = a.tilt_deg * M_PI / 180.0 * u(rng);
    tilt = (Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) * Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX())).toRotationMatrix().cast<float>();
  }
  float gain = a.intensity_gain > 0 ? static_cast<float>(1.0 + a.intensity_gain * u(rng)) : 1.0f;
  if (a.missing_intensity_probability > 0 && u01(rng) < a.missing_intensity_probability) gain = 0.0f;  // every intensity 0
  const bool keep_rings = !(a.missing_rings_probability > 0 && u01(rng) < a.missing_rings_probability);

  core::PointCloud out;
  out.stamp_s = scan.stamp_s;
  out.reserve(scan.size());
  const bool labelled = !scan.labels.empty();
  for (std::size_t i = 0; i < scan.size(); ++i) {
    if (drop > 0 && u01(rng) < drop) continue;
    Eigen::Vector3f p = scan.positions[i];
    p = Eigen::Vector3f(c * p.x() - sn * p.y(), sn * p.x() + c * p.y(), p.z());
    if (flip_y) p.y() = -p.y();
    if (flip_x) p.x() = -p.x();
    if (a.tilt_deg > 0) p = tilt * p;
    p = s * p + t;
    out.push_back(p, scan.time_offset_s.empty() ? 0.0f : scan.time_offset_s[i],
                  scan.intensity.empty() ? 0.0f : gain * scan.intensity[i], scan.ring.empty() || !keep_rings ? 0 : scan.ring[i]);
    if (labelled) out.labels.push_back(scan.labels[i]);
  }
  return out;
}

TrainingSample makeSample(const core::PointCloud& cloud, const perception::RangeImagePipeline& pipeline) {
  TrainingSample s;
  s.input = pipeline.prepare(cloud);
  const std::size_t pixels = static_cast<std::size_t>(s.input.width) * s.input.height;
  s.labels.assign(pixels, -1);
  if (cloud.labels.empty()) return s;
  for (std::size_t p = 0; p < pixels; ++p) {
    const std::int32_t i = s.input.image.index[p];
    if (i >= 0 && cloud.labels[static_cast<std::size_t>(i)] != core::kUnknownClass) {
      s.labels[p] = cloud.labels[static_cast<std::size_t>(i)];
    }
  }
  return s;
}

}  // namespace semfuse::learning
