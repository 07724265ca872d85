#include "semfuse/io/ros_msgs.hpp"

#include <cmath>
#include <cstring>
#include <functional>
#include <stdexcept>

namespace semfuse::io::ros {

std::uint64_t Time::nanoseconds() const {
  return static_cast<std::uint64_t>(std::max<std::int64_t>(0, sec)) * 1000000000ull + nanosec;
}

Time Time::fromSeconds(double s) {
  Time t;
  const double whole = std::floor(s);
  t.sec = static_cast<std::int32_t>(whole);
  t.nanosec = static_cast<std::uint32_t>(std::llround((s - whole) * 1e9));
  if (t.nanosec >= 1000000000u) ++t.sec, t.nanosec -= 1000000000u;
  return t;
}

std::size_t PointField::size(std::uint8_t t) {
  switch (t) {
    case kInt8: case kUint8: return 1;
    case kInt16: case kUint16: return 2;
    case kInt32: case kUint32: case kFloat32: return 4;
    case kFloat64: return 8;
    default: return 0;
  }
}

const PointField* PointCloud2::field(const std::string& name) const {
  for (const auto& f : fields) {
    if (f.name == name) return &f;
  }
  return nullptr;
}

namespace {

/// Writes CDR: one `field` call per message field, in the definition's order.
class Writer {
 public:
  Writer() { s_.assign("\x00\x01\x00\x00", 4); }  // CDR_LE encapsulation, no options
  template <typename T>
  void field(const char*, const T& v) {
    static_assert(std::is_arithmetic_v<T>);
    align(sizeof(T));
    char b[sizeof(T)];
    std::memcpy(b, &v, sizeof(T));
    s_.append(b, sizeof(T));
  }
  void field(const char* n, const bool& v) { field(n, static_cast<std::uint8_t>(v)); }
  void field(const char* n, const std::string& v) {  // a string: length with its NUL, bytes, NUL
    field(n, static_cast<std::uint32_t>(v.size() + 1));
    s_ += v;
    s_.push_back('\0');
  }
  void blob(const char* n, const std::string& v, std::string_view view = {}) {  // uint8[]
    const std::string_view b = view.data() ? view : std::string_view(v);
    field(n, static_cast<std::uint32_t>(b.size()));
    s_ += b;
  }
  template <typename T, std::size_t N>
  void field(const char* n, const std::array<T, N>& a) {
    for (const T& v : a) field(n, v);
  }
  void field(const char* n, const std::vector<double>& v) {
    field(n, static_cast<std::uint32_t>(v.size()));
    for (double x : v) field(n, x);
  }
  template <typename T, typename F>
  void sequence(const char* n, const std::vector<T>& v, F each) {
    field(n, static_cast<std::uint32_t>(v.size()));
    for (const T& e : v) each(const_cast<T&>(e));
  }
  bool ros1() const { return false; }
  std::string take() { return std::move(s_); }

