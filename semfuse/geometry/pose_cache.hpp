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

class StampPoseCache {
 public:
  /// Poses at stamp_s + offset, of frame S mounted at T_B_S on the trajectory T_W_B.
  StampPoseCache(const Trajectory& T_W_B, const SE3& T_B_S, double stamp_s) : T_W_B_(&T_W_B), T_B_S_(T_B_S), stamp_s_(stamp_s) {}

  /// T_W_S (3 x 4) at the offset, or null when the trajectory does not cover it. The
  /// pointer stays valid for the cache's life.
  const Eigen::Matrix<double, 3, 4>* find(float offset_s) {
    std::uint32_t key;
    std::memcpy(&key, &offset_s, sizeof key);
    if (slots_.empty() || 2 * (size_ + 1) > slots_.size()) grow();
    const std::size_t mask = slots_.size() - 1;
    for (std::size_t k = hash(key) & mask;; k = (k + 1) & mask) {
      Slot& s = slots_[k];
      if (s.pose == kEmpty) {  // first sight of this stamp: interpolate
        s.key = key;
        const auto T = T_W_B_->tryPoseAt(stamp_s_ + offset_s);
        s.pose = T ? static_cast<std::uint32_t>(poses_.size()) : kInvalid;
        if (T) poses_.push_back((*T * T_B_S_).matrix3x4());
        ++size_;
        return T ? &poses_.back() : nullptr;
      }
      if (s.key == key) return s.pose == kInvalid ? nullptr : &poses_[s.pose];
    }
  }

 private:
  struct Slot {
    std::uint32_t key = 0, pose = kEmpty;
  };
  static constexpr std::uint32_t kEmpty = 0xffffffffu, kInvalid = 0xfffffffeu;
  static std::size_t hash(std::uint32_t key) { return core::MixHash()(key); }
  void grow() {
    std::vector<Slot> old = std::move(slots_);
    slots_.assign(std::max<std::size_t>(4096, old.size() * 2), Slot{});
    const std::size_t mask = slots_.size() - 1;
    for (const Slot& s : old) {
      if (s.pose == kEmpty) continue;
      std::size_t k = hash(s.key) & mask;
      while (slots_[k].pose != kEmpty) k = (k + 1) & mask;
      slots_[k] = s;
    }
  }
  const Trajectory* T_W_B_;
  SE3 T_B_S_;
  double stamp_s_;
  std::vector<Slot> slots_;
  std::deque<Eigen::Matrix<double, 3, 4>> poses_;  ///< stable addresses
  std::size_t size_ = 0;
};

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
