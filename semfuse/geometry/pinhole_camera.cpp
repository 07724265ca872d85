#include "semfuse/geometry/pinhole_camera.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace semfuse::geometry {

void PinholeIntrinsics::validate() const {
  auto bad = [](const std::string& field, const std::string& why) {
    throw std::invalid_argument("PinholeIntrinsics." + field + ": " + why);
  };
  if (width <= 0 || height <= 0) bad("width/height", "image size must be positive");
  if (!(fx > 0) || !(fy > 0) || !std::isfinite(fx) || !std::isfinite(fy)) {
    bad("fx/fy", "focal lengths must be positive and finite");
  }
  if (!std::isfinite(cx) || !std::isfinite(cy)) bad("cx/cy", "principal point not finite");
  for (double d : {k1, k2, p1, p2, k3}) {
    if (!std::isfinite(d)) bad("k1..k3/p1/p2", "distortion coefficients must be finite");
  }
}

PinholeCamera::PinholeCamera(const PinholeIntrinsics& intrinsics) : k_(intrinsics) {
  k_.validate();
  max_r2_ = std::numeric_limits<double>::infinity();
  if (!k_.hasDistortion()) return;
  // The radius of the farthest image corner in undistorted normalised coordinates, plus
  // 20 %: beyond it the polynomial is extrapolated and may fold back into the image.
  double r2 = 0.0;
  for (double u : {-0.5, k_.width - 0.5}) {
    for (double v : {-0.5, k_.height - 0.5}) {
      const Eigen::Vector3d ray = unproject({u, v});
      r2 = std::max(r2, ray.head<2>().squaredNorm());
    }
  }
  max_r2_ = 1.44 * r2;
}


Eigen::Vector2d PinholeCamera::undistort(const Eigen::Vector2d& xd) const {
  if (!k_.hasDistortion()) return xd;
  // Fixed-point iteration x <- x + (xd - distort(x)), which converges wherever the lens
  // model is close to the identity's slope (all real lenses inside their image).
  Eigen::Vector2d x = xd;
  for (int it = 0; it < 50; ++it) {
    const Eigen::Vector2d step = xd - distort(x);
    x += step;
    if (step.squaredNorm() < 1e-24) break;
  }
  return x;
}


Eigen::Vector3d PinholeCamera::unproject(const Eigen::Vector2d& uv) const {
  const Eigen::Vector2d xd((uv.x() - k_.cx) / k_.fx, (uv.y() - k_.cy) / k_.fy);
  const Eigen::Vector2d xn = undistort(xd);
  return {xn.x(), xn.y(), 1.0};
}


}  // namespace semfuse::geometry
