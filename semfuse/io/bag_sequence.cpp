#include "semfuse/io/bag_sequence.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <numeric>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <set>

#include "semfuse/core/error.hpp"
#include "semfuse/core/logging.hpp"
#include "semfuse/io/file_util.hpp"
#include "semfuse/io/bag_file.hpp"
#include "semfuse/io/yaml_reader.hpp"

namespace semfuse::io {

namespace fs = std::filesystem;
using core::FileError;

// ---------------------------------------------------------------------------------------
// The topic mapping

BagTopics readBagTopics(const fs::path& path) {
  YAML::Node root;
  try {
    root = YAML::Load(readTextFile(path));
  } catch (const YAML::Exception& e) {
    throw FileError(path, std::string("invalid YAML: ") + e.what());
  }
  BagTopics t;
  YamlMapReader r(root, "", path);
  r.read("label_space", t.label_space);
  r.read("base_frame", t.base_frame);
  r.read("tf_static", t.tf_static);
  {
    YamlMapReader tr(r.child("trajectory"), "trajectory", path);
    tr.read("odometry", t.odometry);
    tr.read("pose", t.pose);
    tr.read("tf_world", t.tf_world);
    tr.read("tf", t.tf);
    tr.finish();
    const int given = !t.odometry.empty() + !t.pose.empty() + !t.tf_world.empty();
    if (given != 1) tr.fail("", "needs exactly one of 'odometry', 'pose' or 'tf_world'");
  }
  {
    YamlMapReader g(r.child("ground_truth"), "ground_truth", path);
    g.read("voxels", t.gt_voxels);
    g.read("voxel_size_m", t.gt_voxel_size_m);
    g.finish();
  }
  const YAML::Node lidars = r.child("lidars"), cameras = r.child("cameras");
  if (!yamlPresent(lidars) || !lidars.IsSequence() || lidars.size() == 0) r.fail("lidars", "needs a list of at least one LiDAR");
  for (std::size_t i = 0; i < lidars.size(); ++i) {
    BagTopics::Lidar l;
    YamlMapReader lr(lidars[i], "lidars[" + std::to_string(i) + "]", path);
    lr.read("name", l.name);
    lr.read("topic", l.topic);
    lr.read("model", l.model);
    lr.read("frame", l.frame);
    lr.read("rate_hz", l.rate_hz);
    lr.read("width", l.width);
    lr.read("intensity_scale", l.intensity_scale);
    lr.read("beam_elevations_deg", l.beam_elevations_deg);
    lr.finish();
    if (l.name.empty() || l.topic.empty()) lr.fail("", "needs 'name' and 'topic'");
    if (!(l.rate_hz > 0) || l.width < 2 || !(l.intensity_scale > 0)) lr.fail("", "'rate_hz' and 'intensity_scale' must be > 0, 'width' >= 2");
    t.lidars.push_back(std::move(l));
  }
  if (yamlPresent(cameras) && !cameras.IsSequence()) r.fail("cameras", "must be a list");
  for (std::size_t i = 0; yamlPresent(cameras) && i < cameras.size(); ++i) {
    BagTopics::Camera c;
    YamlMapReader cr(cameras[i], "cameras[" + std::to_string(i) + "]", path);
    std::string kind = "rgbd";
    cr.read("name", c.name);
    cr.read("kind", kind);
    cr.read("image", c.image);
    cr.read("depth", c.depth);
    cr.read("info", c.info);
    cr.read("label", c.label);
    cr.read("boxes", c.boxes);
    cr.read("frame", c.frame);
    cr.read("rate_hz", c.rate_hz);
    cr.read("depth_unit_m", c.depth_unit_m);
    cr.read("thermal_unit_K", c.thermal_unit_K);
    cr.finish();
    try {
      c.kind = parseCameraKind(kind);
    } catch (const std::invalid_argument& e) {
      cr.fail("kind", e.what());
    }
    if (c.name.empty() || c.image.empty() || c.info.empty()) cr.fail("", "needs 'name', 'image' and 'info'");
    if (c.kind == CameraKind::kRgbd && c.depth.empty()) cr.fail("depth", "an rgbd camera needs its depth topic");
    t.cameras.push_back(std::move(c));
  }
  r.finish();
  return t;
}

void writeBagTopics(const fs::path& path, const BagTopics& t) {
  YAML::Emitter out;
  out << YAML::BeginMap << YAML::Key << "label_space" << YAML::Value << t.label_space << YAML::Key << "base_frame" << YAML::Value
      << t.base_frame << YAML::Key << "tf_static" << YAML::Value << t.tf_static;
  out << YAML::Key << "trajectory" << YAML::Value << YAML::BeginMap;
  if (!t.odometry.empty()) out << YAML::Key << "odometry" << YAML::Value << t.odometry;
  if (!t.pose.empty()) out << YAML::Key << "pose" << YAML::Value << t.pose;
  if (!t.tf_world.empty()) out << YAML::Key << "tf_world" << YAML::Value << t.tf_world << YAML::Key << "tf" << YAML::Value << t.tf;
  out << YAML::EndMap;
  if (!t.gt_voxels.empty()) {
    out << YAML::Key << "ground_truth" << YAML::Value << YAML::BeginMap << YAML::Key << "voxels" << YAML::Value << t.gt_voxels << YAML::Key
        << "voxel_size_m" << YAML::Value << t.gt_voxel_size_m << YAML::EndMap;
  }
  out << YAML::Key << "lidars" << YAML::Value << YAML::BeginSeq;
  for (const auto& l : t.lidars) {
    out << YAML::BeginMap << YAML::Key << "name" << YAML::Value << l.name << YAML::Key << "topic" << YAML::Value << l.topic << YAML::Key
        << "model" << YAML::Value << l.model << YAML::Key << "rate_hz" << YAML::Value << l.rate_hz << YAML::Key << "width" << YAML::Value
        << l.width << YAML::Key << "intensity_scale" << YAML::Value << l.intensity_scale;
    if (!l.frame.empty()) out << YAML::Key << "frame" << YAML::Value << l.frame;
    if (!l.beam_elevations_deg.empty()) out << YAML::Key << "beam_elevations_deg" << YAML::Value << YAML::Flow << l.beam_elevations_deg;
    out << YAML::EndMap;
  }
  out << YAML::EndSeq << YAML::Key << "cameras" << YAML::Value << YAML::BeginSeq;
  for (const auto& c : t.cameras) {
    out << YAML::BeginMap << YAML::Key << "name" << YAML::Value << c.name << YAML::Key << "kind" << YAML::Value << cameraKindName(c.kind);
    const auto topic = [&](const char* k, const std::string& v) {
      if (!v.empty()) out << YAML::Key << k << YAML::Value << v;
    };
    topic("image", c.image), topic("depth", c.depth), topic("info", c.info), topic("label", c.label), topic("boxes", c.boxes);
    topic("frame", c.frame);
    if (c.rate_hz > 0) out << YAML::Key << "rate_hz" << YAML::Value << c.rate_hz;
    out << YAML::Key << "depth_unit_m" << YAML::Value << c.depth_unit_m << YAML::Key << "thermal_unit_K" << YAML::Value << c.thermal_unit_K
        << YAML::EndMap;
  }
  out << YAML::EndSeq << YAML::EndMap;
  atomicWriteText(path, std::string(out.c_str()) + "\n");
}

// ---------------------------------------------------------------------------------------
// PointCloud2 fields

namespace {

/// A cloud field's value as float; beyond float's range (a FLOAT64 field, converting would be
/// undefined) it becomes NaN, and the point is skipped and counted as non-finite.
float floatOrNan(double v) {
  return std::fabs(v) <= std::numeric_limits<float>::max() ? static_cast<float>(v) : std::numeric_limits<float>::quiet_NaN();
}

/// A ring field's value as a beam index; -1 (a beam the stream does not have: skipped) for
/// anything but a whole number 0..65535.
int ringOf(double v) { return v >= 0 && v <= 65535 && v == std::floor(v) ? static_cast<int>(v) : -1; }

/// One scalar field of a PointCloud2, read as double.
struct FieldReader {
  const ros::PointField* f = nullptr;
  explicit operator bool() const { return f != nullptr; }
  double operator()(const char* point) const {
    const char* p = point + f->offset;
    switch (f->datatype) {
      case ros::PointField::kInt8: return static_cast<double>(*reinterpret_cast<const std::int8_t*>(p));
      case ros::PointField::kUint8: return static_cast<double>(*reinterpret_cast<const std::uint8_t*>(p));
      default: break;
    }
    const auto get = [p](auto v) {
      std::memcpy(&v, p, sizeof v);
      return static_cast<double>(v);
    };
    switch (f->datatype) {
      case ros::PointField::kInt16: return get(std::int16_t{});
      case ros::PointField::kUint16: return get(std::uint16_t{});
      case ros::PointField::kInt32: return get(std::int32_t{});
      case ros::PointField::kUint32: return get(std::uint32_t{});
      case ros::PointField::kFloat32: return get(float{});
      default: return get(double{});
    }
  }
};

FieldReader fieldOf(const ros::PointCloud2& c, std::initializer_list<const char*> names) {
  for (const char* n : names) {
    if (const ros::PointField* f = c.field(n)) {
      const std::size_t size = ros::PointField::size(f->datatype);
      if (size == 0) throw std::runtime_error(std::string("field '") + n + "' has unknown datatype " + std::to_string(f->datatype));
      if (f->offset + size > c.point_step) throw std::runtime_error(std::string("field '") + n + "' lies beyond point_step " + std::to_string(c.point_step));
      return {f};
    }
  }
  return {};
}

void checkLayout(const ros::PointCloud2& c) {
  if (c.is_bigendian) throw std::runtime_error("is_bigendian is set: big-endian point data are not supported");
  if (c.point_step == 0 || static_cast<std::uint64_t>(c.width) * c.point_step > c.row_step) {
    throw std::runtime_error("point_step " + std::to_string(c.point_step) + " x width " + std::to_string(c.width) + " does not fit row_step " +
                             std::to_string(c.row_step));
  }
  if (static_cast<std::uint64_t>(c.row_step) * c.height > c.bytes().size()) {
    throw std::runtime_error("data holds " + std::to_string(c.bytes().size()) + " bytes, row_step x height needs " +
                             std::to_string(static_cast<std::uint64_t>(c.row_step) * c.height));
  }
}

/// The fields semfuse reads of a PointCloud2, and a walk over its points: position, ring
/// (or organized row), time offset from the header stamp (from `t`, `time` or `timestamp`,
/// else from the point order), intensity and label. Points at the origin (no return) or
/// not finite are skipped.
class CloudFields {
 public:
  CloudFields(const ros::PointCloud2& c, double period_s, bool need_rings) : c_(c), period_(period_s) {
    checkLayout(c);
    x_ = fieldOf(c, {"x"}), y_ = fieldOf(c, {"y"}), z_ = fieldOf(c, {"z"});
    if (!x_ || !y_ || !z_) throw std::runtime_error("needs float fields x, y and z");
    ring_ = fieldOf(c, {"ring", "channel"});
    if (need_rings && !ring_ && c.height < 2) throw std::runtime_error("an unorganized cloud (height 1) needs a 'ring' field");
    t_ns_ = fieldOf(c, {"t"}), t_s_ = fieldOf(c, {"time"}), t_abs_ = fieldOf(c, {"timestamp"});
    intensity_ = fieldOf(c, {"intensity", "signal", "reflectivity"}), label_ = fieldOf(c, {"label"});
    // x, y, z as consecutive float32 (every driver's layout) are read directly.
    xyz_f32_ = x_.f->datatype == ros::PointField::kFloat32 && y_.f->datatype == ros::PointField::kFloat32 &&
               z_.f->datatype == ros::PointField::kFloat32 && y_.f->offset == x_.f->offset + 4 && z_.f->offset == x_.f->offset + 8;
  }
  bool hasTime() const { return t_ns_ || t_s_ || t_abs_; }
  bool hasLabel() const { return bool(label_); }

