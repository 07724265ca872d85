// Reading a robot's bag: a 2 s MCAP of an OS0-128 (organized PointCloud2 at 10 Hz, the
// Ouster driver's fields) and an 848x480 RGB-D camera (rgb8 colour and 16UC1 depth, 30 Hz,
// with camera infos), odometry at 100 Hz; opened through its topic mapping and every scan
// and image decoded to semfuse's types, on one thread. The counter x_realtime is seconds of
// data per second of reading (the issue asks for >= 10 on one core).
#include <benchmark/benchmark.h>

#include <opencv2/core.hpp>
#include <random>

#include "semfuse/core/allocation.hpp"
#include "semfuse/io/bag_sequence.hpp"
#include "semfuse/io/ros_bag_writer.hpp"

namespace {

namespace io = semfuse::io;
namespace ros = semfuse::io::ros;
namespace fs = std::filesystem;

constexpr double kSeconds = 2.0;
constexpr int kBeams = 128, kColumns = 1024, kWidth = 848, kHeight = 480;

fs::path benchBag(io::mcap::Compression c) {
  const fs::path p = fs::temp_directory_path() / (std::string("semfuse-bench-") + (c == io::mcap::Compression::kNone ? "none" : io::mcap::compressionName(c)) + ".mcap");
  if (fs::exists(p)) return p;
  io::mcap::Writer::Options o;
  o.compression = c;
  io::RosBagWriter bag(p, o);
  bag.write(bag.topic<ros::TFMessage>("/tf_static"),
            ros::TFMessage{{io::rosTransform(semfuse::geometry::SE3(), 0, "base_link", "os_sensor"),
                            io::rosTransform(semfuse::geometry::SE3::fromYawPitchRoll(0, 0, 0, {0.1, 0, -0.1}), 0, "base_link", "camera")}},
            0);
  std::mt19937 rng(1);
  std::uniform_real_distribution<float> range(1.0f, 50.0f);
  for (int k = 0; k <= static_cast<int>(kSeconds * 100); ++k) {
    ros::Odometry odom;
    odom.header = io::rosHeader(0.01 * k, "odom");
    odom.child_frame_id = "base_link";
    odom.pose.position.x = 0.05 * k;
    bag.write(bag.topic<ros::Odometry>("/odom"), odom, 0.01 * k);
  }
  for (int s = 0; s < static_cast<int>(kSeconds * 10) - 1; ++s) {
    io::CloudBuilder b(io::rosHeader(0.1 * s, "os_sensor"), kBeams, kColumns);
    const auto x = b.add("x", ros::PointField::kFloat32), y = b.add("y", ros::PointField::kFloat32), z = b.add("z", ros::PointField::kFloat32);
    const auto in = b.add("intensity", ros::PointField::kFloat32), t = b.add("t", ros::PointField::kUint32);
    const auto refl = b.add("reflectivity", ros::PointField::kUint16), ring = b.add("ring", ros::PointField::kUint16);
    const auto amb = b.add("ambient", ros::PointField::kUint16), rng_mm = b.add("range", ros::PointField::kUint32);
    b.allocate();
    for (int v = 0; v < kBeams; ++v) {
      const double el = (45.0 - 90.0 * v / (kBeams - 1)) * M_PI / 180;
      for (int u = 0; u < kColumns; ++u) {
        const std::size_t i = static_cast<std::size_t>(v) * kColumns + u;
        b.set(i, t, 100000000ull * u / kColumns), b.set(i, ring, v);
        if ((u + v) % 10 == 0) continue;  // no return
        const double az = M_PI - (u + 0.5) * 2 * M_PI / kColumns;
        const float r = range(rng);
        b.set(i, x, r * std::cos(el) * std::cos(az)), b.set(i, y, r * std::cos(el) * std::sin(az)), b.set(i, z, r * std::sin(el));
        b.set(i, in, 100 + u % 400), b.set(i, refl, v), b.set(i, amb, u % 77), b.set(i, rng_mm, 1000 * r);
      }
    }
    bag.write(bag.topic<ros::PointCloud2>("/ouster/points"), b.take(), 0.1 * s);
  }
  cv::Mat rgb(kHeight, kWidth, CV_8UC3), depth(kHeight, kWidth, CV_16UC1);
  for (int f = 0; f < static_cast<int>(kSeconds * 30); ++f) {
    cv::randu(rgb, cv::Scalar::all(0), cv::Scalar::all(255));  // a noisy sensor: little for zstd to find
    cv::randu(depth, cv::Scalar(300), cv::Scalar(8000));
    const double t = f / 30.0;
    bag.write(bag.topic<ros::Image>("/camera/color/image_raw"), io::rosImage(rgb, t, "camera"), t);
    bag.write(bag.topic<ros::Image>("/camera/aligned_depth_to_color/image_raw"), io::rosImage(depth, t, "camera"), t);
    bag.write(bag.topic<ros::CameraInfo>("/camera/color/camera_info"), io::rosCameraInfo({kWidth, kHeight, 420, 420, 424, 240}, t, "camera"), t);
  }
  bag.close();
  return p;
}

io::BagTopics topics() {
  io::BagTopics t;
  t.odometry = "/odom";
  io::BagTopics::Lidar l;
  l.name = "os0", l.topic = "/ouster/points", l.model = "os0-128", l.width = kColumns;
  t.lidars.push_back(l);
  io::BagTopics::Camera c;
  c.name = "color", c.image = "/camera/color/image_raw", c.depth = "/camera/aligned_depth_to_color/image_raw", c.info = "/camera/color/camera_info";
  t.cameras.push_back(c);
  return t;
}

void BM_ReadBag(benchmark::State& state) {
  cv::setNumThreads(1);
  semfuse::core::keepLargeAllocationsInHeap();  // as the pipeline does: scans reuse the heap
  const auto compression = static_cast<io::mcap::Compression>(state.range(0));
  const bool crcs = state.range(1) != 0;
  const fs::path bag = benchBag(compression);
  double data_s = 0;
  std::size_t bytes = 0;
  for (auto _ : state) {
    const io::Sequence seq = io::openBag(bag, topics(), crcs);
    const auto& l = seq.manifest().lidars[0];
    for (std::size_t k = 0; k < l.stamps_s.size(); ++k) benchmark::DoNotOptimize(seq.readScan(l, k).range_m.data());
    const auto& c = seq.manifest().cameras[0];
    for (std::size_t k = 0; k < c.stamps_s.size(); ++k) {
      benchmark::DoNotOptimize(seq.readCameraImage(c, "rgb", k).data);
      benchmark::DoNotOptimize(seq.readCameraImage(c, "depth", k).data);
    }
    data_s = seq.trajectory().endTime() - seq.trajectory().startTime();
  }
  bytes = fs::file_size(bag);
  state.counters["x_realtime"] = benchmark::Counter(data_s * static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["MiB"] = static_cast<double>(bytes) / (1 << 20);
  state.SetLabel(std::string(compression == io::mcap::Compression::kNone ? "none" : io::mcap::compressionName(compression)) +
                 (crcs ? ", CRCs checked" : ", CRCs not checked"));
}
BENCHMARK(BM_ReadBag)
    ->Args({static_cast<int>(io::mcap::Compression::kNone), 1})
    ->Args({static_cast<int>(io::mcap::Compression::kNone), 0})
    ->Args({static_cast<int>(io::mcap::Compression::kLz4), 1})
    ->Args({static_cast<int>(io::mcap::Compression::kLz4), 0})
    ->Args({static_cast<int>(io::mcap::Compression::kZstd), 1})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
