#pragma once
/// A simulated flight or drive (`semfuse simulate`, the demo, the experiment), written as a
/// sequence with OUT/metrics.json: the world, the sensors' work, and the error models that
/// stand in for the image CNNs measured against the ground truth.

#include <cstdint>
#include <optional>
#include <string>

#include "semfuse/core/label_space.hpp"
#include "semfuse/sim/simulation.hpp"
#include "semfuse/workflows/feedback.hpp"

namespace semfuse::workflows {

struct SimulateOptions {
  std::string world = "campus";  ///< campus, disaster, or a world YAML file
  std::uint64_t seed = 1;
  std::string flight = "default";  ///< the trajectory's seed: "default" (the world's) or a number
  bool drive = false;              ///< a car drive with the HDL-64E-like LiDAR instead of a flight
  double duration_s = 30.0;
  int lidar_columns = 1024;
  std::string out;
  bool no_gt_map = false;
  int threads = 0;                 ///< worker threads (0: all cores)
  int rgb_jpeg_quality = 95;
  bool rgb_png = false;
  std::size_t eval_stride = 10;    ///< the error models are measured on every n-th camera frame
  double lidar_tilt_deg = 0;  ///< drives: the LiDAR rolled about the driving direction (Paris-CARLA-3D's tilted sensor)
  std::optional<double> lane_offset_m;  ///< drives: right of the centre line (sim::DriveConfig's 2 m when unset)
};

/// The simulator's settings for these options (what `semfuse simulate` and `semfuse soak` fly).
sim::SimulationConfig simulationConfig(const SimulateOptions& options);
/// Simulates and writes the sequence; says what it does, progress "simulating" per scan.
void simulate(const SimulateOptions& options, const core::LabelSpace& space, const Feedback& feedback = {});

}  // namespace semfuse::workflows