  struct Point {
    float xyz[3];
    float r2;  ///< squared range
    int ring;
    double t;
    const char* bytes;
  };
  /// Calls f(point) for every usable point, in the cloud's order; returns the points skipped.
  template <typename F>
  std::size_t forEach(F f) const {
    const double stamp = c_.header.stamp.seconds();
    const std::size_t n = static_cast<std::size_t>(c_.width) * c_.height;
    std::size_t skipped = 0;
    for (std::uint32_t r = 0; r < c_.height; ++r) {
      const char* row = c_.bytes().data() + static_cast<std::size_t>(r) * c_.row_step;
      for (std::uint32_t k = 0; k < c_.width; ++k) {
        Point q;
        q.bytes = row + static_cast<std::size_t>(k) * c_.point_step;
        if (xyz_f32_) {
          std::memcpy(q.xyz, q.bytes + x_.f->offset, 12);
        } else {
          q.xyz[0] = floatOrNan(x_(q.bytes)), q.xyz[1] = floatOrNan(y_(q.bytes)), q.xyz[2] = floatOrNan(z_(q.bytes));
        }
        q.r2 = q.xyz[0] * q.xyz[0] + q.xyz[1] * q.xyz[1] + q.xyz[2] * q.xyz[2];
        if (!(q.r2 >= 1e-6f) || !std::isfinite(q.r2)) {
          ++skipped;
          continue;
        }
        q.ring = ring_ ? ringOf(ring_(q.bytes)) : static_cast<int>(r);
        if (t_ns_) q.t = 1e-9 * t_ns_(q.bytes);
        else if (t_s_) q.t = t_s_(q.bytes);
        else if (t_abs_) q.t = t_abs_(q.bytes) - stamp;
        else q.t = period_ * (c_.height > 1 ? static_cast<double>(k) / c_.width : static_cast<double>(static_cast<std::size_t>(r) * c_.width + k) / static_cast<double>(n));
        f(q);
      }
    }
    return skipped;
  }
  float intensity(const Point& q) const { return intensity_ ? floatOrNan(intensity_(q.bytes)) : 0.0f; }
  core::ClassId label(const Point& q) const {
    if (!label_) return core::kUnknownClass;
    const double v = label_(q.bytes);
    return v >= 0 && v < 255 ? static_cast<core::ClassId>(v) : core::kUnknownClass;
  }

