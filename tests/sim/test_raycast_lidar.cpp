#include <gtest/gtest.h>

#include <array>
#include <cmath>

#include "semfuse/io/sequence.hpp"
#include "semfuse/sim/raycaster.hpp"
#include "semfuse/sim/sensors.hpp"
#include "semfuse/sim/world_gen.hpp"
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

const core::LabelSpace& labelSpace() {
  static const core::LabelSpace s = core::LabelSpace::semfuse15();
  return s;
}

/// A wall (class 3) across the x axis at x = `x`, 40 m wide and 12 m high, of `m`.
WorldObject wallAt(std::uint32_t id, float x, const Material& m) {
  WorldObject o;
  o.instance_id = id;
  o.class_id = 3;
  o.material = m;
  o.mesh = makeBox({0.2, 40, 12});
  o.mesh.transform(placeAt(x + 0.1, 0, 0));
  return o;
}

/// The HDL-64E without random effects, or its realism only where asked.
LidarModel quietHdl64() {
  LidarModel m = LidarModel::hdl64e();
  m.range_noise_m = 0.0;
  m.random_dropout = 0.0;
  return m;
}

/// One scan of world `w` from a sensor hovering at height z.
io::RangeScan scanOf(const World& w, const LidarModel& m, double z, std::uint64_t seed) {
  RayCaster rc(w);
  return LidarSimulator(m).scan(rc, hover(z), geometry::SE3(), 0.0, seed);
}

/// The 120 m campus of seed 4, with or without lidar_realism.
World smallCampus(bool lidar_realism) {
  WorldConfig cfg = presetWorldConfig("campus", 4);
  cfg.size_m = 120;
  cfg.lidar_realism = lidar_realism;
  return generateWorld(cfg, labelSpace());
}

/// The share of returns among the rays that hit instance `id` in a scan made without drop-out.
double returnShare(const World& w, std::uint32_t id, LidarModel m, double z) {
  const io::RangeScan scan = scanOf(w, m, z, 7);
  m.detection_range_m = 1e4;  // every ray that hits comes back
  const io::RangeScan all = scanOf(w, m, z, 7);
  std::size_t hit = 0, returned = 0;
  for (std::size_t k = 0; k < all.instance.size(); ++k) {
    if (all.instance[k] != id) continue;
    ++hit;
    returned += scan.instance[k] == id;
  }
  EXPECT_GT(hit, 500u);
  return hit ? static_cast<double>(returned) / hit : 0.0;
}

TEST(Mesh, ExtrudedProfileIsClosedWithOutwardNormals) {
  // An L-shaped (star-shaped) profile: its volume by the divergence theorem is the profile's
  // area times the width, positive only if every normal points out.
  const std::vector<Eigen::Vector2f> profile = {{0, 0}, {2, 0}, {2, 1}, {1, 1}, {1, 2}, {0, 2}};
  const TriangleMesh m = makeExtrudedProfile(profile, 0.5f);
  double volume = 0;
  for (const auto& t : m.triangles) {
    volume += m.vertices[t[0]].cast<double>().dot(m.vertices[t[1]].cast<double>().cross(m.vertices[t[2]].cast<double>())) / 6.0;
  }
  EXPECT_NEAR(volume, 3.0 * 0.5, 1e-6);
  EXPECT_NEAR(m.area(), 2 * 3.0 + 8.0 * 0.5, 1e-5);  // two sides and the band (perimeter 8)
  // With realism, a car is shaped as one: a roof at 1.45 m, a hood lower than it.
  const World w = smallCampus(true);
  std::size_t cars = 0;
  for (const auto& o : w.objects) {
    if (o.kind != "moving-car") continue;
    ++cars;
    EXPECT_NEAR(o.mesh.bounds().second.z(), 1.45f, 1e-4f);
  }
  EXPECT_GT(cars, 0u);
}

