#include "semfuse/eval/error_model_eval.hpp"

#include <algorithm>

namespace semfuse::eval {

double DetectionScore::recall(const std::string& cls) const {
  const auto g = ground_truth.find(cls);
  if (g == ground_truth.end() || g->second == 0) return 0.0;
  const auto d = detected.find(cls);
  return d == detected.end() ? 0.0 : static_cast<double>(d->second) / g->second;
}

void scoreDetections(const std::vector<core::Detection2D>& dets, const std::vector<core::Detection2D>& gt,
                     const core::LabelSpace& space, DetectionScore& score, double min_iou) {
  std::vector<std::size_t> order(dets.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return dets[a].score > dets[b].score; });
  std::vector<bool> matched(gt.size(), false);
  for (const auto& g : gt) ++score.ground_truth[space.nameOf(g.class_id)];
  for (std::size_t i : order) {
    ++score.detections;
    double best = min_iou;
    std::optional<std::size_t> best_j;
    for (std::size_t j = 0; j < gt.size(); ++j) {
      if (matched[j] || gt[j].class_id != dets[i].class_id) continue;
      const double iou = dets[i].box.iou(gt[j].box);
      if (iou >= best) best = iou, best_j = j;
    }
    if (best_j) {
      matched[*best_j] = true;
      ++score.true_positives;
      ++score.detected[space.nameOf(gt[*best_j].class_id)];
    }
  }
}

ErrorModelReport evaluateErrorModels(const io::Sequence& seq, const core::LabelSpace& space,
                                     const sim::SegmentationErrorConfig& seg_cfg,
                                     const sim::DetectionErrorConfig& rgb_cfg,
                                     const sim::DetectionErrorConfig& thermal_cfg, std::size_t stride) {
  ErrorModelReport report(space.size());
  const sim::SegmentationErrorModel seg(seg_cfg, space);
  const sim::DetectionErrorModel rgb_det(rgb_cfg, space), thermal_det(thermal_cfg, space);
  for (const auto& cam : seq.manifest().cameras) {
    const bool thermal = cam.kind == io::CameraKind::kThermal;
    for (std::size_t i = 0; i < cam.stamps_s.size(); i += std::max<std::size_t>(stride, 1)) {
      const cv::Mat label = seq.readCameraImage(cam, "label", i);
      const auto boxes = seq.readBoxes(cam, i);
      const std::uint64_t frame_key = i * 16 + static_cast<std::uint64_t>(&cam - seq.manifest().cameras.data());
      if (thermal) {
        scoreDetections(thermal_det.apply(boxes, label.cols, label.rows, frame_key), boxes, space, report.thermal_detection);
      } else {
        cv::Mat depth_m;
        seq.readCameraImage(cam, "depth", i).convertTo(depth_m, CV_32F, cam.depth_unit_m);
        const core::ProbImage logits = seg.apply(label, depth_m, boxes, frame_key);
        const auto pred = logits.argmaxLabels();
        for (int v = 0; v < label.rows; ++v)
          for (int u = 0; u < label.cols; ++u) {
            report.segmentation.add(label.at<std::uint8_t>(v, u), pred[static_cast<std::size_t>(v) * label.cols + u]);
          }
        scoreDetections(rgb_det.apply(boxes, label.cols, label.rows, frame_key), boxes, space, report.rgb_detection);
      }
      ++report.frames;
    }
  }
  return report;
}

}  // namespace semfuse::eval
