#include "semfuse/workflows/soak.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <deque>
#include <limits>
#include <mutex>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "semfuse/io/file_util.hpp"
#include "semfuse/pipeline/runtime.hpp"
#include "semfuse/pipeline/stage_runner.hpp"
#include "semfuse/sim/error_models.hpp"
#include "semfuse/sim/simulation.hpp"
#include "semfuse/workflows/demo.hpp"
#include "semfuse/workflows/simulate.hpp"
#include "semfuse/workflows/text.hpp"

namespace semfuse::workflows {

namespace fs = std::filesystem;

SoakOptions::SoakOptions() { lidar.model = kAdaptedModel; }

bool SoakSummary::ok() const {
  return std::all_of(faults.begin(), faults.end(), [](const SoakFault& f) { return f.accounted(); }) &&
         std::all_of(balance.begin(), balance.end(), [](const StageBalance& b) { return b.unaccounted == 0; });
}

namespace {

constexpr std::size_t kNone = std::numeric_limits<std::size_t>::max();

/// A camera that stops delivering for a while.
struct Outage {
  std::size_t camera = 0;
  double begin_s = 0, end_s = 0;
};

/// The recording's events with the faults of the plan: a camera's events withheld in its
/// outage, and once, the events before the latest delivered again (older than it: out of
/// order).
class FaultySource : public pipeline::SensorSource {
 public:
  FaultySource(pipeline::SensorSource& inner, std::vector<Outage> outages, double burst_at_s, std::size_t burst)
      : inner_(inner), outages_(std::move(outages)), withheld_(outages_.size(), 0), burst_at_s_(burst_at_s), burst_(burst) {}

  std::optional<pipeline::SensorEvent> next() override {
    if (!replay_.empty()) {
      const pipeline::SensorEvent e = replay_.front();
      replay_.pop_front();
      return e;
    }
    for (;;) {
      std::optional<pipeline::SensorEvent> e = inner_.next();
      if (!e) return e;
      if (withhold(*e)) continue;
      if (!burst_done_ && e->stamp_s >= burst_at_s_ && !recent_.empty()) {
        burst_done_ = true;
        // Those strictly older than the latest delivered; the latest itself would be a
        // duplicate at an equal stamp, not out of order.
        const double latest = recent_.back().stamp_s;
        for (const auto& r : recent_) {
          if (r.stamp_s < latest) replay_.push_back(r);
        }
        replayed_ = replay_.size();
        replay_.push_back(*e);
        remember(*e);
        const pipeline::SensorEvent first = replay_.front();
        replay_.pop_front();
        return first;
      }
      remember(*e);
      return e;
    }
  }
  std::size_t withheld(std::size_t outage) const { return withheld_[outage]; }
  std::size_t replayed() const { return replayed_; }

 private:
  bool withhold(const pipeline::SensorEvent& e) {
    if (e.kind != pipeline::SensorEvent::Kind::kCamera) return false;
    for (std::size_t k = 0; k < outages_.size(); ++k) {
      if (outages_[k].camera == e.stream && e.stamp_s >= outages_[k].begin_s && e.stamp_s < outages_[k].end_s) {
        ++withheld_[k];
        return true;
      }
    }
    return false;
  }
  void remember(const pipeline::SensorEvent& e) {
    recent_.push_back(e);
    if (recent_.size() > burst_ + 1) recent_.pop_front();
  }

  pipeline::SensorSource& inner_;
  std::vector<Outage> outages_;
  std::vector<std::size_t> withheld_;
  double burst_at_s_;
  std::size_t burst_;
  bool burst_done_ = false;
  std::size_t replayed_ = 0;
  std::deque<pipeline::SensorEvent> recent_, replay_;
};

/// NaN returns in chosen scans, counted as they are read.
struct NanFault {
  std::vector<std::size_t> scans;
  std::size_t every = 7;
  std::shared_ptr<std::atomic<std::size_t>> injected = std::make_shared<std::atomic<std::size_t>>(0);
  void operator()(std::size_t scan, io::RangeScan& s) const {
    if (std::find(scans.begin(), scans.end(), scan) == scans.end()) return;
    for (std::size_t i = 0; i < s.range_m.size(); i += every) s.range_m[i] = std::numeric_limits<float>::quiet_NaN(), ++*injected;
  }
};

double percentile(const std::vector<double>& v, double q) { return 1e3 * pipeline::quantile(v, q); }

/// What the sink and the mapping thread record: per-interval latencies and counts (the sink
/// thread), samples with the map's size (the mapping thread, which owns the map).
class SoakRecorder {
 public:
  SoakRecorder(const io::Sequence& seq, std::size_t lidar, std::vector<Outage> outages, double sample_every_s)
      : stamps_(seq.manifest().lidars.at(lidar).stamps_s),
        period_(1.0 / seq.manifest().lidars.at(lidar).rate_hz),
        outages_(std::move(outages)),
        missing_(outages_.size(), 0),
        in_window_(outages_.size(), 0),
        every_(sample_every_s) {}

