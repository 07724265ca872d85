#include "semfuse/pipeline/runtime.hpp"

#include <sys/resource.h>
#include <tbb/task_arena.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <condition_variable>
#include <deque>
#include <exception>
#include <future>
#include <fstream>
#include <iomanip>
#include <limits>
#include <mutex>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>
#include <variant>

#include "semfuse/core/allocation.hpp"
#include "semfuse/core/error.hpp"
#include "semfuse/core/logging.hpp"
#include "semfuse/geometry/pose_cache.hpp"
#include "semfuse/pipeline/bounded_queue.hpp"

namespace semfuse::pipeline {

using Clock = std::chrono::steady_clock;

namespace {

double threadCpuSeconds() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

double processCpuSeconds() {
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  const auto s = [](const timeval& t) { return static_cast<double>(t.tv_sec) + 1e-6 * static_cast<double>(t.tv_usec); };
  return s(ru.ru_utime) + s(ru.ru_stime);
}

double seconds(Clock::duration d) { return std::chrono::duration<double>(d).count(); }

double quantile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  const std::size_t k = std::min(v.size() - 1, static_cast<std::size_t>(std::floor(q * static_cast<double>(v.size() - 1) + 0.5)));
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
  return v[k];
}

/// Outputs per second from the first output to the last: the sustained rate, independent of
/// start-up and of the time the last inputs take to drain.
double outputRate(std::size_t n, const std::optional<Clock::time_point>& first, const std::optional<Clock::time_point>& last) {
  if (n < 2 || !first || !last || *last <= *first) return 0.0;
  return static_cast<double>(n - 1) / seconds(*last - *first);
}

/// Lowers the calling thread's priority by `nice` (Linux: niceness is per thread).
void niceThisThread(int nice) {
  if (nice == 0) return;
  const int now = getpriority(PRIO_PROCESS, static_cast<id_t>(gettid()));
  if (setpriority(PRIO_PROCESS, static_cast<id_t>(gettid()), now + nice) != 0) {
    core::logDebug("pipeline: could not renice a camera thread");
  }
}

constexpr std::size_t kNoFrame = std::numeric_limits<std::size_t>::max();
/// A fused image whose previous frame is older than this starts afresh (Eq. 6 needs a
/// recent correspondence; after a long gap moving objects have moved on).
constexpr double kImageFusionGapS = 0.5;
/// Camera frames kept at most per camera for synchronisation: in kRealTime playback the
/// newest few (a frame not newer than a scan that waited in a queue); in kFast playback as
/// many as the cameras can run ahead of the LiDAR path through the bounded queues.
constexpr std::size_t kFramesKeptRealTime = 4, kFramesKeptFast = 64;

/// An event on its way: released at `released`, with how many events of every camera had
/// been released before it (a scan in kFast playback waits for those to be perceived).
struct Job {
  SensorEvent event;
  std::vector<std::size_t> camera_released;
  Clock::time_point released;
};

struct ScanJob {
  Job job;
  core::PointCloud cloud;
};

struct FusedJob {
  Job job;
  ScanResult result;
};

struct ImageJob {
  Job job;
  std::shared_ptr<const CameraFrame> frame;
};

using SinkItem = std::variant<ScanResult, ImageResult>;

/// The perceived frames of one camera, for synchronisation. A frame is kept while a
/// consumer may still choose it: every consumer (cloud fusion; the image fusions for the
/// thermal camera) asks with non-decreasing stamps, so once each has asked at or after the
/// next frame's stamp, a frame is never the latest one not newer than the stamp again.
/// That makes kFast playback reproducible however far the cameras run ahead; `cap` bounds
/// the frames kept in any case (a stalled consumer in kRealTime playback).
class FrameBuffer {
 public:
  void configure(std::size_t consumers, std::size_t cap) {
    cursors_.assign(consumers, -std::numeric_limits<double>::infinity());
    cap_ = cap;
  }
  void add(std::shared_ptr<const CameraFrame> frame) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (frame) {
        frames_.push_back(std::move(frame));
        std::sort(frames_.begin(), frames_.end(), [](const auto& a, const auto& b) { return a->stamp_s < b->stamp_s; });
        evict();
      }
      ++processed_;
    }
    changed_.notify_all();
  }
  void abort() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      aborted_ = true;
    }
    changed_.notify_all();
  }
  /// The latest frame not newer than t within max_age, for `consumer`; with `wait_for`,
  /// first waits until that many of the camera's events have been perceived (or failed).
  std::shared_ptr<const CameraFrame> latest(std::size_t consumer, double t, double max_age, std::optional<std::size_t> wait_for,
                                            FrameSyncStats& stats) {
    std::unique_lock<std::mutex> lock(mutex_);
    if (wait_for) changed_.wait(lock, [&] { return aborted_ || processed_ >= *wait_for; });
    std::vector<double> stamps;
    for (const auto& f : frames_) stamps.push_back(f->stamp_s);
    const auto k = latestFrameWithin(stamps, t, max_age, &stats);
    std::shared_ptr<const CameraFrame> found = k ? frames_[*k] : nullptr;
    cursors_.at(consumer) = std::max(cursors_[consumer], t);
    evict();
    return found;
  }

 private:
  void evict() {
    const double done = cursors_.empty() ? std::numeric_limits<double>::infinity() : *std::min_element(cursors_.begin(), cursors_.end());
    while (frames_.size() > 1 && (frames_[1]->stamp_s <= done || frames_.size() > cap_)) frames_.pop_front();
  }

  std::mutex mutex_;
  std::condition_variable changed_;
  std::deque<std::shared_ptr<const CameraFrame>> frames_;
  std::vector<double> cursors_;
  std::size_t cap_ = 4;
  std::size_t processed_ = 0;
  bool aborted_ = false;
};