 private:
  const ros::PointCloud2& c_;
  double period_;
  FieldReader x_, y_, z_, ring_, t_ns_, t_s_, t_abs_, intensity_, label_;
  bool xyz_f32_ = false;
};

/// A cloud's usable points as arrays (for the beam estimate and the ground-truth voxels).
struct CloudPoints {
  std::vector<Eigen::Vector3f> xyz;
  std::vector<int> ring;
  std::vector<double> t;
  std::vector<core::ClassId> label;
  bool has_time = false, has_label = false;
};

CloudPoints cloudPoints(const ros::PointCloud2& c, double period_s, bool need_rings = true) {
  const CloudFields fields(c, period_s, need_rings);
  CloudPoints out;
  out.has_time = fields.hasTime();
  out.has_label = fields.hasLabel();
  fields.forEach([&](const CloudFields::Point& q) {
    out.xyz.emplace_back(q.xyz[0], q.xyz[1], q.xyz[2]);
    out.ring.push_back(q.ring);
    out.t.push_back(q.t);
    out.label.push_back(fields.label(q));
  });
  return out;
}

}  // namespace

RangeScan cloudToRangeScan(const ros::PointCloud2& cloud, const LidarStream& stream, const std::vector<int>& ring_to_row, bool* warn_no_time) {
  // One pass over the cloud's bytes into the range image: row from the ring, column from
  // the azimuth (Eq. 18), the closest point per pixel.
  const CloudFields fields(cloud, 1.0 / stream.rate_hz, true);
  if (warn_no_time) *warn_no_time = !fields.hasTime();
  const geometry::SphericalProjection proj(stream.projection());
  RangeScan s;
  s.width = stream.width, s.height = stream.height;
  const std::size_t n = static_cast<std::size_t>(s.width) * s.height;
  s.range_m.assign(n, 0.0f);
  s.intensity.assign(n, 0);
  s.label.assign(n, core::kUnknownClass);
  s.instance.assign(n, 0);
  std::vector<double> t_sum(s.width, 0.0);
  std::vector<int> t_count(s.width, 0);
  const double stamp = cloud.header.stamp.seconds();
  const int rings = static_cast<int>(ring_to_row.size());
  fields.forEach([&](const CloudFields::Point& q) {
    if (q.ring < 0 || q.ring >= rings) return;  // a beam the stream does not have
    const int u = proj.columnOfFast(q.xyz[0], q.xyz[1]);
    const std::size_t px = static_cast<std::size_t>(ring_to_row[q.ring]) * s.width + u;
    const float range = std::sqrt(q.r2);
    t_sum[u] += q.t, ++t_count[u];
    if (s.range_m[px] > 0 && s.range_m[px] <= range) return;  // the closest point wins
    s.range_m[px] = range;
    s.intensity[px] = static_cast<std::uint16_t>(std::clamp(std::lround(fields.intensity(q) / stream.intensity_scale), 0L, 65535L));
    s.label[px] = fields.label(q);
  });
  // Each column's time is its points' mean; a column without points is interpolated
  // between the nearest columns with points (a spinning sensor's time is linear in its
  // azimuth), or extrapolated beyond the first and last of them.
  std::vector<int> known;
  for (int u = 0; u < s.width; ++u) {
    if (t_count[u]) known.push_back(u);
  }
  s.column_time_s.assign(s.width, stamp);
  if (known.size() == 1) s.column_time_s.assign(s.width, stamp + t_sum[known[0]] / t_count[known[0]]);
  if (known.size() < 2) return s;
  const auto at = [&](int u) { return stamp + t_sum[u] / t_count[u]; };
  std::size_t j = 0;  // known[j] <= u < known[j + 1], clamped to the first and last pair
  for (int u = 0; u < s.width; ++u) {
    while (j + 2 < known.size() && known[j + 1] <= u) ++j;
    if (t_count[u]) {
      s.column_time_s[u] = at(u);
      continue;
    }
    const int a = known[j], b = known[j + 1];
    s.column_time_s[u] = at(a) + (at(b) - at(a)) * (u - a) / static_cast<double>(b - a);
  }
  return s;
}

// ---------------------------------------------------------------------------------------
// The bag

namespace {

/// The schema names a topic may carry for a message type (ROS 2 spells pkg/msg/Name; older
/// tools pkg/Name).
template <typename T>
void checkSchema(const BagFile& bag, const BagChannel& ch) {
  const std::string want = ros::Schema<T>::name;
  const BagSchema& s = bag.schemaOf(ch);
  std::string short_name = want;
  short_name.erase(short_name.find("/msg/"), 4);
  if (s.name != want && s.name != short_name) {
    throw FileError(bag.path(), "topic '" + ch.topic + "': schema '" + s.name + "' is not " + want);
  }
  if (ch.message_encoding != "cdr" && ch.message_encoding != "ros1") {
    throw FileError(bag.path(), "topic '" + ch.topic + "': message encoding '" + ch.message_encoding + "' is neither cdr (ROS 2) nor ros1");
  }
}

/// A message of T in its channel's encoding (ROS 2 CDR or ROS 1).
template <typename T>
T decodeMessage(const BagFile& bag, const BagMessage& e) {
  const auto v = bag.view(e);
  return bag.channels().at(e.channel).message_encoding == "ros1" ? ros::decodeRos1<T>(v.bytes) : ros::decode<T>(v.bytes);
}

/// A message of a topic with its header stamp.
struct Stamped {
  BagMessage entry;
  double stamp_s = 0;
};

/// A ROS transform or pose as SE(3) (the quaternion normalized: drivers write 4 digits).
geometry::SE3 se3Of(const ros::Vector3& t, const ros::Quaternion& q) {
  return geometry::SE3(Eigen::Quaterniond(q.w, q.x, q.y, q.z).normalized(), Eigen::Vector3d(t.x, t.y, t.z));
}

/// Static transforms as a tree: child -> (parent, T_parent_child).
class TransformTree {
 public:
  void add(const ros::TransformStamped& t) { edges_[t.child_frame_id] = {t.header.frame_id, se3Of(t.translation, t.rotation)}; }
  /// T_target_source, or nullopt when the frames are not connected.
  std::optional<geometry::SE3> lookup(const std::string& target, const std::string& source) const {
    const auto up = [&](std::string f) {  // frame -> T_f_root ... as a chain of T_root_f
      std::map<std::string, geometry::SE3> T_root;  // T_f_frame for each ancestor f
      geometry::SE3 T;
      T_root[f] = T;
      for (int depth = 0; depth < 64; ++depth) {
        const auto it = edges_.find(f);
        if (it == edges_.end()) break;
        T = it->second.second * T;
        f = it->second.first;
        T_root[f] = T;
      }
      return T_root;
    };
    const auto a = up(target), b = up(source);
    for (const auto& [frame, T_f_source] : b) {
      const auto it = a.find(frame);
      if (it != a.end()) return it->second.inverse() * T_f_source;
    }
    return std::nullopt;
  }
  std::string frames() const {
    std::string s;
    for (const auto& [child, e] : edges_) s += (s.empty() ? "" : ", ") + e.first + " -> " + child;
    return s.empty() ? "none" : s;
  }

