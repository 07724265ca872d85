#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "semfuse/geometry/pose_cache.hpp"
#include "semfuse/geometry/se3.hpp"
#include "semfuse/geometry/trajectory.hpp"
#include "test_utils/test_utils.hpp"

namespace semfuse::geometry {
namespace {

TEST(SE3, ComposesAndInvertsWithFrameNames) {
  const SE3 T_W_B = SE3::fromYawPitchRoll(M_PI / 2, 0, 0, {1, 0, 0});
  const SE3 T_B_L = SE3::fromYawPitchRoll(0, 0, 0, {0, 0, 0.5});
  const Eigen::Vector3d p_L(1, 0, 0);
  // L's x axis is B's x axis, which the base's yaw of 90 deg turns into W's y axis.
  const Eigen::Vector3d p_W = (T_W_B * T_B_L) * p_L;
  EXPECT_TRUE(p_W.isApprox(Eigen::Vector3d(1, 1, 0.5), 1e-12)) << p_W.transpose();
  EXPECT_TRUE(((T_W_B.inverse() * T_W_B) * p_L).isApprox(p_L, 1e-12));
  EXPECT_TRUE(SE3::fromMatrix4(T_W_B.matrix()).matrix().isApprox(T_W_B.matrix(), 1e-12));
}

TEST(SE3, RejectsMatricesThatAreNoRotation) {
  Eigen::Matrix<double, 3, 4> m = Eigen::Matrix<double, 3, 4>::Zero();
  m.leftCols<3>() = 2.0 * Eigen::Matrix3d::Identity();
  SEMFUSE_EXPECT_THROW_WITH(SE3::fromMatrix(m), "not a rotation");
  m.leftCols<3>() = -Eigen::Matrix3d::Identity();  // a reflection, det -1
  SEMFUSE_EXPECT_THROW_WITH(SE3::fromMatrix(m), "det");
}

TEST(Trajectory, InterpolatesBetweenSamplesAgainstHandComputedPoses) {
  Trajectory traj;
  traj.append(0.0, SE3::fromYawPitchRoll(0, 0, 0, {0, 0, 10}));
  traj.append(1.0, SE3::fromYawPitchRoll(M_PI / 2, 0, 0, {4, 2, 10}));
  traj.append(3.0, SE3::fromYawPitchRoll(M_PI / 2, 0, 0, {4, 6, 12}));
  const SE3 mid = traj.poseAt(0.5);  // halfway: yaw 45 deg, translation (2, 1, 10)
  EXPECT_TRUE(mid.translation().isApprox(Eigen::Vector3d(2, 1, 10), 1e-12));
  const Eigen::Vector3d x_axis = mid.rotation() * Eigen::Vector3d::UnitX();
  EXPECT_TRUE(x_axis.isApprox(Eigen::Vector3d(std::sqrt(0.5), std::sqrt(0.5), 0), 1e-12));
  const SE3 late = traj.poseAt(2.5);  // 3/4 of the way from t=1 to t=3
  EXPECT_TRUE(late.translation().isApprox(Eigen::Vector3d(4, 5, 11.5), 1e-12));
  EXPECT_TRUE(traj.poseAt(3.0).translation().isApprox(Eigen::Vector3d(4, 6, 12), 1e-12));
  EXPECT_TRUE(traj.poseAt(0.0).translation().isApprox(Eigen::Vector3d(0, 0, 10), 1e-12));
  // Relative motion between two stamps, the middle term of Eq. (1).
  const SE3 rel = *traj.relative(1.0, 3.0);
  EXPECT_TRUE(rel.translation().isApprox(Eigen::Vector3d(4, 0, 2), 1e-12))
      << rel.translation().transpose();
}

TEST(Trajectory, QueriesOutsideTheSpanAreErrorsNotExtrapolations) {
  Trajectory traj({{1.0, SE3()}, {2.0, SE3()}});
  SEMFUSE_EXPECT_THROW_WITH(traj.poseAt(2.5), "outside");
  SEMFUSE_EXPECT_THROW_WITH(traj.poseAt(0.999), "outside");
  EXPECT_FALSE(traj.tryPoseAt(2.0001).has_value());
  EXPECT_FALSE(traj.relative(1.5, 3.0).has_value());
  SEMFUSE_EXPECT_THROW_WITH(Trajectory().poseAt(0.0), "empty");
}

TEST(Trajectory, OutOfOrderSamplesNameTheirIndex) {
  SEMFUSE_EXPECT_THROW_WITH(Trajectory({{0.0, SE3()}, {1.0, SE3()}, {1.0, SE3()}}), "sample 2");
  Trajectory traj;
  traj.append(5.0, SE3());
  SEMFUSE_EXPECT_THROW_WITH(traj.append(4.0, SE3()), "not later");
  SEMFUSE_EXPECT_THROW_WITH(traj.append(std::nan(""), SE3()), "non-finite");
}

}  // namespace
}  // namespace semfuse::geometry

