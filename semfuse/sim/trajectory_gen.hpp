#pragma once
/// Trajectories of the base frame B through a world: UAV flights (smooth, 5-20 m high,
/// heading changes, up to 5 m/s) and car drives (the source domain, sensor 1.73 m high).
/// Poses are sampled at `rate_hz` (100 Hz by default) and interpolated between.

#include "semfuse/geometry/trajectory.hpp"
#include "semfuse/sim/world.hpp"

namespace semfuse::sim {

/// The longest trajectory generated: a day (the soak flies an hour, the recorded flights less).
inline constexpr double kMaxTrajectoryDurationS = 86400.0;

struct FlightConfig {
  double duration_s = 30.0;
  double rate_hz = 100.0;
  double min_altitude_m = 5.0, max_altitude_m = 20.0;
  double max_speed_mps = 5.0;
  double yaw_swing_rad = 0.6;  ///< look-around heading changes on top of the course
  std::uint64_t seed = 1;
  void validate() const;
};

struct DriveConfig {
  double duration_s = 30.0;
  double rate_hz = 100.0;
  double speed_mps = 8.0;
  double lane_offset_m = 2.0;  ///< right of the centre line; within the road's half width
  std::uint64_t seed = 1;
  void validate() const;
};

/// A flight over the world's streets (or around the centre where it has no street grid),
/// altitude varying smoothly in [min, max], slight roll and pitch from acceleration.
geometry::Trajectory generateFlight(const World& world, const FlightConfig& config);
/// A drive along the streets at ground level (B on the road surface, x forward).
geometry::Trajectory generateDrive(const World& world, const DriveConfig& config);

}  // namespace semfuse::sim
