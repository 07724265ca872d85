#include "semfuse/core/log_prob.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>

namespace semfuse::core {

float logSumExp(const float* x, std::size_t n) {
  assert(n > 0);
  bool nan = false;
  for (std::size_t i = 0; i < n; ++i) nan |= x[i] != x[i];
  if (nan) return std::numeric_limits<float>::quiet_NaN();
  const float x_m = max4(x, n);
  if (!std::isfinite(x_m)) return x_m;  // all -inf, or +inf: nothing to factor
  // Eq. (15)-(16): factor out the largest summand x_m (its first occurrence, m), then
  // log(1 + sum_{i != m} exp(x_i - x_m)), in chunks through a stack buffer.
  const std::size_t m = static_cast<std::size_t>(std::find(x, x + n, x_m) - x);
  constexpr std::size_t kChunk = 64;
  float e[kChunk];
  float sum = 0.0f;
  for (std::size_t off = 0; off < n; off += kChunk) {
    const std::size_t len = std::min(kChunk, n - off);
    expShifted(x + off, x_m, e, len);
    if (m >= off && m < off + len) e[m - off] = 0.0f;
    sum += sum4(e, len);
  }
  return x_m + std::log1p(sum);
}

void normalizeLog(float* log_p, std::size_t n) {
  const float s = logSumExp(log_p, n);
  for (std::size_t i = 0; i < n; ++i) log_p[i] = std::max(log_p[i] - s, kLogProbFloor);
}

void logSoftmax(const float* logits, float* out, std::size_t n) {
  const float s = logSumExp(logits, n);  // Eq. (2): p_i = exp(c_i) / sum_j exp(c_j)
  for (std::size_t i = 0; i < n; ++i) out[i] = std::max(logits[i] - s, kLogProbFloor);
}

void probToLog(const float* p, float* out_log, std::size_t n) {
  for (std::size_t i = 0; i < n; ++i) {
    out_log[i] = p[i] > 0.0f ? std::max(std::log(p[i]), kLogProbFloor) : kLogProbFloor;
  }
  normalizeLog(out_log, n);
}

void logToProb(const float* log_p, float* out_p, std::size_t n) {
  for (std::size_t i = 0; i < n; ++i) out_p[i] = expFast(log_p[i]);
}

void bayesUpdateLog(float* prior, const float* observation, std::size_t n) {
  for (std::size_t i = 0; i < n; ++i) prior[i] += observation[i];  // Eq. (14): S_i
  const float s = logSumExp(prior, n);                                // Eq. (17): S
  for (std::size_t i = 0; i < n; ++i) {
    prior[i] = std::max(prior[i] - s, kLogProbFloor);  // Eq. (13): L_i = S_i - S
  }
}

void maxEntropyLog(ClassId cls, float p, float* out_log, std::size_t n) {
  assert(cls < n && n > 1);
  const float pc = std::clamp(p, 1e-6f, 1.0f - 1e-6f);
  const float rest = std::log((1.0f - pc) / static_cast<float>(n - 1));
  for (std::size_t i = 0; i < n; ++i) out_log[i] = rest;
  out_log[cls] = std::log(pc);
}

ClassId argmax(const float* x, std::size_t n) {
  return static_cast<ClassId>(std::max_element(x, x + n) - x);
}

float entropyLog(const float* log_p, std::size_t n) {
  float h = 0.0f;
  for (std::size_t i = 0; i < n; ++i) h -= expFast(log_p[i]) * log_p[i];
  return h;
}

}  // namespace semfuse::core
