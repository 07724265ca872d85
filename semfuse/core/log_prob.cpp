#include "semfuse/core/log_prob.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>

namespace semfuse::core {

float logSumExp(const float* x, std::size_t n) {
  assert(n > 0);
  constexpr float kNegInf = -std::numeric_limits<float>::infinity();
  // In four-lane vectors, the tail padded with -inf. Chunks of 64 keep any n on the stack.
  constexpr std::size_t kChunk = 64;
  Float4 v[kChunk / 4];
  auto loadChunk = [&](std::size_t off, std::size_t len) {
    const std::size_t full = len / 4;
    for (std::size_t k = 0; k < full; ++k) v[k] = loadv<Float4>(x + off + 4 * k);
    if (len % 4) {
      Float4 t = {kNegInf, kNegInf, kNegInf, kNegInf};
      for (std::size_t j = 0; j < len % 4; ++j) t[j] = x[off + 4 * full + j];
      v[full] = t;
    }
    return (len + 3) / 4;
  };
  // The largest summand x_m; NaN anywhere gives NaN.
  Float4 mx = {kNegInf, kNegInf, kNegInf, kNegInf};
  Int4 nan = {};
  for (std::size_t off = 0; off < n; off += kChunk) {
    const std::size_t nv = loadChunk(off, std::min(kChunk, n - off));
    for (std::size_t k = 0; k < nv; ++k) mx = maxv(mx, v[k]), nan |= v[k] != v[k];
  }
  if (nan[0] | nan[1] | nan[2] | nan[3]) return std::numeric_limits<float>::quiet_NaN();
  const float x_m = std::max(std::max(mx[0], mx[1]), std::max(mx[2], mx[3]));
  if (!std::isfinite(x_m)) return x_m;  // all -inf, or +inf: nothing to factor
  // Eq. (15)-(17): log sum exp(x) = x_m + log(1 + sum_{i != m} exp(x_i - x_m)). The terms
  // equal to x_m are left out of the vector sum and counted instead (all but one of them
  // contribute exp(0) = 1), so that the small remainder keeps its precision.
  Float4 rest = {};
  Int4 ties = {};
  for (std::size_t off = 0; off < n; off += kChunk) {
    const std::size_t nv = loadChunk(off, std::min(kChunk, n - off));
    for (std::size_t k = 0; k < nv; ++k) {
      const Int4 is_max = v[k] == x_m;
      const Float4 e = expFast4(v[k] - x_m);
      rest += is_max ? Float4{} : e;
      ties -= is_max;  // true is -1
    }
  }
  const float sum = (rest[0] + rest[1]) + (rest[2] + rest[3]) + static_cast<float>(ties[0] + ties[1] + ties[2] + ties[3] - 1);
  return x_m + log1pFast(sum);
}

void normalizeLog(float* log_p, std::size_t n) {
  const float s = logSumExp(log_p, n);
  for (std::size_t i = 0; i < n; ++i) log_p[i] = std::max(log_p[i] - s, kLogProbFloor);
}

void shiftToMaxLog(float* log_p, std::size_t n) {
  const float m = max4(log_p, n);
  for (std::size_t i = 0; i < n; ++i) log_p[i] = std::max(log_p[i] - m, kLogProbFloor);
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

float maxEntropyRatio(float p, std::size_t n) {
  assert(n > 1);
  const float pc = std::clamp(p, 1e-6f, 1.0f - 1e-6f);
  return pc / ((1.0f - pc) / static_cast<float>(n - 1));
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
