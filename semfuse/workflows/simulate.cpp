#include "semfuse/workflows/simulate.hpp"

#include <tbb/global_control.h>

#include <iomanip>
#include <nlohmann/json.hpp>
#include <sstream>

#include "semfuse/eval/error_model_eval.hpp"
#include "semfuse/io/file_util.hpp"
#include "semfuse/sim/random.hpp"
#include "semfuse/sim/simulation.hpp"

namespace semfuse::workflows {
namespace {

nlohmann::json detectionJson(const eval::DetectionScore& s) {
  nlohmann::json j = {{"precision", s.precision()}, {"detections", s.detections}, {"recall", nlohmann::json::object()},
                      {"ground_truth_boxes", s.ground_truth}};
  for (const auto& [cls, n] : s.ground_truth) j["recall"][cls] = s.recall(cls);
  return j;
}

}  // namespace

sim::SimulationConfig simulationConfig(const SimulateOptions& o) {
  sim::SimulationConfig cfg;
  const bool preset = o.world == "campus" || o.world == "disaster";
  cfg.world = preset ? sim::presetWorldConfig(o.world, o.seed) : sim::loadWorldConfig(o.world);
  if (!preset && o.seed != 1) cfg.world.seed = o.seed;
  cfg.drive = o.drive;
  cfg.duration_s = o.duration_s;
  const std::uint64_t traj_seed = o.flight == "default" ? cfg.world.seed : std::stoull(o.flight);
  cfg.flight.seed = traj_seed;
  cfg.drive_config.seed = traj_seed;
  cfg.rig = o.drive ? sim::SensorRig::car() : sim::SensorRig::uav(o.lidar_columns);
  if (o.lidar_tilt_deg != 0) {
    if (!o.drive) throw std::invalid_argument("--lidar-tilt is for drives (--drive)");
    // Rolled about the driving direction: one side's scan lines sweep the facades to the top.
    cfg.rig.T_B_L = cfg.rig.T_B_L * geometry::SE3::fromYawPitchRoll(0, 0, o.lidar_tilt_deg * M_PI / 180.0, Eigen::Vector3d::Zero());
  }
  if (o.lane_offset_m) {
    if (!o.drive) throw std::invalid_argument("--lane-offset is for drives (--drive)");
    cfg.drive_config.lane_offset_m = *o.lane_offset_m;
  }
  cfg.ground_truth_map = !o.no_gt_map;
  cfg.rgb_jpeg_quality = o.rgb_png ? 0 : o.rgb_jpeg_quality;
  cfg.noise_seed = sim::deriveSeed(cfg.world.seed, 7, traj_seed);
  cfg.name = cfg.world.preset + (o.drive ? "-drive-" : "-flight-") + std::to_string(cfg.world.seed) + "-" + std::to_string(traj_seed);
  return cfg;
}

void simulate(const SimulateOptions& o, const core::LabelSpace& space, const Feedback& feedback) {
  std::optional<tbb::global_control> threads;
  if (o.threads > 0) threads.emplace(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(o.threads));
  const sim::SimulationConfig cfg = simulationConfig(o);
  std::ostringstream head;
  head << "semfuse simulate: " << cfg.name << ", " << o.duration_s << " s, LiDAR " << cfg.rig.lidar.name << " " << cfg.rig.lidar.columns
       << "x" << cfg.rig.lidar.beam_elevations_deg.size() << ", " << cfg.rig.cameras.size() << " cameras -> " << o.out;
  feedback.line(head.str());
  const std::size_t scans = static_cast<std::size_t>(o.duration_s * cfg.rig.lidar.rate_hz);
  const sim::SimulationStats st = sim::runSimulation(cfg, space, o.out, [&](std::size_t d, std::size_t) { feedback.step(d, scans, "simulating"); });

  nlohmann::json m;
  m["sequence"] = cfg.name;
  m["world"] = {{"preset", cfg.world.preset}, {"seed", cfg.world.seed}, {"grass_class", cfg.world.grass_class},
                {"ground_relief", cfg.world.ground_relief}, {"lidar_realism", cfg.world.lidar_realism}, {"objects", st.objects},
                {"dynamic_objects", st.dynamic_objects}, {"triangles", st.triangles}};
  m["scans"] = st.scans;
  m["camera_frames"] = st.camera_frames;
  m["lidar_returns"] = st.lidar_returns;
  m["lidar_rays"] = st.lidar_rays;
  m["camera_rays"] = st.camera_rays;
  m["seconds"] = {{"total", st.seconds_total}, {"lidar", st.seconds_lidar}, {"cameras", st.seconds_cameras}, {"writing", st.seconds_writing}};
  m["rays_per_second_sensors"] = (st.lidar_rays + st.camera_rays) / std::max(1e-9, st.seconds_lidar + st.seconds_cameras);
  m["bytes_on_disk"] = st.bytes_on_disk;
  m["gt_voxels"] = st.gt_voxels;
  for (std::size_t c = 0; c < space.size(); ++c) m["lidar_points_per_class"][space.nameOf(static_cast<core::ClassId>(c))] = st.lidar_class_points[c];
  if (!cfg.rig.cameras.empty()) {
    // Measure the error models that stand in for the image CNNs on a subsample of frames.
    const io::Sequence seq = io::Sequence::open(o.out);
    const auto report = eval::evaluateErrorModels(seq, space, {}, {}, sim::DetectionErrorConfig::thermal(), o.eval_stride);
    nlohmann::json seg = {{"kind", "pixel-wise IoU, RGB cameras, all pixels"}, {"frames_every", o.eval_stride},
                          {"miou", report.segmentation.meanIou()}, {"per_class", nlohmann::json::object()}};
    for (std::size_t c = 0; c < space.size(); ++c) {
      if (auto v = report.segmentation.iou(c)) seg["per_class"][space.nameOf(static_cast<core::ClassId>(c))] = *v;
    }
    m["error_models"] = {{"note", "simulated stand-ins for image CNNs, measured against ground truth"},
                         {"segmentation", seg}, {"rgb_detector", detectionJson(report.rgb_detection)},
                         {"thermal_detector", detectionJson(report.thermal_detection)}};
    std::ostringstream line;
    line << "error models (" << report.frames << " frames): segmentation pixel-wise mIoU " << std::setprecision(3)
         << 100 * report.segmentation.meanIou() << " %, RGB person recall " << 100 * report.rgb_detection.recall("person")
         << " %, thermal person recall " << 100 * report.thermal_detection.recall("person") << " %";
    feedback.line(line.str());
  }
  io::atomicWriteText(std::filesystem::path(o.out) / "metrics.json", m.dump(2) + "\n");
  std::ostringstream done;
  done << "simulated " << st.scans << " scans and " << st.camera_frames << " camera frames in " << std::fixed << std::setprecision(1)
       << st.seconds_total << " s (" << m["rays_per_second_sensors"].get<double>() / 1e6 << " M rays/s), " << st.bytes_on_disk / 1e6
       << " MB in " << o.out;
  feedback.line(done.str());
}

}  // namespace semfuse::workflows
