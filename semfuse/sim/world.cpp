#include "semfuse/sim/world.hpp"

#include <cmath>
#include <stdexcept>

#include "semfuse/sim/random.hpp"

namespace semfuse::sim {

bool facadeWindowAt(const Material& m, const Eigen::Vector3f& p, const Eigen::Vector3f& n) {
  if (m.pattern != Material::Pattern::kFacade || std::abs(n.z()) >= 0.3f) return false;
  const Eigen::Vector2f tangent(-n.y(), n.x());
  const float along = p.head<2>().dot(tangent.normalized());
  const float fz = p.z() / 3.2f - std::floor(p.z() / 3.2f), fh = along / 3.0f - std::floor(along / 3.0f);
  return p.z() > 0.8f && fz > 0.3f && fz < 0.8f && fh > 0.25f && fh < 0.75f;
}

float valueNoise(float x, float y, float z, std::uint64_t seed) {
  const float fx = std::floor(x), fy = std::floor(y), fz = std::floor(z);
  const auto ix = static_cast<std::int64_t>(fx), iy = static_cast<std::int64_t>(fy),
             iz = static_cast<std::int64_t>(fz);
  auto corner = [&](std::int64_t dx, std::int64_t dy, std::int64_t dz) {
    const std::uint64_t h = mix64(seed ^ mix64(static_cast<std::uint64_t>(ix + dx) * 73856093ull ^
                                               static_cast<std::uint64_t>(iy + dy) * 19349663ull ^
                                               static_cast<std::uint64_t>(iz + dz) * 83492791ull));
    return static_cast<float>(h >> 40) * (2.0f / 16777216.0f) - 1.0f;
  };
  auto smooth = [](float t) { return t * t * (3.0f - 2.0f * t); };
  const float tx = smooth(x - fx), ty = smooth(y - fy), tz = smooth(z - fz);
  auto lerp = [](float a, float b, float t) { return a + (b - a) * t; };
  const float c00 = lerp(corner(0, 0, 0), corner(1, 0, 0), tx);
  const float c10 = lerp(corner(0, 1, 0), corner(1, 1, 0), tx);
  const float c01 = lerp(corner(0, 0, 1), corner(1, 0, 1), tx);
  const float c11 = lerp(corner(0, 1, 1), corner(1, 1, 1), tx);
  return lerp(lerp(c00, c10, ty), lerp(c01, c11, ty), tz);
}

float valueNoise2(float x, float y, std::uint64_t seed) {
  const float fx = std::floor(x), fy = std::floor(y);
  const auto ix = static_cast<std::int64_t>(fx), iy = static_cast<std::int64_t>(fy);
  auto corner = [&](std::int64_t dx, std::int64_t dy) {
    const std::uint64_t h = mix64(seed ^ (static_cast<std::uint64_t>(ix + dx) * 0x9e3779b97f4a7c15ull) ^
                                  (static_cast<std::uint64_t>(iy + dy) * 0xc2b2ae3d27d4eb4full));
    return static_cast<float>(h >> 40) * (2.0f / 16777216.0f) - 1.0f;
  };
  auto smooth = [](float t) { return t * t * (3.0f - 2.0f * t); };
  const float tx = smooth(x - fx), ty = smooth(y - fy);
  const float c0 = corner(0, 0) + (corner(1, 0) - corner(0, 0)) * tx;
  const float c1 = corner(0, 1) + (corner(1, 1) - corner(0, 1)) * tx;
  return c0 + (c1 - c0) * ty;
}

double MotionPath::length() const {
  double l = 0;
  for (std::size_t i = 0; i < waypoints.size(); ++i) {
    l += (waypoints[(i + 1) % waypoints.size()] - waypoints[i]).norm();
  }
  return l;
}

geometry::SE3 MotionPath::poseAt(double t_s) const {
  if (waypoints.size() < 2) throw std::logic_error("MotionPath needs two waypoints");
  const double total = length();
  double s = std::fmod(start_offset_m + speed_mps * t_s, total);
  if (s < 0) s += total;
  for (std::size_t i = 0;; i = (i + 1) % waypoints.size()) {
    const Eigen::Vector2d a = waypoints[i], b = waypoints[(i + 1) % waypoints.size()];
    const double seg = (b - a).norm();
    if (s <= seg || seg == 0.0) {
      const Eigen::Vector2d p = a + (seg > 0 ? s / seg : 0.0) * (b - a);
      const double yaw = std::atan2(b.y() - a.y(), b.x() - a.x());
      return geometry::SE3::fromYawPitchRoll(yaw, 0, 0, {p.x(), p.y(), z_m});
    }
    s -= seg;
  }
}

const WorldObject* World::object(std::uint32_t instance_id) const {
  // Instance ids are index + 1 by construction (see world_gen.cpp); check to be safe.
  if (instance_id == 0 || instance_id > objects.size()) return nullptr;
  const WorldObject& o = objects[instance_id - 1];
  return o.instance_id == instance_id ? &o : nullptr;
}

geometry::SE3 World::objectPose(const WorldObject& o, double t_s) const {
  return o.motion ? o.motion->poseAt(t_s) : geometry::SE3();
}

std::size_t World::triangleCount() const {
  std::size_t n = 0;
  for (const auto& o : objects) n += o.mesh.triangles.size();
  return n;
}

}  // namespace semfuse::sim
