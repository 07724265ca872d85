#include "semfuse/perception/thermal_agc.hpp"

#include <algorithm>
#include <stdexcept>
#include <vector>

namespace semfuse::perception {

void ThermalAgcConfig::validate() const {
  if (!(tail_rejection >= 0 && tail_rejection < 0.5)) throw std::invalid_argument("ThermalAgcConfig.tail_rejection: must be in [0, 0.5)");
  if (!(plateau > 0 && plateau <= 1)) throw std::invalid_argument("ThermalAgcConfig.plateau: must be in (0, 1]");
  if (!(linear_mix >= 0 && linear_mix <= 1)) throw std::invalid_argument("ThermalAgcConfig.linear_mix: must be in [0, 1]");
}

cv::Mat thermalAgc(const cv::Mat& raw, const ThermalAgcConfig& c) {
  c.validate();
  if (raw.type() != CV_16UC1 || raw.empty()) throw std::invalid_argument("thermalAgc: expects a non-empty 16UC1 image");
  std::vector<std::uint32_t> hist(65536, 0);
  for (int v = 0; v < raw.rows; ++v) {
    const auto* row = raw.ptr<std::uint16_t>(v);
    for (int u = 0; u < raw.cols; ++u) ++hist[row[u]];
  }
  const double n = static_cast<double>(raw.total());
  // Tail rejection: the raw range that holds all but the extreme percentiles.
  int lo = 0, hi = 65535;
  for (double acc = 0; lo < 65535 && (acc += hist[lo]) <= c.tail_rejection * n;) ++lo;
  for (double acc = 0; hi > 0 && (acc += hist[hi]) <= c.tail_rejection * n;) --hi;
  cv::Mat out(raw.size(), CV_8UC1);
  if (hi <= lo) {
    out.setTo(128);
    return out;
  }
  // Plateau equalisation over [lo, hi]: clipped histogram, cumulated.
  const double plateau = c.plateau * n;
  // Each raw value maps to the middle of its share of the clipped histogram.
  std::vector<double> cdf(static_cast<std::size_t>(hi - lo + 1));
  double acc = 0;
  for (int r = lo; r <= hi; ++r) {
    const double bin = std::min<double>(hist[r], plateau);
    cdf[r - lo] = acc + 0.5 * bin;
    acc += bin;
  }
  std::vector<std::uint8_t> lut(65536);
  for (int r = 0; r < 65536; ++r) {
    const int k = std::clamp(r, lo, hi);
    const double eq = cdf[k - lo] / acc;
    const double lin = static_cast<double>(k - lo) / (hi - lo);
    lut[r] = static_cast<std::uint8_t>(std::clamp(255.0 * (c.linear_mix * lin + (1 - c.linear_mix) * eq) + 0.5, 0.0, 255.0));
  }
  for (int v = 0; v < raw.rows; ++v) {
    const auto* in = raw.ptr<std::uint16_t>(v);
    auto* o = out.ptr<std::uint8_t>(v);
    for (int u = 0; u < raw.cols; ++u) o[u] = lut[in[u]];
  }
  return out;
}

}  // namespace semfuse::perception