TEST(LidarRealism, ABlackCarDropsMoreReturnsThanAWhiteWallAtTheSameRange) {
  // lidar_realism gives car paint a reflectivity by its colour; the generated world is
  // otherwise the same (no random numbers drawn for it).
  const World plain = smallCampus(false), real = smallCampus(true);
  ASSERT_EQ(plain.objects.size(), real.objects.size());
  float black = -1, white = -1;
  for (std::size_t i = 0; i < real.objects.size(); ++i) {
    const Material &a = plain.objects[i].material, &b = real.objects[i].material;
    EXPECT_EQ(a.color, b.color);
    if (real.objects[i].class_id != labelSpace().id("car")) {  // cars are shaped (above)
      EXPECT_EQ(plain.objects[i].mesh.vertices, real.objects[i].mesh.vertices);
    }
    if (real.objects[i].kind == "ground") {
      EXPECT_EQ(b.penetration_m, 0.0f);  // lawns stay solid
    }
    EXPECT_LT(a.remission, 0.0f);  // the presets: rho^0.7
    if (real.objects[i].class_id == labelSpace().id("road")) {
      EXPECT_NEAR(b.remission, 0.32f, 0.32f * 0.15f + 1e-6f);
      EXPECT_EQ(b.remission_zero_share, 0.034f);
    }
    if (real.objects[i].class_id != labelSpace().id("car")) continue;
    if (b.color == core::Rgb{22, 22, 22}) black = b.reflectivity;
    if (b.color == core::Rgb{222, 222, 222}) white = b.reflectivity;
  }
  EXPECT_TRUE(worldConfigFromYaml("lidar_realism: true\n", "w.yaml").lidar_realism);
  SEMFUSE_EXPECT_THROW_WITH(worldConfigFromYaml("lidar_realism: maybe\n", "w.yaml"), "field 'lidar_realism'");
  ASSERT_GT(black, 0) << "no black car in the world";
  ASSERT_GT(white, 0) << "no white car in the world";
  EXPECT_LT(black, 0.15f);
  EXPECT_GT(white, 0.65f);
  // At 60 m, the reach of Eq. "rho / r^2": a black surface loses most returns, a white one few.
  Material black_paint, white_wall;
  black_paint.reflectivity = black;
  white_wall.reflectivity = 0.8f;
  World w;
  w.objects = {wallAt(1, 60, black_paint)};
  const double black_share = returnShare(w, 1, quietHdl64(), 2.0);
  w.objects = {wallAt(1, 60, white_wall)};
  const double white_share = returnShare(w, 1, quietHdl64(), 2.0);
  EXPECT_LT(black_share, 0.5);
  EXPECT_GT(white_share, 0.9);
}

TEST(LidarRealism, WindowsLoseReturnsWallsKeepThem) {
  Material facade;
  facade.reflectivity = 0.6f;
  facade.pattern = Material::Pattern::kFacade;
  facade.window_transmission = 0.8f;
  World w;
  w.objects = {wallAt(1, 12, facade)};
  const LidarModel m = quietHdl64();
  const io::RangeScan scan = scanOf(w, m, 1.7, 3);
  Material solid = facade;
  solid.window_transmission = 0;
  w.objects = {wallAt(1, 12, solid)};
  const io::RangeScan all = scanOf(w, m, 1.7, 3);
  const geometry::SphericalProjection projection(m.projection());
  std::size_t window = 0, window_kept = 0, wall = 0, wall_kept = 0;
  const Eigen::Vector3f normal(-1, 0, 0);  // the face the sensor sees
  for (int v = 0; v < all.height; ++v) for (int u = 0; u < all.width; ++u) {
    const std::size_t k = static_cast<std::size_t>(v) * all.width + u;
    if (all.range_m[k] <= 0) continue;
    const Eigen::Vector3f p_W = projection.unproject(u, v, all.range_m[k]) + Eigen::Vector3f(0, 0, 1.7f);
    const bool kept = scan.range_m[k] > 0;
    if (facadeWindowAt(facade, p_W, normal)) {
      ++window, window_kept += kept;
    } else {
      ++wall, wall_kept += kept;
    }
  }
  ASSERT_GT(window, 300u);
  ASSERT_GT(wall, 300u);
  EXPECT_NEAR(static_cast<double>(window_kept) / window, 0.2, 0.05);
  EXPECT_EQ(wall_kept, wall);
}

