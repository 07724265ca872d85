// Uses the installed semfuse package: exits 0 only when the pieces work together.
#include <cmath>
#include <iostream>

#include "semfuse/core/label_space.hpp"
#include "semfuse/core/log_prob.hpp"
#include "semfuse/fusion/cloud_fusion.hpp"
#include "semfuse/geometry/spherical_projection.hpp"
#include "semfuse/mapping/semantic_map.hpp"

int main() {
  const auto space = semfuse::core::LabelSpace::semfuse15();
  float prior[2] = {std::log(0.9f), std::log(0.1f)};
  const float obs[2] = {std::log(0.2f), std::log(0.8f)};
  semfuse::core::bayesUpdateLog(prior, obs, 2);
  const semfuse::geometry::SphericalProjection proj;
  const auto px = proj.pixelOf({10.0f, 0.0f, 0.0f});
  // A point with a LiDAR distribution, fused with nothing (LiDAR-only), into the map.
  semfuse::core::PointCloud cloud;
  cloud.push_back({1.0f, 2.0f, 3.0f}, 0.0f, 0.0f, 0);
  cloud.initLogProbs(space.size());
  cloud.logProbs(0)[space.id("car")] = 0.0f;
  semfuse::core::normalizeLog(cloud.logProbs(0), space.size());
  semfuse::geometry::Trajectory still;
  still.append(0.0, semfuse::geometry::SE3());
  still.append(1.0, semfuse::geometry::SE3());
  semfuse::fusion::CloudFusionConfig lidar_only;
  lidar_only.mode = semfuse::fusion::FusionMode::kLidarOnly;
  semfuse::fusion::fuseCloud(cloud, space.size(), still, semfuse::geometry::SE3(), {}, lidar_only);
  semfuse::mapping::SemanticMap map({}, space.size());
  map.integrate(cloud, semfuse::geometry::SE3());
  const auto voxel = map.at({1.0, 2.0, 3.0});
  const bool ok = space.size() == 15 && std::abs(std::exp(prior[0]) - 0.18f / 0.26f) < 1e-5f &&
                  px && px->u == 512 && px->v == 64 && voxel && voxel->label == space.id("car");
  std::cout << "semfuse package consumer: " << (ok ? "ok" : "FAILED") << "\n";
  return ok ? 0 : 1;
}