  /// Sink thread. `window_from` per outage: scans ending at or after it (and before the
  /// outage's end) can have no frame of that camera.
  void scan(const pipeline::ScanResult& r, const std::vector<double>& window_from) {
    const double t = stamps_.at(r.scan) + period_;
    for (std::size_t k = 0; k < outages_.size(); ++k) {
      if (t >= window_from[k] && t < outages_[k].end_s) {
        ++in_window_[k];
        missing_[k] += r.frames.at(outages_[k].camera) == kNone;
      }
    }
    std::lock_guard<std::mutex> lock(mutex_);
    all_latency_.push_back(r.latency_s);
    interval_latency_.push_back(r.latency_s);
    ++interval_scans_;
  }
  void image() {
    std::lock_guard<std::mutex> lock(mutex_);
    ++interval_images_;
  }
  /// Mapping thread, after each scan: a sample once the data time passes the next boundary.
  std::optional<SoakSample> maybeSample(double data_s, std::size_t map_voxels, double wall_s) {
    if (data_s < next_) return std::nullopt;
    next_ += every_;
    SoakSample s;
    s.data_s = data_s;
    s.wall_s = wall_s;
    s.rss_mb = pipeline::residentMemoryMb();
    s.map_voxels = map_voxels;
    std::vector<double> lat;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      lat.swap(interval_latency_);
      s.scans = std::exchange(interval_scans_, 0);
      s.images = std::exchange(interval_images_, 0);
    }
    s.latency_p50_ms = percentile(lat, 0.5);
    s.latency_p95_ms = percentile(lat, 0.95);
    s.latency_p99_ms = percentile(lat, 0.99);
    s.latency_max_ms = percentile(lat, 1.0);
    return s;
  }
  void startAt(double data0_s) { next_ = data0_s + every_; }
  const std::vector<double>& latencies() const { return all_latency_; }  // after the run
  std::size_t missing(std::size_t k) const { return missing_[k]; }
  std::size_t inWindow(std::size_t k) const { return in_window_[k]; }