 private:
  std::map<std::string, std::pair<std::string, geometry::SE3>> edges_;
};

geometry::SE3 poseToSE3(const ros::Pose& p) { return se3Of(p.position, p.orientation); }

/// The image of a message as OpenCV wants it: BGR for colour, 16-bit for depth and thermal.
cv::Mat imageOf(const BagFile& bag, const std::string& schema, const BagMessage& e, const std::string& what, double depth_unit_m) {
  const auto view = bag.view(e);  // the pixels are read where they lie (decodeInPlace)
  const bool ros1 = bag.channels().at(e.channel).message_encoding == "ros1";
  if (schema.find("CompressedImage") != std::string::npos) {
    const auto m = ros::decodeInPlace<ros::CompressedImage>(view.bytes, ros1);
    if (m.format.find("compressedDepth") != std::string::npos) throw std::runtime_error("compressedDepth images are not supported");
    cv::Mat img = cv::imdecode(cv::Mat(1, static_cast<int>(m.bytes().size()), CV_8UC1, const_cast<char*>(m.bytes().data())), cv::IMREAD_UNCHANGED);
    if (img.empty()) throw std::runtime_error("the " + m.format + " data do not decode");
    if (what == "rgb" && img.channels() == 1) cv::cvtColor(img, img, cv::COLOR_GRAY2BGR);
    return img;
  }
  const auto m = ros::decodeInPlace<ros::Image>(view.bytes, ros1);
  if (m.is_bigendian) throw std::runtime_error("big-endian image data are not supported");
  struct Enc {
    int type;
    int code;  // cvtColor code to BGR for colour, -1 none
  };
  static const std::map<std::string, Enc> encodings{
      {"rgb8", {CV_8UC3, cv::COLOR_RGB2BGR}}, {"bgr8", {CV_8UC3, -1}},  {"rgba8", {CV_8UC4, cv::COLOR_RGBA2BGR}},
      {"bgra8", {CV_8UC4, cv::COLOR_BGRA2BGR}}, {"mono8", {CV_8UC1, -1}}, {"8UC1", {CV_8UC1, -1}},
      {"mono16", {CV_16UC1, -1}}, {"16UC1", {CV_16UC1, -1}}, {"32FC1", {CV_32FC1, -1}}};
  const auto it = encodings.find(m.encoding);
  if (it == encodings.end()) throw std::runtime_error("image encoding '" + m.encoding + "' is not supported");
  const std::string_view data = m.bytes();
  if (static_cast<std::uint64_t>(m.step) * m.height > data.size() || m.step < m.width * CV_ELEM_SIZE(it->second.type)) {
    throw std::runtime_error("image data (" + std::to_string(data.size()) + " bytes, step " + std::to_string(m.step) + ") do not hold " +
                             std::to_string(m.width) + "x" + std::to_string(m.height) + " " + m.encoding);
  }
  const cv::Mat wrapped(static_cast<int>(m.height), static_cast<int>(m.width), it->second.type, const_cast<char*>(data.data()), m.step);
  cv::Mat img;
  if (what == "rgb") {
    if (it->second.code >= 0) cv::cvtColor(wrapped, img, it->second.code);
    else if (wrapped.channels() == 1) cv::cvtColor(wrapped, img, cv::COLOR_GRAY2BGR);
    else img = wrapped.clone();
    if (img.depth() != CV_8U) throw std::runtime_error("a colour image needs 8-bit data, not " + m.encoding);
  } else if (wrapped.type() == CV_32FC1) {  // depth in metres
    cv::Mat clean = wrapped.clone();
    cv::patchNaNs(clean, 0.0);
    clean.convertTo(img, CV_16UC1, 1.0 / depth_unit_m);
  } else {
    img = wrapped.clone();
  }
  return img;
}

class BagStore : public SequenceStore {
 public:
  struct CameraTopics {
    std::vector<BagMessage> image, depth, label, boxes;  ///< per frame; empty entries: none
    std::string image_schema, depth_schema, label_schema;
    std::string image_topic, depth_topic, label_topic, boxes_topic;
  };
  struct LidarTopic {
    std::vector<BagMessage> scans;
    std::vector<int> ring_to_row;
    std::string topic;
  };

  BagStore(const fs::path& path, bool check_crcs) : file(openBagFile(path, check_crcs)) {}
  const BagFile& bag() const { return *file; }

