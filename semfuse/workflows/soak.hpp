#pragma once
/// The soak (`semfuse soak`): a long simulated flight rendered live (sim::simulateLive, no
/// files) in real-time playback through the whole online pipeline with the LiDAR network,
/// with faults injected on the way, and a record of it every minute: resident memory, map
/// size, outputs, latency percentiles. It answers whether the system runs for an hour on a
/// UAV: memory flat once the map is full, every input accounted for, every fault counted.
///
/// The faults, at fixed fractions of the duration:
/// - a camera stream stops and resumes (rgb_top at 25 %, the thermal camera at 50 %; 30 s
///   and 60 s, shortened to a tenth of the duration in short soaks);
/// - a burst of out-of-order stamps (at 40 %: the 20 events before the latest are delivered
///   again, older than it);
/// - scans with NaN returns (at 60 %, three scans with every 7th range NaN).

#include <filesystem>
#include <string>
#include <vector>

#include "semfuse/core/label_space.hpp"
#include "semfuse/pipeline/pipeline_report.hpp"
#include "semfuse/workflows/feedback.hpp"
#include "semfuse/workflows/run_and_evaluate.hpp"

namespace semfuse::workflows {

struct SoakOptions {
  double duration_s = 3600;
  std::string out = "soak-out";
  std::string config;        ///< pipeline YAML (empty: the defaults); its playback must be realtime
  LidarModelChoice lidar;    ///< the LiDAR network (empty model: the simulator's LiDAR model)
  bool faults = true;
  std::uint64_t seed = 1;    ///< world, flight and noise
  double sample_every_s = 60;  ///< one row of soak.csv per this much sensor time
  SoakOptions();
};

/// One row of soak.csv: the interval since the row before.
struct SoakSample {
  double data_s = 0, wall_s = 0;
  double rss_mb = 0;
  std::size_t map_voxels = 0;
  std::size_t scans = 0, images = 0;  ///< out in this interval
  double latency_p50_ms = 0, latency_p95_ms = 0, latency_p99_ms = 0, latency_max_ms = 0;
};

/// A fault, what it should cause and what the pipeline counted of it.
struct SoakFault {
  std::string kind;     ///< camera-outage, out-of-order, nan-returns
  std::string what;     ///< in words
  double at_s = 0, length_s = 0;
  std::size_t injected = 0;  ///< events withheld, events replayed, NaN ranges read
  std::size_t expected = 0;  ///< what the pipeline should count
  std::size_t counted = 0;   ///< what it counted
  bool accounted() const { return counted == expected; }
};

/// A stage's inputs that are neither processed, dropped nor failed (0 when all is well).
struct StageBalance {
  std::string stage;
  long long unaccounted = 0;
};

struct SoakSummary {
  std::vector<SoakSample> samples;
  std::vector<SoakFault> faults;
  std::vector<StageBalance> balance;
  pipeline::PipelineReport timing;
  double plateau_from_s = 0;   ///< data time from which the map holds >= 95 % of its largest size
  double rss_plateau_min_mb = 0, rss_plateau_max_mb = 0;
  double rssSpread() const { return rss_plateau_min_mb > 0 ? rss_plateau_max_mb / rss_plateau_min_mb - 1 : 0; }
  double latency_p50_ms = 0, latency_p95_ms = 0, latency_p99_ms = 0, latency_max_ms = 0;  ///< over the whole run
  std::size_t map_voxels = 0;
  bool ok() const;  ///< every fault counted and every stage balanced
  std::vector<std::filesystem::path> written;
};

/// Runs the soak and writes OUT/soak.csv (rewritten every sample, so an interrupted soak
/// keeps its record), OUT/timing.csv, OUT/soak.json and OUT/soak.md. Says a line per sample.
SoakSummary runSoak(const SoakOptions& options, const core::LabelSpace& space, const Feedback& feedback = {});

}  // namespace semfuse::workflows
