#include "semfuse/io/sequence.hpp"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <cstdio>
#include <iomanip>
#include <nlohmann/json.hpp>
#include <sstream>

#include "semfuse/core/error.hpp"
#include "semfuse/core/logging.hpp"
#include "semfuse/io/file_util.hpp"
#include "semfuse/io/image_io.hpp"
#include "semfuse/io/kitti.hpp"
#include "semfuse/io/npz.hpp"

#include <opencv2/imgcodecs.hpp>

namespace semfuse::io {

namespace fs = std::filesystem;

const char* cameraKindName(CameraKind kind) { return kind == CameraKind::kRgbd ? "rgbd" : "thermal"; }

CameraKind parseCameraKind(const std::string& name) {
  if (name == "rgbd") return CameraKind::kRgbd;
  if (name == "thermal") return CameraKind::kThermal;
  throw std::invalid_argument("'" + name + "' is not one of rgbd, thermal");
}
using core::FileError;

std::size_t RangeScan::validReturns() const {
  std::size_t n = 0;
  for (float r : range_m) n += r > 0;
  return n;
}

geometry::SphericalProjectionConfig LidarStream::projection() const {
  geometry::SphericalProjectionConfig c;
  c.width = width;
  c.height = height;
  c.beam_elevations_rad = beam_elevations_rad;
  if (!beam_elevations_rad.empty()) {
    const double gap = height > 1 ? (beam_elevations_rad.front() - beam_elevations_rad.back()) / (height - 1) : 0.01;
    c.fov_up_rad = beam_elevations_rad.front() + 0.5 * gap;
    c.fov_down_rad = -beam_elevations_rad.back() + 0.5 * gap;
  }
  return c;
}

namespace {
std::string indexName(std::size_t index, const char* ext);
}  // namespace

std::string CameraStream::imagePath(const std::string& what, std::size_t index) const {
  const char* ext = what == "boxes" ? ".json" : (what == "rgb" && rgb_jpeg_quality > 0) ? ".jpg" : ".png";
  return "cameras/" + name + "/" + what + "/" + indexName(index, ext);
}

const LidarStream& SequenceManifest::lidar(const std::string& n) const {
  for (const auto& l : lidars) if (l.name == n) return l;
  throw std::out_of_range("sequence '" + name + "' has no LiDAR '" + n + "'");
}

const CameraStream& SequenceManifest::camera(const std::string& n) const {
  for (const auto& c : cameras) if (c.name == n) return c;
  throw std::out_of_range("sequence '" + name + "' has no camera '" + n + "'");
}

namespace {

std::string indexName(std::size_t index, const char* ext) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%06zu%s", index, ext);
  return buf;
}

fs::path scanPath(const fs::path& dir, const LidarStream& s, std::size_t i) {
  return dir / "lidar" / s.name / indexName(i, ".npz");
}

fs::path cameraPath(const fs::path& dir, const CameraStream& s, const std::string& what, std::size_t i) {
  return dir / s.imagePath(what, i);
}

void emitPose(YAML::Emitter& out, const geometry::SE3& T) {
  const auto& q = T.rotation();
  const auto& t = T.translation();
  out << YAML::BeginMap << YAML::Key << "translation" << YAML::Value << YAML::Flow
      << std::vector<double>{t.x(), t.y(), t.z()} << YAML::Key << "rotation_xyzw" << YAML::Value
      << YAML::Flow << std::vector<double>{q.x(), q.y(), q.z(), q.w()} << YAML::EndMap;
}

void writeStamps(const fs::path& path, const std::vector<double>& stamps) {
  std::ostringstream ss;
  ss << std::setprecision(9) << std::fixed;
  for (double t : stamps) ss << t << "\n";
  atomicWriteText(path, ss.str());
}

/// Reads YAML values with errors naming the manifest and the field path.
struct Fields {
  const fs::path& path;
  YAML::Node get(const YAML::Node& node, const std::string& key, const std::string& where) const {
    const YAML::Node v = node[key];
    if (!v) throw FileError(path, "field '" + where + key + "' missing");
    return v;
  }
  template <typename T>
  T as(const YAML::Node& node, const std::string& key, const std::string& where) const {
    try {
      return get(node, key, where).as<T>();
    } catch (const YAML::Exception& e) {
      throw FileError(path, "field '" + where + key + "': " + e.what());
    }
  }
  geometry::SE3 pose(const YAML::Node& node, const std::string& where) const {
    const auto t = as<std::vector<double>>(get(node, "T_B_S", where), "translation", where + "T_B_S.");
    const auto q = as<std::vector<double>>(get(node, "T_B_S", where), "rotation_xyzw", where + "T_B_S.");
    if (t.size() != 3 || q.size() != 4) throw FileError(path, "field '" + where + "T_B_S': needs 3 + 4 values");
    try {
      return geometry::SE3(Eigen::Quaterniond(q[3], q[0], q[1], q[2]), Eigen::Vector3d(t[0], t[1], t[2]));
    } catch (const std::invalid_argument& e) {
      throw FileError(path, "field '" + where + "T_B_S': " + e.what());
    }
  }
};

std::vector<double> readStamps(const fs::path& path) { return readKittiTimes(path); }

}  // namespace

