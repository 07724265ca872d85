#include "semfuse/geometry/spherical_projection.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <stdexcept>
#include <string>

namespace semfuse::geometry {

void SphericalProjectionConfig::validate() const {
  auto bad = [](const std::string& field, const std::string& why) {
    throw std::invalid_argument("SphericalProjectionConfig." + field + ": " + why);
  };
  if (width <= 0) bad("width", "must be positive");
  if (height <= 0) bad("height", "must be positive");
  if (!(fov_up_rad + fov_down_rad > 0) || std::abs(fov_up_rad) > M_PI_2 ||
      std::abs(fov_down_rad) > M_PI_2) {
    bad("fov_up_rad/fov_down_rad", "need -pi/2 <= f_up, f_down <= pi/2 and f_up + f_down > 0");
  }
  if (!(min_range_m >= 0) || !(max_range_m > min_range_m)) {
    bad("min_range_m/max_range_m", "need 0 <= min_range_m < max_range_m");
  }
  if (!beam_elevations_rad.empty()) {
    if (static_cast<int>(beam_elevations_rad.size()) != height) {
      bad("beam_elevations_rad", "has " + std::to_string(beam_elevations_rad.size()) +
                                     " entries for height " + std::to_string(height));
    }
    for (std::size_t i = 1; i < beam_elevations_rad.size(); ++i) {
      if (!(beam_elevations_rad[i] < beam_elevations_rad[i - 1])) {
        bad("beam_elevations_rad[" + std::to_string(i) + "]",
            "elevations must decrease strictly from the top beam (row 0) down");
      }
    }
  }
}

SphericalProjection::SphericalProjection(SphericalProjectionConfig config)
    : config_(std::move(config)) {
  config_.validate();
}

Eigen::Vector2d SphericalProjection::continuousPixel(const Eigen::Vector3f& p_f) const {
  const Eigen::Vector3d p = p_f.cast<double>();
  const double r = p.norm();
  const double f = config_.fov_up_rad + config_.fov_down_rad;
  // Eq. (18)
  const double u = 0.5 * (1.0 - std::atan2(p.y(), p.x()) / M_PI) * config_.width;
  const double v = (1.0 - (std::asin(p.z() / r) + config_.fov_down_rad) / f) * config_.height;
  return {u, v};
}

int SphericalProjection::rowOf(double elevation) const {
  const auto& el = config_.beam_elevations_rad;
  const int h = config_.height;
  if (el.empty()) {
    const double f = config_.fov_up_rad + config_.fov_down_rad;
    const double v = (1.0 - (elevation + config_.fov_down_rad) / f) * h;  // Eq. (18)
    if (v < -0.5 || v >= h + 0.5) return -1;
    return std::clamp(static_cast<int>(std::floor(v)), 0, h - 1);
  }
  // Nearest beam in a decreasing table; half a beam gap of tolerance beyond the ends.
  const auto it = std::lower_bound(el.begin(), el.end(), elevation, std::greater<double>());
  int row;
  if (it == el.begin()) {
    row = 0;
  } else if (it == el.end()) {
    row = h - 1;
  } else {
    const int below = static_cast<int>(it - el.begin());
    row = (el[below - 1] - elevation) < (elevation - el[below]) ? below - 1 : below;
  }
  const double gap = h > 1 ? (el.front() - el.back()) / (h - 1) : config_.fov_up_rad;
  if (elevation > el.front() + 0.5 * gap || elevation < el.back() - 0.5 * gap) return -1;
  return row;
}

std::optional<int> SphericalProjection::columnOf(const Eigen::Vector3f& p_f, double* elevation) const {
  if (!p_f.allFinite()) return std::nullopt;
  const Eigen::Vector3d p = p_f.cast<double>();
  const double r = p.norm();
  if (r < config_.min_range_m || r > config_.max_range_m || r == 0.0) return std::nullopt;
  if (elevation) *elevation = std::asin(p.z() / r);
  const double u_cont = 0.5 * (1.0 - std::atan2(p.y(), p.x()) / M_PI) * config_.width;  // Eq. (18)
  int u = static_cast<int>(std::floor(u_cont));
  if (u >= config_.width) u -= config_.width;  // atan2 = -pi wraps to column 0
  if (u < 0) u = 0;
  return u;
}

std::optional<RangePixel> SphericalProjection::pixelOf(const Eigen::Vector3f& p_f) const {
  double elevation = 0.0;
  const auto u = columnOf(p_f, &elevation);
  if (!u) return std::nullopt;
  const int v = rowOf(elevation);
  if (v < 0) return std::nullopt;
  return RangePixel{*u, v};
}

RangeImage SphericalProjection::project(const std::vector<Eigen::Vector3f>& points, const std::vector<std::uint16_t>* rings,
                                        int ring_divisor) const {
  if (rings && rings->size() != points.size()) {
    throw std::invalid_argument("SphericalProjection::project: " + std::to_string(rings->size()) + " rings for " +
                                std::to_string(points.size()) + " points");
  }
  if (ring_divisor < 1) throw std::invalid_argument("SphericalProjection::project: ring_divisor must be positive");
  RangeImage img;
  img.width = config_.width;
  img.height = config_.height;
  const std::size_t n_px = static_cast<std::size_t>(img.width) * img.height;
  img.range_m.assign(n_px, 0.0f);
  img.index.assign(n_px, -1);
  img.point_pixel.assign(points.size(), RangePixel{-1, -1});
  for (std::size_t i = 0; i < points.size(); ++i) {
    std::optional<RangePixel> px;
    if (!rings) {
      px = pixelOf(points[i]);
    } else if (const int v = (*rings)[i] / ring_divisor; v < config_.height) {
      if (const auto u = columnOf(points[i], nullptr)) px = RangePixel{*u, v};
    }
    if (!px) continue;
    img.point_pixel[i] = *px;
    ++img.num_projected;
    const std::size_t k = static_cast<std::size_t>(px->v) * img.width + px->u;
    const float r = points[i].norm();
    if (img.index[k] < 0) {
      img.index[k] = static_cast<std::int32_t>(i);
      img.range_m[k] = r;
    } else {
      ++img.num_occluded;
      if (r < img.range_m[k]) {  // closest point wins
        img.index[k] = static_cast<std::int32_t>(i);
        img.range_m[k] = r;
      }
    }
  }
  return img;
}

double SphericalProjection::columnAzimuth(double u) const {
  // Inverse of u = 1/2 (1 - atan2(y,x)/pi) w.
  return M_PI * (1.0 - 2.0 * u / config_.width);
}

double SphericalProjection::rowElevation(int v) const {
  if (!config_.beam_elevations_rad.empty()) return config_.beam_elevations_rad.at(v);
  const double f = config_.fov_up_rad + config_.fov_down_rad;
  return config_.fov_up_rad - (v + 0.5) * f / config_.height;
}

Eigen::Vector3f SphericalProjection::unproject(int u, int v, float range_m) const {
  const double az = columnAzimuth(u + 0.5);
  const double el = rowElevation(v);
  return (range_m * Eigen::Vector3d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az),
                                    std::sin(el)))
      .cast<float>();
}

}  // namespace semfuse::geometry