TEST(LidarRealism, FoliageReturnsFromInsideTheCrown) {
  Material leaves;
  leaves.reflectivity = 0.55f;
  leaves.penetration_m = 0.3f;
  World w;
  w.objects = {wallAt(1, 10, leaves)};
  const LidarModel m = quietHdl64();
  const io::RangeScan scan = scanOf(w, m, 1.7, 5);
  const core::PointCloud cloud = io::rangeScanToCloud(scan, m.stream(geometry::SE3()));
  double depth_sum = 0;
  std::size_t n = 0, in_front = 0;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    if (cloud.labels[i] != 3) continue;
    const Eigen::Vector3f& p = cloud.positions[i];
    // The depth behind the face x = 10, along the ray.
    const double depth = (p.x() - 10.0) * p.norm() / p.x();
    in_front += depth < -0.005;  // the 4 mm range quantum
    depth_sum += depth;
    ++n;
  }
  ASSERT_GT(n, 2000u);
  EXPECT_EQ(in_front, 0u);
  EXPECT_NEAR(depth_sum / n, 0.3, 0.03);  // the exponential's mean
}

TEST(LidarRealism, MixedPixelsAppearOnlyAtDepthEdges) {
  // A pole-like box 8 m away in front of a wall at 20 m: every return between the two
  // surfaces lies next to the box's silhouette in its row.
  Material m0;
  m0.reflectivity = 0.8f;
  World w;
  w.objects = {wallAt(1, 20, m0)};
  WorldObject post;
  post.instance_id = 2;
  post.class_id = 5;
  post.material = m0;
  post.mesh = makeBox({0.5, 2, 6});
  post.mesh.transform(placeAt(8.25, 0, 0));
  w.objects.push_back(post);
  const LidarModel base = quietHdl64();
  LidarModel mixed = base.withRealism();
  mixed.mixed_pixel_probability = 1.0;
  const io::RangeScan plain = scanOf(w, base, 1.7, 9), scan = scanOf(w, mixed, 1.7, 9);
  const int W = scan.width;
  std::size_t between = 0, at_edge = 0, moved = 0;
  for (int v = 0; v < scan.height; ++v) {
    for (int c = 0; c < W; ++c) {
      const std::size_t k = static_cast<std::size_t>(v) * W + c;
      if (scan.range_m[k] != plain.range_m[k]) ++moved;
      auto jump = [&](int dc) {
        const std::size_t j = static_cast<std::size_t>(v) * W + (c + dc + W) % W;
        return plain.range_m[j] > 0 && plain.range_m[k] > 0 && std::abs(plain.range_m[j] - plain.range_m[k]) > 0.5f;
      };
      const bool edge = jump(-1) || jump(1);
      // Neither on the post (x 8..8.5, ranges of 8-9 m here) nor on the wall (20 m and beyond).
      const float r = scan.range_m[k];
      const bool mid = r > 9.5f && r < 19.5f && plain.range_m[k] > 19.5f;
      between += mid;
      at_edge += mid && edge;
      if (scan.range_m[k] != plain.range_m[k]) {
        EXPECT_TRUE(edge) << "row " << v << " column " << c;
      }
    }
  }
  EXPECT_GT(between, 20u);
  EXPECT_EQ(at_edge, between);
  EXPECT_GT(moved, between);
  // Off, the scan is the plain one; and the remission comes in KITTI's 0.01 steps (10 of the
  // stored thousandths).
  for (std::size_t k = 0; k < scan.intensity.size(); ++k) EXPECT_EQ(scan.intensity[k] % 10, 0) << k;
  EXPECT_EQ(base.mixed_pixel_probability, 0.0);
}