namespace semfuse::geometry {
namespace {

/// The pose cache gives every stamp its interpolated pose, in frame A, whatever the order
/// of the lookups: column-major, ring-major with gaps (where the guess of the next stamp
/// fails), shuffled; stamps outside the trajectory give null.
TEST(StampPoseCache, FindsEachStampsPoseInAnyOrder) {
  Trajectory traj;
  for (int k = 0; k <= 10; ++k) traj.append(0.01 * k, SE3::fromYawPitchRoll(0.1 * k, 0, 0, {0.5 * k, 0, 0}));
  const SE3 T_B_S = SE3::fromYawPitchRoll(0, 0.2, 0, {0, 0, 0.1}), T_A_W = SE3::fromYawPitchRoll(0.3, 0, 0, {1, 2, 3});
  std::vector<float> offsets;
  for (int c = 0; c < 64; ++c) offsets.push_back(0.0015f * c);
  offsets.push_back(0.2f);  // beyond the trajectory's end
  std::vector<std::size_t> order;
  for (int ring = 0; ring < 4; ++ring)
    for (std::size_t c = 0; c < offsets.size(); ++c) {
      if ((c * 7 + ring) % 5 != 0) order.push_back(c);  // gaps differ from ring to ring
    }
  std::mt19937 rng(2);
  std::vector<std::size_t> shuffled = order;
  std::shuffle(shuffled.begin(), shuffled.end(), rng);
  for (const auto& lookups : {order, shuffled}) {
    StampPoseCache cache(traj, T_B_S, 0.0, T_A_W);
    for (const std::size_t c : lookups) {
      const auto* T = cache.find(offsets[c]);
      const auto expected = traj.tryPoseAt(offsets[c]);
      ASSERT_EQ(T != nullptr, expected.has_value()) << c;
      if (T) {
        EXPECT_LT((*T - (T_A_W * *expected * T_B_S).matrix3x4()).cwiseAbs().maxCoeff(), 1e-12) << c;
      }
    }
  }
}

}  // namespace
}  // namespace semfuse::geometry

#include "semfuse/geometry/scan_pose_table.hpp"