/// What a stage measures while it runs.
struct StageAcc {
  std::string name;
  std::mutex mutex;
  std::vector<double> ms;
  double cpu_s = 0;
  std::size_t failed = 0;
  std::size_t rate_skipped = 0;
  std::optional<Clock::time_point> first_done, last_done;
  std::function<QueueCounters()> queue;
  core::RateLimitedWarning failures;
  explicit StageAcc(std::string n) : name(n), failures(n + ": input skipped") {}
};

}  // namespace

// ---------------------------------------------------------------------------------------
// Sources and config

SequenceSource::SequenceSource(const io::SequenceManifest& m, std::size_t lidar, double begin_s, double end_s) {
  const auto in = [&](double t) { return t >= begin_s && t < end_s; };
  const io::LidarStream& l = m.lidars.at(lidar);
  for (std::size_t k = 0; k < l.stamps_s.size(); ++k) {
    // A scan is complete one revolution after its first column.
    if (in(l.stamps_s[k])) events_.push_back({SensorEvent::Kind::kLidar, lidar, k, l.stamps_s[k] + 1.0 / l.rate_hz});
  }
  for (std::size_t c = 0; c < m.cameras.size(); ++c) {
    const auto& s = m.cameras[c].stamps_s;
    for (std::size_t k = 0; k < s.size(); ++k) {
      if (in(s[k])) events_.push_back({SensorEvent::Kind::kCamera, c, k, s[k]});
    }
  }
  // By stamp; at equal stamps cameras first, so a scan finds frames taken at its end.
  std::stable_sort(events_.begin(), events_.end(), [](const SensorEvent& a, const SensorEvent& b) {
    if (a.stamp_s != b.stamp_s) return a.stamp_s < b.stamp_s;
    return a.kind == SensorEvent::Kind::kCamera && b.kind == SensorEvent::Kind::kLidar;
  });
}

std::optional<SensorEvent> SequenceSource::next() {
  if (next_ == events_.size()) return std::nullopt;
  return events_[next_++];
}

PipelineConfig::PipelineConfig() {
  // A bounded map for long runs: the paper's local map around the UAV.
  map.horizon_scans = 10;
  map.crop_radius_m = 80.0;
  map.max_voxels = 1'000'000;
}

void PipelineConfig::validate() const {
  const auto bad = [](const std::string& field, const std::string& why) {
    throw std::invalid_argument("pipeline config: '" + field + "' " + why);
  };
  if (!(speed > 0) || !std::isfinite(speed)) bad("playback.speed", "must be positive");
  if (!(start_s >= 0)) bad("playback.start_s", "must be >= 0");
  if (!(duration_s >= 0)) bad("playback.duration_s", "must be >= 0");
  if (lidar_backend != "sim" && lidar_backend != "network") bad("lidar.backend", "must be sim or network, not '" + lidar_backend + "'");
  if (lidar_backend == "network" && lidar_model.empty()) bad("lidar.model", "is required with the network backend");
  if (camera_backend != "sim" && camera_backend != "networks") {
    bad("cameras.backend", "must be sim (the simulator's camera error models) or networks (real image models), not '" + camera_backend + "'");
  }
  if (camera_backend == "networks") {
    if (camera_segmenter.empty()) bad("cameras.segmenter", "is required with the networks backend (a model YAML)");
    if (camera_detector.empty()) bad("cameras.detector", "is required with the networks backend (a model YAML)");
    if (thermal_detector.empty()) bad("cameras.thermal_detector", "is required with the networks backend (a model YAML)");
  }
  if (torch_threads < 1) bad("lidar.torch_threads", "must be >= 1");
  if (!(lidar_rate_hz >= 0)) bad("lidar.rate_hz", "must be >= 0");
  if (!(camera_rate_hz >= 0)) bad("cameras.rate_hz", "must be >= 0");
  for (const auto& [name, r] : camera_rates_hz) {
    if (!(r >= 0)) bad("cameras.rates_hz." + name, "must be >= 0");
  }
  for (const auto& [name, r] : camera_image_scales) {
    if (!(r > 0 && r <= 8)) bad("cameras.image_scales." + name, "must be in (0, 8]");
  }
  if (!(max_frame_age_s >= 0)) bad("sync.max_frame_age_s", "must be >= 0");
  if (queue_capacity < 1) bad("sync.queue_capacity", "must be >= 1");
  if (stage_threads < 1) bad("threads.stage", "must be >= 1");
  if (camera_nice < 0 || camera_nice > 19) bad("threads.camera_nice", "must be in 0..19");
  cloud.validate();
  image.validate();
  map.validate();
}

