#include <gtest/gtest.h>

#include "semfuse/core/log_prob.hpp"
#include "semfuse/io/file_util.hpp"
#include "semfuse/io/ply.hpp"
#include "semfuse/workflows/view.hpp"
#include "test_utils/test_utils.hpp"

namespace semfuse::workflows {
namespace {

core::PointCloud labelledCloud(double stamp, std::size_t n, std::size_t classes) {
  core::PointCloud c;
  c.stamp_s = stamp;
  for (std::size_t i = 0; i < n; ++i) c.push_back({0.5f * i, 1.0f, 0.2f * (i % 4)}, 0.0f, 0.0f, 0);
  c.initLogProbs(classes);
  for (std::size_t i = 0; i < n; ++i) core::maxEntropyLog(static_cast<core::ClassId>(i % classes), 0.7f, c.logProbs(i), classes);
  return c;
}

/// A run folder as `semfuse run` leaves it: the compact map, two clouds, the body's poses
/// and the cameras.
void writeRunFolder(const std::filesystem::path& dir, std::size_t classes = 15) {
  mapping::SemanticMap map(mapping::SemanticMapConfig{}, classes);
  map.integrate(labelledCloud(0.0, 30, classes), geometry::SE3());
  map.saveCompact(dir / "map_compact.sfmap");
  io::writePly(dir / "clouds" / "scan_000010_fused.ply", labelledCloud(1.0, 20, classes), nullptr, {true, false});
  io::writePly(dir / "clouds" / "scan_000000_fused.ply", labelledCloud(0.0, 10, classes), nullptr, {true, false});
  geometry::Trajectory poses;
  poses.append(0.0, geometry::SE3());
  poses.append(1.0, geometry::SE3(Eigen::Quaterniond::Identity(), {4, 0, 0}));
  io::writeTumTrajectory(dir / kRunTrajectoryFile, poses);
  writeViewerCameras(dir / kRunCamerasFile, {{"rgb_top", 848, 480, 420, 421, 424, 240,
                                              geometry::SE3(Eigen::Quaterniond(0, 1, 0, 0), {0.1, 0, -0.05})}});
}

TEST(View, ARunFolderGivesItsMapCloudsTrajectoryAndCameras) {
  test::TempDir dir;
  writeRunFolder(dir.path());
  const auto space = core::LabelSpace::semfuse15();
  const eval::ViewerScene scene = viewScene(dir.path(), space, {"my run", 8});
  EXPECT_EQ(scene.title, "my run");
  ASSERT_TRUE(scene.map);
  EXPECT_EQ(scene.map->positions.size(), mapping::SemanticMap::load(dir / "map_compact.sfmap").size());
  ASSERT_EQ(scene.scans.size(), 2u);
  EXPECT_EQ(scene.scans[0].name, "scan_000000_fused");  // in time order
  EXPECT_EQ(scene.scans[1].stamp_s, 1.0);               // the PLY's stamp
  EXPECT_EQ(scene.scans[1].positions.size(), 7u);       // 20 points, every 3rd for at most 8
  ASSERT_TRUE(scene.scans[1].T_W_B);
  EXPECT_NEAR(scene.scans[1].T_W_B->translation().x(), 4.0, 1e-9);
  EXPECT_EQ(scene.trajectory.size(), 2u);
  ASSERT_EQ(scene.cameras.size(), 1u);
  EXPECT_EQ(scene.cameras[0].name, "rgb_top");
  EXPECT_DOUBLE_EQ(scene.cameras[0].fy, 421);
  EXPECT_NEAR(scene.cameras[0].T_B_C.rotation().angularDistance(Eigen::Quaterniond(0, 1, 0, 0)), 0.0, 1e-9);
  if (!eval::viewerAvailable()) GTEST_FAIL() << "built without three.js";
  const auto written = writeView(dir.path(), dir / "view", space);
  EXPECT_TRUE(std::filesystem::exists(dir / "view" / "index.html"));
  EXPECT_TRUE(std::filesystem::exists(dir / "view" / "data" / "scan_000010_fused.js"));
}

TEST(View, MapsCloudsAndKittiFrameOutputs) {
  test::TempDir dir;
  writeRunFolder(dir.path());
  const auto space = core::LabelSpace::semfuse15();
  const eval::ViewerScene map = viewScene(dir / "map_compact.sfmap", space);
  EXPECT_TRUE(map.map);
  EXPECT_TRUE(map.scans.empty());
  const eval::ViewerScene ply = viewScene(dir / "clouds" / "scan_000010_fused.ply", space);
  EXPECT_FALSE(ply.map);
  ASSERT_EQ(ply.scans.size(), 1u);
  EXPECT_EQ(ply.scans[0].positions.size(), 20u);
  std::filesystem::create_directories(dir / "kitti");
  std::filesystem::copy_file(dir / "clouds" / "scan_000010_fused.ply", dir / "kitti" / "000008_cloud_fused.ply");
  const eval::ViewerScene kitti = viewScene(dir / "kitti", space);
  ASSERT_EQ(kitti.scans.size(), 1u);
  EXPECT_EQ(kitti.scans[0].name, "000008_cloud_fused");
}

TEST(View, BadInputIsNamed) {
  test::TempDir dir;
  writeRunFolder(dir.path());
  const auto space = core::LabelSpace::semfuse15();
  SEMFUSE_EXPECT_THROW_WITH(viewScene(dir / "missing.sfmap", space), "no such file");
  test::writeBytes(dir / "notes.txt", "hello");
  SEMFUSE_EXPECT_THROW_WITH(viewScene(dir / "notes.txt", space), "neither a map (.sfmap) nor a cloud (.ply)");
  std::filesystem::create_directories(dir / "empty");
  SEMFUSE_EXPECT_THROW_WITH(viewScene(dir / "empty", space), "holds no map");
  test::truncateFile(dir / "map_compact.sfmap", 30);
  SEMFUSE_EXPECT_THROW_WITH(viewScene(dir.path(), space), "map_compact.sfmap");
  test::writeBytes(dir / kRunCamerasFile, R"({"cameras": [{"name": "a", "width": 10}]})");
  SEMFUSE_EXPECT_THROW_WITH(readViewerCameras(dir / kRunCamerasFile), "camera 0");
  test::TempDir other;
  writeRunFolder(other.path(), 3);  // a map of 3 classes against semfuse15
  SEMFUSE_EXPECT_THROW_WITH(viewScene(other / "map_compact.sfmap", space), "a map of 3 classes");
}

}  // namespace
}  // namespace semfuse::workflows
