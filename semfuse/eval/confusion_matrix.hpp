#pragma once
/// Confusion matrices and intersection over union. Every IoU states what it counts:
/// point-wise, pixel-wise or voxel-wise (users of peer projects confuse them).

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "semfuse/core/label_space.hpp"

namespace semfuse::eval {

class ConfusionMatrix {
 public:
  explicit ConfusionMatrix(std::size_t num_classes);
  std::size_t numClasses() const { return n_; }
  /// Counts one sample. A ground truth of kUnknownClass (or >= C) is ignored; a prediction
  /// of kUnknownClass counts as a miss (a false negative of the ground-truth class).
  void add(core::ClassId ground_truth, core::ClassId prediction, std::uint64_t count = 1);
  void merge(const ConfusionMatrix& other);
  std::uint64_t at(std::size_t gt, std::size_t pred) const { return m_[gt * n_ + pred]; }
  std::uint64_t groundTruthCount(std::size_t c) const;
  std::uint64_t total() const;
  /// TP / (TP + FP + FN) of class c; std::nullopt when c is absent from the ground truth.
  std::optional<double> iou(std::size_t c) const;
  /// Mean IoU over the classes present in the ground truth.
  double meanIou() const;
  /// Classes absent from the ground truth (left out of the mean).
  std::vector<std::size_t> absentClasses() const;
  double accuracy() const;

 private:
  std::size_t n_;
  std::vector<std::uint64_t> m_;
  std::vector<std::uint64_t> missed_;  ///< per ground-truth class: predicted unknown
};


}  // namespace semfuse::eval
