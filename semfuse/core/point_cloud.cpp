#include "semfuse/core/point_cloud.hpp"

#include <cmath>
#include <stdexcept>
#include <algorithm>
#include <string>

#include "semfuse/core/log_prob.hpp"

namespace semfuse::core {

void PointCloud::reserve(std::size_t n) {
  positions.reserve(n);
  time_offset_s.reserve(n);
  intensity.reserve(n);
  ring.reserve(n);
}

bool PointCloud::hasRings() const {
  return std::any_of(ring.begin(), ring.end(), [](std::uint16_t r) { return r != 0; });
}

void PointCloud::push_back(const Eigen::Vector3f& p, float dt_s, float value,
                           std::uint16_t beam) {
  positions.push_back(p);
  time_offset_s.push_back(dt_s);
  intensity.push_back(value);
  ring.push_back(beam);
  // Present log-probabilities stay one row per point: the new point starts uniform.
  if (num_classes_ > 0) log_probs_.resize(log_probs_.size() + num_classes_, -std::log(static_cast<float>(num_classes_)));
}

void PointCloud::resize(std::size_t n) {
  positions.resize(n, Eigen::Vector3f::Zero());
  time_offset_s.resize(n, 0.0f);
  intensity.resize(n, 0.0f);
  ring.resize(n, 0);
  if (!labels.empty()) labels.resize(n, kUnknownClass);
  if (num_classes_ > 0) {
    log_probs_.resize(n * num_classes_, -std::log(static_cast<float>(num_classes_)));
  }
}

void PointCloud::initLogProbs(std::size_t num_classes) {
  if (num_classes < 2 || num_classes >= kUnknownClass) {
    throw std::invalid_argument("PointCloud::initLogProbs: num_classes " +
                                std::to_string(num_classes) + " outside 2..254");
  }
  num_classes_ = num_classes;
  log_probs_.assign(size() * num_classes, -std::log(static_cast<float>(num_classes)));
}

void PointCloud::clearLogProbs() {
  num_classes_ = 0;
  log_probs_.clear();
}

std::vector<ClassId> PointCloud::argmaxLabels() const {
  if (!hasLogProbs()) throw std::logic_error("PointCloud::argmaxLabels: no log-probabilities");
  std::vector<ClassId> out(size());
  for (std::size_t i = 0; i < size(); ++i) out[i] = argmax(logProbs(i), num_classes_);
  return out;
}

void PointCloud::validate() const {
  const std::size_t n = size();
  auto check = [n](std::size_t m, const char* field) {
    if (m != n) {
      throw std::invalid_argument(std::string("PointCloud field '") + field + "' has " +
                                  std::to_string(m) + " entries for " + std::to_string(n) +
                                  " points");
    }
  };
  check(time_offset_s.size(), "time_offset_s");
  check(intensity.size(), "intensity");
  check(ring.size(), "ring");
  if (!labels.empty()) check(labels.size(), "labels");
  if (num_classes_ > 0) check(log_probs_.size() / num_classes_, "log_probs");
  for (std::size_t i = 0; i < n; ++i) {
    if (!positions[i].allFinite()) {
      throw std::invalid_argument("PointCloud point " + std::to_string(i) +
                                  " has a non-finite coordinate");
    }
  }
}

std::size_t PointCloud::removeNonFinite() {
  std::size_t out = 0;
  const std::size_t n = size();
  const std::size_t c = num_classes_;
  for (std::size_t i = 0; i < n; ++i) {
    if (!positions[i].allFinite()) continue;
    if (out != i) {
      positions[out] = positions[i];
      time_offset_s[out] = time_offset_s[i];
      intensity[out] = intensity[i];
      ring[out] = ring[i];
      if (!labels.empty()) labels[out] = labels[i];
      for (std::size_t k = 0; k < c; ++k) log_probs_[out * c + k] = log_probs_[i * c + k];
    }
    ++out;
  }
  const std::size_t removed = n - out;
  resize(out);
  return removed;
}

}  // namespace semfuse::core
