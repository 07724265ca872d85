#include "semfuse/pipeline/runtime.hpp"

#include <limits>

#include "semfuse/core/allocation.hpp"
#include "semfuse/perception/image_models.hpp"
#include "semfuse/perception/lidar_segmenter.hpp"
#include "semfuse/pipeline/camera_stage.hpp"
#include "semfuse/pipeline/cloud_fusion_stage.hpp"
#include "semfuse/pipeline/image_fusion_stage.hpp"
#include "semfuse/pipeline/lidar_stage.hpp"
#include "semfuse/pipeline/mapping_stage.hpp"
#include "semfuse/pipeline/sink_stage.hpp"
#include "semfuse/pipeline/source_stage.hpp"

namespace semfuse::pipeline {

namespace {

/// Camera frames kept at most per camera for synchronisation: in kRealTime playback the
/// newest few (a frame not newer than a scan that waited in a queue); in kFast playback as
/// many as the cameras can run ahead of the LiDAR path through the bounded queues.
constexpr std::size_t kFramesKeptRealTime = 4, kFramesKeptFast = 64;

}  // namespace

struct Runtime::State {
  const io::Sequence& sequence;
  const core::LabelSpace& space;
  PipelineConfig config;
  const io::LidarStream& lidar_stream;
  std::size_t lidar = 0;  ///< index of lidar_stream in the manifest
  mapping::SemanticMap map;
  std::optional<perception::LidarSegmenter> own_network;
  const perception::LidarSegmenter* network = nullptr;
  std::unique_ptr<perception::ImageSegmenter> segmenter;
  std::unique_ptr<perception::ObjectDetector> rgb_detector, thermal_detector;
  std::optional<perception::NetworkPerception> networks;
  std::optional<ScanFusion> fusion;

