#include "semfuse/core/prob_image.hpp"

#include <algorithm>
#include <stdexcept>
#include <string>

#include "semfuse/core/log_prob.hpp"

namespace semfuse::core {

ProbImage::ProbImage(int width, int height, int channels, ScoreKind kind, float fill)
    : width_(width), height_(height), channels_(channels), kind_(kind) {
  if (width <= 0 || height <= 0 || channels <= 0) {
    throw std::invalid_argument("ProbImage: size " + std::to_string(width) + "x" +
                                std::to_string(height) + "x" + std::to_string(channels) +
                                " must be positive");
  }
  data_.assign(static_cast<std::size_t>(width) * height * channels, fill);
}

ProbImage ProbImage::unset(int width, int height, int channels, ScoreKind kind) {
  ProbImage p;
  if (width <= 0 || height <= 0 || channels <= 0) return ProbImage(width, height, channels, kind);  // its error
  p.width_ = width;
  p.height_ = height;
  p.channels_ = channels;
  p.kind_ = kind;
  p.data_.resize(static_cast<std::size_t>(width) * height * channels);  // default-initialised: not written
  return p;
}

std::vector<ClassId> ProbImage::argmaxLabels() const {
  std::vector<ClassId> out(static_cast<std::size_t>(width_) * height_);
  for (std::size_t i = 0; i < out.size(); ++i) {
    out[i] = argmax(data_.data() + i * channels_, channels_);
  }
  return out;
}

float Box2D::iou(const Box2D& o) const {
  const float iw = std::min(x_max, o.x_max) - std::max(x_min, o.x_min);
  const float ih = std::min(y_max, o.y_max) - std::max(y_min, o.y_min);
  if (iw <= 0 || ih <= 0) return 0.0f;
  const float inter = iw * ih;
  return inter / (area() + o.area() - inter);
}

}  // namespace semfuse::core