TEST(LidarSim, RemissionFallsWithIncidenceAsModelled) {
  // The remission response: rho^0.7 cos(i) (1 - 0.3 min(r / 60, 1)). On the flat ground seen
  // from 2 m, a point's incidence cosine is its height over its range.
  Material ground;
  ground.reflectivity = 0.5f;
  World w;
  WorldObject o;
  o.instance_id = 1;
  o.class_id = 0;
  o.material = ground;
  o.mesh = makeQuad({-100, -100}, {100, 100}, 0.0f);
  w.objects = {o};
  LidarModel m = quietHdl64();
  const io::RangeScan scan = scanOf(w, m, 2.0, 11);
  const core::PointCloud cloud = io::rangeScanToCloud(scan, m.stream(geometry::SE3()));
  ASSERT_GT(cloud.size(), 10000u);
  double worst = 0;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const double r = cloud.positions[i].norm(), cos_i = 2.0 / r;
    const double expected = std::pow(0.5, 0.7) * cos_i * (1 - 0.3 * std::min(r / 60, 1.0));
    // The noise is 0.03 (1 sigma; Irwin-Hall tails end at 3.5 sigma).
    worst = std::max(worst, std::abs(cloud.intensity[i] - expected));
  }
  EXPECT_LT(worst, 0.03 * 3.5 + 0.001);
  // With realism: a weak incidence dependence, r0 (0.8 + 0.2 cos), a material's own r0, a
  // share read as 0 and the 0.01 steps.
  o.material.remission = 0.4f;
  o.material.remission_zero_share = 0.5f;
  w.objects = {o};
  const LidarModel real = m.withRealism();
  const io::RangeScan real_scan = scanOf(w, real, 2.0, 11);
  const core::PointCloud real_cloud = io::rangeScanToCloud(real_scan, real.stream(geometry::SE3()));
  ASSERT_GT(real_cloud.size(), 10000u);
  std::size_t zeros = 0;
  double expected_zeros = 0;  // the material's half, and the sensor's range term on top
  worst = 0;
  for (std::size_t i = 0; i < real_cloud.size(); ++i) {
    const double far = 1.0 / (1.0 + std::exp(-(real_cloud.positions[i].norm() - real.remission_zero_range_m) / real.remission_zero_softness_m));
    expected_zeros += 1.0 - 0.5 * (1.0 - far);
    if (real_cloud.intensity[i] == 0) {
      ++zeros;
      continue;
    }
    const double r = real_cloud.positions[i].norm(), cos_i = 2.0 / r;
    const double expected = 0.4 * (0.8 + 0.2 * cos_i) * (1 - 0.3 * std::min(r / 60, 1.0));
    worst = std::max(worst, std::abs(real_cloud.intensity[i] - expected));
  }
  EXPECT_LT(worst, 0.03 * 3.5 + 0.005 + 0.001);
  EXPECT_NEAR(static_cast<double>(zeros) / real_cloud.size(), expected_zeros / real_cloud.size(), 0.03);
}

TEST(LidarRealism, FarReturnsReadZeroAsOftenAsFitted) {
  // A real HDL-64E reads 0 on a quarter of its returns at 30-40 m and two thirds at 40-60 m,
  // whatever the surface; lidar_realism's range term: 1 / (1 + exp(-(r - 44.5 m) / 8.3 m)).
  Material wall;
  wall.reflectivity = 0.8f;
  wall.remission = 0.4f;
  LidarModel m = quietHdl64().withRealism();
  m.detection_range_m = 1e4;  // every ray that hits comes back: the zeros alone are measured
  EXPECT_EQ(m.remission_zero_range_m, 44.5);
  std::vector<double> shares;
  for (const float x : {15.0f, 50.0f}) {
    World w;
    w.objects = {wallAt(1, x, wall)};
    const io::RangeScan scan = scanOf(w, m, 2.0, 5);
    std::size_t returns = 0, zeros = 0;
    double expected = 0;
    for (std::size_t k = 0; k < scan.instance.size(); ++k) {
      if (scan.instance[k] != 1) continue;
      ++returns;
      zeros += scan.intensity[k] == 0;
      expected += 1.0 / (1.0 + std::exp(-(scan.range_m[k] - 44.5) / 8.3));
    }
    ASSERT_GT(returns, 300u) << x << " m";
    EXPECT_NEAR(static_cast<double>(zeros) / returns, expected / returns, 0.04) << x << " m";
    shares.push_back(static_cast<double>(zeros) / returns);
  }
  EXPECT_LT(shares[0], 0.06);  // 15 m: 3 %
  EXPECT_GT(shares[1], 0.55);  // 50 m: 66 %
  // Without realism no return reads 0 on this surface; a negative range is refused.
  World w;
  w.objects = {wallAt(1, 50.0f, wall)};
  LidarModel plain = quietHdl64();
  plain.detection_range_m = 1e4;
  const io::RangeScan scan = scanOf(w, plain, 2.0, 5);
  for (std::size_t k = 0; k < scan.instance.size(); ++k) {
    if (scan.instance[k] == 1) {
      ASSERT_GT(scan.intensity[k], 0) << k;
    }
  }
  m.remission_zero_range_m = -1;
  SEMFUSE_EXPECT_THROW_WITH(m.validate(), "remission_zero_range_m");
}

