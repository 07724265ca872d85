// semfuse's MCAP against independent tools (tests/mcap_node): @mcap/core reads every file
// semfuse writes and @foxglove/rosmsg2-serialization decodes every message's CDR from the
// file's own schema text; semfuse reads the files @mcap/core writes.
#include <gtest/gtest.h>

#include <cstdio>
#include <nlohmann/json.hpp>

#include "semfuse/io/mcap.hpp"
#include "semfuse/io/ros_bag_writer.hpp"
#include "test_utils/test_utils.hpp"

namespace semfuse {
namespace {

namespace fs = std::filesystem;
namespace mcap = io::mcap;
namespace ros = io::ros;

/// Runs `node SCRIPT ARG` in tests/mcap_node; its standard output. Fails the test when node
/// or the npm packages are missing (make deps installs them) or the script fails.
std::string node(const std::string& script, const fs::path& arg) {
  const fs::path dir = SEMFUSE_MCAP_NODE_DIR;
  if (!fs::exists(dir / "node_modules" / "@mcap" / "core")) {
    ADD_FAILURE() << "the npm packages are missing in " << dir << ": run `make deps` (npm ci there)";
    return {};
  }
  const std::string cmd = std::string(SEMFUSE_NODE) + " " + (dir / script).string() + " " + arg.string() + " 2>&1";
  FILE* p = ::popen(cmd.c_str(), "r");
  std::string out;
  char buf[4096];
  while (p && std::fgets(buf, sizeof buf, p)) out += buf;
  const int rc = p ? ::pclose(p) : -1;
  EXPECT_EQ(rc, 0) << cmd << "\n" << out;
  return out;
}

/// One message of every type semfuse writes, on its own topic.
void writeEveryType(const fs::path& path, mcap::Compression c) {
  mcap::Writer::Options o;
  o.compression = c;
  o.chunk_size = 2048;  // several chunks
  io::RosBagWriter bag(path, o);
  io::CloudBuilder b(io::rosHeader(5.25, "os"), 2, 3);
  const auto x = b.add("x", ros::PointField::kFloat32), t = b.add("t", ros::PointField::kUint32), l = b.add("label", ros::PointField::kUint16);
  b.allocate();
  for (std::size_t i = 0; i < 6; ++i) b.set(i, x, 0.5 * i), b.set(i, t, 1000 * i), b.set(i, l, i);
  bag.write(bag.topic<ros::PointCloud2>("/points"), b.take(), 5.25);
  cv::Mat rgb(4, 6, CV_8UC3, cv::Scalar(10, 20, 30));  // BGR
  bag.write(bag.topic<ros::Image>("/image"), io::rosImage(rgb, 5.5, "cam"), 5.5);
  bag.write(bag.topic<ros::CameraInfo>("/info"), io::rosCameraInfo({6, 4, 3.5, 3.25, 3, 2}, 5.5, "cam"), 5.5);
  ros::CompressedImage ci;
  ci.header = io::rosHeader(5.5, "cam"), ci.format = "png", ci.data = std::string("\x89PNG", 4);
  bag.write(bag.topic<ros::CompressedImage>("/image/compressed"), ci, 5.5);
  bag.write(bag.topic<ros::TFMessage>("/tf"), ros::TFMessage{{io::rosTransform(geometry::SE3::fromYawPitchRoll(0, 0, 0, {1, 2, 3}), 6, "map", "base_link")}}, 6);
  ros::Odometry odom;
  odom.header = io::rosHeader(6, "map");
  odom.child_frame_id = "base_link";
  odom.pose.position = {7, 8, 9};
  odom.pose_covariance[7] = 0.25;
  for (int i = 0; i < 40; ++i) bag.write(bag.topic<ros::Odometry>("/odom"), odom, 6 + 0.01 * i);
  ros::PoseStamped pose{io::rosHeader(6, "map"), {{1, 1, 1}, {0, 0, 0, 1}}};
  bag.write(bag.topic<ros::PoseStamped>("/pose"), pose, 6);
  ros::Detection2DArray d;
  d.header = io::rosHeader(5.5, "cam");
  ros::Detection2D det;
  det.header = d.header;
  det.results.push_back({"11", 0.75});
  det.center_x = 3, det.center_y = 2, det.size_x = 2, det.size_y = 1, det.id = "4";
  d.detections.push_back(det);
  bag.write(bag.topic<ros::Detection2DArray>("/detections"), d, 5.5);
  bag.close();
}

TEST(IndependentReader, ReadsAndDecodesEveryFileAndMessageSemfuseWrites) {
  test::TempDir dir;
  for (const auto c : {mcap::Compression::kZstd, mcap::Compression::kLz4, mcap::Compression::kNone}) {
    const fs::path p = dir / (std::string("every_") + mcap::compressionName(c) + ".mcap");
    writeEveryType(p, c);
    const std::string out = node("check.mjs", p);
    const auto j = nlohmann::json::parse(out, nullptr, false);
    ASSERT_FALSE(j.is_discarded()) << out;
    EXPECT_EQ(j.at("messages"), 47) << mcap::compressionName(c);
    const auto& t = j.at("topics");
    const auto& cloud = t.at("/points").at("first");
    EXPECT_EQ(t.at("/points").at("schema"), "sensor_msgs/msg/PointCloud2");
    EXPECT_EQ(cloud.at("header").at("stamp").at("nanosec"), 250000000);
    EXPECT_EQ(cloud.at("fields").size(), 3u);
    EXPECT_EQ(cloud.at("fields")[2].at("name"), "label");
    EXPECT_EQ(cloud.at("point_step"), 12);
    EXPECT_EQ(cloud.at("data").at("length"), 2 * 3 * 12);
    const auto& img = t.at("/image").at("first");
    EXPECT_EQ(img.at("encoding"), "rgb8");
    EXPECT_EQ(img.at("step"), 18);
    EXPECT_EQ(img.at("data").at("length"), 72);
    EXPECT_EQ(t.at("/info").at("first").at("k")[2], 3.0);
    EXPECT_EQ(t.at("/info").at("first").at("p").size(), 12u);
    EXPECT_EQ(t.at("/info").at("first").at("roi").at("do_rectify"), false);
    EXPECT_EQ(t.at("/image/compressed").at("first").at("format"), "png");
    EXPECT_EQ(t.at("/tf").at("first").at("transforms")[0].at("child_frame_id"), "base_link");
    EXPECT_EQ(t.at("/tf").at("first").at("transforms")[0].at("transform").at("translation").at("z"), 3.0);
    EXPECT_EQ(t.at("/odom").at("count"), 40);
    EXPECT_EQ(t.at("/odom").at("first").at("pose").at("pose").at("position").at("y"), 8.0);
    EXPECT_EQ(t.at("/odom").at("first").at("pose").at("covariance")[7], 0.25);
    EXPECT_EQ(t.at("/pose").at("first").at("pose").at("orientation").at("w"), 1.0);
    const auto& det = t.at("/detections").at("first").at("detections")[0];
    EXPECT_EQ(det.at("results")[0].at("hypothesis").at("class_id"), "11");
    EXPECT_EQ(det.at("results")[0].at("hypothesis").at("score"), 0.75);
    EXPECT_EQ(det.at("bbox").at("size_x"), 2.0);
    EXPECT_EQ(det.at("id"), "4");
  }
}

TEST(IndependentWriter, SemfuseReadsTheFilesOfMcapCore) {
  test::TempDir dir;
  node("write.mjs", dir.path());
  for (const char* name : {"js_zstd.mcap", "js_zstd_noindex.mcap", "js_nochunks.mcap"}) {
    const mcap::Reader r(dir / name);
    std::vector<ros::PoseStamped> poses;
    std::vector<ros::PointCloud2> clouds;
    for (const auto& e : r.messages()) {
      const std::string& topic = r.channels().at(e.channel).topic;
      if (topic == "/pose") poses.push_back(ros::decode<ros::PoseStamped>(r.read(e)));
      if (topic == "/points") clouds.push_back(ros::decode<ros::PointCloud2>(r.read(e)));
    }
    ASSERT_EQ(poses.size(), 5u) << name;
    ASSERT_EQ(clouds.size(), 1u) << name;
    EXPECT_EQ(poses[3].pose.position.y, 6.0) << name;
    EXPECT_EQ(poses[3].header.stamp.sec, 13) << name;
    EXPECT_EQ(poses[2].header.frame_id, "map");
    EXPECT_EQ(clouds[0].width, 3u);
    ASSERT_NE(clouds[0].field("z"), nullptr);
    float z2;
    std::memcpy(&z2, clouds[0].data.data() + 2 * 12 + 8, 4);
    EXPECT_EQ(z2, 9.0f);
    // Log-time order across the channels: the cloud (12.5 s) sits between poses 2 and 3.
    EXPECT_EQ(r.channels().at(r.messages()[3].channel).topic, "/points") << name;
  }
}

}  // namespace
}  // namespace semfuse