double PipelineConfig::cameraRate(const std::string& name) const {
  const auto it = camera_rates_hz.find(name);
  return it == camera_rates_hz.end() ? camera_rate_hz : it->second;
}

// ---------------------------------------------------------------------------------------
// The runtime

struct Runtime::State {
  const io::Sequence& sequence;
  const core::LabelSpace& space;
  PipelineConfig config;
  ScanFusion fusion;
  std::size_t lidar = 0;
  mapping::SemanticMap map;
  const perception::LidarSegmenter* network = nullptr;
  std::unique_ptr<perception::ImageSegmenter> segmenter;
  std::unique_ptr<perception::ObjectDetector> rgb_detector, thermal_detector;

  State(const io::Sequence& seq, const core::LabelSpace& sp, PipelineConfig cfg)
      : sequence(seq), space(sp), config(std::move(cfg)), fusion(seq, sp, {}, config.lidar), map(config.map, sp.size()) {}
};

Runtime::Runtime(const io::Sequence& sequence, const core::LabelSpace& space, PipelineConfig config,
                 const perception::LidarSegmenter* network) {
  config.validate();
  state_ = std::make_unique<State>(sequence, space, std::move(config));
  auto& s = *state_;
  const auto& m = sequence.manifest();
  for (std::size_t k = 0; k < m.lidars.size(); ++k) {
    if (&m.lidars[k] == &s.fusion.lidar()) s.lidar = k;
  }
  for (const auto& [name, rate] : s.config.camera_rates_hz) m.camera(name);  // throws for an unknown camera
  ScanFusion::ImageNetworks nets;
  for (const auto& [name, scale] : s.config.camera_image_scales) {
    const auto& cam = m.camera(name);  // throws for an unknown camera
    nets.image_scales[static_cast<std::size_t>(&cam - m.cameras.data())] = scale;
  }
  if (s.config.lidar_backend == "network") {
    if (!network) throw std::invalid_argument("pipeline config: the network LiDAR backend needs a loaded network");
    s.fusion.setLidarNetwork(network);
    s.network = network;
  }
  if (s.config.camera_backend == "networks") {
    s.segmenter = std::make_unique<perception::ImageSegmenter>(perception::loadImageModelConfig(s.config.camera_segmenter), space);
    if (!nets.image_scales.empty() && s.segmenter->config().input.resize != perception::ResizeMode::kScale) {
      throw std::invalid_argument("pipeline config: 'cameras.image_scales' needs a segmenter with 'input.resize: scale' (" +
                                  s.config.camera_segmenter + " has another)");
    }
    s.rgb_detector = std::make_unique<perception::ObjectDetector>(perception::loadImageModelConfig(s.config.camera_detector), space);
    s.thermal_detector = std::make_unique<perception::ObjectDetector>(perception::loadImageModelConfig(s.config.thermal_detector), space);
    nets.segmenter = s.segmenter.get();
    nets.rgb_detector = s.rgb_detector.get();
    nets.thermal_detector = s.thermal_detector.get();
    s.fusion.setImageNetworks(nets);
  }
  // Eq. (5)'s FoV_vert / Res_vert from this LiDAR's beam table.
  const auto& beams = s.fusion.lidar().beam_elevations_rad;
  if (beams.size() > 1) {
    const auto [lo, hi] = std::minmax_element(beams.begin(), beams.end());
    s.config.cloud.lidar_line_spacing_rad = (*hi - *lo) / static_cast<double>(beams.size());
  }
}

Runtime::~Runtime() = default;

const mapping::SemanticMap& Runtime::map() const { return state_->map; }
const ScanFusion& Runtime::scanFusion() const { return state_->fusion; }

SequenceSource Runtime::sequenceSource() const {
  const auto& c = state_->config;
  const double end = c.duration_s > 0 ? c.start_s + c.duration_s : std::numeric_limits<double>::infinity();
  const double t0 = state_->sequence.trajectory().startTime();
  return SequenceSource(state_->sequence.manifest(), state_->lidar, t0 + c.start_s, t0 + end);
}

