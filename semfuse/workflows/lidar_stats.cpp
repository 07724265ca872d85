#include "semfuse/workflows/lidar_stats.hpp"

#include <sstream>

#include "semfuse/io/file_util.hpp"
#include "semfuse/io/sequence.hpp"
#include "semfuse/perception/range_image_input.hpp"

namespace semfuse::workflows {

std::string lidarStatsYaml(const std::string& sequence, std::size_t every, int subsample, const std::string& out, const Feedback& feedback) {
  if (every == 0) throw std::invalid_argument("lidar statistics: every must be positive");
  const io::Sequence seq = io::Sequence::open(sequence);
  if (seq.manifest().lidars.empty()) throw std::invalid_argument(sequence + ": the sequence has no LiDAR");
  const io::LidarStream& lidar = seq.manifest().lidars.front();
  perception::RangeInputConfig cfg;
  cfg.projection = lidar.projection();
  cfg.subsample = subsample;
  std::vector<core::PointCloud> clouds;
  const std::size_t total = (lidar.stamps_s.size() + every - 1) / every;
  for (std::size_t s = 0; s < lidar.stamps_s.size(); s += every) {
    clouds.push_back(io::rangeScanToCloud(seq.readScan(lidar, s), lidar));
    feedback.step(clouds.size(), total, "reading scans");
  }
  const auto stats = perception::channelStatistics(clouds, cfg);
  std::ostringstream comment;
  comment << "LiDAR input normalisation from " << clouds.size() << " scans of " << sequence << " (" << lidar.model << ", "
          << cfg.networkProjection().width << "x" << cfg.networkProjection().height << ")";
  const std::string yaml = perception::normYaml(cfg.channels, stats, comment.str());
  if (!out.empty()) io::atomicWriteText(out, yaml);
  return yaml;
}

}  // namespace semfuse::workflows
