#include "semfuse/geometry/scan_pose_table.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace semfuse::geometry {

ScanPoseTable::ScanPoseTable(const Trajectory& T_W_B, const SE3& T_B_S, double stamp_s, const SE3& T_A_W, float lo, float hi,
                             double max_step_s) {
  if (T_W_B.empty() || !(lo <= hi) || !std::isfinite(lo) || !std::isfinite(hi) || !(max_step_s > 0)) return;
  // The covered part, in float offsets. Rounding may put an end up to half a float ulp
  // (nanoseconds) outside the trajectory, and stamp_s + offset rounds again at epoch-scale
  // stamps: the nodes' times are clamped into the trajectory, so such an end takes the
  // trajectory's end pose rather than an error.
  const double start = T_W_B.startTime(), end = T_W_B.endTime();
  const double t0 = std::max<double>(lo, start - stamp_s), t1 = std::min<double>(hi, end - stamp_s);
  if (!(t0 <= t1)) return;
  lo_ = static_cast<float>(t0), hi_ = static_cast<float>(t1);
  // A scan spans 0.1 s (100 nodes); a malformed one that spans the whole flight gets wider
  // steps rather than a table of the flight's size. (1 - 1e-6: a span of k steps plus
  // rounding stays k segments.)
  const double segments = std::ceil((static_cast<double>(hi_) - lo_) / max_step_s * (1 - 1e-6));
  segments_ = static_cast<int>(std::clamp(segments, 1.0, static_cast<double>(kMaxSegments)));
  last_ = segments_ - 1;
  const double step = (static_cast<double>(hi_) - lo_) / segments_;
  inv_step_ = step > 0 ? static_cast<float>(1.0 / step) : 0.0f;
  std::vector<Eigen::Matrix<double, 3, 4>> T(static_cast<std::size_t>(segments_) + 1);
  for (int k = 0; k <= segments_; ++k) {
    const double t = k == segments_ ? static_cast<double>(hi_) : lo_ + k * step;
    T[static_cast<std::size_t>(k)] = (T_A_W * T_W_B.poseAt(std::clamp(stamp_s + t, start, end)) * T_B_S).matrix3x4();
  }
  nodes_.assign(static_cast<std::size_t>(segments_) * kFloats, 0.0f);
  for (int k = 0; k < segments_; ++k) {
    float* s = nodes_.data() + static_cast<std::size_t>(k) * kFloats;
    const auto& A = T[static_cast<std::size_t>(k)];
    const auto& B = T[static_cast<std::size_t>(k) + 1];
    for (int c = 0; c < 4; ++c)
      for (int r = 0; r < 3; ++r) {
        s[4 * c + r] = static_cast<float>(A(r, c));
        s[16 + 4 * c + r] = static_cast<float>(B(r, c) - A(r, c));
      }
  }
}

ScanPoseTable ScanPoseTable::forCloud(const core::PointCloud& cloud, const Trajectory& T_W_B, const SE3& T_B_S,
                                      const SE3& T_A_W, double max_step_s) {
  // Branch-free (it vectorises): NaN offsets fail both comparisons and drop out.
  float lo = std::numeric_limits<float>::max(), hi = std::numeric_limits<float>::lowest();
  for (const float t : cloud.time_offset_s) lo = t < lo ? t : lo, hi = t > hi ? t : hi;
  return ScanPoseTable(T_W_B, T_B_S, cloud.stamp_s, T_A_W, lo, hi, max_step_s);
}

}  // namespace semfuse::geometry