  RangeScan readScan(const LidarStream& stream, std::size_t index) const override {
    const LidarTopic& l = lidarOf(stream);
    if (index >= l.scans.size()) throw FileError(bag().path(), "topic '" + l.topic + "': no scan " + std::to_string(index));
    try {
      bool no_time = false;
      const auto view = bag().view(l.scans[index]);  // the points are read where they lie
      const bool ros1 = bag().channels().at(l.scans[index].channel).message_encoding == "ros1";
      RangeScan s = cloudToRangeScan(ros::decodeInPlace<ros::PointCloud2>(view.bytes, ros1), stream, l.ring_to_row, &no_time);
      if (no_time) no_time_.report("topic '" + l.topic + "' has no per-point time field (t, time, timestamp): column times from the point order");
      return s;
    } catch (const FileError&) {
      throw;
    } catch (const std::exception& e) {
      throw FileError(bag().path(), "topic '" + l.topic + "', message " + std::to_string(index) + ": " + e.what());
    }
  }

  cv::Mat readCameraImage(const CameraStream& stream, const std::string& what, std::size_t index) const override {
    const CameraTopics& c = cameraOf(stream);
    const std::vector<BagMessage>* list = nullptr;
    const std::string* schema = nullptr;
    const std::string* topic = nullptr;
    if (what == "rgb" || what == "thermal") list = &c.image, schema = &c.image_schema, topic = &c.image_topic;
    else if (what == "depth") list = &c.depth, schema = &c.depth_schema, topic = &c.depth_topic;
    else if (what == "label") list = &c.label, schema = &c.label_schema, topic = &c.label_topic;
    if (!list || list->empty()) {
      throw FileError(bag().path(), "camera '" + stream.name + "' has no '" + what + "' images in the topic mapping");
    }
    if (index >= list->size()) throw FileError(bag().path(), "topic '" + *topic + "': no frame " + std::to_string(index));
    cv::Mat img;
    try {
      img = imageOf(bag(), *schema, (*list)[index], what, stream.depth_unit_m);
    } catch (const FileError&) {
      throw;
    } catch (const std::exception& e) {
      throw FileError(bag().path(), "topic '" + *topic + "', frame " + std::to_string(index) + ": " + e.what());
    }
    if (img.cols != stream.intrinsics.width || img.rows != stream.intrinsics.height) {
      throw FileError(bag().path(), "topic '" + *topic + "', frame " + std::to_string(index) + ": image is " + std::to_string(img.cols) + "x" +
                                      std::to_string(img.rows) + ", the camera info says " + std::to_string(stream.intrinsics.width) + "x" +
                                      std::to_string(stream.intrinsics.height));
    }
    return img;
  }

  std::vector<core::Detection2D> readBoxes(const CameraStream& stream, std::size_t index) const override {
    const CameraTopics& c = cameraOf(stream);
    if (c.boxes.empty()) throw FileError(bag().path(), "camera '" + stream.name + "' has no 'boxes' topic in the topic mapping");
    if (index >= c.boxes.size()) throw FileError(bag().path(), "topic '" + c.boxes_topic + "': no frame " + std::to_string(index));
    std::vector<core::Detection2D> out;
    try {
      const auto m = decodeMessage<ros::Detection2DArray>(bag(), c.boxes[index]);
      for (std::size_t i = 0; i < m.detections.size(); ++i) {
        const auto& d = m.detections[i];
        if (d.results.empty()) throw std::runtime_error("detection " + std::to_string(i) + " has no class hypothesis");
        core::Detection2D b;
        const std::string what = "boxes message " + std::to_string(index) + ", detection " + std::to_string(i);
        b.box = {narrowToFloat(d.center_x - 0.5 * d.size_x, bag().path(), what), narrowToFloat(d.center_y - 0.5 * d.size_y, bag().path(), what),
                 narrowToFloat(d.center_x + 0.5 * d.size_x, bag().path(), what), narrowToFloat(d.center_y + 0.5 * d.size_y, bag().path(), what)};
        std::size_t used = 0;
        const int cls = std::stoi(d.results[0].class_id, &used);
        if (used != d.results[0].class_id.size() || cls < 0 || cls >= core::kUnknownClass) throw std::invalid_argument(d.results[0].class_id);
        b.class_id = static_cast<core::ClassId>(cls);
        b.score = 1.0f;  // ground truth: the score carries the visible fraction
        b.visible_fraction = narrowToFloat(d.results[0].score, bag().path(), what);
        b.instance = static_cast<std::uint32_t>(std::stoul(d.id.empty() ? "0" : d.id));
        out.push_back(b);
      }
    } catch (const FileError&) {
      throw;
    } catch (const std::invalid_argument& e) {
      throw FileError(bag().path(), "topic '" + c.boxes_topic + "', frame " + std::to_string(index) + ": class or id '" + e.what() +
                                      "' is not a class index / instance number");
    } catch (const std::exception& e) {
      throw FileError(bag().path(), "topic '" + c.boxes_topic + "', frame " + std::to_string(index) + ": " + e.what());
    }
    return out;
  }

  bool hasGroundTruthVoxels() const override { return gt_voxels.has_value(); }

  void readGroundTruthVoxels(std::vector<Eigen::Vector3i>& voxels, std::vector<core::ClassId>& labels) const override {
    if (!gt_voxels) throw FileError(bag().path(), "no ground-truth voxel topic in the topic mapping");
    voxels.clear(), labels.clear();
    try {
      const CloudPoints p = cloudPoints(decodeMessage<ros::PointCloud2>(bag(), *gt_voxels), 0.1, false);
      if (!p.has_label) throw std::runtime_error("needs a 'label' field");
      for (std::size_t i = 0; i < p.xyz.size(); ++i) {
        voxels.push_back((p.xyz[i].cast<double>() / gt_voxel_size).array().floor().cast<int>());
        labels.push_back(p.label[i]);
      }
    } catch (const std::exception& e) {
      throw FileError(bag().path(), "the ground-truth voxels: " + std::string(e.what()));
    }
  }

  std::unique_ptr<BagFile> file;
  std::map<std::string, LidarTopic> lidars;
  std::map<std::string, CameraTopics> cameras;
  std::optional<BagMessage> gt_voxels;
  double gt_voxel_size = 0.25;

