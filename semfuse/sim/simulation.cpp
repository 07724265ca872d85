#include "semfuse/sim/simulation.hpp"

#include <chrono>
#include <condition_variable>
#include <deque>
#include <mutex>
#include <thread>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <sstream>
#include <stdexcept>

#include "semfuse/io/file_util.hpp"
#include "semfuse/io/sequence.hpp"
#include "semfuse/sim/ground_truth.hpp"
#include "semfuse/sim/random.hpp"

namespace semfuse::sim {

namespace {
using Clock = std::chrono::steady_clock;
double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

/// Encodes and writes files on a thread of its own while the next scan and frames are ray
/// cast, with a bounded queue (memory stays flat). The first failure is rethrown by finish().
class AsyncWriter {
 public:
  explicit AsyncWriter(std::size_t max_pending) : max_pending_(max_pending), thread_([this] { run(); }) {}
  ~AsyncWriter() {
    try {
      finish();
    } catch (...) {  // already reported by the caller's finish(), or the run is failing anyway
    }
  }
  void post(std::function<void()> job) {
    std::unique_lock<std::mutex> lock(mutex_);
    space_.wait(lock, [this] { return jobs_.size() < max_pending_ || error_; });
    if (error_) std::rethrow_exception(error_);
    jobs_.push_back(std::move(job));
    ready_.notify_one();
  }
  void finish() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      done_ = true;
      ready_.notify_one();
    }
    if (thread_.joinable()) thread_.join();
    if (error_) std::rethrow_exception(std::exchange(error_, nullptr));
  }
  double busySeconds() const { return busy_s_; }

 private:
  void run() {
    for (;;) {
      std::function<void()> job;
      {
        std::unique_lock<std::mutex> lock(mutex_);
        ready_.wait(lock, [this] { return !jobs_.empty() || done_; });
        if (jobs_.empty()) return;
        job = std::move(jobs_.front());
        jobs_.pop_front();
        space_.notify_one();
      }
      const auto t = Clock::now();
      try {
        job();
      } catch (...) {
        std::lock_guard<std::mutex> lock(mutex_);
        if (!error_) error_ = std::current_exception();
        space_.notify_all();
      }
      busy_s_ += since(t);
    }
  }
  std::size_t max_pending_;
  std::mutex mutex_;
  std::condition_variable ready_, space_;
  std::deque<std::function<void()>> jobs_;
  bool done_ = false;
  std::exception_ptr error_;
  double busy_s_ = 0;
  std::thread thread_;
};
}  // namespace

geometry::SE3 forwardCamera(const Eigen::Vector3d& t_B, double pitch_down_rad) {
  Eigen::Matrix3d R_B_C0;  // columns: the camera's x (right), y (down), z (forward) in B
  R_B_C0 << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  const Eigen::Matrix3d pitch = Eigen::AngleAxisd(pitch_down_rad, Eigen::Vector3d::UnitY()).toRotationMatrix();
  return geometry::SE3(pitch * R_B_C0, t_B);
}

SensorRig SensorRig::uav(int lidar_columns) {
  SensorRig r;
  r.lidar = LidarModel::os0_128(lidar_columns);
  r.T_B_L = geometry::SE3::fromYawPitchRoll(0, 0, 0, {0.0, 0.0, 0.12});
  r.cameras.push_back({CameraModel::d455("rgb_top"), forwardCamera({0.15, 0.0, -0.05}, 15 * M_PI / 180), 0.013});
  r.cameras.push_back({CameraModel::d455("rgb_bottom"), forwardCamera({0.15, 0.0, -0.12}, 60 * M_PI / 180), 0.021});
  r.cameras.push_back({CameraModel::thermal640("thermal"), forwardCamera({0.16, 0.05, -0.09}, 35 * M_PI / 180), 0.037});
  return r;
}

SensorRig SensorRig::car() {
  SensorRig r;
  r.lidar = LidarModel::hdl64e();
  r.T_B_L = geometry::SE3::fromYawPitchRoll(0, 0, 0, {0.0, 0.0, 1.73});
  return r;
}

void SimulationConfig::validate(double max_duration_s) const {
  world.validate();
  flight.validate();
  drive_config.validate();
  rig.lidar.validate();
  for (const auto& c : rig.cameras) c.model.validate();
  max_duration_s = std::min(max_duration_s, kMaxTrajectoryDurationS - 1);
  if (!(duration_s >= 0.2 && duration_s <= max_duration_s)) {
    std::ostringstream ss;
    ss << "SimulationConfig.duration_s: must be in [0.2, " << max_duration_s << "]";
    throw std::invalid_argument(ss.str());
  }
  if (!(gt_voxel_size_m >= 0.05 && gt_voxel_size_m <= 2)) throw std::invalid_argument("SimulationConfig.gt_voxel_size_m: must be in [0.05, 2]");
}

