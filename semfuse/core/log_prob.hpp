#pragma once
/// Log-probability math of the paper (Sec. 3.3, 3.4). Class distributions are stored as
/// log-probabilities L_i = log P(l_i | X) (float, C values contiguous), because the naive
/// product of probabilities collapses to zero for confident, contradicting observations.
///
/// All functions take a pointer to C contiguous floats; none allocates.

#include <cstddef>

#include "semfuse/core/fast_math.hpp"
#include "semfuse/core/label_space.hpp"

namespace semfuse::core {


/// Lowest log-probability kept. Bayes updates clamp at it so that a voxel or point that saw
/// 1,000 confident observations of one class can still change its mind after a few dozen
/// contradicting ones, and so that no value ever becomes -inf (and then NaN).
inline constexpr float kLogProbFloor = -1000.0f;

/// log(sum_i exp(x_i)), with the largest term x_m factored out, Eq. (15)-(16):
/// log sum x = x_m + log(1 + sum_{i != m} exp(x_i - x_m)). Finite for finite input.
float logSumExp(const float* x, std::size_t n);

/// In-place L_i -= logsumexp(L): makes the distribution sum to one.
void normalizeLog(float* log_p, std::size_t n);

/// In-place L_i -= max_j L_j, clamped at kLogProbFloor: the distribution up to its
/// normaliser (at most log n away from normalizeLog), without a single exp. Where a
/// normalisation follows anyway (Eq. 13 cancels any constant), this is all a stored
/// distribution needs to stay bounded.
void shiftToMaxLog(float* log_p, std::size_t n);

/// Soft-max of class scores, Eq. (2), in log space: out_i = c_i - logsumexp(c).
/// `out` may alias `logits`.
void logSoftmax(const float* logits, float* out, std::size_t n);

/// Log of a probability vector, each entry clamped at kLogProbFloor (a zero stays finite);
/// then normalised, so that an input summing to 0.999 comes out as a distribution.
void probToLog(const float* p, float* out_log, std::size_t n);

/// exp of log-probabilities.
void logToProb(const float* log_p, float* out_p, std::size_t n);

/// Recursive Bayes update in log space, Eq. (8) as Eq. (13), (14) and (17):
///   S_i = L_{i,1:k-1} + L_{i,k}                          Eq. (14)
///   S   = S_m + log(1 + sum_{i != m} exp(S_i - S_m))     Eq. (17)
///   L_{i,1:k} = S_i - S                                  Eq. (13)
/// `prior` (L_{1:k-1}) is replaced by the posterior. Both inputs must be normalised
/// log-probabilities. Also serves Eq. (3) and (4): fusing two modalities is one update.
void bayesUpdateLog(float* prior, const float* observation, std::size_t n);

/// The maximum-entropy distribution for a detector that scores only one class (Sec. 3.3):
/// p_cls = p, and the rest 1 - p spread equally over the other C - 1 classes. p is clamped
/// into [1e-6, 1 - 1e-6] so that the result is finite. Written as log-probabilities.
void maxEntropyLog(ClassId cls, float p, float* out_log, std::size_t n);

/// The same completion as a likelihood ratio for probability-space Bayes: the completed
/// distribution is proportional to 1 for every class but `cls` and to the returned ratio
/// p / ((1 - p) / (C - 1)) for it (same clamp); the constant cancels in the normalisation.
float maxEntropyRatio(float p, std::size_t n);

/// Index of the largest entry (first one on ties).
ClassId argmax(const float* x, std::size_t n);

/// Shannon entropy in nats of a normalised log distribution.
float entropyLog(const float* log_p, std::size_t n);

}  // namespace semfuse::core