 private:
  const LidarTopic& lidarOf(const LidarStream& s) const { return lidars.at(s.name); }
  const CameraTopics& cameraOf(const CameraStream& s) const { return cameras.at(s.name); }
  mutable core::RateLimitedWarning no_time_{"bag"};
};

/// The header stamps of the messages of the mapped topics, found in one pass over the bag in
/// file order (each chunk decompressed once, headers decoded in place).
class HeaderStamps {
 public:
  HeaderStamps(const BagFile& bag, const std::set<std::string>& topics) {
    std::set<std::uint16_t> wanted;
    for (const auto& [id, c] : bag.channels()) {
      if (topics.count(c.topic)) wanted.insert(id);
    }
    std::vector<std::size_t> order;
    for (std::size_t i = 0; i < bag.messages().size(); ++i) {
      if (wanted.count(bag.messages()[i].channel)) order.push_back(i);
    }
    std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
      const BagMessage &x = bag.messages()[a], &y = bag.messages()[b];
      return x.chunk != y.chunk ? x.chunk < y.chunk : x.offset < y.offset;
    });
    std::map<std::uint16_t, std::vector<std::pair<std::size_t, double>>> found;
    for (const std::size_t i : order) {
      const BagMessage& e = bag.messages()[i];
      const BagChannel& ch = bag.channels().at(e.channel);
      try {
        const auto v = bag.view(e);
        found[e.channel].emplace_back(i, ros::decodeHeader(v.bytes, ch.message_encoding == "ros1").stamp.seconds());
      } catch (const FileError&) {
        throw;
      } catch (const std::exception& ex) {
        throw FileError(bag.path(), "topic '" + ch.topic + "', the message logged at " + std::to_string(e.log_time_ns) + " ns: " + ex.what());
      }
    }
    for (auto& [channel, list] : found) {  // back into log-time order
      std::sort(list.begin(), list.end());
      auto& out = stamps_[channel];
      for (const auto& [i, t] : list) out.push_back({bag.messages()[i], t});
    }
  }
  /// The messages of a topic of type T by log time, with their stamps; those not newer
  /// than the one before are skipped (counted, logged).
  template <typename T>
  std::vector<Stamped> of(const BagFile& bag, const std::string& topic) const {
    const BagChannel& ch = bag.channel(topic);
    checkSchema<T>(bag, ch);
    std::vector<Stamped> out;
    std::size_t skipped = 0;
    const auto it = stamps_.find(ch.id);
    if (it != stamps_.end()) {
      for (const Stamped& s : it->second) {
        if (!out.empty() && !(s.stamp_s > out.back().stamp_s)) {
          ++skipped;
          continue;
        }
        out.push_back(s);
      }
    }
    if (skipped) core::logWarn("bag " + bag.path().string() + ": topic '" + topic + "': " + std::to_string(skipped) + " messages not newer than the one before skipped");
    if (out.empty()) throw FileError(bag.path(), "topic '" + topic + "' has no messages");
    return out;
  }

 private:
  std::map<std::uint16_t, std::vector<Stamped>> stamps_;
};

template <typename T>
T decodeAt(const BagFile& bag, const std::string& topic, const BagMessage& e) {
  try {
    return decodeMessage<T>(bag, e);
  } catch (const FileError&) {
    throw;
  } catch (const std::exception& ex) {
    throw FileError(bag.path(), "topic '" + topic + "': " + ex.what());
  }
}

/// For each frame, the message of `other` with the same stamp (within `tol`), or none.
std::vector<std::optional<std::size_t>> match(const std::vector<Stamped>& frames, const std::vector<Stamped>& other, double tol) {
  std::vector<std::optional<std::size_t>> out(frames.size());
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const auto it = std::lower_bound(other.begin(), other.end(), frames[i].stamp_s, [](const Stamped& s, double t) { return s.stamp_s < t; });
    std::optional<std::size_t> best;
    for (auto j = it == other.begin() ? it : it - 1; j != other.end() && j <= it; ++j) {
      if (std::abs(j->stamp_s - frames[i].stamp_s) <= tol && (!best || std::abs(j->stamp_s - frames[i].stamp_s) < std::abs(other[*best].stamp_s - frames[i].stamp_s))) {
        best = static_cast<std::size_t>(j - other.begin());
      }
    }
    out[i] = best;
  }
  return out;
}

double medianPeriod(const std::vector<Stamped>& s) {
  if (s.size() < 2) return 0;
  std::vector<double> d;
  for (std::size_t i = 1; i < s.size(); ++i) d.push_back(s[i].stamp_s - s[i - 1].stamp_s);
  std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
  return d[d.size() / 2];
}

/// Per-ring elevations from the first scans (median per ring; rings never hit are filled
/// from their neighbours), then rows ordered top first.
void estimateBeams(const std::vector<CloudPoints>& scans, int rings, std::vector<double>& elevations_top_first, std::vector<int>& ring_to_row) {
  std::vector<std::vector<double>> el(rings);
  for (const auto& s : scans) {
    for (std::size_t i = 0; i < s.xyz.size(); ++i) {
      if (s.ring[i] >= 0 && s.ring[i] < rings) el[s.ring[i]].push_back(std::atan2(s.xyz[i].z(), std::hypot(s.xyz[i].x(), s.xyz[i].y())));
    }
  }
  std::vector<double> e(rings, std::numeric_limits<double>::quiet_NaN());
  std::vector<int> known;
  for (int r = 0; r < rings; ++r) {
    if (el[r].empty()) continue;
    std::nth_element(el[r].begin(), el[r].begin() + el[r].size() / 2, el[r].end());
    e[r] = el[r][el[r].size() / 2];
    known.push_back(r);
  }
  if (known.size() < 2) throw std::runtime_error("fewer than two beams have returns in the first scans: the beam elevations cannot be estimated (give 'beam_elevations_deg')");
  for (int r = 0; r < rings; ++r) {  // linear inter- and extrapolation in ring order
    if (!std::isnan(e[r])) continue;
    auto hi = std::upper_bound(known.begin(), known.end(), r);
    if (hi == known.end()) --hi;
    if (hi == known.begin()) ++hi;
    const int a = *(hi - 1), b = *hi;
    e[r] = e[a] + (e[b] - e[a]) * (r - a) / static_cast<double>(b - a);
  }
  std::vector<int> order(rings);
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return e[a] > e[b]; });
  ring_to_row.assign(rings, 0);
  elevations_top_first.resize(rings);
  for (int row = 0; row < rings; ++row) {
    ring_to_row[order[row]] = row;
    elevations_top_first[row] = e[order[row]];
    // Strictly decreasing (the projection's beam table): separate equal estimates.
    if (row > 0 && !(elevations_top_first[row] < elevations_top_first[row - 1])) elevations_top_first[row] = elevations_top_first[row - 1] - 1e-6;
  }
}

}  // namespace

