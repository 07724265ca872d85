#pragma once
/// What a run of the online pipeline measured: per stage and for the whole process (the
/// paper's Table 2), as Markdown, CSV and JSON.

#include <cstddef>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "semfuse/pipeline/frame_sync.hpp"

namespace semfuse::pipeline {

/// The figures of one stage.
struct StageReport {
  std::string name;
  std::size_t received = 0;   ///< inputs offered to the stage
  std::size_t processed = 0;
  std::size_t dropped = 0;    ///< lost to drop-oldest
  std::size_t rate_skipped = 0;  ///< left out by the configured processing rate
  std::size_t failed = 0;     ///< inputs that could not be read (logged), skipped
  std::size_t max_queue = 0;
  double median_ms = 0, p95_ms = 0, max_ms = 0;  ///< processing time per input
  double cpu_s = 0;          ///< CPU time of the stage's thread
  double cpu_load = 0;       ///< cpu_s / wall time (1 = one core)
  double output_hz = 0;      ///< outputs per second, from the first output to the last
};

struct MemorySample {
  double wall_s = 0;
  double rss_mb = 0;
  std::size_t map_voxels = 0;
};

struct PipelineReport {
  double wall_s = 0;         ///< run time
  double data_s = 0;         ///< sensor time covered
  double cpu_s = 0;          ///< process CPU time (all threads, LibTorch's and TBB's included)
  double cpu_load = 0;       ///< cpu_s / wall_s
  double peak_rss_mb = 0;
  std::size_t scans_out = 0, images_out = 0;
  std::size_t events_out_of_order = 0;  ///< older than the event before them: skipped (logged)
  std::size_t events_unknown_stream = 0;  ///< of a stream the runtime does not run: skipped
  std::uint64_t ranges_non_finite = 0;    ///< LiDAR ranges not finite: taken as no return (logged)
  double cloud_hz = 0;       ///< fused, mapped scans per second (first to last output)
  double image_hz = 0;       ///< fused images per second per RGB-D camera (likewise)
  double scan_latency_median_ms = 0, scan_latency_p95_ms = 0;
  double image_latency_median_ms = 0, image_latency_p95_ms = 0;
  std::vector<StageReport> stages;
  std::map<std::string, FrameSyncStats> scan_sync;   ///< per camera: frames found for scans
  std::map<std::string, FrameSyncStats> image_sync;  ///< thermal frames found for images
  std::vector<MemorySample> memory;  ///< one sample per mapped scan
  /// The paper's Table 2, one row per stage and a total (Markdown).
  std::string table() const;
  std::string stagesCsv() const;
  std::string memoryCsv() const;
  std::string json() const;
};

/// Resident and peak memory of this process, MiB.
double residentMemoryMb();
double peakResidentMemoryMb();

}  // namespace semfuse::pipeline
