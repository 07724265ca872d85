#pragma once
/// Writing ROS 2 bags: typed topics over an MCAP writer, and the conversions from semfuse's
/// types to the messages (clouds, images, camera infos, transforms) that export-bag and the
/// pipeline's recorder share.

#include <map>
#include <opencv2/core.hpp>
#include <string>

#include "semfuse/core/point_cloud.hpp"
#include "semfuse/geometry/pinhole_camera.hpp"
#include "semfuse/geometry/se3.hpp"
#include "semfuse/io/mcap.hpp"
#include "semfuse/io/ros_msgs.hpp"

namespace semfuse::io {

class RosBagWriter {
 public:
  explicit RosBagWriter(const std::filesystem::path& path, mcap::Writer::Options options = {});
  /// The channel of a topic of message type T (its schema added once per type).
  template <typename T>
  std::uint16_t topic(const std::string& name) {
    const std::string schema = ros::Schema<T>::name;
    auto s = schemas_.find(schema);
    if (s == schemas_.end()) s = schemas_.emplace(schema, writer_.addSchema(schema, "ros2msg", ros::Schema<T>::text)).first;
    const auto c = channels_.find(name);
    if (c != channels_.end()) return c->second;
    return channels_[name] = writer_.addChannel(s->second, name, "cdr");
  }
  /// Writes a message with log and publish time = stamp_s (thread-safe).
  template <typename T>
  void write(std::uint16_t channel, const T& message, double stamp_s) {
    const std::string cdr = ros::encode(message);
    const std::uint64_t ns = ros::Time::fromSeconds(std::max(0.0, stamp_s)).nanoseconds();
    writer_.write(channel, ns, ns, cdr.data(), cdr.size());
  }
  void close() { writer_.close(); }
  mcap::Writer& mcap() { return writer_; }

 private:
  mcap::Writer writer_;
  std::map<std::string, std::uint16_t> schemas_, channels_;
};

ros::Header rosHeader(double stamp_s, const std::string& frame);

/// A PointCloud2 built field by field: add the fields, then set each point's values.
class CloudBuilder {
 public:
  CloudBuilder(const ros::Header& header, std::uint32_t height, std::uint32_t width);
  /// Returns the field's index for set().
  std::size_t add(const std::string& name, std::uint8_t datatype);
  /// Allocates the data; call after the last add().
  void allocate();
  template <typename T>
  void set(std::size_t point, std::size_t field, T value) {
    char* p = cloud_.data.data() + point * cloud_.point_step + cloud_.fields[field].offset;
    switch (cloud_.fields[field].datatype) {
      case ros::PointField::kUint8: return put(p, static_cast<std::uint8_t>(value));
      case ros::PointField::kUint16: return put(p, static_cast<std::uint16_t>(value));
      case ros::PointField::kUint32: return put(p, static_cast<std::uint32_t>(value));
      case ros::PointField::kFloat64: return put(p, static_cast<double>(value));
      default: return put(p, static_cast<float>(value));
    }
  }
  ros::PointCloud2 take() { return std::move(cloud_); }

 private:
  template <typename V>
  static void put(char* p, V v) {
    std::memcpy(p, &v, sizeof v);
  }
  ros::PointCloud2 cloud_;
};

/// An 8UC3 (BGR, written rgb8), 8UC1 (mono8) or 16UC1 (16UC1, or mono16 with `mono16`) image.
ros::Image rosImage(const cv::Mat& image, double stamp_s, const std::string& frame, bool mono16 = false);
ros::CameraInfo rosCameraInfo(const geometry::PinholeIntrinsics& K, double stamp_s, const std::string& frame);
ros::TransformStamped rosTransform(const geometry::SE3& T_parent_child, double stamp_s, const std::string& parent, const std::string& child);
ros::Pose rosPose(const geometry::SE3& T);

}  // namespace semfuse::io