Sequence openBag(const fs::path& path, const BagTopics& topics, bool check_crcs) {
  auto store = std::make_shared<BagStore>(path, check_crcs);
  const BagFile& bag = store->bag();
  std::set<std::string> mapped;
  for (const auto& l : topics.lidars) mapped.insert(l.topic);
  for (const auto& c : topics.cameras) mapped.insert({c.image, c.depth, c.info, c.label, c.boxes});
  const HeaderStamps headers(bag, mapped);
  SequenceManifest m;
  m.name = path.stem().string();
  m.label_space = topics.label_space;
  m.source["bag"] = path.string();
  m.gt_voxel_size_m = topics.gt_voxel_size_m;

  // Static transforms: every sensor's frame in the base frame.
  TransformTree tree;
  if (!topics.tf_static.empty()) {
    const BagChannel& ch = bag.channel(topics.tf_static);
    checkSchema<ros::TFMessage>(bag, ch);
    for (const auto& e : bag.messages()) {
      if (e.channel != ch.id) continue;
      for (const auto& t : decodeAt<ros::TFMessage>(bag, topics.tf_static, e).transforms) tree.add(t);
    }
  }
  const auto extrinsics = [&](const std::string& frame, const std::string& topic) {
    const auto T = tree.lookup(topics.base_frame, frame);
    if (!T) {
      throw FileError(path, "topic '" + topic + "': frame '" + frame + "' is not connected to base frame '" + topics.base_frame + "' in " +
                                topics.tf_static + " (transforms there: " + tree.frames() + ")");
    }
    return *T;
  };

  // Trajectory.
  geometry::Trajectory trajectory;
  std::size_t poses_skipped = 0;
  const auto addPose = [&](double t, const geometry::SE3& T) {
    if (!trajectory.empty() && !(t > trajectory.endTime())) return void(++poses_skipped);
    trajectory.append(t, T);
  };
  if (!topics.odometry.empty() || !topics.pose.empty()) {
    const std::string& topic = topics.odometry.empty() ? topics.pose : topics.odometry;
    const BagChannel& ch = bag.channel(topic);
    if (!topics.odometry.empty()) checkSchema<ros::Odometry>(bag, ch);
    else checkSchema<ros::PoseStamped>(bag, ch);
    for (const auto& e : bag.messages()) {
      if (e.channel != ch.id) continue;
      if (!topics.odometry.empty()) {
        const auto o = decodeAt<ros::Odometry>(bag, topic, e);
        geometry::SE3 T_W_C = poseToSE3(o.pose);
        if (!o.child_frame_id.empty() && o.child_frame_id != topics.base_frame) T_W_C = T_W_C * extrinsics(o.child_frame_id, topic).inverse();
        addPose(o.header.stamp.seconds(), T_W_C);
      } else {
        const auto p = decodeAt<ros::PoseStamped>(bag, topic, e);
        addPose(p.header.stamp.seconds(), poseToSE3(p.pose));
      }
    }
  } else {
    const BagChannel& ch = bag.channel(topics.tf);
    checkSchema<ros::TFMessage>(bag, ch);
    for (const auto& e : bag.messages()) {
      if (e.channel != ch.id) continue;
      for (const auto& t : decodeAt<ros::TFMessage>(bag, topics.tf, e).transforms) {
        if (t.header.frame_id != topics.tf_world || t.child_frame_id != topics.base_frame) continue;
        addPose(t.header.stamp.seconds(), se3Of(t.translation, t.rotation));
      }
    }
  }
  if (poses_skipped) core::logWarn("bag " + path.string() + ": " + std::to_string(poses_skipped) + " poses not newer than the one before skipped");
  if (trajectory.size() < 2) throw FileError(path, "the trajectory (" + (topics.odometry + topics.pose + topics.tf_world) + ") has fewer than two poses");

  // LiDARs: stamps, sensor frame, beams.
  for (const auto& lt : topics.lidars) {
    const auto msgs = headers.of<ros::PointCloud2>(bag, lt.topic);
    LidarStream l;
    l.name = lt.name, l.model = lt.model, l.rate_hz = lt.rate_hz, l.width = lt.width, l.intensity_scale = lt.intensity_scale;
    BagStore::LidarTopic& store_l = store->lidars[lt.name];
    store_l.topic = lt.topic;
    std::vector<CloudPoints> first;
    ros::PointCloud2 head;
    int rings = 0;
    double t0 = 0;
    for (std::size_t k = 0; k < std::min<std::size_t>(msgs.size(), 5); ++k) {
      try {
        const auto c = decodeMessage<ros::PointCloud2>(bag, msgs[k].entry);
        if (k == 0) head = c;
        first.push_back(cloudPoints(c, 1.0 / lt.rate_hz));
      } catch (const FileError&) {
        throw;
      } catch (const std::exception& e) {
        throw FileError(path, "topic '" + lt.topic + "', message " + std::to_string(k) + ": " + e.what());
      }
      for (int r : first.back().ring) rings = std::max(rings, r + 1);
      if (k == 0 && !first[0].t.empty()) t0 = *std::min_element(first[0].t.begin(), first[0].t.end());
    }
    l.height = std::max<int>(rings, head.height > 1 ? static_cast<int>(head.height) : 0);
    if (!lt.beam_elevations_deg.empty()) {
      if (static_cast<int>(lt.beam_elevations_deg.size()) < l.height) {
        throw FileError(path, "topic '" + lt.topic + "': 'beam_elevations_deg' has " + std::to_string(lt.beam_elevations_deg.size()) + " beams, the clouds " +
                                  std::to_string(l.height));
      }
      l.height = static_cast<int>(lt.beam_elevations_deg.size());
      std::vector<int> order(l.height);
      std::iota(order.begin(), order.end(), 0);
      std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return lt.beam_elevations_deg[a] > lt.beam_elevations_deg[b]; });
      store_l.ring_to_row.assign(l.height, 0);
      for (int row = 0; row < l.height; ++row) {
        store_l.ring_to_row[order[row]] = row;
        l.beam_elevations_rad.push_back(lt.beam_elevations_deg[order[row]] * M_PI / 180.0);
      }
    } else {
      try {
        estimateBeams(first, l.height, l.beam_elevations_rad, store_l.ring_to_row);
      } catch (const std::exception& e) {
        throw FileError(path, "topic '" + lt.topic + "': " + e.what());
      }
    }
    const std::string frame = lt.frame.empty() ? head.header.frame_id : lt.frame;
    l.T_B_S = extrinsics(frame, lt.topic);
    // Scans whose sweep the trajectory does not cover cannot be de-skewed (Eq. 1): skipped.
    std::size_t uncovered = 0;
    for (const auto& s : msgs) {
      const double begin = s.stamp_s + t0;
      if (!trajectory.covers(begin) || !trajectory.covers(begin + 1.0 / lt.rate_hz)) {
        ++uncovered;
        continue;
      }
      l.stamps_s.push_back(begin);
      store_l.scans.push_back(s.entry);
    }
    if (uncovered) {
      core::logWarn("bag " + path.string() + ": topic '" + lt.topic + "': " + std::to_string(uncovered) + " of " + std::to_string(msgs.size()) +
                    " scans outside the trajectory's time span skipped");
    }
    if (l.stamps_s.empty()) throw FileError(path, "topic '" + lt.topic + "': no scan lies within the trajectory's time span");
    m.lidars.push_back(std::move(l));
  }

  // Cameras: frames of the image topic, each with its depth (and ground truth) of that stamp.
  for (const auto& ct : topics.cameras) {
    CameraStream c;
    c.name = ct.name, c.kind = ct.kind, c.depth_unit_m = ct.depth_unit_m, c.thermal_unit_K = ct.thermal_unit_K;
    // Ground truth: boxes, and for an RGB-D camera label images.
    c.has_ground_truth = !ct.boxes.empty() && (ct.kind == CameraKind::kThermal || !ct.label.empty());
    const auto info_msgs = headers.of<ros::CameraInfo>(bag, ct.info);
    const auto info = decodeAt<ros::CameraInfo>(bag, ct.info, info_msgs.front().entry);
    c.intrinsics.width = static_cast<int>(info.width), c.intrinsics.height = static_cast<int>(info.height);
    c.intrinsics.fx = info.k[0], c.intrinsics.fy = info.k[4], c.intrinsics.cx = info.k[2], c.intrinsics.cy = info.k[5];
    if ((info.distortion_model.empty() || info.distortion_model == "plumb_bob" || info.distortion_model == "rational_polynomial") && info.d.size() >= 5) {
      c.intrinsics.k1 = info.d[0], c.intrinsics.k2 = info.d[1], c.intrinsics.p1 = info.d[2], c.intrinsics.p2 = info.d[3], c.intrinsics.k3 = info.d[4];
    } else if (std::any_of(info.d.begin(), info.d.end(), [](double v) { return v != 0; })) {
      throw FileError(path, "topic '" + ct.info + "': distortion model '" + info.distortion_model + "' is not supported (plumb_bob)");
    }
    try {
      c.intrinsics.validate();
    } catch (const std::invalid_argument& e) {
      throw FileError(path, "topic '" + ct.info + "': " + e.what());
    }
    BagStore::CameraTopics& st = store->cameras[ct.name];
    const auto schemaName = [&](const std::string& topic) {
      const BagChannel& ch = bag.channel(topic);
      const std::string& s = bag.schemaOf(ch).name;
      if (s.find("CompressedImage") != std::string::npos) checkSchema<ros::CompressedImage>(bag, ch);
      else checkSchema<ros::Image>(bag, ch);
      return s;
    };
    const auto images = [&](const std::string& topic) {
      return bag.schemaOf(bag.channel(topic)).name.find("CompressedImage") != std::string::npos ? headers.of<ros::CompressedImage>(bag, topic)
                                                                                              : headers.of<ros::Image>(bag, topic);
    };
    st.image_schema = schemaName(ct.image), st.image_topic = ct.image;
    const auto frames = images(ct.image);
    const double period = ct.rate_hz > 0 ? 1.0 / ct.rate_hz : medianPeriod(frames);
    c.rate_hz = period > 0 ? 1.0 / period : 10.0;
    const double tol = std::max(1e-3, 0.25 * period);
    std::vector<std::vector<std::optional<std::size_t>>> matched;
    std::vector<std::vector<Stamped>> others;
    std::vector<std::vector<BagMessage>*> lists;
    const auto want = [&](const std::string& topic, std::vector<BagMessage>& list, std::vector<Stamped> msgs) {
      matched.push_back(match(frames, msgs, tol));
      others.push_back(std::move(msgs));
      lists.push_back(&list);
      (void)topic;
    };
    if (!ct.depth.empty()) st.depth_schema = schemaName(ct.depth), st.depth_topic = ct.depth, want(ct.depth, st.depth, images(ct.depth));
    if (c.has_ground_truth) {
      if (!ct.label.empty()) st.label_schema = schemaName(ct.label), st.label_topic = ct.label, want(ct.label, st.label, images(ct.label));
      checkSchema<ros::Detection2DArray>(bag, bag.channel(ct.boxes));
      st.boxes_topic = ct.boxes, want(ct.boxes, st.boxes, headers.of<ros::Detection2DArray>(bag, ct.boxes));
    }
    std::size_t unpaired = 0;
    std::size_t uncovered = 0;
    for (std::size_t i = 0; i < frames.size(); ++i) {
      if (!trajectory.covers(frames[i].stamp_s)) {
        ++uncovered;
        continue;
      }
      const bool all = std::all_of(matched.begin(), matched.end(), [&](const auto& mm) { return mm[i].has_value(); });
      if (!all) {
        ++unpaired;
        continue;
      }
      c.stamps_s.push_back(frames[i].stamp_s);
      st.image.push_back(frames[i].entry);
      for (std::size_t k = 0; k < lists.size(); ++k) lists[k]->push_back(others[k][*matched[k][i]].entry);
    }
    if (unpaired) {
      core::logWarn("bag " + path.string() + ": camera '" + ct.name + "': " + std::to_string(unpaired) + " of " + std::to_string(frames.size()) +
                    " frames without a depth (or ground-truth) message of their stamp skipped");
    }
    if (uncovered) {
      core::logWarn("bag " + path.string() + ": camera '" + ct.name + "': " + std::to_string(uncovered) + " frames outside the trajectory's time span skipped");
    }
    if (c.stamps_s.empty()) throw FileError(path, "camera '" + ct.name + "': no frame of '" + ct.image + "' has its depth (or ground truth) of the same stamp");
    const std::string frame = ct.frame.empty() ? info.header.frame_id : ct.frame;
    c.T_B_S = extrinsics(frame, ct.info);
    m.cameras.push_back(std::move(c));
  }

  if (!topics.gt_voxels.empty()) {
    const BagChannel& ch = bag.channel(topics.gt_voxels);
    checkSchema<ros::PointCloud2>(bag, ch);
    for (const auto& e : bag.messages()) {
      if (e.channel == ch.id) store->gt_voxels = e;  // the last one
    }
    store->gt_voxel_size = topics.gt_voxel_size_m;
  }
  return Sequence::fromStore(path, std::move(m), std::move(trajectory), std::move(store));
}

}  // namespace semfuse::io
