// MCAP reader and writer, CDR messages, bags as sequences: round trips, the spec's byte
// layout, and every kind of bad input the readers must name.
#include <gtest/gtest.h>

#include <fstream>

#include "semfuse/core/error.hpp"
#include "semfuse/io/bag_sequence.hpp"
#include "semfuse/io/file_util.hpp"
#include "semfuse/io/mcap.hpp"
#include "semfuse/io/ros_bag_writer.hpp"
#include "test_utils/test_utils.hpp"

namespace semfuse {
namespace {

namespace fs = std::filesystem;
namespace mcap = io::mcap;
namespace ros = io::ros;
using test::TempDir;

std::string bytesOf(const fs::path& p) {
  const auto b = io::readBinaryFile(p);
  return std::string(b.begin(), b.end());
}

void writeBytes(const fs::path& p, const std::string& s) { io::atomicWriteBytes(p, s.data(), s.size()); }

template <typename F>
std::string errorOf(F f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "no error";
}

/// 40 messages on two channels, interleaved and partly out of log-time order, in chunks of
/// about 1 KiB.
void writeSample(const fs::path& path, mcap::Compression c) {
  mcap::Writer::Options o;
  o.compression = c;
  o.chunk_size = 1024;
  mcap::Writer w(path, o);
  const auto s = w.addSchema("test/msg/Blob", "ros2msg", "uint8[] data\n");
  const auto a = w.addChannel(s, "/a", "cdr", {{"qos", "x"}});
  const auto b = w.addChannel(s, "/b", "cdr");
  for (int i = 0; i < 40; ++i) {
    const std::string payload(100 + i, static_cast<char>('A' + i % 26));
    const std::uint64_t t = 1000 + 10 * static_cast<std::uint64_t>(i) + (i % 7 == 3 ? 25 : 0);  // a few late ones
    w.write(i % 2 ? b : a, t, t + 1, payload.data(), payload.size());
  }
  w.close();
}

TEST(Mcap, EveryCompressionRoundTripsInLogTimeOrder) {
  TempDir dir;
  for (const auto c : {mcap::Compression::kZstd, mcap::Compression::kLz4, mcap::Compression::kNone}) {
    const fs::path p = dir / (std::string("s_") + mcap::compressionName(c) + ".mcap");
    writeSample(p, c);
    EXPECT_FALSE(fs::exists(p.string() + ".partial"));
    const std::string bytes = bytesOf(p);
    ASSERT_EQ(bytes.substr(0, 8), std::string("\x89MCAP0\r\n", 8));
    ASSERT_EQ(bytes.substr(bytes.size() - 8), std::string("\x89MCAP0\r\n", 8));
    mcap::Reader r(p);
    EXPECT_EQ(r.profile(), "ros2");
    ASSERT_EQ(r.channels().size(), 2u);
    EXPECT_EQ(r.channel("/a").metadata.at("qos"), "x");
    EXPECT_EQ(r.schemaOf(r.channel("/b")).name, "test/msg/Blob");
    ASSERT_EQ(r.messages().size(), 40u);
    std::uint64_t last = 0;
    for (const auto& e : r.messages()) {
      EXPECT_GE(e.log_time_ns, last) << mcap::compressionName(c);
      last = e.log_time_ns;
      // Recover i from the time; the payload must be that message's.
      const std::string data = r.read(e);
      ASSERT_GE(data.size(), 100u);
      const int i = static_cast<int>(data.size()) - 100;
      EXPECT_EQ(data, std::string(100 + i, static_cast<char>('A' + i % 26)));
      EXPECT_EQ(e.channel, r.channel(i % 2 ? "/b" : "/a").id);
    }
  }
}

TEST(Mcap, AWriterEndedByAnExceptionKeepsWhatItWrote) {
  // A recording cut short by an error (the writer destroyed, not closed) is a complete file
  // with every message written so far; until then only the .partial file exists.
  TempDir dir;
  const fs::path p = dir / "cut.mcap";
  try {
    mcap::Writer w(p, {});
    const auto c = w.addChannel(w.addSchema("test/msg/Blob", "ros2msg", "uint8[] data\n"), "/a", "cdr");
    for (int i = 0; i < 3; ++i) w.write(c, 10 + i, 10 + i, "abc", 3);
    EXPECT_FALSE(fs::exists(p));
    EXPECT_TRUE(fs::exists(p.string() + ".partial"));
    throw std::runtime_error("the pipeline failed");
  } catch (const std::runtime_error&) {
  }
  const mcap::Reader r(p);
  ASSERT_EQ(r.messages().size(), 3u);
  EXPECT_EQ(r.read(r.messages()[2]), "abc");
}

TEST(Mcap, TruncatedFileIsAnErrorNamingIt) {
  TempDir dir;
  writeSample(dir / "s.mcap", mcap::Compression::kZstd);
  const std::string bytes = bytesOf(dir / "s.mcap");
  writeBytes(dir / "cut.mcap", bytes.substr(0, bytes.size() / 2));
  const std::string e = errorOf([&] { mcap::Reader r(dir / "cut.mcap"); });
  EXPECT_NE(e.find("cut.mcap"), std::string::npos) << e;
  EXPECT_NE(e.find("truncated"), std::string::npos) << e;
  writeBytes(dir / "short.mcap", bytes.substr(0, 5));
  EXPECT_NE(errorOf([&] { mcap::Reader r(dir / "short.mcap"); }).find("not an MCAP file"), std::string::npos);
}

TEST(Mcap, BadCrcsAreErrorsNamingTheRecord) {
  TempDir dir;
  writeSample(dir / "s.mcap", mcap::Compression::kNone);
  std::string bytes = bytesOf(dir / "s.mcap");
  // A payload byte inside the first chunk (stored, so only its CRC can tell).
  const std::size_t at = bytes.find(std::string(100, 'A'));
  ASSERT_NE(at, std::string::npos);
  bytes[at + 50] = 'Z';
  writeBytes(dir / "crc.mcap", bytes);
  mcap::Reader r(dir / "crc.mcap");  // the index is intact
  const std::string e = errorOf([&] { r.read(r.messages().front()); });
  EXPECT_NE(e.find("CRC mismatch"), std::string::npos) << e;
  EXPECT_NE(e.find("Chunk"), std::string::npos) << e;
  // A byte of the summary.
  std::string b2 = bytesOf(dir / "s.mcap");
  const std::size_t topic = b2.rfind("/b");
  b2[topic + 1] = 'c';
  writeBytes(dir / "summary.mcap", b2);
  EXPECT_NE(errorOf([&] { mcap::Reader r2(dir / "summary.mcap"); }).find("summary CRC mismatch"), std::string::npos);
}

TEST(Mcap, MissingTopicListsThoseThereAre) {
  TempDir dir;
  writeSample(dir / "s.mcap", mcap::Compression::kLz4);
  mcap::Reader r(dir / "s.mcap");
  const std::string e = errorOf([&] { r.channel("/points"); });
  EXPECT_NE(e.find("no topic '/points' (there are: /a, /b)"), std::string::npos) << e;
}

TEST(Cdr, HeaderBytesFollowTheSpec) {
  ros::PoseStamped m;
  m.header = {{1, 2}, "ab"};
  m.pose.position = {1.5, 0, 0};
  const std::string cdr = ros::encode(m);
  // Encapsulation CDR_LE, sec, nanosec, string length 3 with its NUL, "ab\0", then padding to
  // 8 for the first float64 (offset 15 from the header's end -> 16).
  const std::string head("\x00\x01\x00\x00" "\x01\x00\x00\x00" "\x02\x00\x00\x00" "\x03\x00\x00\x00" "ab\x00" "\x00", 20);
  EXPECT_EQ(cdr.substr(0, 20), head);
  ASSERT_EQ(cdr.size(), 4u + 16u + 7u * 8u);
  double x;
  std::memcpy(&x, cdr.data() + 20, 8);
  EXPECT_EQ(x, 1.5);
  const auto back = ros::decode<ros::PoseStamped>(cdr);
  EXPECT_EQ(back.header.frame_id, "ab");
  EXPECT_EQ(back.header.stamp.nanosec, 2u);
  EXPECT_EQ(back.pose.orientation.w, 1.0);
}

TEST(Cdr, EveryMessageRoundTrips) {
  ros::CameraInfo ci = io::rosCameraInfo({848, 480, 420.5, 421.5, 424, 240}, 12.25, "cam");
  const auto ci2 = ros::decode<ros::CameraInfo>(ros::encode(ci));
  EXPECT_EQ(ci2.k, ci.k);
  EXPECT_EQ(ci2.p, ci.p);
  EXPECT_EQ(ci2.d.size(), 5u);
  EXPECT_EQ(ci2.header.stamp.seconds(), 12.25);

  ros::TFMessage tf{{io::rosTransform(geometry::SE3::fromYawPitchRoll(0.3, 0, 0, {1, 2, 3}), 1, "base_link", "lidar")}};
  const auto tf2 = ros::decode<ros::TFMessage>(ros::encode(tf));
  ASSERT_EQ(tf2.transforms.size(), 1u);
  EXPECT_EQ(tf2.transforms[0].child_frame_id, "lidar");
  EXPECT_DOUBLE_EQ(tf2.transforms[0].translation.z, 3.0);

  ros::Detection2DArray d;
  ros::Detection2D det;
  det.header.frame_id = "cam";
  det.results.push_back({"7", 0.5});
  det.center_x = 10, det.center_y = 20, det.size_x = 4, det.size_y = 6, det.id = "12";
  d.detections.push_back(det);
  const auto d2 = ros::decode<ros::Detection2DArray>(ros::encode(d));
  ASSERT_EQ(d2.detections.size(), 1u);
  EXPECT_EQ(d2.detections[0].results[0].class_id, "7");
  EXPECT_EQ(d2.detections[0].size_y, 6.0);
  EXPECT_EQ(d2.detections[0].id, "12");

  ros::Odometry o;
  o.child_frame_id = "base_link";
  o.pose.position = {4, 5, 6};
  o.twist_covariance[35] = 9;
  const auto o2 = ros::decode<ros::Odometry>(ros::encode(o));
  EXPECT_EQ(o2.pose.position.y, 5.0);
  EXPECT_EQ(o2.twist_covariance[35], 9.0);

  const cv::Mat img(3, 5, CV_16UC1, cv::Scalar(777));
  const auto im2 = ros::decode<ros::Image>(ros::encode(io::rosImage(img, 1, "t", true)));
  EXPECT_EQ(im2.encoding, "mono16");
  EXPECT_EQ(im2.step, 10u);
  EXPECT_EQ(im2.data.size(), 30u);
}

TEST(Cdr, BadMessagesAreErrorsNamingTheField) {
  ros::PointCloud2 c;
  c.width = 3;
  c.data = std::string(48, 'x');
  std::string cdr = ros::encode(c);
  EXPECT_NE(errorOf([&] { ros::decode<ros::PointCloud2>(cdr.substr(0, cdr.size() - 20)); }).find("field 'data' is cut short"), std::string::npos);
  std::string be = cdr;
  be[1] = 0x00;  // CDR_BE
  EXPECT_NE(errorOf([&] { ros::decode<ros::PointCloud2>(be); }).find("big-endian"), std::string::npos);
  EXPECT_NE(errorOf([&] { ros::decode<ros::PointCloud2>(std::string("\x00\x07\x00\x00", 4)); }).find("unknown CDR encapsulation"), std::string::npos);
  // A count that cannot fit is refused before anything is allocated.
  std::string huge = ros::encode(ros::TFMessage{});
  huge.replace(4, 4, std::string("\xff\xff\xff\x7f", 4));
  EXPECT_NE(errorOf([&] { ros::decode<ros::TFMessage>(huge); }).find("do not fit"), std::string::npos);
}

/// A minimal bag: static TF, two poses, and organized clouds of 4 beams x 8 columns.
void writeBag(const fs::path& path, bool time_field, const std::string& cloud_schema = "") {
  io::RosBagWriter bag(path);
  bag.write(bag.topic<ros::TFMessage>("/tf_static"),
            ros::TFMessage{{io::rosTransform(geometry::SE3::fromYawPitchRoll(0, 0, 0, {0, 0, 0.5}), 0, "base_link", "os")}}, 100);
  const auto odom = bag.topic<ros::Odometry>("/odom");
  for (int k = 0; k <= 10; ++k) {
    ros::Odometry o;
    o.header = io::rosHeader(100 + 0.1 * k, "map");
    o.child_frame_id = "base_link";
    o.pose.position.x = 0.1 * k;
    bag.write(odom, o, 100 + 0.1 * k);
  }
  std::uint16_t points;
  if (cloud_schema.empty()) {
    points = bag.topic<ros::PointCloud2>("/points");
  } else {
    const auto s = bag.mcap().addSchema(cloud_schema, "ros2msg", "int32 x\n");
    points = bag.mcap().addChannel(s, "/points", "cdr");
  }
  const double el[4] = {0.2, 0.1, -0.1, -0.2};
  for (int k = 0; k < 5; ++k) {
    io::CloudBuilder b(io::rosHeader(100.05 + 0.1 * k, "os"), 4, 8);
    const auto x = b.add("x", ros::PointField::kFloat32), y = b.add("y", ros::PointField::kFloat32), z = b.add("z", ros::PointField::kFloat32);
    const auto in = b.add("intensity", ros::PointField::kFloat32);
    const auto t = time_field ? b.add("t", ros::PointField::kUint32) : 0;
    b.allocate();
    for (int v = 0; v < 4; ++v) {
      for (int u = 0; u < 8; ++u) {
        const double az = M_PI - (u + 0.5) * 2 * M_PI / 8, r = 5.0 + v;
        const std::size_t i = static_cast<std::size_t>(v) * 8 + u;
        b.set(i, x, r * std::cos(el[v]) * std::cos(az)), b.set(i, y, r * std::cos(el[v]) * std::sin(az)), b.set(i, z, r * std::sin(el[v]));
        b.set(i, in, 10 * v + u);
        if (time_field) b.set(i, t, 1000000 * u);
      }
    }
    const std::string cdr = ros::encode(b.take());
    const std::uint64_t ns = ros::Time::fromSeconds(100.05 + 0.1 * k).nanoseconds();
    bag.mcap().write(points, ns, ns, cdr.data(), cdr.size());
  }
  bag.close();
}

io::BagTopics lidarOnly() {
  io::BagTopics t;
  t.odometry = "/odom";
  io::BagTopics::Lidar l;
  l.name = "os", l.topic = "/points", l.width = 8;
  t.lidars.push_back(l);
  return t;
}

TEST(Bag, OrganizedCloudsBecomeRangeScansWithBeamsTimesAndExtrinsics) {
  TempDir dir;
  writeBag(dir / "b.mcap", true);
  const io::Sequence seq = io::openBag(dir / "b.mcap", lidarOnly());
  const auto& l = seq.manifest().lidars.at(0);
  EXPECT_EQ(l.height, 4);
  ASSERT_EQ(l.beam_elevations_rad.size(), 4u);
  EXPECT_NEAR(l.beam_elevations_rad[0], 0.2, 1e-6);
  EXPECT_NEAR(l.beam_elevations_rad[3], -0.2, 1e-6);
  EXPECT_NEAR(l.T_B_S.translation().z(), 0.5, 1e-12);
  // The last scan's sweep ends at 100.55, inside the poses (100.0 .. 101.0): all five kept.
  ASSERT_EQ(l.stamps_s.size(), 5u);
  EXPECT_NEAR(l.stamps_s[2], 100.25, 1e-9);
  EXPECT_EQ(seq.trajectory().size(), 11u);
  const io::RangeScan s = seq.readScan(l, 2);
  ASSERT_EQ(s.width, 8);
  for (int v = 0; v < 4; ++v) {
    for (int u = 0; u < 8; ++u) {
      EXPECT_NEAR(s.range_m[v * 8 + u], 5.0 + v, 1e-4) << v << "," << u;
      EXPECT_EQ(s.intensity[v * 8 + u], 10 * v + u);
    }
    EXPECT_NEAR(s.column_time_s[v], 100.25 + 1e-3 * v, 1e-6);
  }
}

TEST(Bag, CloudWithoutTimeFieldTakesItsColumnTimesFromThePointOrder) {
  TempDir dir;
  writeBag(dir / "b.mcap", false);
  const io::Sequence seq = io::openBag(dir / "b.mcap", lidarOnly());
  const io::RangeScan s = seq.readScan(seq.manifest().lidars[0], 0);
  // Organized: column k of 8 at k/8 of the 0.1 s revolution.
  EXPECT_NEAR(s.column_time_s[0], 100.05, 1e-9);
  EXPECT_NEAR(s.column_time_s[4], 100.05 + 0.05, 1e-9);
}

TEST(Bag, BigEndianOrMalformedCloudsAreErrorsNamingTheField) {
  io::LidarStream l;
  l.width = 8, l.height = 1, l.beam_elevations_rad = {0.0};
  io::CloudBuilder b(io::rosHeader(1, "os"), 1, 2);
  b.add("x", ros::PointField::kFloat32), b.add("y", ros::PointField::kFloat32), b.add("z", ros::PointField::kFloat32);
  b.add("ring", ros::PointField::kUint16);
  b.allocate();
  ros::PointCloud2 c = b.take();
  c.is_bigendian = true;
  EXPECT_NE(errorOf([&] { io::cloudToRangeScan(c, l, {0}); }).find("is_bigendian is set"), std::string::npos);
  c.is_bigendian = false;
  c.data.resize(10);
  EXPECT_NE(errorOf([&] { io::cloudToRangeScan(c, l, {0}); }).find("data holds 10 bytes"), std::string::npos);
  c.data.resize(c.row_step);
  c.fields[0].datatype = 42;
  EXPECT_NE(errorOf([&] { io::cloudToRangeScan(c, l, {0}); }).find("field 'x' has unknown datatype 42"), std::string::npos);
}

TEST(Bag, BadMappingsAndBagsAreErrorsNamingTheTopic) {
  TempDir dir;
  writeBag(dir / "b.mcap", true);
  io::BagTopics t = lidarOnly();
  t.lidars[0].topic = "/ouster/points";
  std::string e = errorOf([&] { io::openBag(dir / "b.mcap", t); });
  EXPECT_NE(e.find("no topic '/ouster/points' (there are: /tf_static, /odom, /points)"), std::string::npos) << e;
  t = lidarOnly();
  t.base_frame = "body";
  e = errorOf([&] { io::openBag(dir / "b.mcap", t); });
  EXPECT_NE(e.find("is not connected to base frame 'body'"), std::string::npos) << e;
  writeBag(dir / "u.mcap", true, "foo/msg/Bar");
  e = errorOf([&] { io::openBag(dir / "u.mcap", lidarOnly()); });
  EXPECT_NE(e.find("topic '/points': schema 'foo/msg/Bar' is not sensor_msgs/msg/PointCloud2"), std::string::npos) << e;
  // The mapping file itself: an unknown key, a missing trajectory.
  io::atomicWriteText(dir / "t.yaml", "lidars:\n  - {name: os, topic: /points, widht: 8}\ntrajectory: {odometry: /odom}\n");
  e = errorOf([&] { io::readBagTopics(dir / "t.yaml"); });
  EXPECT_NE(e.find("'lidars[0].widht': not a setting here"), std::string::npos) << e;
  io::atomicWriteText(dir / "t2.yaml", "lidars:\n  - {name: os, topic: /points}\n");
  e = errorOf([&] { io::readBagTopics(dir / "t2.yaml"); });
  EXPECT_NE(e.find("needs exactly one of 'odometry', 'pose' or 'tf_world'"), std::string::npos) << e;
}

TEST(Bag, TopicMappingRoundTripsThroughItsYaml) {
  TempDir dir;
  io::BagTopics t = lidarOnly();
  t.lidars[0].beam_elevations_deg = {2, 1, -1};
  io::BagTopics::Camera c;
  c.name = "front", c.image = "/c/image", c.depth = "/c/depth", c.info = "/c/info", c.rate_hz = 30;
  t.cameras.push_back(c);
  io::writeBagTopics(dir / "t.yaml", t);
  const io::BagTopics r = io::readBagTopics(dir / "t.yaml");
  EXPECT_EQ(r.odometry, "/odom");
  EXPECT_EQ(r.lidars.at(0).beam_elevations_deg, (std::vector<double>{2, 1, -1}));
  EXPECT_EQ(r.cameras.at(0).depth, "/c/depth");
  EXPECT_EQ(r.cameras.at(0).rate_hz, 30.0);
  // The example in config/bags (docs/robot.md) stays valid.
  const io::BagTopics ex = io::readBagTopics(fs::path(SEMFUSE_CONFIG_DIR) / "bags" / "ouster_realsense.yaml");
  EXPECT_EQ(ex.lidars.at(0).topic, "/ouster/points");
  EXPECT_EQ(ex.cameras.at(1).kind, io::CameraKind::kThermal);
  EXPECT_EQ(ex.odometry, "/odometry");
}

}  // namespace
}  // namespace semfuse

