// Virtual scans of an aggregated labelled cloud (paper Sec. 3.5): the z-buffer,
// the range limit and the dynamic window.
#include <gtest/gtest.h>

#include <cmath>

#include "semfuse/labelprop/virtual_scan.hpp"
#include "test_utils/test_utils.hpp"

namespace semfuse::labelprop {
namespace {

const core::LabelSpace& space() {
  static const core::LabelSpace s = core::LabelSpace::semfuse15();
  return s;
}

geometry::SphericalProjectionConfig os0() {
  geometry::SphericalProjectionConfig p;
  p.width = 1024;
  p.height = 128;
  p.fov_up_rad = p.fov_down_rad = M_PI / 4;
  return p;
}

core::PointCloud labelled(const std::vector<Eigen::Vector3f>& pts, core::ClassId label) {
  core::PointCloud c;
  for (const auto& p : pts) {
    c.push_back(p, 0, 7.0f, 0);
    c.labels.push_back(label);
  }
  return c;
}

TEST(VirtualScan, KeepsTheClosestPointPerPixelWithinTheRangeLimit) {
  const core::ClassId building = space().id("building"), pole = space().id("pole"), road = space().id("road");
  CloudAggregator agg(space(), 0.05);
  // Along one ray from the virtual sensor at (0, 0, 10): a pole at 5 m in front of a
  // building at 10 m; a road point 60 m away, beyond the 50 m limit.
  agg.add(labelled({{10, 0, 10}}, building), 0);
  agg.add(labelled({{5, 0, 10}}, pole), 0);
  agg.add(labelled({{60, 0, 10}}, road), 0);
  const geometry::SE3 T_W_L = geometry::SE3::fromYawPitchRoll(0, 0, 0, {0, 0, 10});
  const core::PointCloud scan = renderVirtualScan(agg.cloud(), space(), T_W_L, 0, os0(), VirtualScanConfig{});
  ASSERT_EQ(scan.size(), 1u);  // the building is hidden, the road too far
  EXPECT_EQ(scan.labels[0], pole);
  EXPECT_NEAR(scan.positions[0].x(), 5.0f, 1e-4f);
  EXPECT_NEAR(scan.positions[0].z(), 0.0f, 1e-4f);  // in the virtual sensor's frame
  EXPECT_EQ(scan.intensity[0], 7.0f);
  // Rotated sensor: the point is seen where the rotation puts it.
  const geometry::SE3 T_yaw = geometry::SE3::fromYawPitchRoll(M_PI / 2, 0, 0, {0, 0, 10});
  const core::PointCloud turned = renderVirtualScan(agg.cloud(), space(), T_yaw, 0, os0(), VirtualScanConfig{});
  ASSERT_EQ(turned.size(), 1u);
  EXPECT_NEAR(turned.positions[0].y(), -5.0f, 1e-4f);
}

TEST(VirtualScan, DynamicPointsComeOnlyFromTheScansAroundThePosition) {
  const core::ClassId person = space().id("person"), building = space().id("building");
  CloudAggregator agg(space(), 0.05);
  // A person walking: at x = 5 in scan 0 and at x = 8 in scan 10 (different pixels: the
  // same direction, but only the window decides); a static wall seen in every scan, thinned.
  for (std::uint32_t s = 0; s <= 10; ++s) agg.add(labelled({{0, 12, 10}, {0, 12.01f, 10}}, building), s);
  agg.add(labelled({{5, 0, 10}}, person), 0);
  agg.add(labelled({{8, 1, 10}}, person), 10);
  EXPECT_EQ(agg.cloud().size(), 3u);  // the wall once (one 5 cm cell), both persons
  const geometry::SE3 T_W_L = geometry::SE3::fromYawPitchRoll(0, 0, 0, {0, 0, 10});
  const auto count = [&](std::uint32_t scan, std::size_t window) {
    VirtualScanConfig cfg;
    cfg.dynamic_window = window;
    const core::PointCloud c = renderVirtualScan(agg.cloud(), space(), T_W_L, scan, os0(), cfg);
    std::size_t persons = 0, walls = 0;
    for (const auto l : c.labels) (l == person ? persons : walls) += 1;
    EXPECT_EQ(walls, 1u) << "scan " << scan;  // static points from every scan
    return persons;
  };
  EXPECT_EQ(count(0, 2), 1u);   // the scan-0 person
  EXPECT_EQ(count(2, 2), 1u);   // still within +-2
  EXPECT_EQ(count(3, 2), 0u);   // neither
  EXPECT_EQ(count(5, 5), 2u);   // a window of 5 takes both (the trail the paper avoids)
  EXPECT_EQ(count(9, 2), 1u);   // the scan-10 person
  VirtualScanConfig bad;
  bad.max_range_m = 0;
  SEMFUSE_EXPECT_THROW_WITH(renderVirtualScan(agg.cloud(), space(), T_W_L, 0, os0(), bad), "max_range_m");
}

}  // namespace
}  // namespace semfuse::labelprop
