#pragma once
/// Pinhole camera with OpenCV's radial-tangential (plumb bob) distortion k1 k2 p1 p2 k3.
/// Camera frame C: x right, y down, z forward (optical axis). Pixel (u, v): u right, v down,
/// the centre of the top-left pixel at (0, 0), as in OpenCV.

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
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
  /// project() and inImage() of n points at once, in single precision and vectorised (the
  /// kernel of core::simdLevel()): point i is (x[i], y[i], z[i]) in a frame X, moved into
  /// the camera by T_C_X first. Writes the points that land in the image, in input order
  /// and compacted: index[j] names the point, (u[j], v[j]) is its pixel. Returns how many.
  /// Fusion projects whole blocks of a scan with it (most points miss a given camera).
  std::size_t projectVisible(const Eigen::Matrix<float, 3, 4>& T_C_X, const float* x, const float* y, const float* z,
                             std::size_t n, float min_depth_m, std::uint32_t* index, float* u, float* v) const;
  /// The ray through pixel (u, v) as a point on the plane z = 1 (undistorted iteratively).
  Eigen::Vector3d unproject(const Eigen::Vector2d& uv) const;
  /// True when (u, v) lies in the image, at least margin_px from its border.
  bool inImage(const Eigen::Vector2d& uv, double margin_px = 0.0) const;

  /// Apply / remove lens distortion on normalised coordinates (x/z, y/z).
  Eigen::Vector2d distort(const Eigen::Vector2d& xn) const;
  Eigen::Vector2d undistort(const Eigen::Vector2d& xd) const;
  /// The largest squared normalised radius project() accepts (infinite without distortion).
  double maxSquaredRadius() const { return max_r2_; }

 private:
  PinholeIntrinsics k_;
  double max_r2_ = 0.0;  ///< largest valid squared normalised radius (see project())
};

// Inline: fusion projects every LiDAR point into every camera.

inline Eigen::Vector2d PinholeCamera::distort(const Eigen::Vector2d& xn) const {
  const double x = xn.x(), y = xn.y();
  const double r2 = x * x + y * y;
  const double radial = 1.0 + r2 * (k_.k1 + r2 * (k_.k2 + r2 * k_.k3));
  return {x * radial + 2.0 * k_.p1 * x * y + k_.p2 * (r2 + 2.0 * x * x),
          y * radial + k_.p1 * (r2 + 2.0 * y * y) + 2.0 * k_.p2 * x * y};
}

inline std::optional<Eigen::Vector2d> PinholeCamera::project(const Eigen::Vector3d& p_C, double min_depth_m) const {
  if (!(p_C.z() >= min_depth_m)) return std::nullopt;  // also rejects NaN
  const Eigen::Vector2d xn = p_C.head<2>() / p_C.z();
  if (!(xn.squaredNorm() <= max_r2_)) return std::nullopt;  // also rejects NaN
  const Eigen::Vector2d xd = distort(xn);
  return Eigen::Vector2d(k_.fx * xd.x() + k_.cx, k_.fy * xd.y() + k_.cy);
}

inline bool PinholeCamera::inImage(const Eigen::Vector2d& uv, double margin_px) const {
  // Pixel centres at integers: the image spans [-0.5, width - 0.5).
  return uv.x() >= -0.5 + margin_px && uv.x() < k_.width - 0.5 - margin_px &&
         uv.y() >= -0.5 + margin_px && uv.y() < k_.height - 0.5 - margin_px;
}

}  // namespace semfuse::geometry