  State(const io::Sequence& seq, const core::LabelSpace& sp, PipelineConfig cfg)
      : sequence(seq), space(sp), config(std::move(cfg)), lidar_stream(ScanFusion::pickLidar(seq, config.lidar)),
        lidar(static_cast<std::size_t>(&lidar_stream - seq.manifest().lidars.data())), map(config.map, sp.size()) {}
  void loadImageNetworks(perception::NetworkPerception::Networks& nets);
  void loadLidarNetwork(perception::NetworkPerception::Networks& nets, const perception::LidarSegmenter* given);
};

void Runtime::State::loadImageNetworks(perception::NetworkPerception::Networks& nets) {
  for (const auto& [name, scale] : config.camera_image_scales) {
    sequence.manifest().camera(name);  // throws for an unknown camera
    nets.image_scales[name] = scale;
  }
  if (config.camera_backend != Backend::kNetwork) return;
  segmenter = std::make_unique<perception::ImageSegmenter>(perception::loadImageModelConfig(config.camera_segmenter), space);
  if (!nets.image_scales.empty() && segmenter->config().input.resize != perception::ResizeMode::kScale) {
    throw std::invalid_argument("pipeline config: 'cameras.image_scales' needs a segmenter with 'input.resize: scale' (" +
                                config.camera_segmenter + " has another)");
  }
  rgb_detector = std::make_unique<perception::ObjectDetector>(perception::loadImageModelConfig(config.camera_detector), space);
  thermal_detector = std::make_unique<perception::ObjectDetector>(perception::loadImageModelConfig(config.thermal_detector), space);
  nets.segmenter = segmenter.get();
  nets.rgb_detector = rgb_detector.get();
  nets.thermal_detector = thermal_detector.get();
}

void Runtime::State::loadLidarNetwork(perception::NetworkPerception::Networks& nets, const perception::LidarSegmenter* given) {
  if (config.lidar_backend != Backend::kNetwork) return;
  if (!given) {
    const auto sensor = lidar_stream.projection();
    own_network.emplace(perception::loadLidarNetwork(config.lidar_model, &sensor, config.lidar_norm, config.lidar_adapt));
    given = &*own_network;
  }
  nets.lidar = network = given;
  nets.lidar_knn.enabled = config.lidar_knn;
}

Runtime::Runtime(const io::Sequence& sequence, const core::LabelSpace& space, PipelineConfig config,
                 const perception::SequencePerception* simulated, const perception::LidarSegmenter* network) {
  config.validate();
  if (!simulated && (config.lidar_backend == Backend::kSim || config.camera_backend == Backend::kSim)) {
    throw std::invalid_argument("pipeline: a 'sim' backend is configured but no simulated perception was given");
  }
  state_ = std::make_unique<State>(sequence, space, std::move(config));
  auto& s = *state_;
  for (const auto& [name, rate] : s.config.camera_rates_hz) sequence.manifest().camera(name);  // throws for an unknown camera
  perception::NetworkPerception::Networks nets;
  s.loadImageNetworks(nets);
  s.loadLidarNetwork(nets, network);
  const perception::SequencePerception* used = simulated;
  if (nets.lidar || nets.segmenter) {
    s.networks.emplace(std::move(nets), space.size(), space.name(), simulated);
    used = &*s.networks;
  }
  s.fusion.emplace(sequence, space, *used, s.config.lidar);
  // Eq. (5)'s FoV_vert / Res_vert from this LiDAR's beam table.
  const auto& beams = s.lidar_stream.beam_elevations_rad;
  if (beams.size() > 1) {
    const auto [lo, hi] = std::minmax_element(beams.begin(), beams.end());
    s.config.cloud.lidar_line_spacing_rad = (*hi - *lo) / static_cast<double>(beams.size());
  }
}

Runtime::~Runtime() = default;

const mapping::SemanticMap& Runtime::map() const { return state_->map; }
const ScanFusion& Runtime::scanFusion() const { return *state_->fusion; }
const PipelineConfig& Runtime::config() const { return state_->config; }
const perception::LidarSegmenter* Runtime::lidarNetwork() const { return state_->network; }

SequenceSource Runtime::sequenceSource() const {
  const auto& c = state_->config;
  const double end = c.duration_s > 0 ? c.start_s + c.duration_s : std::numeric_limits<double>::infinity();
  const double t0 = state_->sequence.trajectory().startTime();
  return SequenceSource(state_->sequence.manifest(), state_->lidar, t0 + c.start_s, t0 + end);
}

namespace {

/// The stages of one run, wired downstream first (each knows where its outputs go), started
/// upstream last, shut down in data-flow order, and reported in it.
class StageGraph {
 public:
  StageGraph(StageContext& ctx, const core::LabelSpace& space, mapping::SemanticMap& map, bool network, const PipelineSinks& sinks,
             const std::function<void(std::size_t, double)>& progress)
      : ctx_(ctx), sink_(ctx, sinks), mapping_(ctx, map, sink_.input(), progress), cloud_(ctx, mapping_.input()), lidar_(ctx, network, cloud_.input()) {
    const std::size_t n = ctx.manifest.cameras.size();
    images_.resize(n);
    std::size_t thermal_consumers = 1;  // cloud fusion is every frame buffer's consumer 0
    for (std::size_t c = 0; c < n; ++c) {
      if (!ctx.config.image_fusion || ctx.manifest.cameras[c].kind != io::CameraKind::kRgbd) continue;
      images_[c] = std::make_unique<ImageFusionStage>(ctx, space, c, thermal_consumers++, sink_.input(), sinks.image_probabilities);
    }
    for (std::size_t c = 0; c < n; ++c) {
      cameras_.push_back(std::make_unique<CameraStage>(ctx, c, images_[c] ? &images_[c]->input() : nullptr));
      const bool thermal = ctx.thermal && c == *ctx.thermal;
      ctx.buffers[c].configure(thermal ? thermal_consumers : 1, ctx.fast ? kFramesKeptFast : kFramesKeptRealTime);
    }
  }

  void start() {
    for (auto& c : cameras_) c->start();
    lidar_.start();  // returns after the network's warm-up
    cloud_.start();
    forImages([](ImageFusionStage& i) { i.start(); });
    mapping_.start();
    sink_.start();
  }

  Stage<Job>& lidar() { return lidar_; }
  std::vector<Stage<Job>*> cameras() {
    std::vector<Stage<Job>*> out;
    for (auto& c : cameras_) out.push_back(c.get());
    return out;
  }

  /// Each queue closes once its producers are done.
  void shutDown() {
    for (auto& c : cameras_) c->close();
    lidar_.close();
    for (auto& c : cameras_) c->join();
    lidar_.join();
    cloud_.close();
    forImages([](ImageFusionStage& i) { i.close(); });
    cloud_.join();
    forImages([](ImageFusionStage& i) { i.join(); });
    mapping_.close();
    mapping_.join();
    sink_.close();
    sink_.join();
  }

