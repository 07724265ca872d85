// `semfuse lidar-stats`: per-channel mean and standard deviation of the LiDAR network's
// inputs over a sequence's scans: the adapted normalisation of the paper (Sec. 3.2: the z
// and intensity statistics of the target sensor), written as YAML for the network config.
#include <iomanip>
#include <iostream>
#include <sstream>

#include "commands.hpp"
#include "progress.hpp"
#include "semfuse/io/file_util.hpp"
#include "semfuse/io/sequence.hpp"
#include "semfuse/perception/range_image_input.hpp"

namespace semfuse::apps {

std::string lidarStatsYaml(const std::string& sequence, std::size_t every, int subsample, const std::string& out) {
  if (every == 0) throw std::invalid_argument("--every must be positive");
  const io::Sequence seq = io::Sequence::open(sequence);
  if (seq.manifest().lidars.empty()) throw std::invalid_argument(sequence + ": the sequence has no LiDAR");
  const io::LidarStream& lidar = seq.manifest().lidars.front();
  perception::RangeInputConfig cfg;
  cfg.projection = lidar.projection();
  cfg.subsample = subsample;
  std::vector<core::PointCloud> clouds;
  ProgressBar bar("reading scans", (lidar.stamps_s.size() + every - 1) / every);
  for (std::size_t s = 0; s < lidar.stamps_s.size(); s += every) {
    clouds.push_back(io::rangeScanToCloud(seq.readScan(lidar, s), lidar));
    bar.update(clouds.size());
  }
  bar.finish();
  const auto stats = perception::channelStatistics(clouds, cfg);
  std::ostringstream comment;
  comment << "LiDAR input normalisation from " << clouds.size() << " scans of " << sequence << " (" << lidar.model << ", "
          << cfg.networkProjection().width << "x" << cfg.networkProjection().height << ")";
  const std::string yaml = perception::normYaml(cfg.channels, stats, comment.str());
  if (!out.empty()) io::atomicWriteText(out, yaml);
  return yaml;
}

void addLidarStatsCommand(CLI::App& app, const GlobalOptions&) {
  auto* cmd = app.add_subcommand("lidar-stats", "Input-channel statistics of a sequence's LiDAR scans (adapted normalisation)");
  auto seq_dir = std::make_shared<std::string>();
  auto out = std::make_shared<std::string>();
  auto every = std::make_shared<std::size_t>(5);
  auto subsample = std::make_shared<int>(2);
  cmd->add_option("--sequence", *seq_dir, "sequence folder")->required();
  cmd->add_option("--every", *every, "use every n-th scan")->capture_default_str();
  cmd->add_option("--subsample", *subsample, "range-image subsampling (1 or 2)")->capture_default_str();
  cmd->add_option("--out", *out, "YAML file to write (default: print only)");
  cmd->callback([=] {
    std::cout << lidarStatsYaml(*seq_dir, *every, *subsample, *out);
    if (!out->empty()) std::cout << *out << "\n";
  });
}

}  // namespace semfuse::apps
