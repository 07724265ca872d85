#pragma once
/// Ray casting into a World with Embree. The static world is one instanced scene; every
/// dynamic object is its own instance in the top-level scene, so moving them (setTime) only
/// rebuilds the small top-level BVH. Rays then see each object where it is at the time set:
/// callers set the time once per quantum (a block of LiDAR columns, a camera frame).

#include <Eigen/Core>
#include <cstdint>
#include <limits>
#include <memory>
#include <vector>

#include "semfuse/sim/world.hpp"

namespace semfuse::sim {

struct Ray {
  Eigen::Vector3f origin_W;
  Eigen::Vector3f direction_W;  ///< unit length
  float t_max = std::numeric_limits<float>::infinity();
};

struct RayHit {
  float distance = std::numeric_limits<float>::infinity();  ///< along the ray; inf = miss
  std::uint32_t instance_id = 0;                              ///< 0 = miss
  Eigen::Vector3f normal_W = Eigen::Vector3f::Zero();         ///< unit, facing the ray
  bool hit() const { return instance_id != 0; }
};

class RayCaster {
 public:
  explicit RayCaster(const World& world);
  ~RayCaster();
  RayCaster(const RayCaster&) = delete;
  RayCaster& operator=(const RayCaster&) = delete;

  /// Moves every dynamic object to its pose at time t.
  void setTime(double t_s);
  double time() const { return time_s_; }

  /// Casts n rays, in packets of 16 (coherent patterns such as LiDAR columns and image rows
  /// gain most), spread over the TBB worker threads.
  void intersect(const Ray* rays, RayHit* hits, std::size_t n) const;
  /// One ray, for tests and sparse queries.
  RayHit intersect(const Ray& ray) const;

  const World& world() const { return world_; }

 private:
  void intersectPacket(const Ray* rays, RayHit* hits, std::size_t n) const;
  struct Impl;
  const World& world_;
  std::unique_ptr<Impl> impl_;
  double time_s_ = 0.0;
};

}  // namespace semfuse::sim
