#include "semfuse/pipeline/runtime.hpp"

#include <limits>

#include "semfuse/core/allocation.hpp"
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

std::optional<std::size_t> firstThermal(const io::SequenceManifest& m) {
  for (std::size_t c = 0; c < m.cameras.size(); ++c) {
    if (m.cameras[c].kind == io::CameraKind::kThermal) return c;
  }
  return std::nullopt;
}

}  // namespace

StageContext::StageContext(const PipelineConfig& cfg, const ScanFusion& f)
    : config(cfg),
      fusion(f),
      sequence(f.sequence()),
      manifest(f.sequence().manifest()),
      fast(cfg.playback == Playback::kFast),
      policy(fast ? QueuePolicy::kBlock : QueuePolicy::kDropOldest),
      thermal(firstThermal(manifest)),
      buffers(manifest.cameras.size()) {
  control.onAbort([this] {
    for (auto& b : buffers) b.abort();
  });
}

struct Runtime::State {
  const io::Sequence& sequence;
  const core::LabelSpace& space;
  PipelineConfig config;
  ScanFusion fusion;
  std::size_t lidar = 0;
  mapping::SemanticMap map;
  std::optional<perception::LidarSegmenter> own_network;
  const perception::LidarSegmenter* network = nullptr;
  std::unique_ptr<perception::ImageSegmenter> segmenter;
  std::unique_ptr<perception::ObjectDetector> rgb_detector, thermal_detector;

  State(const io::Sequence& seq, const core::LabelSpace& sp, PipelineConfig cfg)
      : sequence(seq), space(sp), config(std::move(cfg)), fusion(seq, sp, {}, config.lidar), map(config.map, sp.size()) {}
  void loadImageNetworks();
};

