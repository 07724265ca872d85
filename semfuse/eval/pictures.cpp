#include "semfuse/eval/pictures.hpp"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "semfuse/core/log_prob.hpp"
#include "semfuse/io/image_io.hpp"
#include "semfuse/io/npz.hpp"

namespace semfuse::eval {

cv::Mat colorizeLabels(const cv::Mat& labels, const core::LabelSpace& space) {
  if (labels.type() != CV_8UC1) throw std::invalid_argument("colorizeLabels: expects 8UC1 class ids");
  cv::Mat lut(1, 256, CV_8UC3);
  for (int i = 0; i < 256; ++i) {
    const auto c = space.colorOf(static_cast<core::ClassId>(i));
    lut.at<cv::Vec3b>(0, i) = cv::Vec3b(c[2], c[1], c[0]);
  }
  cv::Mat bgr;
  cv::cvtColor(labels, bgr, cv::COLOR_GRAY2BGR);
  cv::LUT(bgr, lut, bgr);
  return bgr;
}

namespace {
cv::Mat turbo(const cv::Mat& values_m, double max_m) {
  cv::Mat scaled;
  values_m.convertTo(scaled, CV_8U, 255.0 / max_m);
  cv::Mat out;
  cv::applyColorMap(scaled, out, cv::COLORMAP_TURBO);
  out.setTo(cv::Scalar(0, 0, 0), values_m <= 0);
  return out;
}
}  // namespace

cv::Mat colorizeDepth(const cv::Mat& depth, double unit_m, double max_m) {
  cv::Mat m;
  depth.convertTo(m, CV_32F, unit_m);
  return turbo(m, max_m);
}

cv::Mat rangeScanLabels(const io::RangeScan& scan, const core::LabelSpace& space) {
  cv::Mat labels(scan.height, scan.width, CV_8UC1, const_cast<core::ClassId*>(scan.label.data()));
  cv::Mat bgr = colorizeLabels(labels, space);
  cv::Mat range(scan.height, scan.width, CV_32FC1, const_cast<float*>(scan.range_m.data()));
  bgr.setTo(cv::Scalar(0, 0, 0), range <= 0);
  return bgr;
}

cv::Mat rangeScanRanges(const io::RangeScan& scan, double max_m) {
  return colorizeRange(scan.range_m, scan.width, scan.height, max_m);
}

cv::Mat colorizeRange(const std::vector<float>& range_m, int width, int height, double max_m) {
  if (range_m.size() != static_cast<std::size_t>(width) * height) throw std::invalid_argument("colorizeRange: size mismatch");
  const cv::Mat range(height, width, CV_32FC1, const_cast<float*>(range_m.data()));
  return turbo(range, max_m);
}

void drawDetections(cv::Mat& img, const std::vector<core::Detection2D>& dets, const core::LabelSpace& space) {
  for (const auto& d : dets) {
    cv::Scalar colour(255, 255, 255);
    std::string name = "unknown";
    if (d.class_id < space.size()) {
      const core::Rgb c = space.colorOf(d.class_id);
      colour = cv::Scalar(c[2], c[1], c[0]);
      name = space.nameOf(d.class_id);
    }
    const cv::Point tl(static_cast<int>(d.box.x_min), static_cast<int>(d.box.y_min));
    const cv::Point br(static_cast<int>(d.box.x_max), static_cast<int>(d.box.y_max));
    cv::rectangle(img, tl, br, cv::Scalar(0, 0, 0), 3);
    cv::rectangle(img, tl, br, colour, 2);
    const std::string text = name + " " + std::to_string(static_cast<int>(std::lround(100 * d.score))) + "%";
    cv::putText(img, text, tl + cv::Point(2, -4), cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(0, 0, 0), 3);
    cv::putText(img, text, tl + cv::Point(2, -4), cv::FONT_HERSHEY_SIMPLEX, 0.45, colour, 1);
  }
}

cv::Mat overlay(const cv::Mat& image, const cv::Mat& labels_bgr, double alpha) {
  cv::Mat out;
  cv::addWeighted(image, 1.0 - alpha, labels_bgr, alpha, 0.0, out);
  return out;
}

}  // namespace semfuse::eval

