// libFuzzer target: the MCAP reader and the ROS 2 CDR decoders on arbitrary bytes. Any input
// may be rejected with an exception; none may crash, hang, leak or read out of bounds.
#include "fuzz_input.hpp"
#include "semfuse/io/mcap.hpp"
#include "semfuse/io/ros_msgs.hpp"

namespace ros = semfuse::io::ros;

template <typename T>
void tryDecode(const std::string& bytes) {
  try {
    (void)ros::decode<T>(bytes);
  } catch (const std::exception&) {
  }
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = semfuse::fuzz::inputFile(data, size, ".mcap");
  try {
    const semfuse::io::mcap::Reader r(path);
    std::size_t n = 0;
    for (const auto& e : r.messages()) {
      if (++n > 64) break;
      std::string bytes;
      try {
        bytes = r.read(e);
      } catch (const std::exception&) {
        continue;
      }
      tryDecode<ros::PointCloud2>(bytes), tryDecode<ros::Image>(bytes), tryDecode<ros::CompressedImage>(bytes);
      tryDecode<ros::CameraInfo>(bytes), tryDecode<ros::TFMessage>(bytes), tryDecode<ros::Odometry>(bytes);
      tryDecode<ros::PoseStamped>(bytes), tryDecode<ros::Detection2DArray>(bytes);
    }
  } catch (const std::exception&) {
  }
  return 0;
}