SequenceWriter::SequenceWriter(fs::path dir) : dir_(std::move(dir)) { fs::create_directories(dir_); }

void SequenceWriter::writeTrajectory(const geometry::Trajectory& T_W_B) {
  writeTumTrajectory(dir_ / "trajectory.txt", T_W_B);
}

void SequenceWriter::writeScan(const LidarStream& stream, std::size_t index, const RangeScan& scan) {
  const std::size_t n = static_cast<std::size_t>(scan.width) * scan.height;
  std::vector<std::uint16_t> range(n);
  for (std::size_t i = 0; i < n; ++i) {
    range[i] = static_cast<std::uint16_t>(std::min(65535.0, std::round(scan.range_m[i] / stream.range_unit_m)));
  }
  const std::vector<std::size_t> shape = {static_cast<std::size_t>(scan.height), static_cast<std::size_t>(scan.width)};
  writeNpz(scanPath(dir_, stream, index),
           {{"range", makeNpyArray(range, shape)},
            {"intensity", makeNpyArray(scan.intensity, shape)},
            {"label", makeNpyArray(scan.label, shape)},
            {"instance", makeNpyArray(scan.instance, shape)},
            {"column_time_s", makeNpyArray(scan.column_time_s, {scan.column_time_s.size()})}});
}

void SequenceWriter::writeCameraFrame(const CameraStream& stream, std::size_t index, const cv::Mat& rgb,
                                      const cv::Mat& depth, const cv::Mat& thermal, const cv::Mat& label,
                                      const cv::Mat& instance, const std::vector<core::Detection2D>& boxes) {
  const std::pair<const char*, const cv::Mat*> images[] = {
      {"rgb", &rgb}, {"depth", &depth}, {"thermal", &thermal}, {"label", &label}, {"instance", &instance}};
  for (const auto& [what, img] : images) {
    if (img->empty()) continue;
    if (std::string(what) == "rgb" && stream.rgb_jpeg_quality > 0) {
      writeImage(cameraPath(dir_, stream, what, index), *img, {cv::IMWRITE_JPEG_QUALITY, stream.rgb_jpeg_quality});
    } else {
      writeImage(cameraPath(dir_, stream, what, index), *img);
    }
  }
  nlohmann::json j = nlohmann::json::array();
  for (const auto& b : boxes) {
    j.push_back({{"class", b.class_id}, {"instance", b.instance.value_or(0)},
                 {"box", {b.box.x_min, b.box.y_min, b.box.x_max, b.box.y_max}},
                 {"visible_fraction", b.visible_fraction.value_or(1.0f)}});
  }
  atomicWriteText(cameraPath(dir_, stream, "boxes", index), j.dump() + "\n");
}

void SequenceWriter::writeGroundTruthVoxels(const std::vector<Eigen::Vector3i>& voxels,
                                            const std::vector<core::ClassId>& labels) {
  std::vector<std::int32_t> idx(3 * voxels.size());
  for (std::size_t i = 0; i < voxels.size(); ++i)
    for (int k = 0; k < 3; ++k) idx[3 * i + k] = voxels[i][k];
  writeNpz(dir_ / "gt" / "voxels.npz",
           {{"index", makeNpyArray(idx, {voxels.size(), 3})}, {"label", makeNpyArray(labels, {labels.size()})}}, 6);
}

