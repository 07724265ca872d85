#include "semfuse/fusion/cloud_fusion.hpp"

#include <algorithm>
#include <cmath>
#include <optional>
#include <stdexcept>
#include <string>

#include "semfuse/core/log_prob.hpp"

namespace semfuse::fusion {

void CloudFusionConfig::validate() const {
  if (!(min_depth_m > 0)) throw std::invalid_argument("CloudFusionConfig.min_depth_m: must be positive");
}

void interpolateScores(const core::ProbImage& img, double u, double v, float* out) {
  const int c = img.channels();
  const int u0 = std::clamp(static_cast<int>(std::floor(u)), 0, img.width() - 1);
  const int v0 = std::clamp(static_cast<int>(std::floor(v)), 0, img.height() - 1);
  const int u1 = std::min(u0 + 1, img.width() - 1), v1 = std::min(v0 + 1, img.height() - 1);
  const float a = static_cast<float>(std::clamp(u - u0, 0.0, 1.0)), b = static_cast<float>(std::clamp(v - v0, 0.0, 1.0));
  const float *p00 = img.at(u0, v0), *p10 = img.at(u1, v0), *p01 = img.at(u0, v1), *p11 = img.at(u1, v1);
  for (int k = 0; k < c; ++k) {
    out[k] = (1 - b) * ((1 - a) * p00[k] + a * p10[k]) + b * ((1 - a) * p01[k] + a * p11[k]);
  }
}

void scoresToLogProbs(core::ScoreKind kind, const float* s, float* out, std::size_t n) {
  switch (kind) {
    case core::ScoreKind::kLogits: core::logSoftmax(s, out, n); break;  // Eq. (2)
    case core::ScoreKind::kProbabilities: core::probToLog(s, out, n); break;
    case core::ScoreKind::kLogProbabilities:
      for (std::size_t i = 0; i < n; ++i) out[i] = s[i];
      core::normalizeLog(out, n);
      break;
  }
}

float detectionProbability(const core::Detection2D& d, double u, double v) {
  const double su = 0.5 * d.box.width(), sv = 0.5 * d.box.height();
  const double du = (u - d.box.centerX()) / su, dv = (v - d.box.centerY()) / sv;
  return static_cast<float>(d.score * std::exp(-0.5 * (du * du + dv * dv)));
}

namespace {

void checkCamera(const CameraObservation& cam, std::size_t c, std::size_t index) {
  const std::string where = "fuseCloud: camera " + std::to_string(index);
  if (!cam.camera) throw std::invalid_argument(where + " has no camera model");
  if (!cam.scores) return;
  if (cam.scores->width() != cam.camera->width() || cam.scores->height() != cam.camera->height()) {
    throw std::invalid_argument(where + ": score image " + std::to_string(cam.scores->width()) + "x" +
                                std::to_string(cam.scores->height()) + " does not match the intrinsics " +
                                std::to_string(cam.camera->width()) + "x" + std::to_string(cam.camera->height()));
  }
  if (static_cast<std::size_t>(cam.scores->channels()) != c) {
    throw std::invalid_argument(where + ": score image has " + std::to_string(cam.scores->channels()) +
                                " channels for " + std::to_string(c) + " classes");
  }
}

}  // namespace

CloudFusionStats fuseCloud(core::PointCloud& cloud, std::size_t C, const geometry::Trajectory& T_W_B,
                           const geometry::SE3& T_B_L, const std::vector<CameraObservation>& cameras,
                           const CloudFusionConfig& config, std::vector<bool>* in_camera) {
  config.validate();
  for (std::size_t i = 0; i < cameras.size(); ++i) checkCamera(cameras[i], C, i);
  CloudFusionStats st;
  st.points = cloud.size();
  if (config.mode == FusionMode::kCameraOnly) {
    cloud.initLogProbs(C);
  } else if (cloud.numClasses() != C) {
    throw std::invalid_argument("fuseCloud: the mode needs the LiDAR network's " + std::to_string(C) +
                                " log-probabilities per point; the cloud has " + std::to_string(cloud.numClasses()));
  }
  if (in_camera) in_camera->assign(cloud.size(), false);
  if (config.mode == FusionMode::kLidarOnly) return st;
  // Per camera: T_C_W(t_c) = T_C_B * T_W_B(t_c)^-1, the first half of Eq. (1).
  std::vector<std::optional<geometry::SE3>> T_C_W(cameras.size());
  for (std::size_t c = 0; c < cameras.size(); ++c) {
    if (auto T = T_W_B.tryPoseAt(cameras[c].stamp_s)) T_C_W[c] = cameras[c].T_B_C.inverse() * T->inverse();
  }
  std::vector<float> scores(C), obs(C);
  double cached_t = std::nan("");
  geometry::SE3 T_W_L;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    if (!cloud.positions[i].allFinite()) {
      ++st.non_finite;
      continue;
    }
    const double t_l = cloud.pointTime(i);
    if (t_l != cached_t) {  // points of one column share a stamp
      const auto T = T_W_B.tryPoseAt(t_l);
      if (!T) {
        ++st.outside_trajectory;
        continue;
      }
      T_W_L = *T * T_B_L;  // T_W_B(t_l) * T_B_L, the second half of Eq. (1)
      cached_t = t_l;
    }
    const Eigen::Vector3d p_W = T_W_L * Eigen::Vector3d(cloud.positions[i].cast<double>());
    bool seen = false;
    for (std::size_t c = 0; c < cameras.size(); ++c) {
      if (!T_C_W[c]) continue;
      const auto uv = cameras[c].camera->project(*T_C_W[c] * p_W, config.min_depth_m);
      if (!uv || !cameras[c].camera->inImage(*uv)) continue;
      seen = true;
      float* post = cloud.logProbs(i);
      if (cameras[c].scores) {
        interpolateScores(*cameras[c].scores, uv->x(), uv->y(), scores.data());
        scoresToLogProbs(cameras[c].scores->kind(), scores.data(), obs.data(), C);
        core::bayesUpdateLog(post, obs.data(), C);  // Eq. (3), in log space (Eq. 13, 14, 17)
      }
      for (const auto& d : cameras[c].detections) {
        if (d.class_id >= C || !d.box.contains(static_cast<float>(uv->x()), static_cast<float>(uv->y()))) continue;
        core::maxEntropyLog(d.class_id, detectionProbability(d, uv->x(), uv->y()), obs.data(), C);
        core::bayesUpdateLog(post, obs.data(), C);  // Eq. (4)
        ++st.detection_updates;
      }
    }
    if (seen) {
      ++st.in_any_camera;
      if (in_camera) (*in_camera)[i] = true;
    }
  }
  return st;
}

}  // namespace semfuse::fusion