  /// The stages' rows in data-flow order, and the outputs' rates, latencies and sync counts.
  void report(SourceStage& playback, PipelineReport& rep) {
    std::vector<StageMetrics*> order{&playback.metrics()};
    for (auto& c : cameras_) order.push_back(&c->metrics());
    order.push_back(&lidar_.metrics());
    order.push_back(&cloud_.metrics());
    std::vector<double> image_latency;
    std::size_t image_cameras = 0;
    forImages([&](ImageFusionStage& i) {
      order.push_back(&i.metrics());
      image_latency.insert(image_latency.end(), i.latencies().begin(), i.latencies().end());
      rep.image_hz += outputRate(i.metrics().ms.size(), i.metrics().first_done, i.metrics().last_done);
      ++image_cameras;
    });
    if (ctx_.thermal) {  // the image fusions' searches for thermal frames, together
      FrameSyncStats& t = rep.image_sync[ctx_.manifest.cameras[*ctx_.thermal].name];
      forImages([&](ImageFusionStage& i) {
        t.matched += i.thermalSync().matched, t.too_old += i.thermalSync().too_old, t.none_yet += i.thermalSync().none_yet;
      });
    }
    order.push_back(&mapping_.metrics());
    order.push_back(&sink_.metrics());
    for (StageMetrics* m : order) rep.stages.push_back(m->report(rep.wall_s));
    if (image_cameras) rep.image_hz /= static_cast<double>(image_cameras);
    rep.scans_out = mapping_.latencies().size();
    rep.images_out = image_latency.size();
    rep.cloud_hz = outputRate(mapping_.metrics().ms.size(), mapping_.metrics().first_done, mapping_.metrics().last_done);
    rep.scan_latency_median_ms = 1e3 * quantile(mapping_.latencies(), 0.5);
    rep.scan_latency_p95_ms = 1e3 * quantile(mapping_.latencies(), 0.95);
    rep.image_latency_median_ms = 1e3 * quantile(image_latency, 0.5);
    rep.image_latency_p95_ms = 1e3 * quantile(image_latency, 0.95);
    rep.scan_sync = cloud_.sync();
    rep.memory = std::move(mapping_.memory());
  }

 private:
  template <typename F>
  void forImages(F f) {
    for (auto& i : images_) {
      if (i) f(*i);
    }
  }

  StageContext& ctx_;
  SinkStage sink_;
  MappingStage mapping_;
  CloudFusionStage cloud_;
  LidarStage lidar_;
  std::vector<std::unique_ptr<ImageFusionStage>> images_;  ///< per camera, RGB-D ones only
  std::vector<std::unique_ptr<CameraStage>> cameras_;
};

}  // namespace

PipelineReport Runtime::run(SensorSource& source, const PipelineSinks& sinks,
                            const std::function<void(std::size_t, double)>& progress) {
  State& s = *state_;
  core::keepLargeAllocationsInHeap();  // per-frame score images are 24 MiB: reuse, don't fault in
  if (s.config.map.max_voxels > 0) s.map.reserve(s.config.map.max_voxels);
  StageContext ctx(s.config, *s.fusion);
  StageGraph stages(ctx, s.space, s.map, s.network != nullptr, sinks, progress);
  stages.start();
  ctx.wall0 = Clock::now();
  const double cpu0 = processCpuSeconds();
  const std::uint64_t non_finite0 = s.sequence.nonFiniteRanges();
  SourceStage playback(ctx, s.lidar, stages.lidar(), stages.cameras());
  playback.play(source);
  stages.shutDown();
  ctx.control.rethrow();

  PipelineReport rep;
  rep.wall_s = seconds(Clock::now() - ctx.wall0);
  rep.data_s = playback.dataSeconds();
  rep.cpu_s = processCpuSeconds() - cpu0;
  rep.cpu_load = rep.wall_s > 0 ? rep.cpu_s / rep.wall_s : 0.0;
  rep.peak_rss_mb = peakResidentMemoryMb();
  rep.events_out_of_order = playback.outOfOrder();
  rep.events_unknown_stream = playback.unknownStream();
  rep.ranges_non_finite = s.sequence.nonFiniteRanges() - non_finite0;
  stages.report(playback, rep);
  return rep;
}

}  // namespace semfuse::pipeline
