#pragma once
/// Pinhole camera with OpenCV's radial-tangential (plumb bob) distortion k1 k2 p1 p2 k3.
/// Camera frame C: x right, y down, z forward (optical axis). Pixel (u, v): u right, v down,
/// the centre of the top-left pixel at (0, 0), as in OpenCV.

#include <Eigen/Core>
#include <optional>

namespace semfuse::geometry {

struct PinholeIntrinsics {
  int width = 0, height = 0;  ///< image size in pixels
  double fx = 0, fy = 0, cx = 0, cy = 0;
  double k1 = 0, k2 = 0, p1 = 0, p2 = 0, k3 = 0;
  /// Throws std::invalid_argument naming the field (size, focal length, principal point).
  void validate() const;
  bool hasDistortion() const { return k1 != 0 || k2 != 0 || p1 != 0 || p2 != 0 || k3 != 0; }
};

class PinholeCamera {
 public:
  PinholeCamera() = default;
  explicit PinholeCamera(const PinholeIntrinsics& intrinsics);

  const PinholeIntrinsics& intrinsics() const { return k_; }
  int width() const { return k_.width; }
  int height() const { return k_.height; }

  /// Pixel of a point p_C, or std::nullopt when it lies behind the camera (z below
  /// min_depth_m) or so far off-axis that the distortion polynomial no longer describes the
  /// lens (beyond the image corners' radius plus a margin, where it can fold back inside).
  /// The pixel may still be outside the image: see inImage().
  std::optional<Eigen::Vector2d> project(const Eigen::Vector3d& p_C,
                                         double min_depth_m = 1e-3) const;
  /// The ray through pixel (u, v) as a point on the plane z = 1 (undistorted iteratively).
  Eigen::Vector3d unproject(const Eigen::Vector2d& uv) const;
  /// True when (u, v) lies in the image, at least margin_px from its border.
  bool inImage(const Eigen::Vector2d& uv, double margin_px = 0.0) const;

  /// Apply / remove lens distortion on normalised coordinates (x/z, y/z).
  Eigen::Vector2d distort(const Eigen::Vector2d& xn) const;
  Eigen::Vector2d undistort(const Eigen::Vector2d& xd) const;

 private:
  PinholeIntrinsics k_;
  double max_r2_ = 0.0;  ///< largest valid squared normalised radius (see project())
};

}  // namespace semfuse::geometry