void SequenceWriter::writeManifest(const SequenceManifest& m) {
  YAML::Emitter out;
  out.SetDoublePrecision(10);
  out << YAML::BeginMap << YAML::Key << "format_version" << YAML::Value << m.format_version
      << YAML::Key << "name" << YAML::Value << m.name << YAML::Key << "label_space" << YAML::Value
      << m.label_space << YAML::Key << "source" << YAML::Value << m.source << YAML::Key
      << "trajectory" << YAML::Value << "trajectory.txt" << YAML::Key << "ground_truth" << YAML::Value
      << YAML::BeginMap << YAML::Key << "voxels" << YAML::Value << "gt/voxels.npz" << YAML::Key
      << "voxel_size_m" << YAML::Value << m.gt_voxel_size_m << YAML::EndMap;
  out << YAML::Key << "lidars" << YAML::Value << YAML::BeginSeq;
  for (const auto& l : m.lidars) {
    writeStamps(dir_ / "lidar" / l.name / "stamps.txt", l.stamps_s);
    std::vector<double> el_deg;
    for (double e : l.beam_elevations_rad) el_deg.push_back(e * 180.0 / M_PI);
    out << YAML::BeginMap << YAML::Key << "name" << YAML::Value << l.name << YAML::Key << "model"
        << YAML::Value << l.model << YAML::Key << "width" << YAML::Value << l.width << YAML::Key
        << "height" << YAML::Value << l.height << YAML::Key << "rate_hz" << YAML::Value << l.rate_hz
        << YAML::Key << "range_unit_m" << YAML::Value << l.range_unit_m << YAML::Key << "intensity_scale"
        << YAML::Value << l.intensity_scale << YAML::Key << "beam_elevations_deg" << YAML::Value
        << YAML::Flow << el_deg << YAML::Key << "T_B_S" << YAML::Value;
    emitPose(out, l.T_B_S);
    out << YAML::Key << "scans" << YAML::Value << ("lidar/" + l.name + "/%06d.npz") << YAML::Key
        << "stamps" << YAML::Value << ("lidar/" + l.name + "/stamps.txt") << YAML::Key << "count"
        << YAML::Value << l.stamps_s.size() << YAML::EndMap;
  }
  out << YAML::EndSeq << YAML::Key << "cameras" << YAML::Value << YAML::BeginSeq;
  for (const auto& c : m.cameras) {
    writeStamps(dir_ / "cameras" / c.name / "stamps.txt", c.stamps_s);
    const auto& k = c.intrinsics;
    out << YAML::BeginMap << YAML::Key << "name" << YAML::Value << c.name << YAML::Key << "kind"
        << YAML::Value << cameraKindName(c.kind) << YAML::Key << "rate_hz" << YAML::Value << c.rate_hz << YAML::Key
        << "intrinsics" << YAML::Value << YAML::BeginMap << YAML::Key << "width" << YAML::Value << k.width
        << YAML::Key << "height" << YAML::Value << k.height << YAML::Key << "fx" << YAML::Value << k.fx
        << YAML::Key << "fy" << YAML::Value << k.fy << YAML::Key << "cx" << YAML::Value << k.cx << YAML::Key
        << "cy" << YAML::Value << k.cy << YAML::Key << "distortion_k1k2p1p2k3" << YAML::Value << YAML::Flow
        << std::vector<double>{k.k1, k.k2, k.p1, k.p2, k.k3} << YAML::EndMap << YAML::Key << "T_B_S"
        << YAML::Value;
    emitPose(out, c.T_B_S);
    out << YAML::Key << "depth_unit_m" << YAML::Value << c.depth_unit_m << YAML::Key << "thermal_unit_K"
        << YAML::Value << c.thermal_unit_K << YAML::Key << "images" << YAML::Value
        << ("cameras/" + c.name + "/<rgb|depth|thermal|label|instance>/%06d.png") << YAML::Key << "rgb_jpeg_quality"
        << YAML::Value << c.rgb_jpeg_quality << YAML::Key << "boxes"
        << YAML::Value << ("cameras/" + c.name + "/boxes/%06d.json") << YAML::Key << "stamps" << YAML::Value
        << ("cameras/" + c.name + "/stamps.txt") << YAML::Key << "count" << YAML::Value << c.stamps_s.size()
        << YAML::EndMap;
  }
  out << YAML::EndSeq << YAML::EndMap;
  atomicWriteText(dir_ / "sequence.yaml", std::string(out.c_str()) + "\n");
}