PipelineReport Runtime::run(SensorSource& source, const PipelineSinks& sinks,
                            const std::function<void(std::size_t, double)>& progress) {
  State& s = *state_;
  const PipelineConfig& cfg = s.config;
  core::keepLargeAllocationsInHeap();  // per-frame score images are 24 MiB: reuse, don't fault in
  if (cfg.map.max_voxels > 0) s.map.reserve(cfg.map.max_voxels);
  const auto& m = s.sequence.manifest();
  const std::size_t num_cameras = m.cameras.size();
  const bool fast = cfg.playback == Playback::kFast;
  const QueuePolicy policy = fast ? QueuePolicy::kBlock : QueuePolicy::kDropOldest;
  std::optional<std::size_t> thermal;
  for (std::size_t c = 0; c < num_cameras; ++c) {
    if (m.cameras[c].kind == "thermal" && !thermal) thermal = c;
  }

  // Queues and frame buffers.
  std::vector<std::unique_ptr<BoundedQueue<Job>>> camera_in;
  std::vector<std::unique_ptr<BoundedQueue<ImageJob>>> image_in(num_cameras);
  std::vector<FrameBuffer> buffers(num_cameras);
  for (std::size_t c = 0; c < num_cameras; ++c) {
    camera_in.push_back(std::make_unique<BoundedQueue<Job>>(cfg.queue_capacity, policy));
    if (cfg.image_fusion && m.cameras[c].kind == "rgbd") {
      image_in[c] = std::make_unique<BoundedQueue<ImageJob>>(cfg.queue_capacity, policy);
    }
  }
  // Consumers of the frame buffers: cloud fusion (0) for every camera; the image fusions
  // (1, 2, ...) for the thermal camera.
  std::vector<std::size_t> thermal_consumer(num_cameras, 0);
  std::size_t image_workers = 0;
  for (std::size_t c = 0; c < num_cameras; ++c) {
    if (image_in[c]) thermal_consumer[c] = 1 + image_workers++;
  }
  for (std::size_t c = 0; c < num_cameras; ++c) {
    buffers[c].configure(1 + (thermal && c == *thermal ? image_workers : 0), fast ? kFramesKeptFast : kFramesKeptRealTime);
  }
  BoundedQueue<Job> lidar_in(cfg.queue_capacity, policy);
  BoundedQueue<ScanJob> fuse_in(cfg.queue_capacity, policy);
  BoundedQueue<FusedJob> map_in(cfg.queue_capacity, policy);
  // Outputs are never dropped: a slow sink holds the pipeline back instead.
  BoundedQueue<SinkItem> sink_in(16, QueuePolicy::kBlock);

  // Stages, in the report's order.
  std::deque<StageAcc> stages;
  const auto stage = [&](const std::string& name, std::function<QueueCounters()> queue) -> StageAcc& {
    stages.emplace_back(name);
    stages.back().queue = std::move(queue);
    return stages.back();
  };
  std::vector<StageAcc*> camera_stage(num_cameras, nullptr), image_stage(num_cameras, nullptr);
  for (std::size_t c = 0; c < num_cameras; ++c) {
    camera_stage[c] = &stage((m.cameras[c].kind == "rgbd" ? "RGB-D perception " : "thermal detection ") + m.cameras[c].name,
                             [q = camera_in[c].get()] { return q->counters(); });
  }
  StageAcc& lidar_stage = stage(std::string("LiDAR ") + (cfg.lidar_backend == "network" ? "network " : "sim model ") + m.lidars[s.lidar].name,
                                [&] { return lidar_in.counters(); });
  StageAcc& fuse_stage = stage("cloud fusion", [&] { return fuse_in.counters(); });
  for (std::size_t c = 0; c < num_cameras; ++c) {
    if (image_in[c]) image_stage[c] = &stage("image fusion " + m.cameras[c].name, [q = image_in[c].get()] { return q->counters(); });
  }
  StageAcc& map_stage = stage("mapping", [&] { return map_in.counters(); });
  StageAcc& sink_stage = stage("output (writing and evaluation)", [&] { return sink_in.counters(); });

  std::map<std::string, FrameSyncStats> scan_sync, image_sync;
  std::vector<FrameSyncStats*> scan_sync_of(num_cameras);
  for (std::size_t c = 0; c < num_cameras; ++c) scan_sync_of[c] = &scan_sync[m.cameras[c].name];
  FrameSyncStats* image_sync_of = thermal ? &image_sync[m.cameras[*thermal].name] : nullptr;
  std::vector<MemorySample> memory;
  std::vector<double> scan_latency, image_latency;
  std::mutex latency_mutex;

  std::exception_ptr fatal;
  std::mutex fatal_mutex;
  std::atomic<bool> aborted{false};
  const auto abortAll = [&] {
    aborted = true;
    for (auto& q : camera_in) q->close();
    for (auto& q : image_in) {
      if (q) q->close();
    }
    lidar_in.close();
    fuse_in.close();
    map_in.close();
    sink_in.close();
    for (auto& b : buffers) b.abort();
  };

  Clock::time_point wall0 = Clock::now();  // reset when the playback starts
  double cpu0 = processCpuSeconds();

  // A stage's thread: pops inputs, runs `work` on each inside a TBB arena of the stage's
  // size, and measures it. An input that fails (a corrupt file, say) is skipped, counted
  // and logged; a failure of the runtime itself (a sink's exception) stops everything.
  const auto worker = [&](StageAcc& acc, auto& queue, auto work, int nice = 0, std::function<void()> init = {}) {
    return std::thread([&acc, &queue, work, nice, init, &cfg, &fatal, &fatal_mutex, &abortAll] {
      niceThisThread(nice);
      tbb::task_arena arena(cfg.stage_threads);
      if (init) {
        try {
          arena.execute(init);
        } catch (...) {
          std::lock_guard<std::mutex> lock(fatal_mutex);
          if (!fatal) fatal = std::current_exception();
          abortAll();
          return;
        }
      }
      while (auto item = queue.pop()) {
        const auto w0 = Clock::now();
        const double c0 = threadCpuSeconds();
        try {
          arena.execute([&] { work(*item); });
        } catch (const core::FileError& e) {
          std::lock_guard<std::mutex> lock(acc.mutex);
          ++acc.failed;
          acc.failures.report(e.what());
          continue;
        } catch (...) {
          std::lock_guard<std::mutex> lock(fatal_mutex);
          if (!fatal) fatal = std::current_exception();
          abortAll();
          return;
        }
        const Clock::time_point done = Clock::now();
        std::lock_guard<std::mutex> lock(acc.mutex);
        acc.ms.push_back(1e3 * seconds(done - w0));
        acc.cpu_s += threadCpuSeconds() - c0;
        if (!acc.first_done) acc.first_done = done;
        acc.last_done = done;
      }
    });
  };

  // Camera perception: the frame's segmentation and detections, kept for synchronisation and
  // handed to the image fusion.
  std::vector<std::thread> camera_threads, image_threads;
  for (std::size_t c = 0; c < num_cameras; ++c) {
    camera_threads.push_back(worker(*camera_stage[c], *camera_in[c], [&, c](const Job& job) {
      std::shared_ptr<const CameraFrame> frame;
      try {
        frame = std::make_shared<const CameraFrame>(s.fusion.loadFrame(c, job.event.index));
      } catch (...) {
        buffers[c].add(nullptr);  // counted as perceived: a scan waiting for it goes on
        throw;
      }
      buffers[c].add(frame);
      if (image_in[c]) image_in[c]->push(ImageJob{job, frame});
    }, cfg.camera_nice));
  }

  // LiDAR perception: the scan, its points and their class distribution.
  // Before the playback starts, the network runs once on this thread: LibTorch's thread
  // count is per calling thread (OpenMP), and the first pass allocates and spins up its
  // thread team (several times a normal pass), which would otherwise cost the first scans.
  std::promise<void> lidar_ready;
  std::thread lidar_thread = worker(
      lidar_stage, lidar_in, [&](const Job& job) { fuse_in.push(ScanJob{job, s.fusion.loadCloud(job.event.index)}); }, 0,
      [&] {
        struct Ready {
          std::promise<void>& p;
          ~Ready() { p.set_value(); }
        } ready{lidar_ready};
        if (!s.network) return;
        perception::configureTorchRuntime(cfg.torch_threads);
        try {
          if (s.fusion.numScans() > 0) s.fusion.loadCloud(0);
        } catch (const core::FileError& e) {
          core::logWarn(std::string("pipeline: the network's warm-up pass failed: ") + e.what());
        }
      });
  lidar_ready.get_future().wait();

  // Cloud fusion (Eq. 1-5) with each camera's latest frame within the age.
  std::thread fuse_thread = worker(fuse_stage, fuse_in, [&](ScanJob& in) {
    FusedJob out{in.job, {}};
    ScanResult& r = out.result;
    r.scan = in.job.event.index;
    r.frames.assign(num_cameras, kNoFrame);
    std::vector<std::shared_ptr<const CameraFrame>> held;
    std::vector<const CameraFrame*> frames;
    for (std::size_t c = 0; c < num_cameras; ++c) {
      const auto wait = fast ? std::optional<std::size_t>(in.job.camera_released[c]) : std::nullopt;
      if (auto f = buffers[c].latest(0, in.job.event.stamp_s, cfg.max_frame_age_s, wait, *scan_sync_of[c])) {
        r.frames[c] = f->index;
        frames.push_back(f.get());
        held.push_back(std::move(f));
      }
    }
    if (in.cloud.hasLogProbs()) r.lidar_labels = in.cloud.argmaxLabels();
    r.stats = s.fusion.fuse(in.cloud, frames, cfg.cloud, &r.in_camera);
    r.cloud = std::move(in.cloud);
    map_in.push(std::move(out));
  });

  // Image fusion (Eq. 6-7) per RGB-D camera, with the thermal camera's latest frame.
  for (std::size_t c = 0; c < num_cameras; ++c) {
    if (!image_in[c]) continue;
    image_threads.push_back(worker(*image_stage[c], *image_in[c], [&, c, fusion = std::make_shared<fusion::ImageFusion>(
                                                                              cfg.image, s.space, geometry::PinholeCamera(m.cameras[c].intrinsics)),
                                   thermal_camera = thermal ? std::make_shared<const geometry::PinholeCamera>(m.cameras[*thermal].intrinsics) : nullptr,
                                   last = std::make_shared<double>(-std::numeric_limits<double>::infinity())](const ImageJob& in) {
      const CameraFrame& f = *in.frame;
      const io::CameraStream& stream = m.cameras[c];
      const auto T_W_B = s.sequence.trajectory().tryPoseAt(f.stamp_s);
      if (!T_W_B) throw core::FileError(s.sequence.dir(), stream.name + " frame " + std::to_string(f.index) + ": stamp outside the trajectory");
      if (f.stamp_s - *last > kImageFusionGapS) fusion->reset();
      *last = f.stamp_s;
      ImageResult r;
      r.frame = in.frame;
      std::optional<fusion::ThermalView> tv;
      std::shared_ptr<const CameraFrame> thermal_frame;
      if (thermal) {
        const auto wait = fast ? std::optional<std::size_t>(in.job.camera_released[*thermal]) : std::nullopt;
        thermal_frame = buffers[*thermal].latest(thermal_consumer[c], f.stamp_s, cfg.max_frame_age_s, wait, *image_sync_of);
      }
      if (thermal_frame) {
        tv = fusion::ThermalView{&*thermal_camera, stream.T_B_S.inverse() * m.cameras[*thermal].T_B_S, thermal_frame->detections};
        r.thermal_frame = thermal_frame->index;
      }
      const core::ProbImage& fused = fusion->fuse(*f.scores, f.depth_m, *T_W_B * stream.T_B_S, f.detections, tv, &r.stats);
      const std::vector<core::ClassId> labels = fused.argmaxLabels();
      cv::Mat(fused.height(), fused.width(), CV_8UC1, const_cast<core::ClassId*>(labels.data())).copyTo(r.labels);
      if (sinks.image_probabilities && sinks.image_probabilities(c, f.index)) r.fused = fused;
      r.latency_s = seconds(Clock::now() - in.job.released);
      {
        std::lock_guard<std::mutex> lock(latency_mutex);
        image_latency.push_back(r.latency_s);
      }
      sink_in.push(std::move(r));
    }, cfg.camera_nice));
  }

  // Mapping (Sec. 3.4): the fused points de-skewed into W, integrated into the bounded map.
  std::size_t mapped = 0;
  std::thread map_thread = worker(map_stage, map_in, [&](FusedJob& in) {
    ScanResult& r = in.result;
    geometry::deskewToWorld(r.cloud, s.sequence.trajectory(), s.fusion.lidar().T_B_S);
    std::optional<Eigen::Vector3d> centre;
    if (const auto T = s.sequence.trajectory().tryPoseAt(r.cloud.stamp_s)) centre = (*T * s.fusion.lidar().T_B_S).translation();
    if (cfg.cloud.mode == fusion::FusionMode::kCameraOnly) {
      core::PointCloud seen = r.cloud;  // the sink gets every point; the map only those with evidence
      fusion::dropPointsOutsideCameras(seen, r.in_camera);
      s.map.integrate(seen, geometry::SE3(), centre);
    } else {
      s.map.integrate(r.cloud, geometry::SE3(), centre);
    }
    r.latency_s = seconds(Clock::now() - in.job.released);
    {
      std::lock_guard<std::mutex> lock(latency_mutex);
      scan_latency.push_back(r.latency_s);
      memory.push_back({seconds(Clock::now() - wall0), residentMemoryMb(), s.map.size()});
    }
    ++mapped;
    if (progress) progress(mapped, in.job.event.stamp_s);
    sink_in.push(std::move(r));
  });

  std::thread sink_thread = worker(sink_stage, sink_in, [&](const SinkItem& item) {
    if (const auto* r = std::get_if<ScanResult>(&item)) {
      if (sinks.scan) sinks.scan(*r);
    } else if (sinks.image) {
      sinks.image(std::get<ImageResult>(item));
    }
  });

  wall0 = Clock::now();
  cpu0 = processCpuSeconds();
  // The source: events released at their stamps (kRealTime) or as the queues take them.
  StageAcc& source_stage = stages.emplace_front("source (playback)");
  std::vector<std::size_t> camera_released(num_cameras, 0);
  std::vector<double> last_taken(num_cameras + 1, -std::numeric_limits<double>::infinity());
  std::optional<double> data0;
  double last_stamp = -std::numeric_limits<double>::infinity(), data_end = 0;
  std::size_t out_of_order = 0, unknown_stream = 0;
  const double source_cpu0 = threadCpuSeconds();
  std::size_t events_read = 0;
  source_stage.queue = [&events_read] { return QueueCounters{events_read, 0, 0}; };
  while (!aborted) {
    std::optional<SensorEvent> ev;
    Clock::time_point t_read = Clock::now();
    try {
      ev = source.next();
    } catch (...) {
      std::lock_guard<std::mutex> lock(fatal_mutex);
      if (!fatal) fatal = std::current_exception();
      abortAll();
      break;
    }
    if (!ev) break;
    ++events_read;
    const bool is_lidar = ev->kind == SensorEvent::Kind::kLidar;
    if ((is_lidar && ev->stream != s.lidar) || (!is_lidar && ev->stream >= num_cameras)) {
      ++unknown_stream;  // another LiDAR, or a stream the manifest does not have
      continue;
    }
    if (!(ev->stamp_s >= last_stamp)) {
      ++out_of_order;
      core::logWarn("pipeline: event of " + (is_lidar ? m.lidars[s.lidar].name : m.cameras[ev->stream].name) + " frame " +
                    std::to_string(ev->index) + " is older than the one before it: skipped");
      continue;
    }
    last_stamp = ev->stamp_s;
    if (!data0) data0 = ev->stamp_s;
    data_end = ev->stamp_s;
    if (!fast) {
      std::this_thread::sleep_until(wall0 + std::chrono::duration_cast<Clock::duration>(
                                                std::chrono::duration<double>((ev->stamp_s - *data0) / cfg.speed)));
      t_read = Clock::now();  // the source's time is reading and pushing, not waiting for the stamp
    }
    const std::size_t slot = is_lidar ? num_cameras : ev->stream;
    const double rate = is_lidar ? cfg.lidar_rate_hz : cfg.cameraRate(m.cameras[ev->stream].name);
    // The configured processing rate, with a 10 % tolerance for stamp jitter.
    if (rate > 0 && ev->stamp_s - last_taken[slot] < 0.9 / rate) {
      StageAcc& acc = is_lidar ? lidar_stage : *camera_stage[ev->stream];
      std::lock_guard<std::mutex> lock(acc.mutex);
      ++acc.rate_skipped;
      continue;
    }
    last_taken[slot] = ev->stamp_s;
    Job job{*ev, camera_released, Clock::now()};
    if (is_lidar) {
      lidar_in.push(std::move(job));
    } else if (camera_in[ev->stream]->push(std::move(job))) {
      ++camera_released[ev->stream];
    }
    const Clock::time_point done = Clock::now();  // this thread only: no lock needed
    source_stage.ms.push_back(1e3 * seconds(done - t_read));
    if (!source_stage.first_done) source_stage.first_done = done;
    source_stage.last_done = done;
  }
  source_stage.cpu_s = threadCpuSeconds() - source_cpu0;
  for (const StageAcc& a : stages) source_stage.rate_skipped += &a == &source_stage ? 0 : a.rate_skipped;
  if (out_of_order) core::logWarn("pipeline: " + std::to_string(out_of_order) + " out-of-order events skipped");
  if (unknown_stream) core::logWarn("pipeline: " + std::to_string(unknown_stream) + " events of other streams skipped");

  // Shut down in data-flow order: each queue closes once its producers are done.
  for (auto& q : camera_in) q->close();
  lidar_in.close();
  for (auto& t : camera_threads) t.join();
  lidar_thread.join();
  fuse_in.close();
  for (auto& q : image_in) {
    if (q) q->close();
  }
  fuse_thread.join();
  for (auto& t : image_threads) t.join();
  map_in.close();
  map_thread.join();
  sink_in.close();
  sink_thread.join();
  if (fatal) std::rethrow_exception(fatal);

  PipelineReport rep;
  rep.wall_s = seconds(Clock::now() - wall0);
  rep.data_s = data0 ? data_end - *data0 : 0.0;
  rep.cpu_s = processCpuSeconds() - cpu0;
  rep.cpu_load = rep.wall_s > 0 ? rep.cpu_s / rep.wall_s : 0.0;
  rep.peak_rss_mb = peakResidentMemoryMb();
  rep.events_out_of_order = out_of_order;
  rep.events_unknown_stream = unknown_stream;
  rep.scans_out = scan_latency.size();
  rep.images_out = image_latency.size();
  std::size_t image_cameras = 0;
  for (const auto& q : image_in) image_cameras += q ? 1 : 0;
  rep.cloud_hz = outputRate(map_stage.ms.size(), map_stage.first_done, map_stage.last_done);
  rep.image_hz = 0;
  for (std::size_t c = 0; c < num_cameras; ++c) {
    if (image_stage[c]) rep.image_hz += outputRate(image_stage[c]->ms.size(), image_stage[c]->first_done, image_stage[c]->last_done);
  }
  if (image_cameras) rep.image_hz /= static_cast<double>(image_cameras);
  rep.scan_latency_median_ms = 1e3 * quantile(scan_latency, 0.5);
  rep.scan_latency_p95_ms = 1e3 * quantile(scan_latency, 0.95);
  rep.image_latency_median_ms = 1e3 * quantile(image_latency, 0.5);
  rep.image_latency_p95_ms = 1e3 * quantile(image_latency, 0.95);
  rep.scan_sync = scan_sync;
  rep.image_sync = image_sync;
  rep.memory = std::move(memory);
  for (StageAcc& a : stages) {
    StageReport r;
    r.name = a.name;
    if (a.queue) {
      const QueueCounters q = a.queue();
      r.received = q.pushed;
      r.dropped = q.dropped;
      r.max_queue = q.max_depth;
    }
    r.processed = a.ms.size();
    r.failed = a.failed;
    r.rate_skipped = a.rate_skipped;
    r.median_ms = quantile(a.ms, 0.5);
    r.p95_ms = quantile(a.ms, 0.95);
    r.max_ms = a.ms.empty() ? 0.0 : *std::max_element(a.ms.begin(), a.ms.end());
    r.cpu_s = a.cpu_s;
    r.cpu_load = a.cpu_s / std::max(rep.wall_s, 1e-9);
    r.output_hz = outputRate(r.processed, a.first_done, a.last_done);
    rep.stages.push_back(r);
  }
  return rep;
}

