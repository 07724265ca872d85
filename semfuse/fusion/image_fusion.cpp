#include "semfuse/fusion/image_fusion.hpp"

#include <algorithm>
#include <atomic>
#include <limits>
#include <stdexcept>
#include <string>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "semfuse/core/log_prob.hpp"
#include "semfuse/fusion/cloud_fusion.hpp"

namespace semfuse::fusion {

void ImageFusionConfig::validate() const {
  auto in01 = [](float a) { return a >= 0.0f && a <= 1.0f; };
  if (!in01(alpha_dynamic) || !in01(alpha_static)) throw std::invalid_argument("ImageFusionConfig.alpha_dynamic/alpha_static: must be in [0, 1]");
  if (!(max_relative_depth_error > 0)) throw std::invalid_argument("ImageFusionConfig.max_relative_depth_error: must be positive");
}

ImageFusion::ImageFusion(ImageFusionConfig config, const core::LabelSpace& space, geometry::PinholeCamera camera)
    : config_(config), camera_(std::move(camera)), classes_(space.size()) {
  config_.validate();
  for (std::size_t c = 0; c < classes_; ++c) {
    alpha_.push_back(space.isDynamic(static_cast<core::ClassId>(c)) ? config_.alpha_dynamic : config_.alpha_static);
  }
  rays_.reserve(static_cast<std::size_t>(camera_.width()) * camera_.height());
  for (int v = 0; v < camera_.height(); ++v)
    for (int u = 0; u < camera_.width(); ++u) rays_.push_back(camera_.unproject({u, v}));
}

void ImageFusion::reset() { has_prev_ = false; }

std::vector<int> ImageFusion::warpPrevious(const cv::Mat& depth_m, const geometry::SE3& T_W_C) const {
  // Eq. (6)'s correspondence by backward warping: every current pixel with depth goes into
  // the previous frame through T_prev_cur and takes the previous pixel it lands on. Unlike
  // forward warping this leaves no holes and needs no z-buffer (rows run in parallel);
  // occlusions and disocclusions fail the check of the landing point's depth against the
  // previous depth image.
  const int w = camera_.width(), h = camera_.height();
  std::vector<int> source(static_cast<std::size_t>(w) * h, -1);
  const geometry::SE3 T_prev_cur = prev_T_W_C_.inverse() * T_W_C;
  const Eigen::Matrix3d R = T_prev_cur.rotation().toRotationMatrix();
  const Eigen::Vector3d t = T_prev_cur.translation();
  tbb::parallel_for(tbb::blocked_range<int>(0, h, 16), [&](const tbb::blocked_range<int>& rows) {
    for (int v = rows.begin(); v != rows.end(); ++v) {
      const float* d = depth_m.ptr<float>(v);
      for (int u = 0; u < w; ++u) {
        if (!(d[u] > 0)) continue;
        const Eigen::Vector3d p = R * (rays_[static_cast<std::size_t>(v) * w + u] * d[u]) + t;
        const auto uv = camera_.project(p);
        if (!uv || !camera_.inImage(*uv)) continue;
        const int pu = static_cast<int>(std::lround(uv->x())), pv = static_cast<int>(std::lround(uv->y()));
        const float dp = prev_depth_.at<float>(pv, pu);
        if (dp > 0 && std::abs(dp - p.z()) <= config_.max_relative_depth_error * p.z()) {
          source[static_cast<std::size_t>(v) * w + u] = pv * w + pu;
        }
      }
    }
  });
  return source;
}

const core::ProbImage& ImageFusion::fuse(const core::ProbImage& scores, const cv::Mat& depth_m, const geometry::SE3& T_W_C,
                                  const std::vector<core::Detection2D>& rgb_dets, const std::optional<ThermalView>& thermal,
                                  ImageFusionStats* stats_out) {
  const int w = camera_.width(), h = camera_.height();
  const std::size_t C = classes_;
  if (scores.width() != w || scores.height() != h || static_cast<std::size_t>(scores.channels()) != C) {
    throw std::invalid_argument("ImageFusion: scores are " + std::to_string(scores.width()) + "x" + std::to_string(scores.height()) +
                                "x" + std::to_string(scores.channels()) + ", the camera needs " + std::to_string(w) + "x" +
                                std::to_string(h) + "x" + std::to_string(C));
  }
  if (!depth_m.empty() && (depth_m.cols != w || depth_m.rows != h || depth_m.type() != CV_32FC1)) {
    throw std::invalid_argument("ImageFusion: depth must be 32FC1 of the camera's size");
  }
  ImageFusionStats st;
  std::atomic<std::size_t> smoothed_total{0};
  st.pixels = static_cast<std::size_t>(w) * h;
  if (cur_.width() != w || cur_.height() != h) cur_ = core::ProbImage(w, h, static_cast<int>(C), core::ScoreKind::kProbabilities);
  core::ProbImage& out = cur_;  // every pixel is written below
  const std::vector<int> source = (has_prev_ && !depth_m.empty() && !prev_depth_.empty()) ? warpPrevious(depth_m, T_W_C) : std::vector<int>();
  std::vector<float> det(C);
  // Rows are independent here: parallel on the calling TBB arena.
  tbb::parallel_for(tbb::blocked_range<int>(0, h, 16), [&](const tbb::blocked_range<int>& rows) {
    std::size_t smoothed = 0;
    for (int v = rows.begin(); v != rows.end(); ++v) {
      for (int u = 0; u < w; ++u) {
        float* p = out.at(u, v);
        // Eq. (2) straight into probabilities (one exp per class, no round trip through logs).
        const float* sc = scores.at(u, v);
        if (scores.kind() == core::ScoreKind::kProbabilities) {
          for (std::size_t c = 0; c < C; ++c) p[c] = std::max(sc[c], 0.0f);
        } else {
          core::expShifted(sc, core::max4(sc, C), p, C);  // logits or log-probabilities alike
        }
        const float sum = core::sum4(p, C);
        if (sum > 0) {
          const float inv = 1.0f / sum;
          for (std::size_t c = 0; c < C; ++c) p[c] *= inv;
        } else {
          std::fill_n(p, C, 1.0f / static_cast<float>(C));
        }
        const std::size_t k = static_cast<std::size_t>(v) * w + u;
        if (!source.empty() && source[k] >= 0) {
          // Eq. (6): p = normalize(alpha o p_img + (1 - alpha) o p_prev).
          const float* q = prev_.data().data() + static_cast<std::size_t>(source[k]) * C;
          for (std::size_t c = 0; c < C; ++c) p[c] = alpha_[c] * p[c] + (1 - alpha_[c]) * q[c];
          const float inv = 1.0f / core::sum4(p, C);
          for (std::size_t c = 0; c < C; ++c) p[c] *= inv;
          ++smoothed;
        }
      }
    }
    smoothed_total += smoothed;
  });
  st.smoothed = smoothed_total;
  // Eq. (7): Bayes with the detections, RGB boxes directly, thermal boxes through depth.
  auto applyDetection = [C](float* p, const core::Detection2D& d, double du, double dv, float* det) {
    core::maxEntropyLog(d.class_id, detectionProbability(d, du, dv), det, C);
    float sum = 0;
    for (std::size_t c = 0; c < C; ++c) sum += (p[c] *= std::exp(det[c]));
    for (std::size_t c = 0; c < C; ++c) p[c] /= sum;
  };
  for (const auto& d : rgb_dets) {
    if (d.class_id >= C) continue;
    const int u0 = std::max(0, static_cast<int>(std::ceil(d.box.x_min - 0.5f))), u1 = std::min(w, static_cast<int>(std::ceil(d.box.x_max - 0.5f)));
    const int v0 = std::max(0, static_cast<int>(std::ceil(d.box.y_min - 0.5f))), v1 = std::min(h, static_cast<int>(std::ceil(d.box.y_max - 0.5f)));
    for (int v = v0; v < v1; ++v)
      for (int u = u0; u < u1; ++u) applyDetection(out.at(u, v), d, u, v, det.data()), ++st.rgb_detection_pixels;
  }
  if (thermal && thermal->camera && !thermal->detections.empty() && !depth_m.empty()) {
    const geometry::SE3 T_T_C = thermal->T_C_T.inverse();
    std::atomic<std::size_t> thermal_pixels{0};
    tbb::parallel_for(tbb::blocked_range<int>(0, h, 16), [&](const tbb::blocked_range<int>& rows) {
      std::vector<float> det_local(C);
      std::size_t n = 0;
      for (int v = rows.begin(); v != rows.end(); ++v) {
        const float* d = depth_m.ptr<float>(v);
        for (int u = 0; u < w; ++u) {
          if (!(d[u] > 0)) continue;
          const auto uv = thermal->camera->project(T_T_C * (rays_[static_cast<std::size_t>(v) * w + u] * d[u]));
          if (!uv) continue;
          for (const auto& td : thermal->detections) {
            if (td.class_id < C && td.box.contains(static_cast<float>(uv->x()), static_cast<float>(uv->y()))) {
              applyDetection(out.at(u, v), td, uv->x(), uv->y(), det_local.data());
              ++n;
            }
          }
        }
      }
      thermal_pixels += n;
    });
    st.thermal_detection_pixels = thermal_pixels;
  }
  std::swap(cur_, prev_);  // the fused image is the next frame's previous one: no copy
  has_prev_ = true;
  depth_m.copyTo(prev_depth_);
  prev_T_W_C_ = T_W_C;
  if (stats_out) *stats_out = st;
  return prev_;
}

}  // namespace semfuse::fusion
