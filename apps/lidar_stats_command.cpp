// `semfuse lidar-stats`: per-channel mean and standard deviation of the LiDAR network's
// inputs over a sequence's scans: the adapted normalisation of the paper (Sec. 3.2: the z
// and intensity statistics of the target sensor), written as YAML for the network config.
#include <iomanip>
#include <iostream>
#include <sstream>

#include "commands.hpp"
#include "progress.hpp"
#include "semfuse/workflows/lidar_stats.hpp"

namespace semfuse::apps {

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
    ConsoleFeedback feedback;
    const std::string yaml = workflows::lidarStatsYaml(*seq_dir, *every, *subsample, *out, feedback);
    feedback.finish();
    std::cout << yaml;
    if (!out->empty()) std::cout << *out << "\n";
  });
}

}  // namespace semfuse::apps