namespace {

void writeTracks(const std::filesystem::path& path, const World& world, double duration_s, const core::LabelSpace& space) {
  std::ostringstream ss;
  ss << "stamp_s,instance,class,kind,x_m,y_m,z_m,yaw_rad\n" << std::fixed << std::setprecision(4);
  for (const auto& s : dynamicTracks(world, duration_s, 10.0)) {
    ss << s.stamp_s << ',' << s.instance_id << ',' << space.nameOf(s.class_id) << ',' << world.object(s.instance_id)->kind
       << ',' << s.position_W.x() << ',' << s.position_W.y() << ',' << s.position_W.z() << ',' << s.yaw_rad << '\n';
  }
  io::atomicWriteText(path, ss.str());
}

// What a recorded and a live simulation share: the trajectory, the manifest's head, the
// scan count, the camera frame times and the noise seeds.

// The trajectory runs a little past the last measurement so every stamp is covered.
constexpr double kTrajectoryMarginS = 0.25;

geometry::Trajectory simulatedTrajectory(const SimulationConfig& cfg, const World& world) {
  const double traj_duration = cfg.duration_s + kTrajectoryMarginS;
  if (cfg.drive) {
    DriveConfig d = cfg.drive_config;
    d.duration_s = traj_duration;
    return generateDrive(world, d);
  }
  FlightConfig f = cfg.flight;
  f.duration_s = traj_duration;
  return generateFlight(world, f);
}

io::SequenceManifest manifestHead(const SimulationConfig& cfg, const core::LabelSpace& space, const std::string& generator) {
  io::SequenceManifest manifest;
  manifest.name = cfg.name;
  manifest.label_space = space.name();
  manifest.gt_voxel_size_m = cfg.gt_voxel_size_m;
  manifest.source = {{"generator", generator}, {"world", cfg.world.preset},
                     {"world_seed", std::to_string(cfg.world.seed)}, {"mode", cfg.drive ? "drive" : "flight"},
                     {"trajectory_seed", std::to_string(cfg.drive ? cfg.drive_config.seed : cfg.flight.seed)},
                     {"noise_seed", std::to_string(cfg.noise_seed)},
                     {"camera_outputs", "rendered images; CNN outputs come from the error models at run time"}};
  return manifest;
}

double scanPeriod(const SimulationConfig& cfg) { return 1.0 / cfg.rig.lidar.rate_hz; }
/// The rig's LiDAR as the world's options have it simulated.
LidarModel simulatedLidar(const SimulationConfig& cfg) {
  return cfg.world.lidar_realism ? cfg.rig.lidar.withRealism() : cfg.rig.lidar;
}
std::size_t scanCount(const SimulationConfig& cfg) {
  return static_cast<std::size_t>(std::floor(cfg.duration_s / scanPeriod(cfg) + 1e-9));
}
std::uint64_t scanSeed(const SimulationConfig& cfg, std::size_t k) { return deriveSeed(cfg.noise_seed, 100, k); }
std::uint64_t frameSeed(const SimulationConfig& cfg, std::size_t camera, std::size_t i) {
  return deriveSeed(cfg.noise_seed, 200 + camera, i);
}
/// Frame i of a camera: its phase plus i periods. Frames are taken while the scans last
/// (before the end of the last sweep) and within the duration.
double frameStamp(const SimulationConfig& cfg, std::size_t camera, std::size_t i) {
  const MountedCamera& c = cfg.rig.cameras[camera];
  return c.phase_s + i / c.model.rate_hz;
}
bool frameTaken(const SimulationConfig& cfg, double t_s, double sweep_end_s) { return t_s < sweep_end_s && t_s <= cfg.duration_s; }

std::uintmax_t folderBytes(const std::filesystem::path& dir) {
  std::uintmax_t n = 0;
  for (const auto& e : std::filesystem::recursive_directory_iterator(dir)) {
    if (e.is_regular_file()) n += e.file_size();
  }
  return n;
}

}  // namespace