 private:
  const std::vector<double>& stamps_;
  double period_;
  std::vector<Outage> outages_;
  std::vector<std::size_t> missing_, in_window_;  // sink thread only
  double every_, next_ = 0;
  std::mutex mutex_;
  std::vector<double> all_latency_, interval_latency_;
  std::size_t interval_scans_ = 0, interval_images_ = 0;
};

std::string samplesCsv(const std::vector<SoakSample>& samples) {
  std::ostringstream o;
  o << "data_s,wall_s,rss_mb,map_voxels,scans,images,latency_p50_ms,latency_p95_ms,latency_p99_ms,latency_max_ms\n";
  for (const auto& s : samples) {
    o << fixed(s.data_s, 1) << ',' << fixed(s.wall_s, 1) << ',' << fixed(s.rss_mb, 1) << ',' << s.map_voxels << ',' << s.scans << ','
      << s.images << ',' << fixed(s.latency_p50_ms, 1) << ',' << fixed(s.latency_p95_ms, 1) << ',' << fixed(s.latency_p99_ms, 1) << ','
      << fixed(s.latency_max_ms, 1) << '\n';
  }
  return o.str();
}

std::size_t cameraIndex(const io::SequenceManifest& m, const std::string& name) {
  for (std::size_t c = 0; c < m.cameras.size(); ++c) {
    if (m.cameras[c].name == name) return c;
  }
  throw std::invalid_argument("soak: the rig has no camera '" + name + "'");
}

/// Every stage's inputs are processed, dropped, or failed, each counted; the source's events
/// are released, left out by the processing rate, or skipped as out of order or of another
/// stream. (The other stages never receive what the rate leaves out.)
std::vector<StageBalance> stageBalance(const pipeline::PipelineReport& rep) {
  std::vector<StageBalance> b;
  for (std::size_t k = 0; k < rep.stages.size(); ++k) {
    const pipeline::StageReport& s = rep.stages[k];
    std::size_t out = s.processed + s.dropped + s.failed;
    if (k == 0) out += s.rate_skipped + rep.events_out_of_order + rep.events_unknown_stream;  // the source, first in data-flow order
    b.push_back({s.name, static_cast<long long>(s.received) - static_cast<long long>(out)});
  }
  return b;
}

std::string soakMarkdown(const SoakOptions& o, const SoakSummary& s, const pipeline::PipelineReport& rep) {
  std::ostringstream md;
  md << "# semfuse soak: " << fixed(rep.data_s / 60, 1) << " min of live-simulated flight in " << fixed(rep.wall_s / 60, 1) << " min\n\n"
     << "LiDAR: " << (o.lidar.model.empty() ? std::string("the simulator's LiDAR model") : "network " + o.lidar.model) << "; "
     << std::thread::hardware_concurrency() << " cores; whole-process CPU " << fixed(100 * rep.cpu_load, 1) << " %; peak memory "
     << fixed(rep.peak_rss_mb, 0) << " MiB; map " << s.map_voxels << " voxels at the end.\n\n"
     << "Memory: resident " << fixed(s.rss_plateau_min_mb, 0) << " to " << fixed(s.rss_plateau_max_mb, 0) << " MiB from "
     << fixed(s.plateau_from_s / 60, 1) << " min on (the map at >= 95 % of its largest size): a spread of "
     << fixed(100 * s.rssSpread(), 1) << " %.\n\n"
     << "Scan latency (release to mapped): p50 " << fixed(s.latency_p50_ms, 1) << " ms, p95 " << fixed(s.latency_p95_ms, 1) << " ms, p99 "
     << fixed(s.latency_p99_ms, 1) << " ms, max " << fixed(s.latency_max_ms, 1) << " ms.\n\n"
     << "## Stages\n\n" << rep.table() << "\n";
  md << "Every stage's inputs are processed, dropped or failed: ";
  bool balanced = true;
  for (const auto& b : s.balance) balanced = balanced && b.unaccounted == 0;
  md << (balanced ? "yes, in every stage" : "NO") << ". Out-of-order events skipped: " << rep.events_out_of_order
     << "; non-finite ranges: " << rep.ranges_non_finite << ".\n\n## Faults\n\n| fault | at | length | injected | expected | counted |\n|---|---|---|---|---|---|\n";
  for (const auto& f : s.faults) {
    md << "| " << f.what << " | " << fixed(f.at_s, 1) << " s | " << fixed(f.length_s, 1) << " s | " << f.injected << " | " << f.expected
       << " | " << f.counted << (f.accounted() ? "" : " (MISMATCH)") << " |\n";
  }
  md << "\n## Every " << fixed(o.sample_every_s, 0) << " s\n\n| data min | RSS MiB | map voxels | scans | images | p50 ms | p95 ms | p99 ms | max ms |\n"
     << "|---|---|---|---|---|---|---|---|---|\n";
  for (const auto& x : s.samples) {
    md << "| " << fixed(x.data_s / 60, 1) << " | " << fixed(x.rss_mb, 0) << " | " << x.map_voxels << " | " << x.scans << " | " << x.images
       << " | " << fixed(x.latency_p50_ms, 1) << " | " << fixed(x.latency_p95_ms, 1) << " | " << fixed(x.latency_p99_ms, 1) << " | "
       << fixed(x.latency_max_ms, 1) << " |\n";
  }
  return md.str();
}

}  // namespace