namespace semfuse {
namespace {

/// A ROS 1 bag written by Debian's rosbag (tests/io/write_ros1_bag.py) in the given
/// compression; fails the test when Debian's python3-rosbag is missing (make deps).
fs::path ros1Bag(const TempDir& dir, const std::string& compression) {
  const fs::path out = dir / ("v_" + compression + ".bag");
  const std::string cmd = std::string("/usr/bin/python3 ") + SEMFUSE_TESTS_DIR + "/io/write_ros1_bag.py " + out.string() + " " + compression + " 2>&1";
  EXPECT_EQ(std::system(cmd.c_str()), 0) << cmd << " (Debian's python3-rosbag and the message packages: make deps)";
  return out;
}

io::BagTopics velodyneAndRealsense() {
  io::BagTopics t;
  t.odometry = "/odom";
  io::BagTopics::Lidar l;
  l.name = "velodyne", l.topic = "/velodyne_points", l.model = "vlp-16", l.width = 64;
  t.lidars.push_back(l);
  io::BagTopics::Camera c;
  c.name = "color", c.image = "/camera/color/image_raw", c.depth = "/camera/depth/image_rect_raw", c.info = "/camera/color/camera_info";
  t.cameras.push_back(c);
  return t;
}

TEST(Ros1Bag, BagsOfDebiansRosbagReadAsSequencesInEveryCompression) {
  TempDir dir;
  constexpr double kT0 = 1700000000.0;
  for (const char* compression : {"none", "bz2", "lz4"}) {
    const fs::path bag = ros1Bag(dir, compression);
    const auto file = io::openBagFile(bag);
    EXPECT_EQ(file->schemaOf(file->channel("/velodyne_points")).name, "sensor_msgs/PointCloud2");
    EXPECT_EQ(file->channel("/odom").message_encoding, "ros1");
    const io::Sequence seq = io::openBag(bag, velodyneAndRealsense());
    const auto& l = seq.manifest().lidars.at(0);
    ASSERT_EQ(l.height, 16) << compression;
    // Velodyne's ring 0 is the lowest beam; semfuse's row 0 the top one.
    EXPECT_NEAR(l.beam_elevations_rad.front(), 15 * M_PI / 180, 1e-5);
    EXPECT_NEAR(l.beam_elevations_rad.back(), -15 * M_PI / 180, 1e-5);
    EXPECT_NEAR(l.T_B_S.translation().z(), 0.3, 1e-12);
    ASSERT_EQ(l.stamps_s.size(), 5u);
    // The driver stamps the sweep's end and gives times from -0.1 s: the scan's stamp is its start.
    EXPECT_NEAR(l.stamps_s[2], kT0 + 0.2, 1e-5);
    const io::RangeScan s = seq.readScan(l, 2);
    for (int row = 0; row < 16; ++row) {
      const int ring = 15 - row;
      EXPECT_NEAR(s.range_m[row * 64 + 10], 4.0 + 0.1 * ring, 1e-4) << compression << " row " << row;
      EXPECT_EQ(s.intensity[row * 64 + 10], ring);
    }
    EXPECT_NEAR(s.column_time_s[32], kT0 + 0.2 + 0.05, 1e-5);
    const auto& c = seq.manifest().cameras.at(0);
    ASSERT_EQ(c.stamps_s.size(), 6u);
    EXPECT_EQ(c.intrinsics.fx, 5.0);
    EXPECT_FALSE(c.has_ground_truth);
    EXPECT_NEAR(c.rate_hz, 1 / 0.15, 1e-4);  // stamps in ns at 1.7e9 s
    const cv::Mat rgb = seq.readCameraImage(c, "rgb", 3), depth = seq.readCameraImage(c, "depth", 3);
    EXPECT_EQ(rgb.at<cv::Vec3b>(1, 1), cv::Vec3b(30, 20, 10));  // rgb8 -> BGR
    EXPECT_EQ(depth.at<std::uint16_t>(2, 2), 1503);
    // The optical frame in base_link: +z (viewing) along the base's +x.
    EXPECT_NEAR((c.T_B_S.rotationMatrix() * Eigen::Vector3d::UnitZ() - Eigen::Vector3d::UnitX()).norm(), 0.0, 1e-9);
    EXPECT_NEAR(seq.trajectory().poseAt(kT0 + 0.5).translation().x(), 0.25, 1e-9);
    EXPECT_NE(errorOf([&] { seq.readCameraImage(c, "label", 0); }).find("camera 'color' has no 'label' images"), std::string::npos);
  }
}

TEST(Ros1Bag, BrokenBagsAreErrorsNamingTheFile) {
  TempDir dir;
  const fs::path bag = ros1Bag(dir, "bz2");
  const std::string bytes = bytesOf(bag);
  writeBytes(dir / "cut.bag", bytes.substr(0, bytes.size() - 300));
  std::string e = errorOf([&] { io::openBagFile(dir / "cut.bag"); });
  EXPECT_NE(e.find("cut.bag"), std::string::npos) << e;
  EXPECT_NE(e.find("truncated"), std::string::npos) << e;
  // A recording that was not closed has index_pos 0.
  std::string open = bytes;
  const std::size_t at = open.find("index_pos=");
  ASSERT_NE(at, std::string::npos);
  open.replace(at + 10, 8, std::string(8, '\0'));
  writeBytes(dir / "open.bag", open);
  EXPECT_NE(errorOf([&] { io::openBagFile(dir / "open.bag"); }).find("not indexed"), std::string::npos);
  writeBytes(dir / "neither.bag", "#ROSBAG V1.2\n");
  EXPECT_NE(errorOf([&] { io::openBagFile(dir / "neither.bag"); }).find("neither an MCAP file nor a ROS 1 bag"), std::string::npos);
}

}  // namespace
}  // namespace semfuse