SimulationStats runSimulation(const SimulationConfig& cfg, const core::LabelSpace& space,
                              const std::filesystem::path& out_dir, const ProgressCallback& progress) {
  cfg.validate();
  const auto t_start = Clock::now();
  SimulationStats stats;
  stats.lidar_class_points.assign(space.size(), 0);
  const World world = generateWorld(cfg.world, space);
  stats.objects = world.objects.size();
  stats.triangles = world.triangleCount();
  for (const auto& o : world.objects) stats.dynamic_objects += o.dynamic();

  const geometry::Trajectory T_W_B = simulatedTrajectory(cfg, world);
  RayCaster caster(world);
  io::SequenceWriter writer(out_dir);
  io::SequenceManifest manifest = manifestHead(cfg, space, "semfuse simulate");
  io::LidarStream lidar = cfg.rig.lidar.stream(cfg.rig.T_B_L);
  std::vector<io::CameraStream> cams;
  std::vector<CameraRenderer> renderers;
  const core::ClassId sky = space.id("sky");
  const std::vector<core::ClassId> box_classes = {space.id("person"), space.id("bicycle"), space.id("car"), space.id("truck")};
  for (const auto& c : cfg.rig.cameras) {
    cams.push_back(c.model.stream(c.T_B_C));
    cams.back().rgb_jpeg_quality = cfg.rgb_jpeg_quality;
    renderers.emplace_back(c.model, c.T_B_C, sky, box_classes);
  }
  const double period = scanPeriod(cfg);
  const std::size_t n_scans = scanCount(cfg);
  std::vector<std::size_t> next_frame(cams.size(), 0);
  const LidarSimulator lidar_sim(simulatedLidar(cfg));
  AsyncWriter async(8);
  for (std::size_t k = 0; k < n_scans; ++k) {
    const double t0 = k * period;
    auto t = Clock::now();
    io::RangeScan scan = lidar_sim.scan(caster, T_W_B, cfg.rig.T_B_L, t0, scanSeed(cfg, k));
    stats.seconds_lidar += since(t);
    stats.lidar_rays += scan.range_m.size();
    for (std::size_t i = 0; i < scan.label.size(); ++i) {
      if (scan.range_m[i] > 0 && scan.label[i] < space.size()) ++stats.lidar_class_points[scan.label[i]];
    }
    stats.lidar_returns += scan.validReturns();
    lidar.stamps_s.push_back(scan.stamp_s());
    async.post([&writer, &lidar, k, scan = std::move(scan)] { writer.writeScan(lidar, k, scan); });
    for (std::size_t c = 0; c < cams.size(); ++c) {
      for (;;) {
        const double tc = frameStamp(cfg, c, next_frame[c]);
        if (!frameTaken(cfg, tc, t0 + period)) break;
        t = Clock::now();
        CameraFrame f = renderers[c].render(caster, T_W_B, tc, frameSeed(cfg, c, next_frame[c]));
        stats.seconds_cameras += since(t);
        stats.camera_rays += static_cast<std::uint64_t>(f.label.total());
        async.post([&writer, stream = &cams[c], i = next_frame[c], f = std::move(f)] {
          writer.writeCameraFrame(*stream, i, f.rgb, f.depth, f.thermal, f.label, f.instance, f.boxes);
        });
        cams[c].stamps_s.push_back(tc);
        ++next_frame[c];
        ++stats.camera_frames;
      }
    }
    ++stats.scans;
    if (progress) progress(k + 1, n_scans);
  }
  async.finish();
  stats.seconds_writing = async.busySeconds();
  writer.writeTrajectory(T_W_B);
  if (cfg.ground_truth_map) {
    const GroundTruthVoxels gt = voxelizeStaticWorld(world, cfg.gt_voxel_size_m, space.size());
    writer.writeGroundTruthVoxels(gt.index, gt.label);
    stats.gt_voxels = gt.index.size();
  }
  writeTracks(out_dir / "gt" / "tracks.csv", world, cfg.duration_s + kTrajectoryMarginS, space);
  manifest.lidars.push_back(lidar);
  manifest.cameras = cams;
  writer.writeManifest(manifest);
  stats.seconds_total = since(t_start);
  stats.bytes_on_disk = folderBytes(out_dir);
  return stats;
}

namespace {

/// The store of a live simulation: every read ray casts. One ray caster per stream (a caster
/// holds the time its dynamic objects were set to), each behind its stream's lock; the last
/// frame of each camera is kept, since a frame is read as several images.
class LiveStore final : public io::SequenceStore {
 public:
  LiveStore(const SimulationConfig& cfg, World world, geometry::Trajectory T_W_B, const core::LabelSpace& space,
            LiveSimulationOptions options)
      : cfg_(cfg), world_(std::make_unique<World>(std::move(world))), T_W_B_(std::move(T_W_B)), options_(std::move(options)) {
    lidar_.emplace_back(std::make_unique<LidarSlot>(*world_, simulatedLidar(cfg)));
    const core::ClassId sky = space.id("sky");
    const std::vector<core::ClassId> box_classes = {space.id("person"), space.id("bicycle"), space.id("car"), space.id("truck")};
    for (const auto& c : cfg.rig.cameras) cameras_.emplace_back(std::make_unique<CameraSlot>(*world_, CameraRenderer(c.model, c.T_B_C, sky, box_classes)));
  }

