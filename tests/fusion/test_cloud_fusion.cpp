#include <gtest/gtest.h>

#include <cmath>

#include "semfuse/core/log_prob.hpp"
#include "semfuse/fusion/cloud_fusion.hpp"
#include "test_utils/test_utils.hpp"

namespace semfuse::fusion {
namespace {

constexpr std::size_t kC = 3;

geometry::PinholeCamera camera() {
  geometry::PinholeIntrinsics k;
  k.width = 64;
  k.height = 48;
  k.fx = k.fy = 50;
  k.cx = 32;
  k.cy = 24;
  return geometry::PinholeCamera(k);
}

/// Base moving sideways (+y) at `speed` m/s; the camera looks along the base's +x.
geometry::Trajectory line(double speed) {
  geometry::Trajectory t;
  for (int k = 0; k <= 20; ++k) t.append(0.01 * k, geometry::SE3::fromYawPitchRoll(0, 0, 0, {0, speed * 0.01 * k, 0}));
  return t;
}

geometry::SE3 lookForward() {
  Eigen::Matrix3d R;
  R << 0, 0, 1, -1, 0, 0, 0, -1, 0;  // columns: camera x, y, z in the base frame
  return geometry::SE3(R, Eigen::Vector3d::Zero());
}

core::PointCloud onePoint(const Eigen::Vector3f& p_L, float dt, const std::vector<float>& lidar_p) {
  core::PointCloud c;
  c.push_back(p_L, dt, 0, 0);
  c.initLogProbs(kC);
  core::probToLog(lidar_p.data(), c.logProbs(0), kC);
  return c;
}

TEST(CloudFusion, ImageAndLidarFuseByBayesInClosedForm) {
  const auto cam = camera();
  core::ProbImage scores(64, 48, kC, core::ScoreKind::kLogits, 0.0f);
  for (int v = 0; v < 48; ++v)
    for (int u = 0; u < 64; ++u) scores.at(u, v)[0] = 1.0f, scores.at(u, v)[1] = 2.0f, scores.at(u, v)[2] = 0.0f;
  const std::vector<CameraObservation> cams = {{&cam, lookForward(), 0.0, &scores, {}}};
  core::PointCloud cloud = onePoint({5, 0, 0}, 0, {0.5f, 0.3f, 0.2f});
  const auto st = fuseCloud(cloud, kC, line(0.0), geometry::SE3(), cams, {});
  EXPECT_EQ(st.in_any_camera, 1u);
  // Eq. (2) and (3): p ~ softmax(c) o p_lidar, normalised.
  const double e[3] = {std::exp(1.0) * 0.5, std::exp(2.0) * 0.3, std::exp(0.0) * 0.2};
  const double z = e[0] + e[1] + e[2];
  for (std::size_t k = 0; k < kC; ++k) EXPECT_NEAR(std::exp(cloud.logProbs(0)[k]), e[k] / z, 1e-6);

  core::PointCloud camera_only = onePoint({5, 0, 0}, 0, {0.5f, 0.3f, 0.2f});
  CloudFusionConfig cfg;
  cfg.mode = FusionMode::kCameraOnly;
  fuseCloud(camera_only, kC, line(0.0), geometry::SE3(), cams, cfg);
  const double s = std::exp(1.0) + std::exp(2.0) + 1.0;
  EXPECT_NEAR(std::exp(camera_only.logProbs(0)[1]), std::exp(2.0) / s, 1e-6);

  core::PointCloud behind = onePoint({-5, 0, 0}, 0, {0.5f, 0.3f, 0.2f});
  std::vector<bool> seen;
  fuseCloud(behind, kC, line(0.0), geometry::SE3(), cams, {}, &seen);
  EXPECT_FALSE(seen[0]);
  EXPECT_NEAR(std::exp(behind.logProbs(0)[0]), 0.5, 1e-6);  // keeps its LiDAR distribution
}

TEST(CloudFusion, DetectionAtTheBoxCentreGivesTheScore) {
  const auto cam = camera();
  core::Detection2D det;
  det.box = {22, 14, 42, 34};  // centre (32, 24): the optical axis
  det.class_id = 2;
  det.score = 0.8f;
  EXPECT_FLOAT_EQ(detectionProbability(det, 32, 24), 0.8f);
  EXPECT_NEAR(detectionProbability(det, 42, 24), 0.8 * std::exp(-0.5), 1e-6);  // one sigma: half the width
  EXPECT_NEAR(detectionProbability(det, 32, 4), 0.8 * std::exp(-0.5 * 4.0), 1e-6);  // two sigma up
  CloudFusionConfig cfg;
  cfg.mode = FusionMode::kCameraOnly;
  core::PointCloud cloud = onePoint({5, 0, 0}, 0, {1.0f / 3, 1.0f / 3, 1.0f / 3});
  const auto st = fuseCloud(cloud, kC, line(0.0), geometry::SE3(), {{&cam, lookForward(), 0.0, nullptr, {det}}}, cfg);
  EXPECT_EQ(st.detection_updates, 1u);
  // Uniform prior times the maximum-entropy completion: p = (0.1, 0.1, 0.8).
  EXPECT_NEAR(std::exp(cloud.logProbs(0)[2]), 0.8, 1e-6);
  EXPECT_NEAR(std::exp(cloud.logProbs(0)[0]), 0.1, 1e-6);
}

TEST(CloudFusion, BilinearInterpolationByHand) {
  core::ProbImage img(2, 2, 1, core::ScoreKind::kLogits, 0.0f);
  img.at(0, 0)[0] = 0, img.at(1, 0)[0] = 10, img.at(0, 1)[0] = 20, img.at(1, 1)[0] = 30;
  float out;
  interpolateScores(img, 0.25, 0.5, &out);
  EXPECT_NEAR(out, 0.5 * (2.5 + 22.5), 1e-5);
}

TEST(CloudFusion, EachPointMovesThroughTheTrajectoryAtItsOwnStamp) {
  // The base flies sideways at 5 m/s. A world point X = (10, 0.5, 0.2) measured by the
  // LiDAR at t = 0 appears, in an image taken at t = 0.1, where the camera's pose at
  // t = 0.1 puts it (Eq. 1). Without the motion term it lands 2.5 px away.
  const auto cam = camera();
  const geometry::Trajectory traj = line(5.0);
  const Eigen::Vector3d X(10, 0.5, 0.2);
  const Eigen::Vector3f p_L = (traj.poseAt(0.0).inverse() * X).cast<float>();
  const auto expected = cam.project(lookForward().inverse() * (traj.poseAt(0.1).inverse() * X));
  const auto naive = cam.project(lookForward().inverse() * Eigen::Vector3d(p_L.cast<double>()));
  ASSERT_TRUE(expected && naive);
  EXPECT_GT((*expected - *naive).norm(), 2.0);
  // A one-pixel detection box around the expected pixel catches the point only with Eq. (1).
  core::Detection2D det;
  det.box = {static_cast<float>(expected->x() - 0.5), static_cast<float>(expected->y() - 0.5),
             static_cast<float>(expected->x() + 0.5), static_cast<float>(expected->y() + 0.5)};
  det.class_id = 1;
  det.score = 0.9f;
  CloudFusionConfig cfg;
  cfg.mode = FusionMode::kCameraOnly;
  core::PointCloud cloud = onePoint(p_L, 0.0f, {1.0f / 3, 1.0f / 3, 1.0f / 3});
  EXPECT_EQ(fuseCloud(cloud, kC, traj, geometry::SE3(), {{&cam, lookForward(), 0.1, nullptr, {det}}}, cfg).detection_updates, 1u);
  // Treating the image as taken at the point's stamp (no motion compensation) misses it.
  core::PointCloud again = onePoint(p_L, 0.0f, {1.0f / 3, 1.0f / 3, 1.0f / 3});
  EXPECT_EQ(fuseCloud(again, kC, traj, geometry::SE3(), {{&cam, lookForward(), 0.0, nullptr, {det}}}, cfg).detection_updates, 0u);
}

TEST(CloudFusion, BadInputIsNamedOrCounted) {
  const auto cam = camera();
  core::ProbImage wrong(32, 48, kC, core::ScoreKind::kLogits);
  core::PointCloud cloud = onePoint({5, 0, 0}, 0, {0.5f, 0.3f, 0.2f});
  SEMFUSE_EXPECT_THROW_WITH(fuseCloud(cloud, kC, line(0), geometry::SE3(), {{&cam, lookForward(), 0.0, &wrong, {}}}, {}),
                            "does not match the intrinsics");
  core::ProbImage channels(64, 48, 5, core::ScoreKind::kLogits);
  SEMFUSE_EXPECT_THROW_WITH(fuseCloud(cloud, kC, line(0), geometry::SE3(), {{&cam, lookForward(), 0.0, &channels, {}}}, {}),
                            "5 channels for 3 classes");
  core::PointCloud no_probs;
  no_probs.push_back({5, 0, 0}, 0, 0, 0);
  SEMFUSE_EXPECT_THROW_WITH(fuseCloud(no_probs, kC, line(0), geometry::SE3(), {}, {}), "log-probabilities");
  core::PointCloud late = onePoint({5, 0, 0}, 5.0f, {0.5f, 0.3f, 0.2f});  // past the trajectory
  late.push_back({std::nanf(""), 0, 0}, 0, 0, 0);
  late.initLogProbs(kC);
  const auto st = fuseCloud(late, kC, line(0), geometry::SE3(), {{&cam, lookForward(), 0.0, nullptr, {}}}, {});
  EXPECT_EQ(st.outside_trajectory, 1u);
  EXPECT_EQ(st.non_finite, 1u);
}

}  // namespace
}  // namespace semfuse::fusion
