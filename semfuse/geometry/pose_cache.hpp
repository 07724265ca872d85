#pragma once
/// Poses of a rolling scan's points: T_W_S(t) = T_W_B(t) * T_B_S per distinct point stamp,
/// interpolated once and found again by an open-addressing hash of the stamp's bits, so
/// that the points of one LiDAR column share one interpolation whatever the point order.

#include <Eigen/Core>
#include <cstdint>
#include <cstring>
#include <deque>
#include <limits>
#include <vector>

#include "semfuse/core/hash.hpp"
#include "semfuse/core/point_cloud.hpp"
#include "semfuse/geometry/trajectory.hpp"

namespace semfuse::geometry {

template <class Scalar>
class BasicStampPoseCache {
 public:
  using Pose = Eigen::Matrix<Scalar, 3, 4>;

  /// Poses at stamp_s + offset, of frame S mounted at T_B_S on the trajectory T_W_B, in
  /// the frame A given by T_A_W (W itself by default).
  BasicStampPoseCache(const Trajectory& T_W_B, const SE3& T_B_S, double stamp_s, const SE3& T_A_W = SE3())
      : T_W_B_(&T_W_B), T_B_S_(T_B_S), T_A_W_(T_A_W), stamp_s_(stamp_s) {}

  /// T_A_S (3 x 4) at the offset, or null when the trajectory does not cover it. The
  /// pointer stays valid for the cache's life.
  const Pose* find(float offset_s) {
    std::uint32_t key;
    std::memcpy(&key, &offset_s, sizeof key);
    // A ring-ordered scan asks for the stamps in the order it first asked for them (column
    // after column, ring after ring): the stamp seen after the previous one is tried first.
    if (last_ + 1 < order_.size() && order_[last_ + 1].key == key) return order_[++last_].pose;
    return lookUp(key, offset_s);
  }

 private:
  const Pose* lookUp(std::uint32_t key, float offset_s) {
    if (slots_.empty() || 2 * (size_ + 1) > slots_.size()) grow();
    const std::size_t mask = slots_.size() - 1;
    for (std::size_t k = hash(key) & mask;; k = (k + 1) & mask) {
      Slot& s = slots_[k];
      if (!s.used) {  // first sight of this stamp: interpolate
        s.key = key;
        s.used = true;
        const auto T = T_W_B_->tryPoseAt(stamp_s_ + offset_s);
        if (T) poses_.push_back((T_A_W_ * *T * T_B_S_).matrix3x4().template cast<Scalar>());
        s.pose = T ? &poses_.back() : nullptr;
        s.order = static_cast<std::uint32_t>(order_.size());
        order_.push_back({key, s.pose});
        last_ = s.order;
        ++size_;
        return s.pose;
      }
      if (s.key == key) {
        last_ = s.order;
        return s.pose;
      }
    }
  }

  struct Slot {
    std::uint32_t key = 0, order = 0;  ///< the stamp's bits; its place in order_
    bool used = false;
    const Pose* pose = nullptr;  ///< null: outside the trajectory
  };
  struct Seen {
    std::uint32_t key;
    const Pose* pose;
  };
  static std::size_t hash(std::uint32_t key) { return core::MixHash()(key); }
  void grow() {
    std::vector<Slot> old = std::move(slots_);
    slots_.assign(std::max<std::size_t>(4096, old.size() * 2), Slot{});
    const std::size_t mask = slots_.size() - 1;
    for (const Slot& s : old) {
      if (!s.used) continue;
      std::size_t k = hash(s.key) & mask;
      while (slots_[k].used) k = (k + 1) & mask;
      slots_[k] = s;
    }
  }
  const Trajectory* T_W_B_;
  SE3 T_B_S_, T_A_W_;
  double stamp_s_;
  std::vector<Slot> slots_;
  std::deque<Pose> poses_;  ///< stable addresses
  std::vector<Seen> order_;  ///< the stamps in the order of their first lookup
  std::size_t last_ = 0;     ///< order_'s entry of the last lookup
  std::size_t size_ = 0;
};

/// Poses in double precision (world coordinates). Fusion, which needs every point's pose
/// in a frame near the scan, blends them from a table instead (scan_pose_table.hpp).
using StampPoseCache = BasicStampPoseCache<double>;

/// The cloud (frame S, per-point stamps) with every point moved into W at its own stamp
/// (de-skewed). Points whose stamp the trajectory does not cover become NaN (consumers skip
/// and count them); returns how many.
inline std::size_t deskewToWorld(core::PointCloud& cloud, const Trajectory& T_W_B, const SE3& T_B_S) {
  StampPoseCache cache(T_W_B, T_B_S, cloud.stamp_s);
  std::size_t outside = 0;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const auto* T = cache.find(cloud.time_offset_s[i]);
    if (!T) {
      cloud.positions[i].setConstant(std::numeric_limits<float>::quiet_NaN());
      ++outside;
      continue;
    }
    cloud.positions[i] = (T->leftCols<3>() * cloud.positions[i].cast<double>() + T->col(3)).cast<float>();
  }
  return outside;
}

}  // namespace semfuse::geometry
