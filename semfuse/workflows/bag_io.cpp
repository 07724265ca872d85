#include "semfuse/workflows/bag_io.hpp"

#include <algorithm>
#include <cmath>
#include <mutex>

#include "semfuse/core/error.hpp"
#include "semfuse/eval/pictures.hpp"
#include "semfuse/io/ros_bag_writer.hpp"
#include "semfuse/mapping/semantic_map.hpp"

namespace semfuse::workflows {

namespace fs = std::filesystem;
namespace ros = io::ros;

namespace {
constexpr const char* kWorld = "map";
constexpr const char* kBase = "base_link";

std::string cameraTopic(const std::string& camera, const char* what) { return "/" + camera + "/" + what; }
}  // namespace

io::BagTopics exportedTopics(const io::SequenceManifest& m, bool ground_truth) {
  io::BagTopics t;
  t.label_space = m.label_space;
  t.base_frame = kBase;
  t.odometry = "/odom";
  if (ground_truth) t.gt_voxels = "/semfuse/gt/voxels", t.gt_voxel_size_m = m.gt_voxel_size_m;
  for (const auto& l : m.lidars) {
    io::BagTopics::Lidar b;
    b.name = l.name, b.topic = "/" + l.name + "/points", b.model = l.model, b.rate_hz = l.rate_hz, b.width = l.width;
    b.intensity_scale = l.intensity_scale;
    for (double e : l.beam_elevations_rad) b.beam_elevations_deg.push_back(std::round(e * 180.0 / M_PI * 1e6) / 1e6);  // exact to 1e-6 deg
    t.lidars.push_back(std::move(b));
  }
  for (const auto& c : m.cameras) {
    io::BagTopics::Camera b;
    b.name = c.name, b.kind = c.kind, b.rate_hz = c.rate_hz, b.depth_unit_m = c.depth_unit_m, b.thermal_unit_K = c.thermal_unit_K;
    b.image = cameraTopic(c.name, "image");
    b.info = cameraTopic(c.name, "camera_info");
    if (c.kind == io::CameraKind::kRgbd) b.depth = cameraTopic(c.name, "depth");
    if (ground_truth) b.boxes = cameraTopic(c.name, "boxes");
    if (ground_truth && c.kind == io::CameraKind::kRgbd) b.label = cameraTopic(c.name, "label");
    t.cameras.push_back(std::move(b));
  }
  return t;
}

namespace {

/// A range scan as the organized PointCloud2 an Ouster driver publishes (H x W, zeros where
/// there is no return), with per-point time t (ns from the stamp), ring and the label.
ros::PointCloud2 scanToCloud(const io::RangeScan& scan, const io::LidarStream& stream, bool labels) {
  const geometry::SphericalProjection proj(stream.projection());
  io::CloudBuilder b(io::rosHeader(scan.stamp_s(), stream.name), static_cast<std::uint32_t>(scan.height), static_cast<std::uint32_t>(scan.width));
  const std::size_t x = b.add("x", ros::PointField::kFloat32), y = b.add("y", ros::PointField::kFloat32), z = b.add("z", ros::PointField::kFloat32);
  const std::size_t in = b.add("intensity", ros::PointField::kFloat32), t = b.add("t", ros::PointField::kUint32);
  const std::size_t ring = b.add("ring", ros::PointField::kUint16);
  const std::size_t label = labels ? b.add("label", ros::PointField::kUint16) : 0;
  b.allocate();
  for (int v = 0; v < scan.height; ++v) {
    for (int u = 0; u < scan.width; ++u) {
      const std::size_t k = static_cast<std::size_t>(v) * scan.width + u;
      b.set(k, t, std::llround(1e9 * (scan.column_time_s[u] - scan.stamp_s())));
      b.set(k, ring, v);
      if (!(scan.range_m[k] > 0)) continue;
      const Eigen::Vector3f p = proj.unproject(u, v, scan.range_m[k]);
      b.set(k, x, p.x()), b.set(k, y, p.y()), b.set(k, z, p.z());
      b.set(k, in, scan.intensity[k] * stream.intensity_scale);
      if (labels) b.set(k, label, scan.label[k]);
    }
  }
  return b.take();
}

ros::Detection2DArray boxesMessage(const std::vector<core::Detection2D>& boxes, const ros::Header& header, bool ground_truth) {
  ros::Detection2DArray m;
  m.header = header;
  for (const auto& d : boxes) {
    ros::Detection2D o;
    o.header = header;
    // Ground truth carries its visible fraction as the score and its instance as the id.
    o.results.push_back({std::to_string(d.class_id), ground_truth ? d.visible_fraction.value_or(1.0f) : d.score});
    o.center_x = d.box.centerX(), o.center_y = d.box.centerY();
    o.size_x = d.box.width(), o.size_y = d.box.height();
    o.id = d.instance ? std::to_string(*d.instance) : "";
    m.detections.push_back(std::move(o));
  }
  return m;
}

}  // namespace

ExportBagSummary exportBag(const ExportBagOptions& o, const Feedback& feedback) {
  const io::Sequence seq = io::Sequence::open(o.sequence);
  const auto& m = seq.manifest();
  const io::BagTopics topics = exportedTopics(m, o.ground_truth);
  ExportBagSummary s;
  s.bag = o.out;
  s.topics = fs::path(o.out).parent_path() / (fs::path(o.out).stem().string() + ".topics.yaml");
  const double t0 = seq.trajectory().startTime();
  const double t1 = o.duration_s > 0 ? t0 + o.duration_s : seq.trajectory().endTime();
  const auto in = [&](double t) { return t >= t0 && t <= t1; };

  io::mcap::Writer::Options wo;
  wo.compression = o.compression;
  io::RosBagWriter bag(o.out, wo);
  // Static frames first, then everything by stamp.
  ros::TFMessage tf;
  for (const auto& l : m.lidars) tf.transforms.push_back(io::rosTransform(l.T_B_S, t0, kBase, l.name));
  for (const auto& c : m.cameras) tf.transforms.push_back(io::rosTransform(c.T_B_S, t0, kBase, c.name));
  bag.write(bag.topic<ros::TFMessage>(topics.tf_static), tf, t0);

  struct Event {
    double t;
    int kind;  // 0 pose, 1 scan, 2 camera
    std::size_t stream, index;
  };
  std::vector<Event> events;
  const auto& poses = seq.trajectory().samples();
  // Poses also cover the last scans' sweeps, and a sample beyond them for interpolation.
  double sweep = 0;
  for (const auto& l : m.lidars) sweep = std::max(sweep, 1.0 / l.rate_hz);
  for (std::size_t i = 0; i < poses.size(); ++i) {
    if (poses[i].stamp_s >= t0 && (poses[i].stamp_s <= t1 + sweep || (i > 0 && poses[i - 1].stamp_s <= t1 + sweep))) {
      events.push_back({poses[i].stamp_s, 0, 0, i});
    }
  }
  for (std::size_t l = 0; l < m.lidars.size(); ++l) {
    for (std::size_t k = 0; k < m.lidars[l].stamps_s.size(); ++k) {
      if (in(m.lidars[l].stamps_s[k])) events.push_back({m.lidars[l].stamps_s[k], 1, l, k});
    }
  }
  for (std::size_t c = 0; c < m.cameras.size(); ++c) {
    for (std::size_t k = 0; k < m.cameras[c].stamps_s.size(); ++k) {
      if (in(m.cameras[c].stamps_s[k])) events.push_back({m.cameras[c].stamps_s[k], 2, c, k});
    }
  }
  std::stable_sort(events.begin(), events.end(), [](const Event& a, const Event& b) { return a.t < b.t; });
  feedback.line("export-bag: " + o.sequence + " -> " + o.out + ": " + std::to_string(events.size()) + " messages' worth of poses, scans and frames (" +
                io::mcap::compressionName(o.compression) + ")");

  const std::uint16_t odom = bag.topic<ros::Odometry>(topics.odometry);
  std::size_t done = 0;
  for (const Event& e : events) {
    if (e.kind == 0) {
      ros::Odometry msg;
      msg.header = io::rosHeader(e.t, kWorld);
      msg.child_frame_id = kBase;
      msg.pose = io::rosPose(poses[e.index].T_W_B);
      bag.write(odom, msg, e.t);
    } else if (e.kind == 1) {
      const auto& l = m.lidars[e.stream];
      const io::RangeScan scan = seq.readScan(l, e.index);
      bag.write(bag.topic<ros::PointCloud2>(topics.lidars[e.stream].topic), scanToCloud(scan, l, o.ground_truth), e.t);
    } else {
      const auto& c = m.cameras[e.stream];
      const auto& ct = topics.cameras[e.stream];
      const bool rgbd = c.kind == io::CameraKind::kRgbd;
      bag.write(bag.topic<ros::CameraInfo>(ct.info), io::rosCameraInfo(c.intrinsics, e.t, c.name), e.t);
      bag.write(bag.topic<ros::Image>(ct.image), io::rosImage(seq.readCameraImage(c, rgbd ? "rgb" : "thermal", e.index), e.t, c.name, !rgbd), e.t);
      if (rgbd) bag.write(bag.topic<ros::Image>(ct.depth), io::rosImage(seq.readCameraImage(c, "depth", e.index), e.t, c.name), e.t);
      if (o.ground_truth) {
        if (rgbd) bag.write(bag.topic<ros::Image>(ct.label), io::rosImage(seq.readCameraImage(c, "label", e.index), e.t, c.name), e.t);
        bag.write(bag.topic<ros::Detection2DArray>(ct.boxes), boxesMessage(seq.readBoxes(c, e.index), io::rosHeader(e.t, c.name), true), e.t);
      }
    }
    feedback.step(++done, events.size(), "export-bag");
  }
  if (o.ground_truth && seq.hasGroundTruthVoxels()) {
    std::vector<Eigen::Vector3i> cells;
    std::vector<core::ClassId> labels;
    seq.readGroundTruthVoxels(cells, labels);
    io::CloudBuilder b(io::rosHeader(t0, kWorld), 1, static_cast<std::uint32_t>(cells.size()));
    const std::size_t x = b.add("x", ros::PointField::kFloat32), y = b.add("y", ros::PointField::kFloat32), z = b.add("z", ros::PointField::kFloat32);
    const std::size_t lab = b.add("label", ros::PointField::kUint16);
    b.allocate();
    for (std::size_t i = 0; i < cells.size(); ++i) {
      const Eigen::Vector3d c = (cells[i].cast<double>() + Eigen::Vector3d::Constant(0.5)) * m.gt_voxel_size_m;
      b.set(i, x, c.x()), b.set(i, y, c.y()), b.set(i, z, c.z()), b.set(i, lab, labels[i]);
    }
    bag.write(bag.topic<ros::PointCloud2>(topics.gt_voxels), b.take(), t0);
  }
  // Cameras without ground truth in the mapping (export without it) keep their label topics out.
  bag.close();
  io::writeBagTopics(s.topics, topics);
  s.messages = bag.mcap().messageCount();
  s.bytes = fs::file_size(s.bag);
  return s;
}

// ---------------------------------------------------------------------------------------
// The recorder

struct BagRecorder::Impl {
  Impl(const fs::path& path, const io::Sequence& seq, const core::LabelSpace& sp, bool lp, io::mcap::Compression c)
      : bag(path, options(c)), sequence(seq), space(sp), log_probs(lp) {}
  static io::mcap::Writer::Options options(io::mcap::Compression c) {
    io::mcap::Writer::Options o;
    o.compression = c;
    return o;
  }
  io::RosBagWriter bag;
  const io::Sequence& sequence;
  const core::LabelSpace& space;
  bool log_probs;
  std::mutex mutex;
  bool finished = false;
};

BagRecorder::BagRecorder(const fs::path& path, const io::Sequence& seq, const core::LabelSpace& space, bool log_probs, io::mcap::Compression compression)
    : impl_(std::make_unique<Impl>(path, seq, space, log_probs, compression)) {
  const auto& m = seq.manifest();
  ros::TFMessage tf;
  const double t0 = seq.trajectory().startTime();
  for (const auto& l : m.lidars) tf.transforms.push_back(io::rosTransform(l.T_B_S, t0, kBase, l.name));
  for (const auto& c : m.cameras) tf.transforms.push_back(io::rosTransform(c.T_B_S, t0, kBase, c.name));
  impl_->bag.write(impl_->bag.topic<ros::TFMessage>("/tf_static"), tf, t0);
}

BagRecorder::~BagRecorder() = default;  // the writer closes a file not finished (an aborted run keeps what it recorded)

std::uint64_t BagRecorder::messages() const { return impl_->bag.mcap().messageCount(); }

void BagRecorder::scan(const pipeline::ScanResult& r) {
  Impl& s = *impl_;
  const core::PointCloud& c = r.cloud;
  const double stamp = c.stamp_s;
  io::CloudBuilder b(io::rosHeader(stamp, kWorld), 1, static_cast<std::uint32_t>(c.size()));
  const std::size_t x = b.add("x", ros::PointField::kFloat32), y = b.add("y", ros::PointField::kFloat32), z = b.add("z", ros::PointField::kFloat32);
  const std::size_t label = b.add("label", ros::PointField::kUint16), conf = b.add("confidence", ros::PointField::kFloat32);
  const std::size_t C = c.numClasses();
  std::vector<std::size_t> lp;
  if (s.log_probs && C > 0) {
    for (std::size_t k = 0; k < C; ++k) lp.push_back(b.add("logp_" + s.space.info(static_cast<core::ClassId>(k)).name, ros::PointField::kFloat32));
  }
  b.allocate();
  for (std::size_t i = 0; i < c.size(); ++i) {
    b.set(i, x, c.positions[i].x()), b.set(i, y, c.positions[i].y()), b.set(i, z, c.positions[i].z());
    if (C == 0) {
      b.set(i, label, core::kUnknownClass);
      continue;
    }
    const float* l = c.logProbs(i);
    const std::size_t best = static_cast<std::size_t>(std::max_element(l, l + C) - l);
    b.set(i, label, best), b.set(i, conf, std::exp(l[best]));
    for (std::size_t k = 0; k < lp.size(); ++k) b.set(i, lp[k], l[k]);
  }
  const auto& traj = s.sequence.trajectory();
  std::lock_guard<std::mutex> lock(s.mutex);
  s.bag.write(s.bag.topic<ros::PointCloud2>("/semfuse/cloud"), b.take(), stamp);
  if (const auto T = traj.tryPoseAt(stamp)) {
    s.bag.write(s.bag.topic<ros::TFMessage>("/tf"), ros::TFMessage{{io::rosTransform(*T, stamp, kWorld, kBase)}}, stamp);
  }
}

void BagRecorder::image(const pipeline::ImageResult& r) {
  Impl& s = *impl_;
  const auto& cam = s.sequence.manifest().cameras.at(r.frame->camera);
  const double stamp = r.frame->stamp_s;
  const std::string base = "/semfuse/" + cam.name + "/";
  ros::Image labels = io::rosImage(r.labels, stamp, cam.name);
  ros::Image color = io::rosImage(eval::colorizeLabels(r.labels, s.space), stamp, cam.name);
  ros::Detection2DArray dets = boxesMessage(r.frame->detections, io::rosHeader(stamp, cam.name), false);
  std::lock_guard<std::mutex> lock(s.mutex);
  s.bag.write(s.bag.topic<ros::Image>(base + "labels"), labels, stamp);
  s.bag.write(s.bag.topic<ros::Image>(base + "labels_color"), color, stamp);
  s.bag.write(s.bag.topic<ros::Detection2DArray>(base + "detections"), dets, stamp);
}

void BagRecorder::finish(const mapping::SemanticMap& map, double stamp_s) {
  Impl& s = *impl_;
  const std::size_t C = map.numClasses();
  io::CloudBuilder b(io::rosHeader(stamp_s, kWorld), 1, static_cast<std::uint32_t>(map.size()));
  const std::size_t x = b.add("x", ros::PointField::kFloat32), y = b.add("y", ros::PointField::kFloat32), z = b.add("z", ros::PointField::kFloat32);
  const std::size_t label = b.add("label", ros::PointField::kUint16), conf = b.add("confidence", ros::PointField::kFloat32);
  std::vector<std::size_t> prob;
  for (std::size_t k = 0; k < C; ++k) prob.push_back(b.add("prob_" + s.space.info(static_cast<core::ClassId>(k)).name, ros::PointField::kFloat32));
  b.allocate();
  std::vector<float> lp(C);
  for (std::size_t i = 0; i < map.size(); ++i) {
    const mapping::Voxel v = map.voxel(i);
    const Eigen::Vector3d c = map.cellCenter(v.cell);
    b.set(i, x, c.x()), b.set(i, y, c.y()), b.set(i, z, c.z()), b.set(i, label, v.label), b.set(i, conf, v.confidence);
    map.logProbs(i, lp.data());
    for (std::size_t k = 0; k < C; ++k) b.set(i, prob[k], std::exp(lp[k]));
  }
  std::lock_guard<std::mutex> lock(s.mutex);
  s.bag.write(s.bag.topic<ros::PointCloud2>("/semfuse/map"), b.take(), stamp_s);
  s.bag.close();
  s.finished = true;
}

}  // namespace semfuse::workflows
