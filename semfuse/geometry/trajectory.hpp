#pragma once
/// A continuous-time trajectory of one frame (usually the UAV base B in the world W),
/// interpolated between timestamped pose samples. Used for the transform chain of Eq. (1):
/// T_C_L(t) = T_C_B * T_W_B(t_c)^-1 * T_W_B(t_l) * T_B_L, with each LiDAR point's own t_l.

#include <optional>
#include <vector>

#include "semfuse/geometry/se3.hpp"

namespace semfuse::geometry {

class Trajectory {
 public:
  struct Sample {
    double stamp_s;
    SE3 T_W_B;
  };

  Trajectory() = default;
  /// Samples must be strictly increasing in time: otherwise std::invalid_argument naming the
  /// index of the first sample out of order.
  explicit Trajectory(std::vector<Sample> samples);

  /// Appends a sample later than every earlier one (std::invalid_argument otherwise).
  void append(double stamp_s, const SE3& T_W_B);

  std::size_t size() const { return samples_.size(); }
  bool empty() const { return samples_.empty(); }
  const std::vector<Sample>& samples() const { return samples_; }
  double startTime() const;
  double endTime() const;
  bool covers(double t_s) const;

  /// The pose at time t: slerp/lerp between the two neighbouring samples. A time outside
  /// [startTime, endTime] is an error (std::out_of_range), never an extrapolation.
  SE3 poseAt(double t_s) const;
  /// Like poseAt(), std::nullopt outside the span (for per-point use on hot paths).
  std::optional<SE3> tryPoseAt(double t_s) const;
  /// Relative motion T_B(t_a)_B(t_b) = T_W_B(t_a)^-1 * T_W_B(t_b), the middle of Eq. (1).
  std::optional<SE3> relative(double t_a_s, double t_b_s) const;

 private:
  std::vector<Sample> samples_;
};

}  // namespace semfuse::geometry