namespace semfuse::geometry {
namespace {

/// The scan's pose table against the exact pose of every point: a 0.1 s scan of 1024
/// columns, the points 50 m away, flown on a curve at 5 m/s turning at 1 rad/s while
/// pitching, with trajectory samples every 10 ms (so that samples fall between the table's
/// nodes). The angular velocity jumps by up to 0.036 rad/s at a sample (its change of 3.6
/// rad/s^2 over 10 ms), which bounds the blend's error by 0.036 * 1 ms / 4 * 50 m = 0.45 mm.
TEST(ScanPoseTable, MatchesTheExactPoseOfEveryPointOfAFastScan) {
  Trajectory traj;
  for (int k = 0; k <= 100; ++k) {
    const double t = 0.01 * k, yaw = 1.0 * t, pitch = 0.3 * std::sin(3 * t);
    traj.append(t, SE3::fromYawPitchRoll(yaw, pitch, 0.1, {5 * std::sin(t), 5 * (1 - std::cos(t)), 10 + t}));
  }
  const SE3 T_B_S = SE3::fromYawPitchRoll(0.4, 0.2, -0.1, {0.1, 0, 0.2});
  core::PointCloud cloud;
  cloud.stamp_s = 0.45;
  for (int c = 0; c < 1024; ++c) {
    const float a = 2 * static_cast<float>(M_PI) * c / 1024;
    for (int ring = 0; ring < 4; ++ring)
      cloud.push_back(50.0f * Eigen::Vector3f(std::cos(a), std::sin(a), 0.1f * (ring - 2)), 1e-4f * c - 0.05f, 0, ring);
  }
  const SE3 T_A_W = (traj.poseAt(cloud.stamp_s) * T_B_S).inverse();
  const ScanPoseTable table = ScanPoseTable::forCloud(cloud, traj, T_B_S, T_A_W);
  EXPECT_EQ(table.segments(), 103);  // 102.3 ms at nodes <= 1 ms apart
  double worst = 0;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const float t = cloud.time_offset_s[i];
    ASSERT_TRUE(table.covers(t)) << i;
    const Eigen::Vector3d exact = T_A_W * traj.poseAt(cloud.stamp_s + t) * T_B_S * cloud.positions[i].cast<double>();
    const core::Float4 p = table.apply(t, cloud.positions[i].x(), cloud.positions[i].y(), cloud.positions[i].z());
    worst = std::max(worst, (Eigen::Vector3d(p[0], p[1], p[2]) - exact).norm());
  }
  EXPECT_LT(worst, 4.5e-4) << "metres, at 50 m";
  EXPECT_GT(worst, 0.0);  // a blend and float arithmetic: not the trajectory itself
}

TEST(ScanPoseTable, CoversOnlyTheTrajectorysSpan) {
  const Trajectory traj({{1.0, SE3()}, {1.05, SE3::fromYawPitchRoll(0.1, 0, 0, {1, 0, 0})}});
  const ScanPoseTable table(traj, SE3(), 1.0, SE3(), -0.02f, 0.08f);
  EXPECT_FALSE(table.covers(-0.001f));
  EXPECT_TRUE(table.covers(0.0f));
  EXPECT_FALSE(table.covers(-1e-8f));
  EXPECT_TRUE(table.covers(0.0499f));
  EXPECT_FALSE(table.covers(0.0501f));
  EXPECT_FALSE(table.covers(std::nanf("")));
  EXPECT_EQ(table.segments(), 50);
  const core::Float4 p = table.apply(0.0499f, 0, 0, 0);  // in the last segment
  EXPECT_NEAR(p[0], 0.998f, 1e-5f);
  // Nothing covered: an empty trajectory, a range beside it, an empty cloud.
  for (const ScanPoseTable& empty : {ScanPoseTable(Trajectory(), SE3(), 0, SE3(), 0, 1), ScanPoseTable(traj, SE3(), 3.0, SE3(), 0, 1),
                                     ScanPoseTable::forCloud(core::PointCloud(), traj, SE3(), SE3())}) {
    EXPECT_EQ(empty.segments(), 0);
    EXPECT_FALSE(empty.covers(0.0f));
    empty.apply(0.0f, 1, 2, 3);  // reads inside the table (the sanitizer build checks)
  }
  // Epoch-scale stamps, the scan starting and ending with the trajectory: sums that round
  // outside its span take its end poses (no error).
  const double t_epoch = 1.7e9;
  const Trajectory late({{t_epoch, SE3()}, {t_epoch + 0.1, SE3::fromYawPitchRoll(0, 0, 0, {1, 0, 0})}});
  const ScanPoseTable at_epoch(late, SE3(), t_epoch + 0.05, SE3(), -0.05f, 0.05f);
  EXPECT_NEAR(at_epoch.segments(), 100, 1);  // the epoch stamps round the span by ~1e-7 s
  // The offsets of points stamped at the trajectory's ends, as a cloud stores them.
  const float first = static_cast<float>(late.startTime() - (t_epoch + 0.05)), last = static_cast<float>(late.endTime() - (t_epoch + 0.05));
  EXPECT_TRUE(at_epoch.covers(first));
  EXPECT_TRUE(at_epoch.covers(last));
  EXPECT_NEAR(at_epoch.apply(first, 0, 0, 0)[0], 0.0f, 1e-5f);
  EXPECT_NEAR(at_epoch.apply(0.0f, 0, 0, 0)[0], 0.5f, 1e-5f);
  EXPECT_NEAR(at_epoch.apply(last, 0, 0, 0)[0], 1.0f, 1e-5f);
  // A malformed scan that spans a long flight gets wider steps, not a table of its size.
  Trajectory flight;
  for (int k = 0; k <= 1000; ++k) flight.append(k, SE3());
  EXPECT_EQ(ScanPoseTable(flight, SE3(), 0, SE3(), 0, 1000).segments(), ScanPoseTable::kMaxSegments);
}

}  // namespace
}  // namespace semfuse::geometry