void Runtime::State::loadImageNetworks() {
  const auto& m = sequence.manifest();
  ScanFusion::ImageNetworks nets;
  for (const auto& [name, scale] : config.camera_image_scales) {
    const auto& cam = m.camera(name);  // throws for an unknown camera
    nets.image_scales[static_cast<std::size_t>(&cam - m.cameras.data())] = scale;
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
  fusion.setImageNetworks(nets);
}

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
  s.loadImageNetworks();
  if (s.config.lidar_backend == Backend::kNetwork) {
    if (!network) {
      const auto sensor = s.fusion.lidar().projection();
      s.own_network.emplace(perception::loadLidarNetwork(s.config.lidar_model, &sensor, s.config.lidar_norm, s.config.lidar_adapt));
      network = &*s.own_network;
    }
    s.fusion.setLidarNetwork(network);
    s.network = network;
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
const PipelineConfig& Runtime::config() const { return state_->config; }
const perception::LidarSegmenter* Runtime::lidarNetwork() const { return state_->network; }

SequenceSource Runtime::sequenceSource() const {
  const auto& c = state_->config;
  const double end = c.duration_s > 0 ? c.start_s + c.duration_s : std::numeric_limits<double>::infinity();
  const double t0 = state_->sequence.trajectory().startTime();
  return SequenceSource(state_->sequence.manifest(), state_->lidar, t0 + c.start_s, t0 + end);
}

PipelineReport Runtime::run(SensorSource& source, const PipelineSinks& sinks,
                            const std::function<void(std::size_t, double)>& progress) {
  State& s = *state_;
  core::keepLargeAllocationsInHeap();  // per-frame score images are 24 MiB: reuse, don't fault in
  if (s.config.map.max_voxels > 0) s.map.reserve(s.config.map.max_voxels);
  StageContext ctx(s.config, s.fusion);
  const std::size_t num_cameras = ctx.manifest.cameras.size();

  // The stages, downstream first: each is built knowing where its outputs go.
  SinkStage sink(ctx, sinks);
  MappingStage mapping(ctx, s.map, sink.input(), progress);
  std::vector<std::unique_ptr<ImageFusionStage>> images(num_cameras);
  std::size_t thermal_consumers = 1;  // cloud fusion is every frame buffer's consumer 0
  for (std::size_t c = 0; c < num_cameras; ++c) {
    if (!s.config.image_fusion || ctx.manifest.cameras[c].kind != io::CameraKind::kRgbd) continue;
    images[c] = std::make_unique<ImageFusionStage>(ctx, s.space, c, thermal_consumers++, sink.input(), sinks.image_probabilities);
  }
  CloudFusionStage cloud(ctx, mapping.input());
  LidarStage lidar(ctx, s.network != nullptr, cloud.input());
  std::vector<std::unique_ptr<CameraStage>> cameras;
  for (std::size_t c = 0; c < num_cameras; ++c) {
    cameras.push_back(std::make_unique<CameraStage>(ctx, c, images[c] ? &images[c]->input() : nullptr));
    const bool thermal = ctx.thermal && c == *ctx.thermal;
    ctx.buffers[c].configure(thermal ? thermal_consumers : 1, ctx.fast ? kFramesKeptFast : kFramesKeptRealTime);
  }

  for (auto& c : cameras) c->start();
  lidar.start();  // returns after the network's warm-up
  cloud.start();
  for (auto& i : images) {
    if (i) i->start();
  }
  mapping.start();
  sink.start();

  ctx.wall0 = Clock::now();
  const double cpu0 = processCpuSeconds();
  std::vector<Stage<Job>*> camera_inputs;
  for (auto& c : cameras) camera_inputs.push_back(c.get());
  SourceStage playback(ctx, s.lidar, lidar, camera_inputs);
  playback.play(source);

  // Shut down in data-flow order: each queue closes once its producers are done.
  for (auto& c : cameras) c->close();
  lidar.close();
  for (auto& c : cameras) c->join();
  lidar.join();
  cloud.close();
  for (auto& i : images) {
    if (i) i->close();
  }
  cloud.join();
  for (auto& i : images) {
    if (i) i->join();
  }
  mapping.close();
  mapping.join();
  sink.close();
  sink.join();
  ctx.control.rethrow();

  PipelineReport rep;
  rep.wall_s = seconds(Clock::now() - ctx.wall0);
  rep.data_s = playback.dataSeconds();
  rep.cpu_s = processCpuSeconds() - cpu0;
  rep.cpu_load = rep.wall_s > 0 ? rep.cpu_s / rep.wall_s : 0.0;
  rep.peak_rss_mb = peakResidentMemoryMb();
  rep.events_out_of_order = playback.outOfOrder();
  rep.events_unknown_stream = playback.unknownStream();
  // The stages in the report's order: the data flow.
  std::vector<StageMetrics*> order{&playback.metrics()};
  for (auto& c : cameras) order.push_back(&c->metrics());
  order.push_back(&lidar.metrics());
  order.push_back(&cloud.metrics());
  std::vector<double> image_latency;
  std::size_t image_cameras = 0;
  for (auto& i : images) {
    if (!i) continue;
    order.push_back(&i->metrics());
    image_latency.insert(image_latency.end(), i->latencies().begin(), i->latencies().end());
    rep.image_hz += outputRate(i->metrics().ms.size(), i->metrics().first_done, i->metrics().last_done);
    ++image_cameras;
  }
  if (ctx.thermal) {  // the image fusions' searches for thermal frames, together
    FrameSyncStats& t = rep.image_sync[ctx.manifest.cameras[*ctx.thermal].name];
    for (auto& i : images) {
      if (i) t.matched += i->thermalSync().matched, t.too_old += i->thermalSync().too_old, t.none_yet += i->thermalSync().none_yet;
    }
  }
  order.push_back(&mapping.metrics());
  order.push_back(&sink.metrics());
  for (StageMetrics* m : order) rep.stages.push_back(m->report(rep.wall_s));
  if (image_cameras) rep.image_hz /= static_cast<double>(image_cameras);
  rep.scans_out = mapping.latencies().size();
  rep.images_out = image_latency.size();
  rep.cloud_hz = outputRate(mapping.metrics().ms.size(), mapping.metrics().first_done, mapping.metrics().last_done);
  rep.scan_latency_median_ms = 1e3 * quantile(mapping.latencies(), 0.5);
  rep.scan_latency_p95_ms = 1e3 * quantile(mapping.latencies(), 0.95);
  rep.image_latency_median_ms = 1e3 * quantile(image_latency, 0.5);
  rep.image_latency_p95_ms = 1e3 * quantile(image_latency, 0.95);
  rep.scan_sync = cloud.sync();
  rep.memory = std::move(mapping.memory());
  return rep;
}

}  // namespace semfuse::pipeline
