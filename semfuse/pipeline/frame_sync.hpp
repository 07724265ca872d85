#pragma once
/// Causal time synchronisation for the online pipeline: a LiDAR scan is fused with
/// each camera's latest frame that is not newer than the scan's reference stamp and not older
/// than a maximum age; with none, the scan goes on without that camera (counted). Unlike
/// ScanFusion's offline choice (the frame nearest to the middle of the sweep), this never
/// waits for a future frame, so a live system can use it.

#include <cstddef>
#include <optional>
#include <vector>

namespace semfuse::pipeline {

struct FrameSyncStats {
  std::size_t matched = 0;   ///< a frame within the age
  std::size_t too_old = 0;   ///< the latest frame is older than max_age_s
  std::size_t none_yet = 0;  ///< no frame at or before the stamp
};

/// Index of the latest stamp <= t with t - stamp <= max_age_s, std::nullopt otherwise.
/// `stamps_s` must be non-decreasing (std::invalid_argument naming the first index that is
/// not); equal stamps resolve to the last of them. Counts the outcome into `stats` if given.
std::optional<std::size_t> latestFrameWithin(const std::vector<double>& stamps_s, double t, double max_age_s,
                                             FrameSyncStats* stats = nullptr);

}  // namespace semfuse::pipeline