// ---------------------------------------------------------------------------------------
// Reports

double residentMemoryMb() {
  std::ifstream statm("/proc/self/statm");
  double pages_total = 0, pages_resident = 0;
  if (!(statm >> pages_total >> pages_resident)) return 0.0;
  return pages_resident * static_cast<double>(sysconf(_SC_PAGESIZE)) / (1024.0 * 1024.0);
}

double peakResidentMemoryMb() {
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  return static_cast<double>(ru.ru_maxrss) / 1024.0;  // KiB on Linux
}

std::string PipelineReport::table() const {
  std::ostringstream o;
  o << std::fixed;
  o << "| stage | inputs | processed | dropped | rate-skipped | failed | median ms | p95 ms | CPU load | output Hz |\n"
    << "|---|---|---|---|---|---|---|---|---|---|\n";
  for (const StageReport& s : stages) {
    o << "| " << s.name << " | " << s.received << " | " << s.processed << " | " << s.dropped << " | " << s.rate_skipped << " | "
      << s.failed << " | " << std::setprecision(1) << s.median_ms << " | " << s.p95_ms << " | " << std::setprecision(1)
      << 100 * s.cpu_load << " % | " << std::setprecision(2) << s.output_hz << " |\n";
  }
  o << "| **whole process** | | " << scans_out << " scans, " << images_out << " images | | | | | | **" << std::setprecision(1)
    << 100 * cpu_load << " %** | cloud **" << std::setprecision(2) << cloud_hz << "**, image " << image_hz << " |\n";
  return o.str();
}

