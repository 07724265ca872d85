#pragma once
/// The fused semantic image (paper Sec. 3.3): the image CNN's distribution, smoothed over
/// time with the previous fused image warped into the current frame by its depth and the
/// relative pose (Eq. 6, alpha per class: 0.8 dynamic, 0.25 static, only where a valid
/// correspondence exists), then fused with RGB detections and with thermal detections that
/// reach the RGB image through the RGB-D depth (Eq. 7).

#include <optional>
#include <opencv2/core.hpp>
#include <vector>

#include "semfuse/core/label_space.hpp"
#include "semfuse/core/prob_image.hpp"
#include "semfuse/geometry/pinhole_camera.hpp"
#include "semfuse/geometry/se3.hpp"

namespace semfuse::fusion {

struct ImageFusionConfig {
  float alpha_dynamic = 0.80f;  ///< alpha of Eq. (6) for dynamic classes
  float alpha_static = 0.25f;   ///< ... and for static ones
  /// A warped pixel corresponds when its depth agrees with the current depth within this
  /// share of the depth (occlusions and disocclusions fail it).
  float max_relative_depth_error = 0.05f;
  void validate() const;
};

/// The thermal camera as the image fusion sees it.
struct ThermalView {
  const geometry::PinholeCamera* camera = nullptr;
  geometry::SE3 T_C_T;  ///< thermal camera in the RGB camera's frame (at the frame's time)
  std::vector<core::Detection2D> detections;  ///< in thermal pixel coordinates
};

struct ImageFusionStats {
  std::size_t pixels = 0, smoothed = 0, rgb_detection_pixels = 0, thermal_detection_pixels = 0;
};

class ImageFusion {
 public:
  ImageFusion(ImageFusionConfig config, const core::LabelSpace& space, geometry::PinholeCamera camera);

  /// Fuses one frame. `scores`: the CNN output at the camera's size (any ScoreKind);
  /// `depth_m`: 32FC1 metres, 0 where invalid (empty: no smoothing, no thermal); `T_W_C`:
  /// the camera pose at the frame's stamp. Returns probabilities (ScoreKind::kProbabilities),
  /// valid until the next call, and keeps them, with depth and pose, for the next frame.
  /// Throws std::invalid_argument naming the input whose size does not match the camera.
  /// Rows run in parallel on the calling TBB arena; the pixel work is vectorised (the
  /// kernels of core::simdLevel()).
  const core::ProbImage& fuse(const core::ProbImage& scores, const cv::Mat& depth_m, const geometry::SE3& T_W_C,
                       const std::vector<core::Detection2D>& rgb_detections,
                       const std::optional<ThermalView>& thermal, ImageFusionStats* stats = nullptr);
  /// Forgets the previous frame (a new sequence, or a gap in the stream).
  void reset();

 private:
  ImageFusionConfig config_;
  geometry::PinholeCamera camera_;
  std::vector<float> alpha_, beta_;  ///< per class: alpha of Eq. (6) and 1 - alpha
  std::vector<float> ray_x_, ray_y_;  ///< per pixel, the ray on the plane z = 1 (undistorted once)
  std::size_t classes_;
  core::ProbImage cur_, prev_;  ///< two buffers, swapped every frame
  bool has_prev_ = false;
  cv::Mat prev_depth_;
  geometry::SE3 prev_T_W_C_;
};

}  // namespace semfuse::fusion
