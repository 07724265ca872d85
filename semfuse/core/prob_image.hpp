#pragma once
/// Class-score images (H x W x C, pixel-major: the C scores of a pixel are contiguous) and
/// 2D detections, as produced by image segmentation and object detection.

#include <cstdint>
#include <memory>
#include <optional>
#include <utility>
#include <vector>

#include "semfuse/core/label_space.hpp"

namespace semfuse::core {

/// What the numbers in a score image are; the consumer converts (softmax, Eq. (2)) as needed.
enum class ScoreKind { kLogits, kProbabilities, kLogProbabilities };

/// std::allocator whose value construction without arguments leaves a float as it is: a
/// score image that a producer writes whole is not zero-filled first (0.45 ms of 24 MB for a
/// camera's 848 x 480 x 15 probabilities).
template <class T>
struct DefaultInitAllocator : std::allocator<T> {
  template <class U>
  struct rebind {
    using other = DefaultInitAllocator<U>;
  };
  using std::allocator<T>::allocator;
  template <class U>
  void construct(U* p) noexcept {
    ::new (static_cast<void*>(p)) U;
  }
  template <class U, class... Args>
  void construct(U* p, Args&&... args) {
    ::new (static_cast<void*>(p)) U(std::forward<Args>(args)...);
  }
};

/// The scores of a ProbImage.
using ScoreBuffer = std::vector<float, DefaultInitAllocator<float>>;

class ProbImage {
 public:
  ProbImage() = default;
  /// An image of width x height pixels with C channels, all set to `fill`.
  ProbImage(int width, int height, int channels, ScoreKind kind, float fill = 0.0f);
  /// The same with the scores left unset, for a producer that writes every one of them.
  static ProbImage unset(int width, int height, int channels, ScoreKind kind);

  int width() const { return width_; }
  int height() const { return height_; }
  int channels() const { return channels_; }
  ScoreKind kind() const { return kind_; }
  bool empty() const { return data_.empty(); }

  /// Scores of pixel (u, v): column u, row v. No bounds check in release builds.
  float* at(int u, int v) { return data_.data() + index(u, v); }
  const float* at(int u, int v) const { return data_.data() + index(u, v); }
  ScoreBuffer& data() { return data_; }
  const ScoreBuffer& data() const { return data_; }

  /// The argmax class per pixel, row-major (H x W).
  std::vector<ClassId> argmaxLabels() const;

 private:
  std::size_t index(int u, int v) const {
    return (static_cast<std::size_t>(v) * width_ + u) * channels_;
  }
  int width_ = 0, height_ = 0, channels_ = 0;
  ScoreKind kind_ = ScoreKind::kLogits;
  ScoreBuffer data_;
};

/// An axis-aligned image box in pixels; x to the right, y down, max exclusive.
struct Box2D {
  float x_min = 0, y_min = 0, x_max = 0, y_max = 0;
  float width() const { return x_max - x_min; }
  float height() const { return y_max - y_min; }
  float centerX() const { return 0.5f * (x_min + x_max); }
  float centerY() const { return 0.5f * (y_min + y_max); }
  float area() const { return width() > 0 && height() > 0 ? width() * height() : 0.0f; }
  bool contains(float u, float v) const {
    return u >= x_min && u < x_max && v >= y_min && v < y_max;
  }
  /// Intersection over union with another box (0 when disjoint).
  float iou(const Box2D& other) const;
};

/// One detection, its class already in the label space of the consumer.
struct Detection2D {
  Box2D box;
  ClassId class_id = kUnknownClass;
  float score = 0.0f;                      ///< detector confidence in [0, 1]
  std::optional<float> visible_fraction;   ///< ground truth only: unoccluded share
  std::optional<std::uint32_t> instance;   ///< ground truth only: object instance id
};

}  // namespace semfuse::core
