#include <gtest/gtest.h>

#include <cmath>

#include "semfuse/core/log_prob.hpp"
#include "semfuse/fusion/cloud_fusion.hpp"
#include "test_utils/test_utils.hpp"

namespace semfuse::fusion {
namespace {

constexpr std::size_t kC = 3;

/// An undistorted camera of the given size and focal length, principal point (cx, cy).
geometry::PinholeCamera camera(int w = 64, int h = 48, double f = 50, double cx = 32, double cy = 24) {
  geometry::PinholeIntrinsics k;
  k.width = w;
  k.height = h;
  k.fx = k.fy = f;
  k.cx = cx;
  k.cy = cy;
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
  // A camera frame the trajectory does not cover is skipped and counted; points keep theirs.
  core::PointCloud early = onePoint({5, 0, 0}, 0.0f, {0.5f, 0.3f, 0.2f});
  const auto st2 = fuseCloud(early, kC, line(0), geometry::SE3(), {{&cam, lookForward(), -3.0, nullptr, {}}}, {});
  EXPECT_EQ(st2.cameras_outside_trajectory, 1u);
  // A detection of a class outside the label space is skipped and counted.
  core::Detection2D alien;
  alien.box = {0, 0, 64, 48};
  alien.class_id = 200;
  alien.score = 0.9f;
  core::PointCloud one = onePoint({5, 0, 0}, 0.0f, {0.5f, 0.3f, 0.2f});
  const auto st3 = fuseCloud(one, kC, line(0), geometry::SE3(), {{&cam, lookForward(), 0.0, nullptr, {alien}}}, {});
  EXPECT_EQ(st3.unknown_class_detections, 1u);
  EXPECT_EQ(st3.detection_updates, 0u);
  EXPECT_EQ(st2.in_any_camera, 0u);
  EXPECT_NEAR(std::exp(early.logProbs(0)[0]), 0.5, 1e-6);
}

}  // namespace
}  // namespace semfuse::fusion

namespace semfuse::fusion {
namespace {

/// A person (0.6 x 1.8 m) at `d` m in front of a wall 4 m behind, in the camera frame,
/// sampled at the LiDAR's spacing at that range. Person points first.
std::vector<BoxPoint> personBeforeWall(double d, std::size_t* persons) {
  std::vector<BoxPoint> pts;
  const double step = d * M_PI / 2 / 128;  // the OS0-128's line spacing at range d
  for (double x = -0.3; x <= 0.3; x += step / 2)
    for (double y = -0.9; y <= 0.9; y += step / 2) pts.push_back({pts.size(), {x, y, d}});
  *persons = pts.size();
  for (double x = -1.5; x <= 1.5; x += step)
    for (double y = -1.5; y <= 1.5; y += step) pts.push_back({pts.size(), {x * (d + 4) / d, y * (d + 4) / d, d + 4}});
  return pts;
}

TEST(BoxClustering, ToleranceFollowsEq5AndScalesWithDistance) {
  const CloudFusionConfig cfg;
  EXPECT_NEAR(clusterTolerance(cfg, 10.0), 1.5 * 10.0 * M_PI / 256, 1e-12);
  for (double d : {5.0, 10.0, 20.0}) {
    std::size_t persons = 0;
    const auto pts = personBeforeWall(d, &persons);
    ASSERT_GT(persons, pts.size() / 4) << "the person must hold the 25 % quantile";
    const auto cluster = clusterBox(pts, cfg);
    ASSERT_EQ(cluster.size(), persons) << "at " << d << " m";
    for (std::size_t k : cluster) EXPECT_LT(k, persons);
    // A fixed tolerance tuned for 5 m breaks the person apart at 20 m.
    if (d == 20.0) {
      CloudFusionConfig fixed = cfg;
      fixed.lidar_line_spacing_rad = cfg.lidar_line_spacing_rad / 4;
      EXPECT_LT(clusterBox(pts, fixed).size(), persons);
    }
  }
  CloudFusionConfig band = cfg;
  band.clustering = BoxClustering::kDepthBand;
  std::size_t persons = 0;
  EXPECT_EQ(clusterBox(personBeforeWall(10.0, &persons), band).size(), persons);
  band.clustering = BoxClustering::kNone;
  EXPECT_EQ(clusterBox(personBeforeWall(10.0, &persons), band).size(), personBeforeWall(10.0, &persons).size());
}

TEST(BoxClustering, OnlyTheClusterGetsTheDetectionAndBleedingIsReset) {
  // The camera looks along the base's +x; the scene of the test above, in the LiDAR frame.
  const geometry::PinholeCamera cam = camera(640, 480, 400, 319.5, 239.5);
  std::size_t persons = 0;
  const auto pts = personBeforeWall(10.0, &persons);
  core::PointCloud cloud;
  for (const auto& p : pts) cloud.push_back(Eigen::Vector3f(p.p_C.z(), -p.p_C.x(), -p.p_C.y()), 0, 0, 0);
  cloud.initLogProbs(kC);
  const float lidar[3] = {0.7f, 0.2f, 0.1f};  // the LiDAR network sees "class 0" everywhere
  for (std::size_t i = 0; i < cloud.size(); ++i) core::probToLog(lidar, cloud.logProbs(i), kC);
  const core::PointCloud start = cloud;
  // The image segmentation bleeds the person (class 2) over the wall inside the box.
  core::ProbImage scores(640, 480, kC, core::ScoreKind::kProbabilities, 0.0f);
  for (int v = 0; v < 480; ++v)
    for (int u = 0; u < 640; ++u) scores.at(u, v)[0] = 0.05f, scores.at(u, v)[1] = 0.05f, scores.at(u, v)[2] = 0.9f;
  core::Detection2D det;
  det.box = {0, 0, 640, 480};
  det.class_id = 2;
  det.score = 0.9f;
  const std::vector<CameraObservation> cams = {{&cam, lookForward(), 0.0, &scores, {det}}};
  const auto st = fuseCloud(cloud, kC, line(0.0), geometry::SE3(), cams, {});
  EXPECT_EQ(st.detection_updates, persons);
  EXPECT_EQ(st.detection_resets, pts.size() - persons);
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const auto cls = core::argmax(cloud.logProbs(i), kC);
    if (i < persons) {
      EXPECT_EQ(cls, 2) << "person point " << i;
    } else {
      EXPECT_EQ(cls, 0) << "wall point " << i;
      EXPECT_FLOAT_EQ(cloud.logProbs(i)[0], start.logProbs(i)[0]);  // back to LiDAR-only
    }
  }
  // Without clustering the whole box becomes a person.
  core::PointCloud naive = start;
  CloudFusionConfig none;
  none.clustering = BoxClustering::kNone;
  fuseCloud(naive, kC, line(0.0), geometry::SE3(), cams, none);
  EXPECT_EQ(core::argmax(naive.logProbs(pts.size() - 1), kC), 2);
}

}  // namespace
}  // namespace semfuse::fusion