TEST(LidarRealism, RemissionSpreadsOverASurfaceHalfInPatchesFixedInTheWorld) {
  // Material::remission_variation 0.3: the log of the readings on a wall spreads by 0.3
  // about the surface's value; half its variance is the world's patch field, which two scans
  // with different noise share, half changes from return to return.
  Material wall;
  wall.reflectivity = 0.8f;
  wall.remission = 0.4f;
  LidarModel m = quietHdl64();
  m.detection_range_m = 1e4;
  const auto readings = [&](float variation, std::uint64_t seed) {
    wall.remission_variation = variation;
    World w;
    w.seed = 7;
    w.objects = {wallAt(1, 10, wall)};
    const io::RangeScan scan = scanOf(w, m, 2.0, seed);
    std::vector<double> logs(scan.instance.size(), std::nan(""));
    for (std::size_t k = 0; k < scan.instance.size(); ++k) {
      // Within 11 m of the sensor: the wall's face seen within 25 deg of its normal.
      if (scan.instance[k] == 1 && scan.intensity[k] > 0 && scan.range_m[k] < 11) logs[k] = std::log(scan.intensity[k] * m.intensity_scale);
    }
    return logs;
  };
  const auto moments = [](const std::vector<double>& a, const std::vector<double>& b) {
    double n = 0, sa = 0, sb = 0, saa = 0, sbb = 0, sab = 0;
    for (std::size_t k = 0; k < a.size(); ++k) {
      if (std::isnan(a[k]) || std::isnan(b[k])) continue;
      n += 1, sa += a[k], sb += b[k], saa += a[k] * a[k], sbb += b[k] * b[k], sab += a[k] * b[k];
    }
    const double va = saa / n - sa * sa / n / n, vb = sbb / n - sb * sb / n / n;
    return std::array<double, 4>{n, std::sqrt(va), std::exp(sa / n), (sab / n - sa * sb / n / n) / std::sqrt(va * vb)};
  };
  const auto a = readings(0.3f, 1), b = readings(0.3f, 2);
  const auto [n, sd, median, corr] = moments(a, b);
  ASSERT_GT(n, 5000);
  EXPECT_NEAR(sd, 0.3, 0.04);  // with the 0.03 reading noise: 0.31
  EXPECT_NEAR(corr, 0.5, 0.1) << "the patch half is the same in both scans";
  const auto plain = readings(0.0f, 1);
  const auto [n0, sd0, median0, corr0] = moments(plain, plain);
  EXPECT_LT(sd0, 0.12);
  EXPECT_NEAR(median / median0, 1.0, 0.06) << "the surface's value stays the median";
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
  m.mixed_pixel_probability = 1.5;
  SEMFUSE_EXPECT_THROW_WITH(m.validate(), "mixed_pixel_probability");
  m = LidarModel::hdl64e();
  m.remission_step = -0.01;
  SEMFUSE_EXPECT_THROW_WITH(m.validate(), "remission_step");
}

}  // namespace
}  // namespace semfuse::sim
