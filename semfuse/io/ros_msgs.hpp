#pragma once
/// The ROS 2 messages semfuse reads and writes, in CDR (the `cdr` message encoding of ROS 2
/// bags: a 4-byte encapsulation header, little-endian XCDR1 with every primitive aligned to
/// its size from the header's end), with their `ros2msg` schema texts for MCAP.
///
/// decode() and decodeRos1() throw std::runtime_error naming the field that is cut short or malformed, and
/// for a big-endian encapsulation (semfuse reads only little-endian CDR, what every ROS 2
/// middleware on x86 and ARM writes); callers add the topic and message.

#include <array>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace semfuse::io::ros {

struct Time {
  std::int32_t sec = 0;
  std::uint32_t nanosec = 0;
  double seconds() const { return sec + 1e-9 * nanosec; }
  std::uint64_t nanoseconds() const;
  static Time fromSeconds(double s);
};

struct Header {
  Time stamp;
  std::string frame_id;
};

struct Vector3 {
  double x = 0, y = 0, z = 0;
};
struct Quaternion {
  double x = 0, y = 0, z = 0, w = 1;
};
struct Pose {
  Vector3 position;
  Quaternion orientation;
};

struct PointField {
  enum Type : std::uint8_t { kInt8 = 1, kUint8, kInt16, kUint16, kInt32, kUint32, kFloat32, kFloat64 };
  std::string name;
  std::uint32_t offset = 0;
  std::uint8_t datatype = kFloat32;
  std::uint32_t count = 1;
  static std::size_t size(std::uint8_t datatype);  ///< bytes of one value; 0 for an unknown type
};

struct PointCloud2 {
  Header header;
  std::uint32_t height = 1, width = 0;
  std::vector<PointField> fields;
  bool is_bigendian = false;
  std::uint32_t point_step = 0, row_step = 0;
  std::string data;
  std::string_view data_view;  ///< decodeInPlace(): the data where they lie, not copied
  /// The point data: data_view after decodeInPlace(), else data.
  std::string_view bytes() const { return data_view.data() ? data_view : std::string_view(data); }
  bool is_dense = false;
  /// The field of that name, or nullptr.
  const PointField* field(const std::string& name) const;
};

struct Image {
  Header header;
  std::uint32_t height = 0, width = 0;
  std::string encoding;  ///< rgb8, bgr8, mono8, mono16, 16UC1, 32FC1, ...
  std::uint8_t is_bigendian = 0;
  std::uint32_t step = 0;
  std::string data;
  std::string_view data_view;  ///< decodeInPlace(): the data where they lie, not copied
  std::string_view bytes() const { return data_view.data() ? data_view : std::string_view(data); }
};

struct CompressedImage {
  Header header;
  std::string format;  ///< jpeg or png (image_transport also writes "rgb8; jpeg compressed bgr8")
  std::string data;
  std::string_view data_view;  ///< decodeInPlace(): the data where they lie, not copied
  std::string_view bytes() const { return data_view.data() ? data_view : std::string_view(data); }
};

struct CameraInfo {
  Header header;
  std::uint32_t height = 0, width = 0;
  std::string distortion_model;  ///< plumb_bob, rational_polynomial, equidistant
  std::vector<double> d;
  std::array<double, 9> k{}, r{};
  std::array<double, 12> p{};
  std::uint32_t binning_x = 0, binning_y = 0;
  std::uint32_t roi_x_offset = 0, roi_y_offset = 0, roi_height = 0, roi_width = 0;
  bool roi_do_rectify = false;
};

struct TransformStamped {
  Header header;  ///< the parent frame
  std::string child_frame_id;
  Vector3 translation;
  Quaternion rotation;
};

struct TFMessage {
  std::vector<TransformStamped> transforms;
};

struct Odometry {
  Header header;
  std::string child_frame_id;
  Pose pose;
  std::array<double, 36> pose_covariance{};
  Vector3 linear, angular;
  std::array<double, 36> twist_covariance{};
};

struct PoseStamped {
  Header header;
  Pose pose;
};

/// vision_msgs/Detection2D (ROS 2 Humble and later): one box with class hypotheses.
struct Detection2D {
  Header header;
  struct Hypothesis {
    std::string class_id;
    double score = 0;
  };
  std::vector<Hypothesis> results;
  double center_x = 0, center_y = 0, theta = 0, size_x = 0, size_y = 0;
  std::string id;
};

struct Detection2DArray {
  Header header;
  std::vector<Detection2D> detections;
};

/// Each message's `ros2msg` schema name (pkg/msg/Name) and text (its definition, then those
/// it uses, each after a line of 80 '=' and "MSG: pkg/Name", as rosbag2 writes them).
template <typename T>
struct Schema;
#define SEMFUSE_ROS_SCHEMA(T) \
  template <>                 \
  struct Schema<T> {          \
    static const char* name;  \
    static const char* text;  \
  };
SEMFUSE_ROS_SCHEMA(PointCloud2)
SEMFUSE_ROS_SCHEMA(Image)
SEMFUSE_ROS_SCHEMA(CompressedImage)
SEMFUSE_ROS_SCHEMA(CameraInfo)
SEMFUSE_ROS_SCHEMA(TFMessage)
SEMFUSE_ROS_SCHEMA(Odometry)
SEMFUSE_ROS_SCHEMA(PoseStamped)
SEMFUSE_ROS_SCHEMA(Detection2DArray)
#undef SEMFUSE_ROS_SCHEMA

std::string encode(const PointCloud2& m);
std::string encode(const Image& m);
std::string encode(const CompressedImage& m);
std::string encode(const CameraInfo& m);
std::string encode(const TFMessage& m);
std::string encode(const Odometry& m);
std::string encode(const PoseStamped& m);
std::string encode(const Detection2DArray& m);

/// decode<T>(bytes): the message, or std::runtime_error (see above).
template <typename T>
T decode(std::string_view cdr);
/// The same messages in ROS 1 serialization (ROS 1 bags): no encapsulation, no alignment,
/// strings without NUL, Header with its seq. Detection2DArray is ROS 2's only.
template <typename T>
T decodeRos1(std::string_view bytes);
/// decode() (ros1: decodeRos1()) leaving a PointCloud2's, Image's or CompressedImage's data
/// in `bytes` (data_view), which must outlive the message: no copy of megabytes per scan.
template <typename T>
T decodeInPlace(std::string_view bytes, bool ros1);
/// Only the header, for indexing without decoding the payload; every message above but
/// TFMessage begins with one.
Header decodeHeader(std::string_view bytes, bool ros1 = false);

}  // namespace semfuse::io::ros
