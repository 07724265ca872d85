#pragma once
/// Spherical projection of a spinning LiDAR's points into a range image, paper Eq. (18):
///   u = 1/2 (1 - atan2(y, x) / pi) w
///   v = (1 - (asin(z / r) + f_down) / f) h,   f = |f_down| + |f_up|
/// in the sensor frame L (x forward, y left, z up). Column 0 looks backwards (-x) and
/// columns advance clockwise seen from above; row 0 is the top beam. When several points
/// fall into one pixel, the closest one is kept. Any beam count works, and a per-beam
/// elevation table (Ouster metadata) replaces the uniform rows of Eq. (18) when given.

#include <algorithm>
#include <cmath>
#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <vector>

namespace semfuse::geometry {

struct SphericalProjectionConfig {
  int width = 1024;                 ///< columns w
  int height = 128;                 ///< rows h (beams)
  double fov_up_rad = 0.785398163;  ///< f_up: elevation of the top edge, +45 deg for OS0
  double fov_down_rad = 0.785398163;  ///< |f_down|: depression of the bottom edge
  double min_range_m = 0.0;         ///< closer points are dropped (sensor housing, UAV legs)
  double max_range_m = 1e9;         ///< farther points are dropped (50 m for virtual scans)
  /// Optional beam elevations (radians, one per row, strictly decreasing: row 0 is the top
  /// beam). A point then goes to the row of the nearest beam.
  std::vector<double> beam_elevations_rad;
  /// Throws std::invalid_argument naming the field.
  void validate() const;
};

/// Pixel of one point: column u, row v.
struct RangePixel {
  int u = 0, v = 0;
};

/// A range image with the index of the point that won each pixel.
struct RangeImage {
  int width = 0, height = 0;
  std::vector<float> range_m;         ///< H x W row-major; 0 where no point
  std::vector<std::int32_t> index;    ///< H x W; index of the kept point, -1 where none
  /// For every input point its pixel, also for points that lost the z-buffer; u = v = -1
  /// for points outside the range limits, the vertical FoV or with non-finite coordinates.
  std::vector<RangePixel> point_pixel;
  std::size_t num_projected = 0;      ///< points with a pixel
  std::size_t num_occluded = 0;       ///< points with a pixel that a closer point won
};

class SphericalProjection {
 public:
  SphericalProjection() : SphericalProjection(SphericalProjectionConfig{}) {}
  explicit SphericalProjection(SphericalProjectionConfig config);

  const SphericalProjectionConfig& config() const { return config_; }
  int width() const { return config_.width; }
  int height() const { return config_.height; }

  /// Continuous image coordinates (u, v) of Eq. (18) (no rounding, no range limits).
  Eigen::Vector2d continuousPixel(const Eigen::Vector3f& p_L) const;
  /// The pixel of a point, std::nullopt when outside the range limits or more than half a
  /// row beyond the vertical FoV.
  std::optional<RangePixel> pixelOf(const Eigen::Vector3f& p_L) const;
  /// Projects a cloud, keeping the closest point per pixel. With `rings` (one per point), a
  /// point's row is its beam divided by `ring_divisor` instead of the row of its elevation:
  /// the sensor's own rows, where the elevations of one beam scatter over more than a row
  /// (a real HDL-64E's lasers sit at offsets, and its rows are not the grid's); a point whose
  /// row is beyond the image gets no pixel.
  RangeImage project(const std::vector<Eigen::Vector3f>& points_L, const std::vector<std::uint16_t>* rings = nullptr,
                     int ring_divisor = 1) const;

  /// The column of Eq. (18) of a point with a polynomial atan2 (error below 1e-5 rad, a six
  /// hundredth of a column at 1024): for decoding whole clouds, where columnOf's double
  /// atan2 costs a third of the time; it differs only for points within 1e-5 rad of a
  /// column's edge.
  int columnOfFast(float x, float y) const {
    int u = static_cast<int>(std::floor(0.5f * (1.0f - fastAtan2(y, x) * static_cast<float>(M_1_PI)) * static_cast<float>(config_.width)));
    if (u >= config_.width) u -= config_.width;  // atan2 = -pi wraps to column 0
    return u < 0 ? 0 : u;
  }
  /// atan2 from the odd degree-9 polynomial of Abramowitz and Stegun 4.4.49 on min/max in
  /// [0, 1] (error at most 1e-5 rad).
  static float fastAtan2(float y, float x) {
    const float ax = std::fabs(x), ay = std::fabs(y), hi = std::max(ax, ay);
    if (hi == 0.0f) return 0.0f;
    const float a = std::min(ax, ay) / hi, s = a * a;
    float r = a * (0.9998660f + s * (-0.3302995f + s * (0.1801410f + s * (-0.0851330f + s * 0.0208351f))));
    if (ay > ax) r = 1.57079637f - r;
    if (x < 0.0f) r = 3.14159274f - r;
    return std::signbit(y) ? -r : r;
  }
  /// Azimuth atan2(y, x) of column u's centre and elevation asin(z/r) of row v's centre.
  double columnAzimuth(double u) const;
  double rowElevation(int v) const;
  /// The point at the centre of pixel (u, v) at the given range: the inverse of Eq. (18).
  Eigen::Vector3f unproject(int u, int v, float range_m) const;

 private:
  int rowOf(double elevation_rad) const;  ///< -1 when outside the FoV
  /// The column of a point within the range limits (and its elevation, if asked).
  std::optional<int> columnOf(const Eigen::Vector3f& p_L, double* elevation) const;
  SphericalProjectionConfig config_;
};

}  // namespace semfuse::geometry