 private:
  void align(std::size_t n) {
    while ((s_.size() - 4) % n) s_.push_back('\0');
  }
  std::string s_;
};

/// Reads CDR with the same calls; every read is bounds-checked and names its field.
class Reader {
 public:
  /// ROS 1 serialization (`ros1`): no encapsulation header, no alignment, strings without
  /// their NUL, and a Header that begins with its uint32 seq.
  explicit Reader(std::string_view s, bool ros1 = false) : s_(s), ros1_(ros1) {
    if (ros1_) return;
    if (s_.size() < 4) throw std::runtime_error("CDR message of " + std::to_string(s_.size()) + " bytes has no encapsulation header");
    if (s_[0] != 0 || (s_[1] != 0x00 && s_[1] != 0x01)) {
      throw std::runtime_error("unknown CDR encapsulation kind 0x" + hex(s_[0]) + hex(s_[1]) + " (CDR_LE is 0x0001)");
    }
    if (s_[1] == 0x00) throw std::runtime_error("big-endian CDR (encapsulation 0x0000) is not supported: only little-endian");
    pos_ = 4;
  }
  template <typename T>
  void field(const char* n, T& v) {
    static_assert(std::is_arithmetic_v<T>);
    align(sizeof(T));
    need(n, sizeof(T));
    std::memcpy(&v, s_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
  }
  void field(const char* n, bool& v) {
    std::uint8_t b = 0;
    field(n, b);
    v = b != 0;
  }
  void field(const char* n, std::string& v) {
    std::uint32_t len = 0;
    field(n, len);
    need(n, len);
    v.assign(s_.data() + pos_, !ros1_ && len > 0 && s_[pos_ + len - 1] == '\0' ? len - 1 : len);
    pos_ += len;
  }
  bool ros1() const { return ros1_; }
  void blob(const char* n, std::string& v, std::string_view* view = nullptr) {
    std::uint32_t len = 0;
    field(n, len);
    need(n, len);
    if (view && in_place_) {
      *view = s_.substr(pos_, len);
    } else {
      v.assign(s_.data() + pos_, len);
    }
    pos_ += len;
  }
  void inPlace() { in_place_ = true; }
  template <typename T, std::size_t N>
  void field(const char* n, std::array<T, N>& a) {
    for (T& v : a) field(n, v);
  }
  void field(const char* n, std::vector<double>& v) {
    std::uint32_t count = 0;
    field(n, count);
    if (count > left() / 8) throw std::runtime_error(std::string("field '") + n + "': " + std::to_string(count) + " values do not fit in the message");
    v.resize(count);
    for (double& x : v) field(n, x);
  }
  template <typename T, typename F>
  void sequence(const char* n, std::vector<T>& v, F each) {
    std::uint32_t count = 0;
    field(n, count);
    if (count > left()) throw std::runtime_error(std::string("field '") + n + "': " + std::to_string(count) + " elements do not fit in the message");
    v.resize(count);
    for (T& e : v) each(e);
  }

 private:
  static std::string hex(char c) {
    char b[3];
    std::snprintf(b, sizeof b, "%02X", static_cast<unsigned char>(c));
    return b;
  }
  std::size_t left() const { return s_.size() - pos_; }
  void align(std::size_t n) {
    if (!ros1_) pos_ = std::min(s_.size(), 4 + (pos_ - 4 + n - 1) / n * n);
  }
  void need(const char* n, std::size_t bytes) const {
    if (bytes > left()) {
      throw std::runtime_error(std::string("field '") + n + "' is cut short (" + std::to_string(bytes) + " bytes wanted at byte " +
                               std::to_string(pos_) + ", " + std::to_string(left()) + " left)");
    }
  }
  std::string_view s_;
  bool ros1_ = false;
  bool in_place_ = false;
  std::size_t pos_ = 0;
};

// The messages' fields, once for both directions.
template <typename A> void io(A& a, Time& t) { a.field("stamp.sec", t.sec), a.field("stamp.nanosec", t.nanosec); }
template <typename A> void io(A& a, Header& h) {
  if (a.ros1()) {
    std::uint32_t seq = 0;
    a.field("header.seq", seq);
  }
  io(a, h.stamp), a.field("header.frame_id", h.frame_id);
}
template <typename A> void io(A& a, Vector3& v) { a.field("x", v.x), a.field("y", v.y), a.field("z", v.z); }
template <typename A> void io(A& a, Quaternion& q) { a.field("x", q.x), a.field("y", q.y), a.field("z", q.z), a.field("w", q.w); }
template <typename A> void io(A& a, Pose& p) { io(a, p.position), io(a, p.orientation); }

/// The uint8[] data of a message with data_view: written from whichever holds them, read
/// into data or (in place) into data_view.
template <typename M>
void blobOf(Writer& a, M& m) {
  a.blob("data", m.data, m.data_view);
}
template <typename M>
void blobOf(Reader& a, M& m) {
  a.blob("data", m.data, &m.data_view);
}

template <typename A> void io(A& a, PointCloud2& m) {
  io(a, m.header);
  a.field("height", m.height), a.field("width", m.width);
  a.sequence("fields", m.fields, [&](PointField& f) {
    a.field("fields.name", f.name), a.field("fields.offset", f.offset), a.field("fields.datatype", f.datatype), a.field("fields.count", f.count);
  });
  a.field("is_bigendian", m.is_bigendian);
  a.field("point_step", m.point_step), a.field("row_step", m.row_step);
  blobOf(a, m);
  a.field("is_dense", m.is_dense);
}

template <typename A> void io(A& a, Image& m) {
  io(a, m.header);
  a.field("height", m.height), a.field("width", m.width), a.field("encoding", m.encoding);
  a.field("is_bigendian", m.is_bigendian), a.field("step", m.step);
  blobOf(a, m);
}

template <typename A> void io(A& a, CompressedImage& m) { io(a, m.header), a.field("format", m.format), blobOf(a, m); }

template <typename A> void io(A& a, CameraInfo& m) {
  io(a, m.header);
  a.field("height", m.height), a.field("width", m.width), a.field("distortion_model", m.distortion_model);
  a.field("d", m.d), a.field("k", m.k), a.field("r", m.r), a.field("p", m.p);
  a.field("binning_x", m.binning_x), a.field("binning_y", m.binning_y);
  a.field("roi.x_offset", m.roi_x_offset), a.field("roi.y_offset", m.roi_y_offset);
  a.field("roi.height", m.roi_height), a.field("roi.width", m.roi_width), a.field("roi.do_rectify", m.roi_do_rectify);
}

template <typename A> void io(A& a, TransformStamped& m) {
  io(a, m.header), a.field("child_frame_id", m.child_frame_id), io(a, m.translation), io(a, m.rotation);
}
template <typename A> void io(A& a, TFMessage& m) {
  a.sequence("transforms", m.transforms, [&](TransformStamped& t) { io(a, t); });
}

template <typename A> void io(A& a, Odometry& m) {
  io(a, m.header), a.field("child_frame_id", m.child_frame_id);
  io(a, m.pose), a.field("pose.covariance", m.pose_covariance);
  io(a, m.linear), io(a, m.angular), a.field("twist.covariance", m.twist_covariance);
}

template <typename A> void io(A& a, PoseStamped& m) { io(a, m.header), io(a, m.pose); }

template <typename A> void io(A& a, Detection2DArray& m) {
  io(a, m.header);
  a.sequence("detections", m.detections, [&](Detection2D& d) {
    io(a, d.header);
    a.sequence("results", d.results, [&](Detection2D::Hypothesis& h) {
      a.field("hypothesis.class_id", h.class_id), a.field("hypothesis.score", h.score);
      Pose unused;  // ObjectHypothesisWithPose's pose: an image box has none
      std::array<double, 36> cov{};
      io(a, unused), a.field("pose.covariance", cov);
    });
    a.field("bbox.center.position.x", d.center_x), a.field("bbox.center.position.y", d.center_y), a.field("bbox.center.theta", d.theta);
    a.field("bbox.size_x", d.size_x), a.field("bbox.size_y", d.size_y);
    a.field("id", d.id);
  });
}

}  // namespace

#define SEMFUSE_ROS_CODEC(T)                   \
  std::string encode(const T& m) {             \
    Writer w;                                  \
    io(w, const_cast<T&>(m));                  \
    return w.take();                           \
  }                                            \
  template <>                                  \
  T decode<T>(std::string_view cdr) {        \
    Reader r(cdr);                             \
    T m;                                       \
    io(r, m);                                  \
    return m;                                  \
  }                                            \
  template <>                                  \
  T decodeRos1<T>(std::string_view bytes) {  \
    Reader r(bytes, true);                     \
    T m;                                       \
    io(r, m);                                  \
    return m;                                  \
  }                                            \
  template <>                                  \
  T decodeInPlace<T>(std::string_view bytes, bool ros1) { \
    Reader r(bytes, ros1);                     \
    r.inPlace();                               \
    T m;                                       \
    io(r, m);                                  \
    return m;                                  \
  }
SEMFUSE_ROS_CODEC(PointCloud2)
SEMFUSE_ROS_CODEC(Image)
SEMFUSE_ROS_CODEC(CompressedImage)
SEMFUSE_ROS_CODEC(CameraInfo)
SEMFUSE_ROS_CODEC(TFMessage)
SEMFUSE_ROS_CODEC(Odometry)
SEMFUSE_ROS_CODEC(PoseStamped)
SEMFUSE_ROS_CODEC(Detection2DArray)
#undef SEMFUSE_ROS_CODEC

Header decodeHeader(std::string_view cdr, bool ros1) {
  Reader r(cdr, ros1);
  Header h;
  io(r, h);
  return h;
}

// ---------------------------------------------------------------------------------------
// Schema texts (the definitions of ROS 2 Humble's common_interfaces, without comments).

namespace {
#define SEP "================================================================================\n"
#define TIME_MSG SEP "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
#define HEADER_MSG SEP "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n" TIME_MSG
#define POINT_MSG SEP "MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n"
#define QUAT_MSG SEP "MSG: geometry_msgs/Quaternion\nfloat64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n"
#define VEC3_MSG SEP "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n"
#define POSE_MSG SEP "MSG: geometry_msgs/Pose\nPoint position\nQuaternion orientation\n" POINT_MSG QUAT_MSG
#define POSE_COV_MSG SEP "MSG: geometry_msgs/PoseWithCovariance\nPose pose\nfloat64[36] covariance\n" POSE_MSG
}  // namespace

const char* Schema<PointCloud2>::name = "sensor_msgs/msg/PointCloud2";
const char* Schema<PointCloud2>::text =
    "std_msgs/Header header\nuint32 height\nuint32 width\nPointField[] fields\nbool is_bigendian\nuint32 point_step\n"
    "uint32 row_step\nuint8[] data\nbool is_dense\n" HEADER_MSG SEP
    "MSG: sensor_msgs/PointField\nuint8 INT8 = 1\nuint8 UINT8 = 2\nuint8 INT16 = 3\nuint8 UINT16 = 4\nuint8 INT32 = 5\n"
    "uint8 UINT32 = 6\nuint8 FLOAT32 = 7\nuint8 FLOAT64 = 8\nstring name\nuint32 offset\nuint8 datatype\nuint32 count\n";

const char* Schema<Image>::name = "sensor_msgs/msg/Image";
const char* Schema<Image>::text =
    "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\nuint32 step\nuint8[] data\n" HEADER_MSG;

const char* Schema<CompressedImage>::name = "sensor_msgs/msg/CompressedImage";
const char* Schema<CompressedImage>::text = "std_msgs/Header header\nstring format\nuint8[] data\n" HEADER_MSG;

const char* Schema<CameraInfo>::name = "sensor_msgs/msg/CameraInfo";
const char* Schema<CameraInfo>::text =
    "std_msgs/Header header\nuint32 height\nuint32 width\nstring distortion_model\nfloat64[] d\nfloat64[9] k\nfloat64[9] r\n"
    "float64[12] p\nuint32 binning_x\nuint32 binning_y\nRegionOfInterest roi\n" HEADER_MSG SEP
    "MSG: sensor_msgs/RegionOfInterest\nuint32 x_offset\nuint32 y_offset\nuint32 height\nuint32 width\nbool do_rectify\n";

const char* Schema<TFMessage>::name = "tf2_msgs/msg/TFMessage";
const char* Schema<TFMessage>::text =
    "geometry_msgs/TransformStamped[] transforms\n" SEP
    "MSG: geometry_msgs/TransformStamped\nstd_msgs/Header header\nstring child_frame_id\nTransform transform\n" HEADER_MSG SEP
    "MSG: geometry_msgs/Transform\nVector3 translation\nQuaternion rotation\n" VEC3_MSG QUAT_MSG;

const char* Schema<Odometry>::name = "nav_msgs/msg/Odometry";
const char* Schema<Odometry>::text =
    "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist\n" HEADER_MSG
        POSE_COV_MSG SEP "MSG: geometry_msgs/TwistWithCovariance\nTwist twist\nfloat64[36] covariance\n" SEP
    "MSG: geometry_msgs/Twist\nVector3 linear\nVector3 angular\n" VEC3_MSG;

const char* Schema<PoseStamped>::name = "geometry_msgs/msg/PoseStamped";
const char* Schema<PoseStamped>::text = "std_msgs/Header header\nPose pose\n" HEADER_MSG POSE_MSG;

const char* Schema<Detection2DArray>::name = "vision_msgs/msg/Detection2DArray";
const char* Schema<Detection2DArray>::text =
    "std_msgs/Header header\nDetection2D[] detections\n" HEADER_MSG SEP
    "MSG: vision_msgs/Detection2D\nstd_msgs/Header header\nObjectHypothesisWithPose[] results\nBoundingBox2D bbox\nstring id\n" SEP
    "MSG: vision_msgs/ObjectHypothesisWithPose\nObjectHypothesis hypothesis\ngeometry_msgs/PoseWithCovariance pose\n" SEP
    "MSG: vision_msgs/ObjectHypothesis\nstring class_id\nfloat64 score\n" POSE_COV_MSG SEP
    "MSG: vision_msgs/BoundingBox2D\nvision_msgs/Pose2D center\nfloat64 size_x\nfloat64 size_y\n" SEP
    "MSG: vision_msgs/Pose2D\nvision_msgs/Point2D position\nfloat64 theta\n" SEP "MSG: vision_msgs/Point2D\nfloat64 x\nfloat64 y\n";

}  // namespace semfuse::io::ros
