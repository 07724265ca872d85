// `semfuse simulate`: a simulated flight or drive (workflows/simulate.hpp).
#include "commands.hpp"
#include "info_command.hpp"
#include "progress.hpp"
#include "semfuse/workflows/simulate.hpp"

namespace semfuse::apps {

void addSimulateCommand(CLI::App& app, const GlobalOptions& global) {
  auto o = std::make_shared<workflows::SimulateOptions>();
  auto* cmd = app.add_subcommand("simulate", "Simulate a UAV flight (or a car drive) with ground truth");
  cmd->add_option("--world", o->world, "campus, disaster, or a world YAML file")->capture_default_str();
  cmd->add_option("--seed", o->seed, "world seed")->capture_default_str();
  cmd->add_option("--flight", o->flight, "trajectory: 'default' (seed of the world) or a trajectory seed")->capture_default_str();
  cmd->add_flag("--drive", o->drive, "a car drive with the HDL-64E-like LiDAR (source domain) instead of a flight");
  cmd->add_option("--lidar-tilt", o->lidar_tilt_deg, "drives: roll the LiDAR by this many degrees (a tilted sensor, as Paris-CARLA-3D's)")
      ->capture_default_str()->check(CLI::Range(-90.0, 90.0));
  cmd->add_option("--lane-offset", o->lane_offset_m, "drives: metres right of the road's centre line (default 2; within the world's half road width)");
  cmd->add_option("--duration", o->duration_s, "seconds")->capture_default_str()->check(CLI::Range(0.2, 3600.0));
  cmd->add_option("--lidar-columns", o->lidar_columns, "OS0 columns: 512, 1024 or 2048")->capture_default_str()->check(CLI::IsMember({512, 1024, 2048}));
  cmd->add_option("--out", o->out, "output folder")->required();
  cmd->add_flag("--no-gt-map", o->no_gt_map, "skip the ground-truth voxel map");
  cmd->add_option("--rgb-jpeg", o->rgb_jpeg_quality, "JPEG quality of the stored RGB images")
      ->capture_default_str()->check(CLI::Range(1, 100));
  cmd->add_flag("--rgb-png", o->rgb_png, "store RGB as lossless PNG (about 3 times the disk)");
  cmd->add_option("--threads", o->threads, "worker threads (0: all cores)")->capture_default_str();
  cmd->add_option("--eval-every", o->eval_stride, "error models are measured on every N-th camera frame")->capture_default_str();
  cmd->callback([o, &global] {
    ConsoleFeedback feedback;
    workflows::simulate(*o, loadLabelSpace(global), feedback);
  });
}

}  // namespace semfuse::apps
