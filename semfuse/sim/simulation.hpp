#pragma once
/// A whole simulated sequence: world, trajectory, sensors, ground truth, written in the
/// semfuse sequence format (docs/formats.md).

#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "semfuse/sim/sensors.hpp"
#include "semfuse/sim/trajectory_gen.hpp"
#include "semfuse/sim/world_gen.hpp"

namespace semfuse::sim {

struct MountedCamera {
  CameraModel model;
  geometry::SE3 T_B_C;
  double phase_s = 0.0;  ///< first frame time: cameras are not synchronised with the LiDAR
};

struct SensorRig {
  LidarModel lidar;
  geometry::SE3 T_B_L;
  std::vector<MountedCamera> cameras;
  /// The paper's UAV: OS0-128 on top, two D455 one above the other (pitched 15 and 60 deg
  /// down), the thermal camera pitched 35 deg down.
  static SensorRig uav(int lidar_columns = 1024);
  /// The source domain: an HDL-64E-like LiDAR 1.73 m above the road, no cameras.
  static SensorRig car();
};

/// Camera optical frame C (x right, y down, z forward) in a base frame B (x forward, y
/// left, z up), looking forward and pitched down by `pitch_down_rad`.
geometry::SE3 forwardCamera(const Eigen::Vector3d& t_B, double pitch_down_rad);

struct SimulationConfig {
  std::string name = "campus-flight";
  WorldConfig world;
  bool drive = false;          ///< car drive (source domain) instead of a UAV flight
  FlightConfig flight;
  DriveConfig drive_config;
  SensorRig rig = SensorRig::uav();
  double duration_s = 30.0;
  double gt_voxel_size_m = 0.25;
  bool ground_truth_map = true;
  /// RGB storage: JPEG of this quality, or 0 for lossless PNG. JPEG by default: a third of
  /// the disk, and no measurement uses simulated RGB pixels (the error models work from the
  /// ground truth); depth, thermal and ground truth are always lossless.
  int rgb_jpeg_quality = 95;
  std::uint64_t noise_seed = 1;
  /// duration_s at most `max_duration_s`: an hour for a recording (about 40 GB at the demo's
  /// rates), longer for a live simulation, which stores nothing.
  void validate(double max_duration_s = 3600) const;
};

struct SimulationStats {
  std::size_t objects = 0, dynamic_objects = 0, triangles = 0;
  std::size_t scans = 0, camera_frames = 0, lidar_returns = 0;
  std::uint64_t lidar_rays = 0, camera_rays = 0;
  std::size_t gt_voxels = 0;
  double seconds_total = 0, seconds_lidar = 0, seconds_cameras = 0, seconds_writing = 0;
  std::uintmax_t bytes_on_disk = 0;
  std::vector<std::size_t> lidar_class_points;  ///< ground-truth points per class
};

/// Called after each LiDAR scan with (scans done, scans in total).
using ProgressCallback = std::function<void(std::size_t, std::size_t)>;

/// Simulates and writes the sequence into `out_dir`; the manifest comes last, so a folder
/// without sequence.yaml is an interrupted run.
SimulationStats runSimulation(const SimulationConfig& config, const core::LabelSpace& space,
                              const std::filesystem::path& out_dir,
                              const ProgressCallback& progress = {});

/// A simulated sequence rendered on demand (a live simulation): the manifest, trajectory and
/// world of runSimulation(cfg) without its files. Every scan and camera frame is ray cast
/// when it is read, with the same noise seeds as runSimulation, so it equals the recorded
/// one up to the files' quantisation; nothing is stored, and a flight of any length runs in
/// constant memory (`semfuse soak`). Reads may come from several threads, one per stream at
/// a time being the fast case: each stream has its own ray caster. No ground-truth map.
struct LiveSimulationOptions {
  /// Called on every scan after it is cast, before it is returned: fault injection (the
  /// soak's NaN returns). Empty: none. May be called from several threads.
  std::function<void(std::size_t scan, io::RangeScan&)> tamper_scan;
};
io::Sequence simulateLive(const SimulationConfig& config, const core::LabelSpace& space,
                          LiveSimulationOptions options = {});

}  // namespace semfuse::sim