std::string PipelineReport::stagesCsv() const {
  std::ostringstream o;
  o << "stage,inputs,processed,dropped,rate_skipped,failed,max_queue,median_ms,p95_ms,max_ms,cpu_s,cpu_load,output_hz\n";
  for (const StageReport& s : stages) {
    o << '"' << s.name << "\"," << s.received << ',' << s.processed << ',' << s.dropped << ',' << s.rate_skipped << ',' << s.failed
      << ',' << s.max_queue << ',' << s.median_ms << ',' << s.p95_ms << ',' << s.max_ms << ',' << s.cpu_s << ',' << s.cpu_load << ','
      << s.output_hz << '\n';
  }
  return o.str();
}

std::string PipelineReport::memoryCsv() const {
  std::ostringstream o;
  o << "wall_s,rss_mb,map_voxels\n";
  for (const MemorySample& s : memory) o << s.wall_s << ',' << s.rss_mb << ',' << s.map_voxels << '\n';
  return o.str();
}

std::string PipelineReport::json() const {
  nlohmann::json j;
  j["wall_s"] = wall_s;
  j["data_s"] = data_s;
  j["cpu_s"] = cpu_s;
  j["cpu_load"] = cpu_load;
  j["peak_rss_mb"] = peak_rss_mb;
  j["scans_out"] = scans_out;
  j["events_out_of_order"] = events_out_of_order;
  j["events_unknown_stream"] = events_unknown_stream;
  j["images_out"] = images_out;
  j["cloud_hz"] = cloud_hz;
  j["image_hz_per_camera"] = image_hz;
  j["scan_latency_ms"] = {{"median", scan_latency_median_ms}, {"p95", scan_latency_p95_ms}};
  j["image_latency_ms"] = {{"median", image_latency_median_ms}, {"p95", image_latency_p95_ms}};
  for (const StageReport& s : stages) {
    j["stages"].push_back({{"name", s.name}, {"inputs", s.received}, {"processed", s.processed}, {"dropped", s.dropped},
                           {"rate_skipped", s.rate_skipped}, {"failed", s.failed}, {"max_queue", s.max_queue},
                           {"median_ms", s.median_ms}, {"p95_ms", s.p95_ms}, {"max_ms", s.max_ms}, {"cpu_s", s.cpu_s},
                           {"cpu_load", s.cpu_load}, {"output_hz", s.output_hz}});
  }
  const auto sync = [](const std::map<std::string, FrameSyncStats>& m) {
    nlohmann::json o = nlohmann::json::object();
    for (const auto& [name, st] : m) o[name] = {{"matched", st.matched}, {"too_old", st.too_old}, {"none_yet", st.none_yet}};
    return o;
  };
  j["scan_sync"] = sync(scan_sync);
  j["image_sync"] = sync(image_sync);
  if (!memory.empty()) {
    j["rss_mb"] = {{"first", memory.front().rss_mb}, {"last", memory.back().rss_mb}, {"peak", peak_rss_mb}};
  }
  return j.dump(2) + "\n";
}

}  // namespace semfuse::pipeline
