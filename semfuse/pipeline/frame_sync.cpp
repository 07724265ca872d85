#include "semfuse/pipeline/frame_sync.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace semfuse::pipeline {

std::optional<std::size_t> latestFrameWithin(const std::vector<double>& stamps, double t, double max_age_s,
                                             FrameSyncStats* stats) {
  if (!(max_age_s >= 0) || !std::isfinite(t)) throw std::invalid_argument("latestFrameWithin: t must be finite and max_age_s >= 0");
  const auto bad = std::is_sorted_until(stamps.begin(), stamps.end());
  if (bad != stamps.end()) {
    throw std::invalid_argument("latestFrameWithin: frame stamps out of order at index " +
                                std::to_string(bad - stamps.begin()));
  }
  const auto after = std::upper_bound(stamps.begin(), stamps.end(), t);  // first stamp > t
  if (after == stamps.begin()) {
    if (stats) ++stats->none_yet;
    return std::nullopt;
  }
  const std::size_t k = static_cast<std::size_t>(after - stamps.begin()) - 1;
  if (t - stamps[k] > max_age_s) {
    if (stats) ++stats->too_old;
    return std::nullopt;
  }
  if (stats) ++stats->matched;
  return k;
}

}  // namespace semfuse::pipeline
