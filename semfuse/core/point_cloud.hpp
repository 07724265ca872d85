#pragma once
/// A LiDAR point cloud, structure-of-arrays: one array per field, so that stages touch only
/// the fields they need. Points carry their own time, since a spinning LiDAR scan is rolling.

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "semfuse/core/label_space.hpp"

namespace semfuse::core {

class PointCloud {
 public:
  /// Scan reference stamp in seconds; point i was measured at stamp_s + time_offset_s[i].
  double stamp_s = 0.0;
  std::vector<Eigen::Vector3f> positions;  ///< metres, in the frame the producer states
  std::vector<float> time_offset_s;        ///< per point, relative to stamp_s
  std::vector<float> intensity;            ///< sensor-specific units (reflectivity, remission)
  /// Beam index (0 = top beam); 0 for every point where the source does not know it (a
  /// KITTI .bin whose point order is not the sensor's).
  std::vector<std::uint16_t> ring;
  std::vector<ClassId> labels;             ///< optional: empty, or one class per point

  std::size_t size() const { return positions.size(); }
  /// Whether the cloud knows its points' beams (some ring is not 0).
  bool hasRings() const;
  bool empty() const { return positions.empty(); }
  void reserve(std::size_t n);
  /// Appends a point to the always-present fields (positions, times, intensity, ring), and
  /// a uniform distribution when the cloud has log-probabilities. Labels are the caller's.
  void push_back(const Eigen::Vector3f& p, float time_offset_s, float intensity,
                 std::uint16_t ring);
  /// Resizes every present field (labels and log-probabilities only when present).
  void resize(std::size_t n);

  /// Time of point i in seconds.
  double pointTime(std::size_t i) const { return stamp_s + time_offset_s[i]; }

  // Class log-probabilities, C per point, point-major (N x C contiguous).
  std::size_t numClasses() const { return num_classes_; }
  bool hasLogProbs() const { return num_classes_ > 0; }
  /// Allocates C log-probabilities per point, each set to the uniform log(1/C).
  void initLogProbs(std::size_t num_classes);
  void clearLogProbs();
  float* logProbs(std::size_t i) { return log_probs_.data() + i * num_classes_; }
  const float* logProbs(std::size_t i) const { return log_probs_.data() + i * num_classes_; }
  const std::vector<float>& logProbData() const { return log_probs_; }
  /// The argmax class of every point (requires log-probabilities).
  std::vector<ClassId> argmaxLabels() const;

  /// Throws std::invalid_argument naming the field whose length differs from size(), or the
  /// index of the first non-finite position.
  void validate() const;
  /// Removes points with a non-finite coordinate from every field; returns how many.
  std::size_t removeNonFinite();

 private:
  std::size_t num_classes_ = 0;
  std::vector<float> log_probs_;
};

}  // namespace semfuse::core
