#pragma once
/// Pictures for people: labels in class colours, depth and range in a colour map, overlays.

#include <Eigen/Core>
#include <filesystem>
#include <opencv2/core.hpp>
#include <vector>

#include "semfuse/core/label_space.hpp"
#include "semfuse/core/prob_image.hpp"
#include "semfuse/io/sequence.hpp"

namespace semfuse::eval {

/// 8UC1 class ids to a BGR image in the label space's colours (unknown: black).
cv::Mat colorizeLabels(const cv::Mat& labels, const core::LabelSpace& space);
/// A 16UC1 depth image (in `unit_m`) in the turbo colour map up to max_m; no depth black.
cv::Mat colorizeDepth(const cv::Mat& depth, double unit_m, double max_m);
/// A range scan's ground-truth classes as an image (rows = beams), no return black.
cv::Mat rangeScanLabels(const io::RangeScan& scan, const core::LabelSpace& space);
/// A range scan's ranges in the turbo colour map up to max_m.
cv::Mat rangeScanRanges(const io::RangeScan& scan, double max_m);
/// Any H x W range image (metres, 0 = none) in the turbo colour map up to max_m.
cv::Mat colorizeRange(const std::vector<float>& range_m, int width, int height, double max_m);
/// Blends a BGR label picture over a BGR image.
cv::Mat overlay(const cv::Mat& image, const cv::Mat& labels_bgr, double alpha = 0.5);
/// Detection boxes drawn on a BGR image in their class colours, with class name and score.
void drawDetections(cv::Mat& image_bgr, const std::vector<core::Detection2D>& detections, const core::LabelSpace& space);

/// The files of a semantic image, written atomically with `stem` as the common prefix:
/// stem.npz (probs: H x W x C float32 probabilities, label: H x W uint8 argmax; left out
/// with `probabilities` false), stem_label.png (class colours) and, when `rgb` is given,
/// stem_overlay.jpg. Returns the paths written.
std::vector<std::filesystem::path> writeSemanticImage(const std::filesystem::path& stem, const core::ProbImage& probs,
                                                      const core::LabelSpace& space, const cv::Mat& rgb = cv::Mat(),
                                                      bool probabilities = true);
/// A top view (orthographic, looking down the z axis) of labelled points in class colours,
/// shaded by height; the highest point of a pixel wins; unknown labels grey, no point dark.
/// The picture spans the points' extent at `metres_per_pixel`, enlarged as needed so that
/// its longer side is at most `max_side` pixels. Each point covers `splat` x `splat` pixels
/// (sparse LiDAR rings read better as 2 x 2). Non-finite points are skipped.
cv::Mat topView(const std::vector<Eigen::Vector3f>& points, const std::vector<core::ClassId>& labels,
                const core::LabelSpace& space, double metres_per_pixel = 0.1, int max_side = 1600, int splat = 1);

}  // namespace semfuse::eval