SoakSummary runSoak(const SoakOptions& o, const core::LabelSpace& space, const Feedback& feedback) {
  if (!(o.duration_s >= 10)) throw std::invalid_argument("soak: the duration must be at least 10 s");
  if (!(o.sample_every_s > 0)) throw std::invalid_argument("soak: the sample interval must be positive");
  const fs::path out(o.out);
  fs::create_directories(out);
  RunOptions run;
  run.config = o.config;
  run.lidar = o.lidar;
  if (!run.lidar.model.empty() && !fs::exists(run.lidar.model)) {
    throw std::invalid_argument("soak: no LiDAR network at " + run.lidar.model + " (run it from the repository, or name one)");
  }
  const pipeline::PipelineConfig cfg = effectiveConfig(run);
  io::atomicWriteText(out / "config.yaml", pipeline::pipelineConfigYaml(cfg));

  SimulateOptions so;  // `semfuse simulate --seed S --duration D`'s flight: the demo's for seed 1
  so.seed = o.seed;
  so.duration_s = o.duration_s;
  so.no_gt_map = true;
  sim::SimulationConfig sc = simulationConfig(so);
  // Three NaN scans at 60 %; outages of up to a tenth of the duration.
  NanFault nan;
  const double rate = sc.rig.lidar.rate_hz;
  if (o.faults) {
    const auto k0 = static_cast<std::size_t>(0.6 * o.duration_s * rate);
    nan.scans = {k0, k0 + 1, k0 + 2};
  }
  sim::LiveSimulationOptions live;
  live.tamper_scan = nan;
  feedback.line("soak: a " + fixed(o.duration_s / 60, 1) + " min flight over the campus world (seed " + std::to_string(o.seed) +
                "), rendered live; setting up the world and its ray casters");
  const io::Sequence seq = sim::simulateLive(sc, space, live);
  const sim::SimulatedPerception simulated({}, space);
  pipeline::Runtime runtime(seq, space, cfg, &simulated);
  const auto lidar = static_cast<std::size_t>(&pipeline::ScanFusion::pickLidar(seq, cfg.lidar) - seq.manifest().lidars.data());

  std::vector<Outage> outages;
  std::vector<SoakFault> faults;
  const double burst_at = 0.4 * o.duration_s;
  const std::size_t burst = o.faults ? 20 : 0;
  if (o.faults) {
    const double len_top = std::min(30.0, 0.1 * o.duration_s), len_thermal = std::min(60.0, 0.1 * o.duration_s);
    outages.push_back({cameraIndex(seq.manifest(), "rgb_top"), 0.25 * o.duration_s, 0.25 * o.duration_s + len_top});
    outages.push_back({cameraIndex(seq.manifest(), "thermal"), 0.5 * o.duration_s, 0.5 * o.duration_s + len_thermal});
  }
  std::vector<double> window_from;  // a scan may still use a frame from before the outage
  for (const auto& w : outages) window_from.push_back(w.begin_s + cfg.max_frame_age_s);

  pipeline::SequenceSource recorded = runtime.sequenceSource();
  FaultySource source(recorded, outages, o.faults ? burst_at : std::numeric_limits<double>::infinity(), burst);
  SoakRecorder recorder(seq, lidar, outages, o.sample_every_s);
  recorder.startAt(seq.manifest().lidars[lidar].stamps_s.empty() ? 0.0 : seq.manifest().lidars[lidar].stamps_s.front());

  SoakSummary s;
  const auto wall0 = std::chrono::steady_clock::now();
  const std::size_t total_scans = seq.manifest().lidars[lidar].stamps_s.size();
  std::string csv_error;
  feedback.line("soak: " + std::to_string(total_scans) + " scans, " + std::to_string(seq.manifest().cameras.size()) + " cameras; " +
                playbackWords(cfg) + "; LiDAR: " + (cfg.lidar_backend == pipeline::Backend::kNetwork ? "network " + cfg.lidar_model : std::string("the simulator's model")) +
                (o.faults ? "; faults on" : "; no faults"));
  s.timing = runtime.run(
      source,
      {[&](const pipeline::ScanResult& r) { recorder.scan(r, window_from); }, [&](const pipeline::ImageResult&) { recorder.image(); }, {}},
      [&](std::size_t done, double data_s) {
        const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
        if (auto x = recorder.maybeSample(data_s, runtime.map().size(), wall)) {
          s.samples.push_back(*x);
          try {
            io::atomicWriteText(out / "soak.csv", samplesCsv(s.samples));
          } catch (const std::exception& e) {  // a full disk must not stop the run
            if (csv_error.empty()) csv_error = e.what(), core::logWarn(std::string("soak: ") + e.what());
          }
          feedback.line("soak: " + fixed(data_s / 60, 1) + " min, " + std::to_string(done) + "/" + std::to_string(total_scans) +
                        " scans; RSS " + fixed(x->rss_mb, 0) + " MiB; map " + std::to_string(x->map_voxels) + " voxels; latency p50 " +
                        fixed(x->latency_p50_ms, 0) + " ms, p99 " + fixed(x->latency_p99_ms, 0) + " ms");
        }
      });
  const pipeline::PipelineReport& rep = s.timing;
  s.map_voxels = runtime.map().size();
  const auto& lat = recorder.latencies();
  s.latency_p50_ms = percentile(lat, 0.5), s.latency_p95_ms = percentile(lat, 0.95);
  s.latency_p99_ms = percentile(lat, 0.99), s.latency_max_ms = percentile(lat, 1.0);
  s.balance = stageBalance(rep);

  // Memory once the map is full: from the first sample at >= 95 % of its largest size.
  std::size_t largest = 0;
  for (const auto& x : s.samples) largest = std::max(largest, x.map_voxels);
  bool plateau = false;
  for (const auto& x : s.samples) {
    if (!plateau && x.map_voxels >= 0.95 * largest) plateau = true, s.plateau_from_s = x.data_s, s.rss_plateau_min_mb = s.rss_plateau_max_mb = x.rss_mb;
    if (plateau) s.rss_plateau_min_mb = std::min(s.rss_plateau_min_mb, x.rss_mb), s.rss_plateau_max_mb = std::max(s.rss_plateau_max_mb, x.rss_mb);
  }

  for (std::size_t k = 0; k < outages.size(); ++k) {
    const auto& w = outages[k];
    const std::string cam = seq.manifest().cameras[w.camera].name;
    s.faults.push_back({"camera-outage", cam + " stops and resumes (scans fused without it)", w.begin_s, w.end_s - w.begin_s,
                        source.withheld(k), recorder.inWindow(k), recorder.missing(k)});
  }
  if (o.faults) {
    s.faults.push_back({"out-of-order", "a burst of stale events (skipped as out of order)", burst_at, 0, source.replayed(), source.replayed(),
                        rep.events_out_of_order});
    s.faults.push_back({"nan-returns", "scans with NaN returns (ranges taken as no return)", nan.scans.front() / rate, 3 / rate,
                        *nan.injected, *nan.injected, rep.ranges_non_finite});
  }

  const auto write = [&](const fs::path& p, const std::string& text) {
    io::atomicWriteText(p, text);
    s.written.push_back(p);
  };
  write(out / "soak.csv", samplesCsv(s.samples));
  write(out / "timing.csv", rep.stagesCsv());
  nlohmann::json j = {{"duration_s", o.duration_s}, {"seed", o.seed}, {"lidar", o.lidar.model.empty() ? std::string("sim") : o.lidar.model},
                      {"timing", nlohmann::json::parse(rep.json())}, {"map_voxels", s.map_voxels},
                      {"memory", {{"plateau_from_s", s.plateau_from_s}, {"rss_min_mb", s.rss_plateau_min_mb}, {"rss_max_mb", s.rss_plateau_max_mb},
                                  {"spread", s.rssSpread()}}},
                      {"latency_ms", {{"p50", s.latency_p50_ms}, {"p95", s.latency_p95_ms}, {"p99", s.latency_p99_ms}, {"max", s.latency_max_ms}}},
                      {"ok", s.ok()}};
  for (const auto& f : s.faults) {
    j["faults"].push_back({{"kind", f.kind}, {"what", f.what}, {"at_s", f.at_s}, {"length_s", f.length_s}, {"injected", f.injected},
                           {"expected", f.expected}, {"counted", f.counted}, {"accounted", f.accounted()}});
  }
  for (const auto& b : s.balance) j["balance"].push_back({{"stage", b.stage}, {"unaccounted", b.unaccounted}});
  write(out / "soak.json", j.dump(2) + "\n");
  write(out / "soak.md", soakMarkdown(o, s, rep));
  return s;
}

}  // namespace semfuse::workflows
