#pragma once
/// The adapted normalisation of the paper (Sec. 3.2): per-channel mean and standard
/// deviation of the LiDAR network's inputs over a sequence's scans (the z and intensity
/// statistics of the target sensor, no labels needed), as the YAML a network config reads.

#include <string>

#include "semfuse/workflows/feedback.hpp"

namespace semfuse::workflows {

/// The statistics of the sequence's first LiDAR over every `every`-th scan, at the range
/// image's `subsample`; written to `out` when given (atomically); returns the YAML.
std::string lidarStatsYaml(const std::string& sequence, std::size_t every, int subsample, const std::string& out,
                           const Feedback& feedback = {});

}  // namespace semfuse::workflows
