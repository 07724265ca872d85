#include "semfuse/pipeline/pipeline_report.hpp"

#include <sys/resource.h>
#include <unistd.h>

#include <fstream>
#include <iomanip>
#include <nlohmann/json.hpp>
#include <sstream>

namespace semfuse::pipeline {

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
  j["ranges_non_finite"] = ranges_non_finite;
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
