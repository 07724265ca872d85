#pragma once
/// Poses of a rolling scan at its points' own stamps (the second half of Eq. 1, T_W_B(t_l)
/// T_B_L, in a frame A near the points) without a lookup per point: the trajectory is
/// sampled at nodes at most `max_step_s` apart over the scan's stamps, and a point's pose is
/// the linear blend of its two nodes' matrices.
///
/// The trajectory itself is slerp and lerp between its samples. Between nodes 1 ms apart
/// the blend departs from it by at most w^2 dt^2 / 8 in rotation (1e-6 rad at 3 rad/s) and,
/// where a trajectory sample falls between two nodes, by |dw| dt / 4 in rotation and |dv|
/// dt / 4 in position (dw, dv the jumps of angular and linear velocity at that sample). A
/// UAV turning with 4 rad/s^2 under 100 Hz odometry gives 1e-5 rad: 0.5 mm at 50 m, a
/// hundredth of a camera pixel. The tests bound it against the exact pose of every point
/// of a fast scan.

#include <Eigen/Core>
#include <algorithm>
#include <cstddef>
#include <vector>

#include "semfuse/core/fast_math.hpp"
#include "semfuse/core/point_cloud.hpp"
#include "semfuse/geometry/trajectory.hpp"

namespace semfuse::geometry {

class ScanPoseTable {
 public:
  /// Poses T_A_S at stamp_s + offset for offsets in [lo, hi] (clipped to the trajectory),
  /// of frame S mounted at T_B_S on T_W_B, in the frame given by T_A_W.
  ScanPoseTable(const Trajectory& T_W_B, const SE3& T_B_S, double stamp_s, const SE3& T_A_W, float lo, float hi,
                double max_step_s = 1e-3);

  /// The table for a cloud's finite stamps (cloud.stamp_s + time_offset_s).
  static ScanPoseTable forCloud(const core::PointCloud& cloud, const Trajectory& T_W_B, const SE3& T_B_S, const SE3& T_A_W,
                                double max_step_s = 1e-3);

  /// Whether the trajectory covers the offset (false for NaN).
  bool covers(float offset_s) const { return offset_s >= lo_ && offset_s <= hi_; }

  /// T_A_S(offset) p for a covered offset, in lanes 0-2 (any value for another).
  SEMFUSE_INLINE core::Float4 apply(float offset_s, float x, float y, float z) const {
    const float f = covers(offset_s) ? (offset_s - lo_) * inv_step_ : 0.0f;
    const int k = std::min(static_cast<int>(f), last_);
    const float a = f - static_cast<float>(k);
    const float* s = nodes_.data() + static_cast<std::size_t>(k) * kFloats;
    // The blend's columns: node k's plus a times the step to node k + 1.
    using core::loadv;
    using core::Float4;
    const Float4 c0 = loadv<Float4>(s) + a * loadv<Float4>(s + 16), c1 = loadv<Float4>(s + 4) + a * loadv<Float4>(s + 20);
    const Float4 c2 = loadv<Float4>(s + 8) + a * loadv<Float4>(s + 24), c3 = loadv<Float4>(s + 12) + a * loadv<Float4>(s + 28);
    return c0 * x + c1 * y + c2 * z + c3;
  }

  /// At most this many node intervals (65 s of scan at 1 ms).
  static constexpr int kMaxSegments = 1 << 16;

  /// The node intervals: ceil((hi - lo) / max_step_s) up to kMaxSegments, 0 where nothing
  /// is covered.
  int segments() const { return segments_; }

 private:
  static constexpr std::size_t kFloats = 32;  ///< per segment: the 4 columns of T_k, then of T_{k+1} - T_k
  float lo_ = 1, hi_ = 0, inv_step_ = 0;      ///< empty: covers nothing
  int segments_ = 0, last_ = 0;               ///< last_: the last segment apply() may read
  std::vector<float> nodes_ = std::vector<float>(kFloats, 0.0f);
};

}  // namespace semfuse::geometry