Sequence Sequence::open(const fs::path& dir) {
  Sequence seq;
  seq.dir_ = dir;
  const fs::path path = dir / "sequence.yaml";
  YAML::Node root;
  try {
    root = YAML::Load(readTextFile(path));
  } catch (const YAML::Exception& e) {
    throw FileError(path, std::string("invalid YAML: ") + e.what());
  }
  const Fields f{path};
  SequenceManifest& m = seq.manifest_;
  m.format_version = f.as<int>(root, "format_version", "");
  if (m.format_version != kSequenceFormatVersion) {
    throw FileError(path, "field 'format_version': " + std::to_string(m.format_version) +
                              " is not the supported version " + std::to_string(kSequenceFormatVersion));
  }
  m.name = f.as<std::string>(root, "name", "");
  m.label_space = f.as<std::string>(root, "label_space", "");
  if (root["source"]) m.source = f.as<std::map<std::string, std::string>>(root, "source", "");
  m.gt_voxel_size_m = f.as<double>(f.get(root, "ground_truth", ""), "voxel_size_m", "ground_truth.");
  const YAML::Node lidars = f.get(root, "lidars", "");
  for (std::size_t i = 0; i < lidars.size(); ++i) {
    const std::string w = "lidars[" + std::to_string(i) + "].";
    LidarStream l;
    l.name = f.as<std::string>(lidars[i], "name", w);
    l.model = f.as<std::string>(lidars[i], "model", w);
    l.width = f.as<int>(lidars[i], "width", w);
    l.height = f.as<int>(lidars[i], "height", w);
    l.rate_hz = f.as<double>(lidars[i], "rate_hz", w);
    l.range_unit_m = f.as<double>(lidars[i], "range_unit_m", w);
    l.intensity_scale = f.as<double>(lidars[i], "intensity_scale", w);
    for (double e : f.as<std::vector<double>>(lidars[i], "beam_elevations_deg", w)) l.beam_elevations_rad.push_back(e * M_PI / 180);
    if (static_cast<int>(l.beam_elevations_rad.size()) != l.height) {
      throw FileError(path, "field '" + w + "beam_elevations_deg': " + std::to_string(l.beam_elevations_rad.size()) +
                                " values for height " + std::to_string(l.height));
    }
    l.T_B_S = f.pose(lidars[i], w);
    l.stamps_s = readStamps(dir / f.as<std::string>(lidars[i], "stamps", w));
    m.lidars.push_back(std::move(l));
  }
  const YAML::Node cameras = f.get(root, "cameras", "");
  for (std::size_t i = 0; i < cameras.size(); ++i) {
    const std::string w = "cameras[" + std::to_string(i) + "].";
    CameraStream c;
    c.name = f.as<std::string>(cameras[i], "name", w);
    try {
      c.kind = parseCameraKind(f.as<std::string>(cameras[i], "kind", w));
    } catch (const std::invalid_argument& e) {
      throw FileError(path, "field '" + w + "kind': " + e.what());
    }
    c.rate_hz = f.as<double>(cameras[i], "rate_hz", w);
    const YAML::Node k = f.get(cameras[i], "intrinsics", w);
    const std::string wk = w + "intrinsics.";
    c.intrinsics.width = f.as<int>(k, "width", wk);
    c.intrinsics.height = f.as<int>(k, "height", wk);
    c.intrinsics.fx = f.as<double>(k, "fx", wk);
    c.intrinsics.fy = f.as<double>(k, "fy", wk);
    c.intrinsics.cx = f.as<double>(k, "cx", wk);
    c.intrinsics.cy = f.as<double>(k, "cy", wk);
    const auto d = f.as<std::vector<double>>(k, "distortion_k1k2p1p2k3", wk);
    if (d.size() != 5) throw FileError(path, "field '" + wk + "distortion_k1k2p1p2k3': needs 5 values");
    c.intrinsics.k1 = d[0], c.intrinsics.k2 = d[1], c.intrinsics.p1 = d[2], c.intrinsics.p2 = d[3], c.intrinsics.k3 = d[4];
    try {
      c.intrinsics.validate();
    } catch (const std::invalid_argument& e) {
      throw FileError(path, "field '" + wk + "': " + e.what());
    }
    c.T_B_S = f.pose(cameras[i], w);
    c.depth_unit_m = f.as<double>(cameras[i], "depth_unit_m", w);
    c.thermal_unit_K = f.as<double>(cameras[i], "thermal_unit_K", w);
    c.rgb_jpeg_quality = cameras[i]["rgb_jpeg_quality"] ? f.as<int>(cameras[i], "rgb_jpeg_quality", w) : 0;
    if (c.rgb_jpeg_quality < 0 || c.rgb_jpeg_quality > 100) {
      throw FileError(path, "field '" + w + "rgb_jpeg_quality': must be 0 (PNG) or a JPEG quality 1..100");
    }
    c.stamps_s = readStamps(dir / f.as<std::string>(cameras[i], "stamps", w));
    m.cameras.push_back(std::move(c));
  }
  seq.trajectory_ = readTumTrajectory(dir / f.as<std::string>(root, "trajectory", ""));
  return seq;
}

