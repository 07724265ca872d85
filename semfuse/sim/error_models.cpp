#include "semfuse/sim/error_models.hpp"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "semfuse/core/log_prob.hpp"
#include "semfuse/sim/random.hpp"
#include "semfuse/sim/sensors.hpp"

namespace semfuse::sim {

void SegmentationErrorConfig::validate() const {
  auto bad = [](const std::string& f, const std::string& why) { throw std::invalid_argument("SegmentationErrorConfig." + f + ": " + why); };
  if (!(sharpness > 0)) bad("sharpness", "must be positive");
  if (!(confusion_rate >= 0 && confusion_rate <= 1)) bad("confusion_rate", "must be in [0, 1]");
  if (border_blur_px < 0 || border_blur_px > 50) bad("border_blur_px", "must be in [0, 50]");
  if (!(confusion_scale_px > 1)) bad("confusion_scale_px", "must be > 1");
}

void DetectionErrorConfig::validate() const {
  auto bad = [](const std::string& f, const std::string& why) { throw std::invalid_argument("DetectionErrorConfig." + f + ": " + why); };
  if (!(max_recall > 0 && max_recall <= 1)) bad("max_recall", "must be in (0, 1]");
  if (!(height_softness_px > 0)) bad("height_softness_px", "must be positive");
  if (!(false_positives_per_frame >= 0)) bad("false_positives_per_frame", "must be >= 0");
}

SegmentationErrorConfig SegmentationErrorConfig::lidar() {
  SegmentationErrorConfig c;
  c.sharpness = 2.2f;
  c.far_range_m = 25.0f;
  c.confusions = {{"vegetation", "terrain"}, {"terrain", "road"},      {"sidewalk", "road"},
                  {"road", "terrain"},       {"barrier", "vegetation"}, {"other-object", "vegetation"},
                  {"truck", "building"},     {"car", "vegetation"},    {"person", "vegetation"},
                  {"bicycle", "vegetation"}, {"pole", "vegetation"},   {"traffic-sign", "vegetation"},
                  {"water", "terrain"},      {"building", "vegetation"}};
  c.confusion_rate = 0.3f;
  c.confusion_scale_px = 40.0f;  // a range-image pixel spans ~0.35 x 0.7 deg
  c.min_person_height_px = 0;
  c.border_blur_px = 1;
  c.blobs_per_frame = 3;
  c.blob_radius_px = 10.0f;
  c.jitter = 1.0f;
  c.seed = 17;
  return c;
}

DetectionErrorConfig DetectionErrorConfig::thermal() {
  DetectionErrorConfig c;
  c.height_50_px = 9.0f;  // warm bodies stand out against the background
  c.height_softness_px = 3.0f;
  c.max_recall = 0.97f;
  c.occlusion_exponent = 1.0f;
  c.false_positives_per_frame = 0.15f;
  c.seed = 13;
  return c;
}

SegmentationErrorModel::SegmentationErrorModel(SegmentationErrorConfig config, const core::LabelSpace& space)
    : config_(std::move(config)), num_classes_(space.size()), confuse_to_(space.size(), core::kUnknownClass),
      person_(space.id("person")), bicycle_(space.id("bicycle")) {
  config_.validate();
  for (const auto& [from, to] : config_.confusions) confuse_to_[space.id(from)] = space.id(to);
}

core::ProbImage SegmentationErrorModel::apply(const cv::Mat& label, const cv::Mat& depth_m,
                                              const std::vector<core::Detection2D>& boxes, std::uint64_t frame) const {
  if (label.type() != CV_8UC1) throw std::invalid_argument("SegmentationErrorModel: label image must be 8UC1");
  if (!depth_m.empty() && (depth_m.size() != label.size() || depth_m.type() != CV_32FC1)) {
    throw std::invalid_argument("SegmentationErrorModel: depth must be 32FC1 of the label's size");
  }
  const int w = label.cols, h = label.rows, C = static_cast<int>(num_classes_);
  cv::Mat pred = label.clone();
  // Small persons and cyclists are missed: the network sees the ground below them.
  for (const auto& b : boxes) {
    if ((b.class_id != person_ && b.class_id != bicycle_) || b.box.height() >= config_.min_person_height_px) continue;
    const int x0 = std::max(0, static_cast<int>(b.box.x_min)), x1 = std::min(w, static_cast<int>(b.box.x_max));
    const int y0 = std::max(0, static_cast<int>(b.box.y_min)), y1 = std::min(h, static_cast<int>(b.box.y_max));
    const int below = std::min(h - 1, y1 + 1);
    for (int v = y0; v < y1; ++v)
      for (int u = x0; u < x1; ++u) {
        std::uint8_t& p = pred.at<std::uint8_t>(v, u);
        if (p == person_ || p == bicycle_) p = label.at<std::uint8_t>(below, std::clamp((x0 + x1) / 2, 0, w - 1));
      }
  }
  // Confusions in smooth patches that drift over time; hallucinated blobs.
  const std::uint64_t fseed = deriveSeed(config_.seed, 1, frame);
  const float drift = 0.03f * static_cast<float>(frame);
  const float threshold = 1.0f - 2.0f * config_.confusion_rate;  // value noise is ~uniform-ish in [-1, 1]
  for (int v = 0; v < h; ++v) {
    auto* row = pred.ptr<std::uint8_t>(v);
    for (int u = 0; u < w; ++u) {
      const std::uint8_t c = row[u];
      if (c >= C || confuse_to_[c] == core::kUnknownClass) continue;
      const float f = valueNoise(u / config_.confusion_scale_px, v / config_.confusion_scale_px, drift + c, config_.seed);
      if (f > threshold) row[u] = confuse_to_[c];
    }
  }
  Rng rng(fseed);
  for (int k = 0; k < config_.blobs_per_frame; ++k) {
    const cv::Point centre(rng.integer(0, w - 1), rng.integer(0, h - 1));
    const int rx = static_cast<int>(config_.blob_radius_px * rng.uniform(0.5, 1.5)), ry = static_cast<int>(rx * rng.uniform(0.5, 1.0));
    cv::ellipse(pred, centre, cv::Size(rx, ry), rng.uniform(0, 180), 0, 360, cv::Scalar(rng.integer(0, C - 1)), cv::FILLED);
  }
  // Logits: a margin for the predicted class, confidence falling with depth, per-frame
  // low-frequency noise per class, then a blur that softens and shifts borders.
  core::ProbImage out(w, h, C, core::ScoreKind::kLogits, 0.0f);
  constexpr int kCell = 8;  // the jitter field is sampled on a coarse grid, then bilinear
  const float jitter_scale = 60.0f;
  const int gw = w / kCell + 2, gh = h / kCell + 2;
  std::vector<float> grid(static_cast<std::size_t>(gw) * gh * C);
  for (int gy = 0; gy < gh; ++gy)
    for (int gx = 0; gx < gw; ++gx)
      for (int k = 0; k < C; ++k) {
        grid[(static_cast<std::size_t>(gy) * gw + gx) * C + k] =
            config_.jitter * valueNoise(gx * kCell / jitter_scale, gy * kCell / jitter_scale,
                                        static_cast<float>(frame) * 0.5f, fseed + static_cast<std::uint64_t>(k));
      }
  for (int v = 0; v < h; ++v) {
    const int gy = v / kCell;
    const float ay = static_cast<float>(v % kCell) / kCell;
    for (int u = 0; u < w; ++u) {
      const int gx = u / kCell;
      const float ax = static_cast<float>(u % kCell) / kCell;
      const float* g00 = &grid[(static_cast<std::size_t>(gy) * gw + gx) * C];
      const float* g01 = g00 + C;
      const float* g10 = g00 + static_cast<std::size_t>(gw) * C;
      const float* g11 = g10 + C;
      float* l = out.at(u, v);
      for (int k = 0; k < C; ++k) {
        l[k] = (1 - ay) * ((1 - ax) * g00[k] + ax * g01[k]) + ay * ((1 - ax) * g10[k] + ax * g11[k]);
      }
      const float z = depth_m.empty() ? 0.0f : depth_m.at<float>(v, u);
      const std::uint8_t c = pred.at<std::uint8_t>(v, u);
      if (c < C) l[c] += config_.sharpness / (1.0f + (z > 0 ? z : 0.0f) / config_.far_range_m);
    }
  }
  if (config_.border_blur_px > 0) {
    cv::Mat logits(h, w, CV_32FC(C), out.data().data());
    const int k = 2 * config_.border_blur_px + 1;
    cv::blur(logits, logits, cv::Size(k, k));
  }
  return out;
}

core::ProbImage SegmentationErrorModel::applyToScan(const io::RangeScan& scan, std::uint64_t frame) const {
  const cv::Mat label(scan.height, scan.width, CV_8UC1, const_cast<core::ClassId*>(scan.label.data()));
  const cv::Mat range(scan.height, scan.width, CV_32FC1, const_cast<float*>(scan.range_m.data()));
  return apply(label, range, {}, frame);
}

DetectionErrorModel::DetectionErrorModel(DetectionErrorConfig config, const core::LabelSpace& space)
    : config_(std::move(config)), space_(space) {
  config_.validate();
  for (const auto& c : config_.classes) classes_.push_back(space.id(c));
}

float DetectionErrorModel::detectionProbability(const core::Detection2D& gt) const {
  const float size = 1.0f / (1.0f + std::exp(-(gt.box.height() - config_.height_50_px) / config_.height_softness_px));
  const float vis = std::pow(std::clamp(gt.visible_fraction.value_or(1.0f), 0.0f, 1.0f), config_.occlusion_exponent);
  return config_.max_recall * size * vis;
}

std::vector<core::Detection2D> DetectionErrorModel::apply(const std::vector<core::Detection2D>& gt, int width, int height,
                                                          std::uint64_t frame) const {
  std::vector<core::Detection2D> out;
  Rng rng(deriveSeed(config_.seed, 2, frame));
  auto confused = [&](core::ClassId c) {
    if (!rng.chance(config_.class_confusion)) return c;
    if (space_.nameOf(c) == "car") return space_.id("truck");
    if (space_.nameOf(c) == "truck") return space_.id("car");
    if (space_.nameOf(c) == "person") return space_.id("bicycle");
    if (space_.nameOf(c) == "bicycle") return space_.id("person");
    return c;
  };
  for (const auto& g : gt) {
    if (std::find(classes_.begin(), classes_.end(), g.class_id) == classes_.end()) continue;
    const float p = detectionProbability(g);
    if (!rng.chance(p)) continue;
    core::Detection2D d = g;
    const float bw = g.box.width(), bh = g.box.height();
    d.box.x_min = std::clamp(g.box.x_min + static_cast<float>(rng.normal(0, config_.box_jitter * bw)), 0.0f, static_cast<float>(width));
    d.box.x_max = std::clamp(g.box.x_max + static_cast<float>(rng.normal(0, config_.box_jitter * bw)), 0.0f, static_cast<float>(width));
    d.box.y_min = std::clamp(g.box.y_min + static_cast<float>(rng.normal(0, config_.box_jitter * bh)), 0.0f, static_cast<float>(height));
    d.box.y_max = std::clamp(g.box.y_max + static_cast<float>(rng.normal(0, config_.box_jitter * bh)), 0.0f, static_cast<float>(height));
    if (d.box.area() <= 0) continue;
    d.class_id = confused(g.class_id);
    d.score = std::clamp(p + static_cast<float>(rng.normal(0, 0.05)), 0.3f, 0.99f);
    d.visible_fraction.reset();
    out.push_back(d);
  }
  // False positives: a Poisson number of boxes of plausible size at random places.
  int fp = 0;
  for (double l = std::exp(-config_.false_positives_per_frame), prod = rng.uniform(); prod > l; prod *= rng.uniform()) ++fp;
  for (int k = 0; k < fp && !classes_.empty(); ++k) {
    core::Detection2D d;
    const float bh = static_cast<float>(rng.uniform(15, 80)), bw = bh * static_cast<float>(rng.uniform(0.4, 2.0));
    const float x = static_cast<float>(rng.uniform(0, width - bw)), y = static_cast<float>(rng.uniform(0, height - bh));
    d.box = {x, y, x + bw, y + bh};
    d.class_id = classes_[static_cast<std::size_t>(rng.integer(0, static_cast<int>(classes_.size()) - 1))];
    d.score = static_cast<float>(rng.uniform(0.3, 0.55));
    out.push_back(d);
  }
  return out;
}

SimulatedPerception::SimulatedPerception(SimulatedPerceptionConfig config, const core::LabelSpace& space)
    : lidar_(std::move(config.lidar), space), image_(std::move(config.image), space),
      rgb_(std::move(config.rgb_detector), space), thermal_(std::move(config.thermal_detector), space) {}

core::PointCloud SimulatedPerception::lidar(const io::RangeScan& scan, const io::LidarStream& stream, std::uint64_t frame) const {
  const core::ProbImage logits = lidar_.applyToScan(scan, frame);
  core::PointCloud cloud = io::rangeScanToCloud(scan, stream);
  const std::size_t C = static_cast<std::size_t>(logits.channels());
  cloud.initLogProbs(C);
  std::size_t i = 0;  // rangeScanToCloud keeps the returns in row-major order
  for (int v = 0; v < scan.height; ++v)
    for (int u = 0; u < scan.width; ++u) {
      if (!(scan.range_m[static_cast<std::size_t>(v) * scan.width + u] > 0)) continue;
      core::logSoftmax(logits.at(u, v), cloud.logProbs(i++), C);  // Eq. (2)
    }
  return cloud;
}

core::PointCloud SimulatedPerception::perceiveScan(const io::Sequence& sequence, const io::LidarStream& stream, std::size_t scan) const {
  return lidar(sequence.readScan(stream, scan), stream, scan);
}

perception::CameraPercept SimulatedPerception::perceiveFrame(const io::Sequence& sequence, const perception::CameraFrameInput& frame) const {
  if (!frame.stream.has_ground_truth) {
    throw std::invalid_argument("camera '" + frame.stream.name + "' has no ground truth (label images, boxes) for the simulated camera perception: "
                                "use the network camera backend");
  }
  const auto boxes = sequence.readBoxes(frame.stream, frame.index);
  perception::CameraPercept p;
  p.detections = detect(frame.stream, boxes, frame.index);
  if (frame.stream.kind == io::CameraKind::kRgbd) p.scores = segment(frame.label, frame.depth_m, boxes, frame.index);
  return p;
}

core::ProbImage SimulatedPerception::segment(const cv::Mat& label, const cv::Mat& depth_m,
                                             const std::vector<core::Detection2D>& boxes, std::uint64_t frame) const {
  return image_.apply(label, depth_m, boxes, frame);
}

std::vector<core::Detection2D> SimulatedPerception::detect(const io::CameraStream& stream,
                                                           const std::vector<core::Detection2D>& boxes,
                                                           std::uint64_t frame) const {
  const auto& model = stream.kind == io::CameraKind::kThermal ? thermal_ : rgb_;
  return model.apply(boxes, stream.intrinsics.width, stream.intrinsics.height, frame);
}

}  // namespace semfuse::sim
