// libFuzzer target: the ROS 1 bag reader and the ROS 1 message decoders on arbitrary bytes.
#include "fuzz_input.hpp"
#include "semfuse/io/ros1_bag.hpp"
#include "semfuse/io/ros_msgs.hpp"

namespace ros = semfuse::io::ros;

template <typename T>
void tryDecode(const std::string& bytes) {
  try {
    (void)ros::decodeRos1<T>(bytes);
  } catch (const std::exception&) {
  }
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = semfuse::fuzz::inputFile(data, size, ".bag");
  try {
    const semfuse::io::Ros1Bag bag(path);
    std::size_t n = 0;
    for (const auto& e : bag.messages()) {
      if (++n > 64) break;
      std::string bytes;
      try {
        bytes = bag.read(e);
      } catch (const std::exception&) {
        continue;
      }
      tryDecode<ros::PointCloud2>(bytes), tryDecode<ros::Image>(bytes), tryDecode<ros::CameraInfo>(bytes);
      tryDecode<ros::TFMessage>(bytes), tryDecode<ros::Odometry>(bytes), tryDecode<ros::PoseStamped>(bytes);
    }
  } catch (const std::exception&) {
  }
  return 0;
}