namespace semfuse::eval {

std::vector<std::filesystem::path> writeSemanticImage(const std::filesystem::path& stem, const core::ProbImage& probs,
                                                      const core::LabelSpace& space, const cv::Mat& rgb, bool probabilities) {
  const int w = probs.width(), h = probs.height();
  const std::size_t C = static_cast<std::size_t>(probs.channels());
  if (C != space.size()) {
    throw std::invalid_argument("writeSemanticImage: " + std::to_string(C) + " channels for " + std::to_string(space.size()) + " classes");
  }
  if (!rgb.empty() && (rgb.cols != w || rgb.rows != h || rgb.type() != CV_8UC3)) {
    throw std::invalid_argument("writeSemanticImage: the RGB image must be 8UC3 of the scores' size");
  }
  std::vector<float> p(probs.data().begin(), probs.data().end());
  if (probs.kind() != core::ScoreKind::kProbabilities) {  // logits or log-probabilities
    for (std::size_t k = 0; k < p.size(); k += C) {
      core::logSoftmax(p.data() + k, p.data() + k, C);
      core::logToProb(p.data() + k, p.data() + k, C);
    }
  }
  const std::vector<core::ClassId> labels = probs.argmaxLabels();
  const auto H = static_cast<std::size_t>(h), W = static_cast<std::size_t>(w);
  std::vector<std::filesystem::path> written;
  if (probabilities) {
    written.push_back(stem.string() + ".npz");
    io::writeNpz(written.back(), {{"probs", io::makeNpyArray(p, {H, W, C})}, {"label", io::makeNpyArray(labels, {H, W})}});
  }
  const cv::Mat colour = colorizeLabels(cv::Mat(h, w, CV_8UC1, const_cast<core::ClassId*>(labels.data())), space);
  written.push_back(stem.string() + "_label.png");
  io::writeImage(written.back(), colour);
  if (!rgb.empty()) {
    written.push_back(stem.string() + "_overlay.jpg");
    io::writeImage(written.back(), overlay(rgb, colour), {cv::IMWRITE_JPEG_QUALITY, 90});
  }
  return written;
}

cv::Mat topView(const std::vector<Eigen::Vector3f>& points, const std::vector<core::ClassId>& labels,
                const core::LabelSpace& space, double metres_per_pixel, int max_side, int splat) {
  if (labels.size() != points.size()) throw std::invalid_argument("topView: one label per point needed");
  if (!(metres_per_pixel > 0) || max_side < 1 || splat < 1) {
    throw std::invalid_argument("topView: metres_per_pixel, max_side and splat must be positive");
  }
  Eigen::Vector3f lo = Eigen::Vector3f::Constant(std::numeric_limits<float>::max()), hi = -lo;
  for (const auto& p : points) {
    if (!p.allFinite()) continue;
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  if (!(lo.x() <= hi.x())) return cv::Mat(1, 1, CV_8UC3, cv::Scalar(40, 40, 40));
  const double extent = std::max(hi.x() - lo.x(), hi.y() - lo.y());
  const double res = std::max(metres_per_pixel, extent / (max_side - 1));
  const int w = static_cast<int>((hi.x() - lo.x()) / res) + 1, h = static_cast<int>((hi.y() - lo.y()) / res) + 1;
  cv::Mat img(h, w, CV_8UC3, cv::Scalar(40, 40, 40));
  cv::Mat top(h, w, CV_32F, cv::Scalar(-std::numeric_limits<float>::infinity()));
  const float dz = std::max(1e-3f, hi.z() - lo.z());
  for (std::size_t i = 0; i < points.size(); ++i) {
    const auto& p = points[i];
    if (!p.allFinite()) continue;
    const int u0 = static_cast<int>((p.x() - lo.x()) / res), v0 = h - 1 - static_cast<int>((p.y() - lo.y()) / res);  // north up
    const float shade = 0.7f + 0.3f * (p.z() - lo.z()) / dz;
    cv::Vec3b bgr(128, 128, 128);
    if (labels[i] < space.size()) {
      const auto c = space.colorOf(labels[i]);
      bgr = cv::Vec3b(c[2], c[1], c[0]);
    }
    const cv::Vec3b shaded(static_cast<uchar>(bgr[0] * shade), static_cast<uchar>(bgr[1] * shade), static_cast<uchar>(bgr[2] * shade));
    for (int v = std::max(0, v0 - splat / 2); v < std::min(h, v0 - splat / 2 + splat); ++v) {
      for (int u = std::max(0, u0 - splat / 2); u < std::min(w, u0 - splat / 2 + splat); ++u) {
        if (p.z() <= top.at<float>(v, u)) continue;
        top.at<float>(v, u) = p.z();
        img.at<cv::Vec3b>(v, u) = shaded;
      }
    }
  }
  return img;
}

}  // namespace semfuse::eval