  io::RangeScan readScan(const io::LidarStream& stream, std::size_t index) const override {
    if (stream.name != cfg_.rig.lidar.name) throw std::invalid_argument("live simulation: no LiDAR '" + stream.name + "'");
    LidarSlot& l = *lidar_.front();
    io::RangeScan scan;
    {
      std::lock_guard<std::mutex> lock(l.mutex);
      scan = l.sim.scan(l.caster, T_W_B_, cfg_.rig.T_B_L, index * scanPeriod(cfg_), scanSeed(cfg_, index));
    }
    if (options_.tamper_scan) options_.tamper_scan(index, scan);
    return scan;
  }

  cv::Mat readCameraImage(const io::CameraStream& stream, const std::string& what, std::size_t index) const override {
    const std::shared_ptr<const CameraFrame> f = frame(stream, index);
    const cv::Mat* img = what == "rgb" ? &f->rgb : what == "depth" ? &f->depth : what == "thermal" ? &f->thermal
                       : what == "label" ? &f->label : what == "instance" ? &f->instance : nullptr;
    if (!img || img->empty()) throw std::invalid_argument("live simulation: camera '" + stream.name + "' has no " + what + " image");
    return *img;  // shared, read-only: cv::Mat copies share the pixels
  }

  std::vector<core::Detection2D> readBoxes(const io::CameraStream& stream, std::size_t index) const override {
    return frame(stream, index)->boxes;
  }
  bool hasGroundTruthVoxels() const override { return false; }
  void readGroundTruthVoxels(std::vector<Eigen::Vector3i>&, std::vector<core::ClassId>&) const override {
    throw std::logic_error("live simulation: no ground-truth voxel map");
  }

 private:
  struct LidarSlot {
    LidarSlot(const World& w, const LidarModel& m) : caster(w), sim(m) {}
    std::mutex mutex;
    RayCaster caster;
    LidarSimulator sim;
  };
  struct CameraSlot {
    CameraSlot(const World& w, CameraRenderer r) : caster(w), renderer(std::move(r)) {}
    std::mutex mutex;
    RayCaster caster;
    CameraRenderer renderer;
    std::size_t index = 0;
    std::shared_ptr<const CameraFrame> last;
  };

  std::shared_ptr<const CameraFrame> frame(const io::CameraStream& stream, std::size_t index) const {
    std::size_t c = 0;
    while (c < cfg_.rig.cameras.size() && cfg_.rig.cameras[c].model.name != stream.name) ++c;
    if (c == cfg_.rig.cameras.size()) throw std::invalid_argument("live simulation: no camera '" + stream.name + "'");
    CameraSlot& s = *cameras_[c];
    std::lock_guard<std::mutex> lock(s.mutex);
    if (!s.last || s.index != index) {
      s.last = std::make_shared<const CameraFrame>(s.renderer.render(s.caster, T_W_B_, frameStamp(cfg_, c, index), frameSeed(cfg_, c, index)));
      s.index = index;
    }
    return s.last;
  }

  SimulationConfig cfg_;
  std::unique_ptr<World> world_;  // the casters hold a reference: it must not move
  geometry::Trajectory T_W_B_;
  LiveSimulationOptions options_;
  std::vector<std::unique_ptr<LidarSlot>> lidar_;
  std::vector<std::unique_ptr<CameraSlot>> cameras_;
};

}  // namespace

io::Sequence simulateLive(const SimulationConfig& cfg, const core::LabelSpace& space, LiveSimulationOptions options) {
  cfg.validate(kMaxTrajectoryDurationS);
  World world = generateWorld(cfg.world, space);
  geometry::Trajectory T_W_B = simulatedTrajectory(cfg, world);
  io::SequenceManifest manifest = manifestHead(cfg, space, "semfuse live simulation");
  io::LidarStream lidar = cfg.rig.lidar.stream(cfg.rig.T_B_L);
  const std::size_t n_scans = scanCount(cfg);
  for (std::size_t k = 0; k < n_scans; ++k) lidar.stamps_s.push_back(k * scanPeriod(cfg));
  manifest.lidars.push_back(lidar);
  const double sweeps_end = n_scans * scanPeriod(cfg);
  for (std::size_t c = 0; c < cfg.rig.cameras.size(); ++c) {
    io::CameraStream cam = cfg.rig.cameras[c].model.stream(cfg.rig.cameras[c].T_B_C);
    cam.rgb_jpeg_quality = cfg.rgb_jpeg_quality;
    for (std::size_t i = 0;; ++i) {
      const double t = frameStamp(cfg, c, i);
      if (!frameTaken(cfg, t, sweeps_end)) break;
      cam.stamps_s.push_back(t);
    }
    manifest.cameras.push_back(std::move(cam));
  }
  geometry::Trajectory traj_copy = T_W_B;
  auto store = std::make_shared<const LiveStore>(cfg, std::move(world), std::move(T_W_B), space, std::move(options));
  return io::Sequence::fromStore("live:" + cfg.name, std::move(manifest), std::move(traj_copy), std::move(store));
}

}  // namespace semfuse::sim
