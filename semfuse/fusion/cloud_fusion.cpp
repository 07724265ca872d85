#include "semfuse/fusion/cloud_fusion.hpp"

#include <algorithm>
#include <cmath>
#include <optional>
#include <stdexcept>
#include <string>
#include <unordered_map>

#include "semfuse/core/log_prob.hpp"

namespace semfuse::fusion {

void CloudFusionConfig::validate() const {
  if (!(min_depth_m > 0)) throw std::invalid_argument("CloudFusionConfig.min_depth_m: must be positive");
  if (!(seed_quantile >= 0 && seed_quantile <= 1)) throw std::invalid_argument("CloudFusionConfig.seed_quantile: must be in [0, 1]");
  if (!(tolerance_scale > 0)) throw std::invalid_argument("CloudFusionConfig.tolerance_scale: must be positive");
  if (!(lidar_line_spacing_rad > 0)) throw std::invalid_argument("CloudFusionConfig.lidar_line_spacing_rad: must be positive");
  if (!(depth_band_m > 0)) throw std::invalid_argument("CloudFusionConfig.depth_band_m: must be positive");
}

double clusterTolerance(const CloudFusionConfig& c, double seed_distance_m) {
  return c.tolerance_scale * seed_distance_m * c.lidar_line_spacing_rad;  // Eq. (5)
}

std::vector<std::size_t> clusterBox(const std::vector<BoxPoint>& pts, const CloudFusionConfig& cfg) {
  std::vector<std::size_t> out;
  if (pts.empty()) return out;
  if (cfg.clustering == BoxClustering::kNone) {
    for (std::size_t i = 0; i < pts.size(); ++i) out.push_back(i);
    return out;
  }
  // The seed: the point at the quantile of camera distance (foreground objects are near).
  std::vector<std::size_t> order(pts.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  const std::size_t q = std::min(pts.size() - 1, static_cast<std::size_t>(cfg.seed_quantile * (pts.size() - 1) + 0.5));
  std::nth_element(order.begin(), order.begin() + static_cast<std::ptrdiff_t>(q), order.end(),
                   [&](std::size_t a, std::size_t b) { return pts[a].p_C.norm() < pts[b].p_C.norm(); });
  const std::size_t seed = order[q];
  const double d_seed = pts[seed].p_C.norm();
  if (cfg.clustering == BoxClustering::kDepthBand) {
    for (std::size_t i = 0; i < pts.size(); ++i) {
      if (std::abs(pts[i].p_C.norm() - d_seed) <= cfg.depth_band_m) out.push_back(i);
    }
    return out;
  }
  // Euclidean growth with tolerance tau (Eq. 5), neighbours found in a hash grid of cells
  // of size tau: linear in the box's points.
  const double tau = clusterTolerance(cfg, d_seed);
  auto cellOf = [tau](const Eigen::Vector3d& p) { return Eigen::Vector3i((p / tau).array().floor().cast<int>()); };
  auto key = [](const Eigen::Vector3i& c) {
    return (static_cast<std::uint64_t>(c.x() + (1 << 20)) << 42) ^ (static_cast<std::uint64_t>(c.y() + (1 << 20)) << 21) ^
           static_cast<std::uint64_t>(c.z() + (1 << 20));
  };
  std::unordered_map<std::uint64_t, std::vector<std::size_t>> grid;
  for (std::size_t i = 0; i < pts.size(); ++i) grid[key(cellOf(pts[i].p_C))].push_back(i);
  std::vector<bool> taken(pts.size(), false);
  std::vector<std::size_t> frontier{seed};
  taken[seed] = true;
  while (!frontier.empty()) {
    const std::size_t i = frontier.back();
    frontier.pop_back();
    out.push_back(i);
    const Eigen::Vector3i c = cellOf(pts[i].p_C);
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dz = -1; dz <= 1; ++dz) {
          const auto it = grid.find(key(c + Eigen::Vector3i(dx, dy, dz)));
          if (it == grid.end()) continue;
          for (std::size_t j : it->second) {
            if (!taken[j] && (pts[j].p_C - pts[i].p_C).norm() <= tau) {
              taken[j] = true;
              frontier.push_back(j);
            }
          }
        }
  }
  std::sort(out.begin(), out.end());
  return out;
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
  // The LiDAR-only distributions, to reset box points outside a detection's cluster.
  const std::vector<float> lidar_only = cloud.logProbData();
  struct Seen {
    BoxPoint point;
    Eigen::Vector2d uv;
  };
  std::vector<std::vector<std::vector<Seen>>> box_points(cameras.size());
  for (std::size_t c = 0; c < cameras.size(); ++c) box_points[c].resize(cameras[c].detections.size());
  // T_W_B(t_l) * T_B_L, the second half of Eq. (1), once per distinct stamp: the points of
  // one LiDAR column share theirs, whatever order the cloud is in.
  std::unordered_map<float, std::optional<geometry::SE3>> T_W_L_at;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    if (!cloud.positions[i].allFinite()) {
      ++st.non_finite;
      continue;
    }
    auto it = T_W_L_at.find(cloud.time_offset_s[i]);
    if (it == T_W_L_at.end()) {
      const auto T = T_W_B.tryPoseAt(cloud.pointTime(i));
      it = T_W_L_at.emplace(cloud.time_offset_s[i], T ? std::optional<geometry::SE3>(*T * T_B_L) : std::nullopt).first;
    }
    if (!it->second) {
      ++st.outside_trajectory;
      continue;
    }
    const geometry::SE3& T_W_L = *it->second;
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
      for (std::size_t j = 0; j < cameras[c].detections.size(); ++j) {
        const auto& d = cameras[c].detections[j];
        if (d.class_id < C && d.box.contains(static_cast<float>(uv->x()), static_cast<float>(uv->y()))) {
          box_points[c][j].push_back({{i, *T_C_W[c] * p_W}, *uv});
        }
      }
    }
    if (seen) {
      ++st.in_any_camera;
      if (in_camera) (*in_camera)[i] = true;
    }
  }
  // Detection fusion, Eq. (4), on each box's cluster; box points outside the cluster that
  // carry the box's class are reset to their LiDAR-only distribution.
  for (std::size_t c = 0; c < cameras.size(); ++c) {
    for (std::size_t j = 0; j < cameras[c].detections.size(); ++j) {
      const auto& d = cameras[c].detections[j];
      const auto& seen_pts = box_points[c][j];
      std::vector<BoxPoint> pts;
      pts.reserve(seen_pts.size());
      for (const auto& s : seen_pts) pts.push_back(s.point);
      const std::vector<std::size_t> cluster = clusterBox(pts, config);
      std::vector<bool> in_cluster(pts.size(), false);
      for (std::size_t k : cluster) in_cluster[k] = true;
      for (std::size_t k = 0; k < pts.size(); ++k) {
        float* post = cloud.logProbs(pts[k].index);
        if (in_cluster[k]) {
          core::maxEntropyLog(d.class_id, detectionProbability(d, seen_pts[k].uv.x(), seen_pts[k].uv.y()), obs.data(), C);
          core::bayesUpdateLog(post, obs.data(), C);  // Eq. (4)
          ++st.detection_updates;
        } else if (core::argmax(post, C) == d.class_id) {
          std::copy_n(lidar_only.data() + pts[k].index * C, C, post);
          ++st.detection_resets;
        }
      }
    }
  }
  return st;
}

}  // namespace semfuse::fusion