Sequence Sequence::fromStore(fs::path source, SequenceManifest manifest, geometry::Trajectory trajectory,
                            std::shared_ptr<const SequenceStore> store) {
  Sequence seq;
  seq.dir_ = std::move(source);
  seq.manifest_ = std::move(manifest);
  seq.trajectory_ = std::move(trajectory);
  seq.store_ = std::move(store);
  return seq;
}

RangeScan Sequence::readScan(const LidarStream& stream, std::size_t index) const {
  if (store_) {
    RangeScan s = store_->readScan(stream, index);
    std::size_t bad = 0;
    for (float& r : s.range_m) {
      if (!(r >= 0) || !std::isfinite(r)) r = 0, ++bad;
    }
    if (bad) {
      *non_finite_ += bad;
      core::logWarn(dir_.string() + ": scan " + std::to_string(index) + " of " + stream.name + ": " + std::to_string(bad) +
              " ranges not finite or negative, taken as no return");
    }
    return s;
  }
  const fs::path path = scanPath(dir_, stream, index);
  const auto arrays = readNpz(path);
  auto get = [&](const char* name) -> const NpyArray& {
    const auto it = arrays.find(name);
    if (it == arrays.end()) throw FileError(path, std::string("array '") + name + "' missing");
    return it->second;
  };
  RangeScan s;
  s.width = stream.width;
  s.height = stream.height;
  const std::size_t n = static_cast<std::size_t>(s.width) * s.height;
  try {
    const auto range = get("range").as<std::uint16_t>();
    s.intensity = get("intensity").as<std::uint16_t>();
    s.label = get("label").as<std::uint8_t>();
    s.instance = get("instance").as<std::uint32_t>();
    s.column_time_s = get("column_time_s").as<double>();
    if (range.size() != n || s.intensity.size() != n || s.label.size() != n || s.instance.size() != n ||
        s.column_time_s.size() != static_cast<std::size_t>(s.width)) {
      throw FileError(path, "array sizes do not match the manifest's " + std::to_string(s.width) + "x" +
                                std::to_string(s.height));
    }
    s.range_m.resize(n);
    for (std::size_t i = 0; i < n; ++i) s.range_m[i] = static_cast<float>(range[i] * stream.range_unit_m);
  } catch (const std::invalid_argument& e) {
    throw FileError(path, e.what());
  }
  return s;
}

cv::Mat Sequence::readCameraImage(const CameraStream& stream, const std::string& what, std::size_t index) const {
  if (store_) return store_->readCameraImage(stream, what, index);
  cv::Mat img = readImage(cameraPath(dir_, stream, what, index));
  if (img.cols != stream.intrinsics.width || img.rows != stream.intrinsics.height) {
    throw FileError(cameraPath(dir_, stream, what, index),
                    "image is " + std::to_string(img.cols) + "x" + std::to_string(img.rows) + ", the intrinsics say " +
                        std::to_string(stream.intrinsics.width) + "x" + std::to_string(stream.intrinsics.height));
  }
  return img;
}

std::vector<core::Detection2D> Sequence::readBoxes(const CameraStream& stream, std::size_t index) const {
  if (store_) return store_->readBoxes(stream, index);
  const fs::path path = cameraPath(dir_, stream, "boxes", index);
  const auto j = nlohmann::json::parse(readTextFile(path), nullptr, false);
  if (j.is_discarded() || !j.is_array()) throw FileError(path, "not a JSON list of boxes");
  std::vector<core::Detection2D> out;
  for (std::size_t i = 0; i < j.size(); ++i) {
    try {
      core::Detection2D d;
      const auto b = j[i].at("box").get<std::vector<float>>();
      if (b.size() != 4) throw FileError(path, "box " + std::to_string(i) + ": needs 4 values");
      d.box = {b[0], b[1], b[2], b[3]};
      d.class_id = j[i].at("class").get<core::ClassId>();
      d.instance = j[i].at("instance").get<std::uint32_t>();
      d.visible_fraction = j[i].at("visible_fraction").get<float>();
      d.score = 1.0f;
      out.push_back(d);
    } catch (const nlohmann::json::exception& e) {
      throw FileError(path, "box " + std::to_string(i) + ": " + e.what());
    }
  }
  return out;
}

