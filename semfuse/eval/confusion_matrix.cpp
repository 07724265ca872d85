#include "semfuse/eval/confusion_matrix.hpp"

#include <iomanip>
#include <sstream>
#include <stdexcept>

namespace semfuse::eval {

ConfusionMatrix::ConfusionMatrix(std::size_t n) : n_(n), m_(n * n, 0), missed_(n, 0) {
  if (n == 0) throw std::invalid_argument("ConfusionMatrix: no classes");
}

void ConfusionMatrix::add(core::ClassId gt, core::ClassId pred, std::uint64_t count) {
  if (gt >= n_) return;
  if (pred >= n_) {
    missed_[gt] += count;
    return;
  }
  m_[gt * n_ + pred] += count;
}

void ConfusionMatrix::merge(const ConfusionMatrix& o) {
  if (o.n_ != n_) throw std::invalid_argument("ConfusionMatrix::merge: class counts differ");
  for (std::size_t i = 0; i < m_.size(); ++i) m_[i] += o.m_[i];
  for (std::size_t i = 0; i < n_; ++i) missed_[i] += o.missed_[i];
}

std::uint64_t ConfusionMatrix::groundTruthCount(std::size_t c) const {
  std::uint64_t s = missed_[c];
  for (std::size_t p = 0; p < n_; ++p) s += m_[c * n_ + p];
  return s;
}

std::uint64_t ConfusionMatrix::total() const {
  std::uint64_t s = 0;
  for (std::size_t c = 0; c < n_; ++c) s += groundTruthCount(c);
  return s;
}

std::optional<double> ConfusionMatrix::iou(std::size_t c) const {
  const std::uint64_t gt = groundTruthCount(c);
  if (gt == 0) return std::nullopt;
  std::uint64_t fp = 0;
  for (std::size_t g = 0; g < n_; ++g) if (g != c) fp += m_[g * n_ + c];
  const std::uint64_t tp = m_[c * n_ + c];
  return static_cast<double>(tp) / static_cast<double>(gt + fp);
}

double ConfusionMatrix::meanIou() const {
  double sum = 0;
  int n = 0;
  for (std::size_t c = 0; c < n_; ++c) {
    if (auto v = iou(c)) sum += *v, ++n;
  }
  return n ? sum / n : 0.0;
}

std::vector<std::size_t> ConfusionMatrix::absentClasses() const {
  std::vector<std::size_t> out;
  for (std::size_t c = 0; c < n_; ++c) if (!iou(c)) out.push_back(c);
  return out;
}

double ConfusionMatrix::accuracy() const {
  std::uint64_t tp = 0;
  for (std::size_t c = 0; c < n_; ++c) tp += m_[c * n_ + c];
  const std::uint64_t t = total();
  return t ? static_cast<double>(tp) / t : 0.0;
}

}  // namespace semfuse::eval
