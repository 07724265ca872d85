#include "semfuse/learning/calibration.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "semfuse/core/label_space.hpp"

namespace semfuse::learning {

CalibrationScore scoreCalibration(const CalibrationSamples& s, double temperature) {
  if (s.size() == 0) throw std::invalid_argument("scoreCalibration: no samples");
  if (!(std::isfinite(temperature) && temperature > 0.0)) throw std::invalid_argument("scoreCalibration: the temperature must be positive");
  if (s.classes < 2 || s.log_probs.size() != s.size() * s.classes) {
    throw std::invalid_argument("scoreCalibration: " + std::to_string(s.log_probs.size()) + " scores for " + std::to_string(s.size()) +
                                " samples of " + std::to_string(s.classes) + " classes");
  }
  constexpr int kBins = 15;  // Guo et al.'s reliability diagram
  std::vector<double> bin_conf(kBins, 0.0), bin_hits(kBins, 0.0);
  const double inv = 1.0 / temperature;
  const std::size_t C = s.classes;
  CalibrationScore r;
  for (std::size_t i = 0; i < s.size(); ++i) {
    const float* l = &s.log_probs[i * C];
    const std::int32_t y = s.labels[i];
    if (y < 0 || static_cast<std::size_t>(y) >= C) {
      throw std::invalid_argument("scoreCalibration: sample " + std::to_string(i) + " has label " + std::to_string(y) + " outside [0, " +
                                  std::to_string(C) + ")");
    }
    std::size_t top = 0;
    for (std::size_t c = 1; c < C; ++c) top = l[c] > l[top] ? c : top;
    // log softmax(l / T)_c = l_c / T - logsumexp(l / T), around the maximum for range.
    const double m = l[top] * inv;
    double sum = 0.0;
    for (std::size_t c = 0; c < C; ++c) sum += std::exp(l[c] * inv - m);
    const double lse = m + std::log(sum);
    r.nll += lse - l[y] * inv;
    const double p_top = std::exp(m - lse);
    const bool hit = top == static_cast<std::size_t>(y);
    r.confidence += p_top;
    r.accuracy += hit;
    const int b = std::min(kBins - 1, static_cast<int>(p_top * kBins));
    bin_conf[b] += p_top, bin_hits[b] += hit;
  }
  const double n = static_cast<double>(s.size());
  for (int b = 0; b < kBins; ++b) r.ece += std::abs(bin_hits[b] - bin_conf[b]) / n;  // sum_b |B_b|/n |acc_b - conf_b|
  r.nll /= n, r.confidence /= n, r.accuracy /= n;
  return r;
}

TemperatureFit fitTemperature(const CalibrationSamples& s) {
  TemperatureFit f;
  f.samples = s.size();
  f.before = scoreCalibration(s, 1.0);
  // Golden-section search over log T: the NLL is convex in 1 / T, so unimodal in log T.
  const double phi = (std::sqrt(5.0) - 1.0) / 2.0;
  double a = std::log(0.05), b = std::log(20.0);
  double x1 = b - phi * (b - a), x2 = a + phi * (b - a);
  double f1 = scoreCalibration(s, std::exp(x1)).nll, f2 = scoreCalibration(s, std::exp(x2)).nll;
  while (b - a > 1e-4) {
    if (f1 < f2) {
      b = x2, x2 = x1, f2 = f1;
      x1 = b - phi * (b - a);
      f1 = scoreCalibration(s, std::exp(x1)).nll;
    } else {
      a = x1, x1 = x2, f1 = f2;
      x2 = a + phi * (b - a);
      f2 = scoreCalibration(s, std::exp(x2)).nll;
    }
  }
  f.temperature = std::exp((a + b) / 2);
  f.after = scoreCalibration(s, f.temperature);
  return f;
}

CalibrationSamples collectCalibrationSamples(const perception::LidarSegmenter& network, const ScanDataset& scans,
                                             std::size_t max_samples,
                                             const std::function<void(std::size_t, std::size_t)>& progress) {
  const std::size_t C = static_cast<std::size_t>(network.config().net.classes);
  if (scans.empty()) throw std::invalid_argument("calibration: no scans");
  if (scans.numClasses() != C) {
    throw std::invalid_argument("calibration: the network has " + std::to_string(C) + " classes, the scans' label space " +
                                std::to_string(scans.numClasses()));
  }
  if (max_samples == 0) throw std::invalid_argument("calibration: max_samples must be positive");
  CalibrationSamples out;
  out.classes = C;
  const std::size_t per_scan = std::max<std::size_t>(1, max_samples / scans.size());
  std::vector<std::size_t> chosen;
  for (std::size_t s = 0; s < scans.size(); ++s) {
    core::PointCloud cloud = scans[s].cloud;
    std::vector<bool> with_pixel;
    network.segment(cloud, {}, 1, &with_pixel);
    chosen.clear();
    for (std::size_t i = 0; i < cloud.size(); ++i) {
      if (with_pixel[i] && i < cloud.labels.size() && cloud.labels[i] != core::kUnknownClass) chosen.push_back(i);
    }
    // Evenly spread over the scan's labelled points: every stride-th of them.
    const std::size_t stride = (chosen.size() + per_scan - 1) / per_scan;
    for (std::size_t k = 0; k < chosen.size(); k += std::max<std::size_t>(stride, 1)) {
      const std::size_t i = chosen[k];
      const float* lp = cloud.logProbs(i);
      out.log_probs.insert(out.log_probs.end(), lp, lp + C);
      out.labels.push_back(static_cast<std::int32_t>(cloud.labels[i]));
    }
    if (progress) progress(s + 1, scans.size());
  }
  if (out.size() == 0) throw std::invalid_argument("calibration: the scans have no labelled point the network sees");
  return out;
}

}  // namespace semfuse::learning
