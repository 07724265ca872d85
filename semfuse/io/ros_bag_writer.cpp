#include "semfuse/io/ros_bag_writer.hpp"

#include <opencv2/imgproc.hpp>
#include <stdexcept>

namespace semfuse::io {

RosBagWriter::RosBagWriter(const std::filesystem::path& path, mcap::Writer::Options options) : writer_(path, std::move(options)) {}

ros::Header rosHeader(double stamp_s, const std::string& frame) { return {ros::Time::fromSeconds(stamp_s), frame}; }

CloudBuilder::CloudBuilder(const ros::Header& header, std::uint32_t height, std::uint32_t width) {
  cloud_.header = header;
  cloud_.height = height;
  cloud_.width = width;
  cloud_.is_dense = false;
}

std::size_t CloudBuilder::add(const std::string& name, std::uint8_t datatype) {
  const std::size_t size = ros::PointField::size(datatype);
  // Each field aligned to its size, as PCL and the drivers lay them out.
  cloud_.point_step = static_cast<std::uint32_t>((cloud_.point_step + size - 1) / size * size);
  cloud_.fields.push_back({name, cloud_.point_step, datatype, 1});
  cloud_.point_step += static_cast<std::uint32_t>(size);
  return cloud_.fields.size() - 1;
}

void CloudBuilder::allocate() {
  cloud_.point_step = (cloud_.point_step + 3) / 4 * 4;
  cloud_.row_step = cloud_.point_step * cloud_.width;
  cloud_.data.assign(static_cast<std::size_t>(cloud_.row_step) * cloud_.height, '\0');
}

ros::Image rosImage(const cv::Mat& image, double stamp_s, const std::string& frame, bool mono16) {
  ros::Image m;
  m.header = rosHeader(stamp_s, frame);
  m.height = static_cast<std::uint32_t>(image.rows);
  m.width = static_cast<std::uint32_t>(image.cols);
  cv::Mat out;
  switch (image.type()) {
    case CV_8UC3:
      cv::cvtColor(image, out, cv::COLOR_BGR2RGB);
      m.encoding = "rgb8";
      break;
    case CV_8UC1:
      out = image;
      m.encoding = "mono8";
      break;
    case CV_16UC1:
      out = image;
      m.encoding = mono16 ? "mono16" : "16UC1";
      break;
    default: throw std::invalid_argument("rosImage: an image of type " + std::to_string(image.type()) + " (8UC3, 8UC1 or 16UC1 wanted)");
  }
  if (!out.isContinuous()) out = out.clone();
  m.step = static_cast<std::uint32_t>(out.cols * out.elemSize());
  m.data.assign(reinterpret_cast<const char*>(out.data), out.total() * out.elemSize());
  return m;
}

ros::CameraInfo rosCameraInfo(const geometry::PinholeIntrinsics& K, double stamp_s, const std::string& frame) {
  ros::CameraInfo m;
  m.header = rosHeader(stamp_s, frame);
  m.height = static_cast<std::uint32_t>(K.height);
  m.width = static_cast<std::uint32_t>(K.width);
  m.distortion_model = "plumb_bob";
  m.d = {K.k1, K.k2, K.p1, K.p2, K.k3};
  m.k = {K.fx, 0, K.cx, 0, K.fy, K.cy, 0, 0, 1};
  m.r = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  m.p = {K.fx, 0, K.cx, 0, 0, K.fy, K.cy, 0, 0, 0, 1, 0};
  return m;
}

ros::Pose rosPose(const geometry::SE3& T) {
  const auto& q = T.rotation();
  const auto& t = T.translation();
  return {{t.x(), t.y(), t.z()}, {q.x(), q.y(), q.z(), q.w()}};
}

ros::TransformStamped rosTransform(const geometry::SE3& T, double stamp_s, const std::string& parent, const std::string& child) {
  const ros::Pose p = rosPose(T);
  return {rosHeader(stamp_s, parent), child, {p.position.x, p.position.y, p.position.z}, p.orientation};
}

}  // namespace semfuse::io