bool Sequence::hasGroundTruthVoxels() const { return store_ ? store_->hasGroundTruthVoxels() : fs::exists(dir_ / "gt" / "voxels.npz"); }

void Sequence::readGroundTruthVoxels(std::vector<Eigen::Vector3i>& voxels, std::vector<core::ClassId>& labels) const {
  if (store_) return store_->readGroundTruthVoxels(voxels, labels);
  const fs::path path = dir_ / "gt" / "voxels.npz";
  const auto arrays = readNpz(path);
  if (!arrays.count("index") || !arrays.count("label")) throw FileError(path, "arrays 'index' and 'label' needed");
  const auto idx = arrays.at("index").as<std::int32_t>();
  labels = arrays.at("label").as<std::uint8_t>();
  if (idx.size() != 3 * labels.size()) throw FileError(path, "'index' is not N x 3 for N labels");
  voxels.resize(labels.size());
  for (std::size_t i = 0; i < labels.size(); ++i) voxels[i] = {idx[3 * i], idx[3 * i + 1], idx[3 * i + 2]};
}

core::PointCloud rangeScanToCloud(const RangeScan& scan, const LidarStream& stream) {
  const geometry::SphericalProjection proj(stream.projection());
  core::PointCloud cloud;
  cloud.stamp_s = scan.stamp_s();
  cloud.reserve(scan.validReturns());
  cloud.labels.reserve(scan.validReturns());
  for (int v = 0; v < scan.height; ++v) {
    for (int u = 0; u < scan.width; ++u) {
      const std::size_t k = static_cast<std::size_t>(v) * scan.width + u;
      if (!(scan.range_m[k] > 0)) continue;
      cloud.push_back(proj.unproject(u, v, scan.range_m[k]), static_cast<float>(scan.column_time_s[u] - cloud.stamp_s),
                      static_cast<float>(scan.intensity[k] * stream.intensity_scale), static_cast<std::uint16_t>(v));
      cloud.labels.push_back(scan.label[k]);
    }
  }
  return cloud;
}

geometry::Trajectory readTumTrajectory(const fs::path& path) {
  std::istringstream in(readTextFile(path));
  std::string line;
  geometry::Trajectory traj;
  for (std::size_t line_no = 1; std::getline(in, line); ++line_no) {
    const auto tok = splitWhitespace(line);
    if (tok.empty() || tok[0][0] == '#') continue;
    if (tok.size() != 8) throw FileError(path, "line " + std::to_string(line_no) + ": expected 't x y z qx qy qz qw'");
    double v[8];
    for (int k = 0; k < 8; ++k) v[k] = parseDouble(tok[k], path, line_no, k);
    try {
      traj.append(v[0], geometry::SE3(Eigen::Quaterniond(v[7], v[4], v[5], v[6]), Eigen::Vector3d(v[1], v[2], v[3])));
    } catch (const std::invalid_argument& e) {
      throw FileError(path, "line " + std::to_string(line_no) + ": " + e.what());
    }
  }
  if (traj.empty()) throw FileError(path, "no poses");
  return traj;
}

void writeTumTrajectory(const fs::path& path, const geometry::Trajectory& traj) {
  std::ostringstream ss;
  ss << "# t x y z qx qy qz qw (T_W_B, TUM format)\n" << std::fixed << std::setprecision(9);
  for (const auto& s : traj.samples()) {
    const auto& t = s.T_W_B.translation();
    const auto& q = s.T_W_B.rotation();
    ss << s.stamp_s << ' ' << t.x() << ' ' << t.y() << ' ' << t.z() << ' ' << q.x() << ' ' << q.y() << ' ' << q.z()
       << ' ' << q.w() << '\n';
  }
  atomicWriteText(path, ss.str());
}

}  // namespace semfuse::io
