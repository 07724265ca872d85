#include <gtest/gtest.h>

#include <cmath>

#include "semfuse/io/sequence.hpp"
#include "semfuse/sim/raycaster.hpp"
#include "semfuse/sim/sensors.hpp"
#include "test_utils/test_utils.hpp"

namespace semfuse::sim {
namespace {

/// A hand-made world: a ground quad (class 0), a box (class 2) and a moving box (class 11).
World analyticWorld() {
  World w;
  w.bounds = Eigen::AlignedBox2d(Eigen::Vector2d(-100, -100), Eigen::Vector2d(100, 100));
  auto add = [&](core::ClassId cls, TriangleMesh mesh, std::optional<MotionPath> motion = {}) {
    WorldObject o;
    o.instance_id = static_cast<std::uint32_t>(w.objects.size() + 1);
    o.class_id = cls;
    o.material.reflectivity = 0.8f;
    o.mesh = std::move(mesh);
    o.motion = std::move(motion);
    w.objects.push_back(std::move(o));
  };
  add(0, makeQuad({-100, -100}, {100, 100}, 0.0f));
  TriangleMesh box = makeBox({2, 4, 3});
  box.transform(placeAt(10, 0, 0));  // faces at x = 9 and 11, y = +-2, top at z = 3
  add(2, box);
  MotionPath path;
  path.waypoints = {{0, 20}, {40, 20}};  // along +x at 2 m/s, then back
  path.speed_mps = 2.0;
  add(11, makeBox({1, 1, 1}), path);
  return w;
}

TEST(RayCaster, HitsAnalyticPrimitivesExactly) {
  const World w = analyticWorld();
  RayCaster rc(w);
  const RayHit wall = rc.intersect({{0, 0, 1}, {1, 0, 0}});
  EXPECT_NEAR(wall.distance, 9.0f, 1e-5);
  EXPECT_EQ(wall.instance_id, 2u);
  EXPECT_TRUE(wall.normal_W.isApprox(Eigen::Vector3f(-1, 0, 0), 1e-5));
  const RayHit ground = rc.intersect({{0, 0, 5}, Eigen::Vector3f(1, 0, -1).normalized()});
  EXPECT_NEAR(ground.distance, 5.0f * std::sqrt(2.0f), 1e-4);
  EXPECT_EQ(ground.instance_id, 1u);
  EXPECT_TRUE(ground.normal_W.isApprox(Eigen::Vector3f(0, 0, 1), 1e-5));
  const RayHit sky = rc.intersect({{0, 0, 5}, {0, 0, 1}});
  EXPECT_FALSE(sky.hit());
  const RayHit roof = rc.intersect({{10, 1, 10}, {0, 0, -1}});
  EXPECT_NEAR(roof.distance, 7.0f, 1e-5);
}

TEST(RayCaster, DynamicObjectsAreWhereTheTimeSays) {
  const World w = analyticWorld();
  RayCaster rc(w);
  const Ray down_at_10{{10, 20, 5}, {0, 0, -1}};
  rc.setTime(0.0);  // the box is at x = 0
  EXPECT_EQ(rc.intersect(down_at_10).instance_id, 1u);
  rc.setTime(5.0);  // 2 m/s * 5 s: the box's centre is at x = 10, top at z = 1
  const RayHit h = rc.intersect(down_at_10);
  EXPECT_EQ(h.instance_id, 3u);
  EXPECT_NEAR(h.distance, 4.0f, 1e-5);
  EXPECT_TRUE(h.normal_W.isApprox(Eigen::Vector3f(0, 0, 1), 1e-5));
  // A side face: the normal is turned with the instance (Embree reports object space).
  rc.setTime(25.0);  // 50 m along a 80 m loop: on the way back at x = 30, facing -x
  const RayHit side = rc.intersect({{20, 20, 0.5}, {1, 0, 0}});
  EXPECT_EQ(side.instance_id, 3u);
  EXPECT_NEAR(side.distance, 9.5f, 1e-4);
  EXPECT_TRUE(side.normal_W.isApprox(Eigen::Vector3f(-1, 0, 0), 1e-4)) << side.normal_W.transpose();
}

geometry::Trajectory hover(double z, double vx = 0.0, double yaw_rate = 0.0) {
  geometry::Trajectory t;
  for (int k = 0; k <= 100; ++k) {
    const double s = 0.01 * k;
    t.append(s, geometry::SE3::fromYawPitchRoll(yaw_rate * s, 0, 0, {vx * s, 0, z}));
  }
  return t;
}

TEST(LidarSim, BeamElevationsColumnTimesAndLabelsMatchTheModel) {
  const World w = analyticWorld();
  RayCaster rc(w);
  LidarModel m = LidarModel::os0_128(512);
  m.range_noise_m = 0.0;
  m.random_dropout = 0.0;
  const io::LidarStream stream = m.stream(geometry::SE3());
  const io::RangeScan scan = LidarSimulator(m).scan(rc, hover(10.0), geometry::SE3(), 0.2, 1);
  ASSERT_EQ(scan.width, 512);
  ASSERT_EQ(scan.height, 128);
  for (int c = 0; c < 512; ++c) EXPECT_NEAR(scan.column_time_s[c], 0.2 + c / (512 * 10.0), 1e-12);
  const core::PointCloud cloud = io::rangeScanToCloud(scan, stream);
  ASSERT_GT(cloud.size(), 10000u);
  std::size_t ground = 0;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const Eigen::Vector3f& p = cloud.positions[i];
    const double el = std::asin(p.z() / p.norm());
    EXPECT_NEAR(el, m.beam_elevations_deg[cloud.ring[i]] * M_PI / 180, 1e-6);
    const Eigen::Vector3f p_W = p + Eigen::Vector3f(0, 0, 10);
    if (cloud.labels[i] == 11) continue;  // the moving box, tested on its own above
    if (cloud.labels[i] == 0) {  // ground: the point lies on z = 0 (4 mm range quantum)
      ++ground;
      EXPECT_NEAR(p_W.z(), 0.0f, 0.005f);
    } else {  // the box: on its surface
      EXPECT_EQ(cloud.labels[i], 2);
      EXPECT_TRUE(p_W.x() > 8.99f && p_W.x() < 11.01f && std::abs(p_W.y()) < 2.01f && p_W.z() < 3.01f) << p_W.transpose();
    }
  }
  EXPECT_GT(ground, 5000u);
  // Upper beams see the sky: no return, no label.
  EXPECT_EQ(scan.range_m[0], 0.0f);
  EXPECT_EQ(scan.label[0], core::kUnknownClass);
}

TEST(LidarSim, ScansAreRollingAndMotionDistorted) {
  // Flying at 5 m/s and yawing: points transformed with each column's own pose land on the
  // wall (x = 9 in W); with the scan-start pose alone they miss it by up to half a metre.
  const World w = analyticWorld();
  RayCaster rc(w);
  LidarModel m = LidarModel::os0_128(1024);
  m.range_noise_m = 0.0;
  const io::LidarStream stream = m.stream(geometry::SE3());
  const geometry::Trajectory traj = hover(1.5, 5.0, 0.8);
  const io::RangeScan scan = LidarSimulator(m).scan(rc, traj, geometry::SE3(), 0.0, 2);
  const core::PointCloud cloud = io::rangeScanToCloud(scan, stream);
  const geometry::SE3 T0 = traj.poseAt(0.0);
  double worst_rolling = 0, worst_static = 0;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    if (cloud.labels[i] != 2) continue;
    // From near y = 0 and below the roof, only the box's face x = 9 is visible.
    const Eigen::Vector3f p = (traj.poseAt(cloud.pointTime(i)) * cloud.positions[i]);
    worst_rolling = std::max(worst_rolling, static_cast<double>(std::abs(p.x() - 9.0f)));
    worst_static = std::max(worst_static, static_cast<double>(std::abs((T0 * cloud.positions[i]).x() - 9.0f)));
  }
  EXPECT_LT(worst_rolling, 0.01);
  EXPECT_GT(worst_static, 0.2);
}

TEST(LidarModel, ValidateNamesTheField) {
  LidarModel m = LidarModel::os0_128();
  m.columns_per_block = 30;
  SEMFUSE_EXPECT_THROW_WITH(m.validate(), "columns_per_block");
  m = LidarModel::hdl64e();
  EXPECT_NO_THROW(m.validate());
  EXPECT_EQ(m.beam_elevations_deg.size(), 64u);
  EXPECT_DOUBLE_EQ(m.beam_elevations_deg.front(), 2.0);
  EXPECT_DOUBLE_EQ(m.beam_elevations_deg.back(), -24.9);
}

}  // namespace
}  // namespace semfuse::sim
