#include "semfuse/geometry/pinhole_camera.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "semfuse/core/simd.hpp"
#include "semfuse/geometry/projection_kernel.hpp"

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

ProjectionKernel::ProjectionKernel(const PinholeCamera& camera, const Eigen::Matrix<float, 3, 4>& T_C_X, float min_depth_m) {
  const PinholeIntrinsics& k = camera.intrinsics();
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) T[4 * r + c] = T_C_X(r, c);
  fx = static_cast<float>(k.fx), fy = static_cast<float>(k.fy), cx = static_cast<float>(k.cx), cy = static_cast<float>(k.cy);
  k1 = static_cast<float>(k.k1), k2 = static_cast<float>(k.k2), k3 = static_cast<float>(k.k3);
  p1 = static_cast<float>(k.p1), p2 = static_cast<float>(k.p2);
  max_r2 = static_cast<float>(camera.maxSquaredRadius());
  u_max = static_cast<float>(k.width - 0.5), v_max = static_cast<float>(k.height - 0.5);
  min_depth = min_depth_m;
  distortion = k.hasDistortion();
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

namespace {

template <int W>
SEMFUSE_INLINE std::size_t projectVisibleT(const ProjectionKernel& k, const float* x, const float* y, const float* z,
                                           std::size_t n, std::uint32_t* index, float* u, float* v) {
  using V = typename core::Simd<W>::F;
  std::size_t visible = 0;
  for (std::size_t i = 0; i < n; i += W) {
    const std::size_t m = std::min<std::size_t>(W, n - i);
    V X, Y, Z;
    if (m == W) {
      X = core::loadv<V>(x + i), Y = core::loadv<V>(y + i), Z = core::loadv<V>(z + i);
    } else {  // the tail through padded vectors (z = 0: behind the camera)
      X = V{}, Y = V{}, Z = V{};
      for (std::size_t l = 0; l < m; ++l) X[l] = x[i + l], Y[l] = y[i + l], Z[l] = z[i + l];
    }
    V pu, pv, pz;
    k.project(X, Y, Z, pu, pv, pz);
    if (!core::anyLane(pu == pu)) continue;  // the common case: no point of the vector is seen
    for (std::size_t l = 0; l < m; ++l) {
      if (!(pu[l] == pu[l])) continue;
      index[visible] = static_cast<std::uint32_t>(i + l), u[visible] = pu[l], v[visible++] = pv[l];
    }
  }
  return visible;
}

std::size_t projectVisibleBaseline(const ProjectionKernel& k, const float* x, const float* y, const float* z, std::size_t n,
                                   std::uint32_t* index, float* u, float* v) {
  return projectVisibleT<4>(k, x, y, z, n, index, u, v);
}

#if SEMFUSE_HAVE_AVX2_KERNELS
SEMFUSE_TARGET_AVX2 std::size_t projectVisibleAvx2(const ProjectionKernel& k, const float* x, const float* y, const float* z,
                                                   std::size_t n, std::uint32_t* index, float* u, float* v) {
  return projectVisibleT<8>(k, x, y, z, n, index, u, v);
}
#endif

}  // namespace

std::size_t PinholeCamera::projectVisible(const Eigen::Matrix<float, 3, 4>& T_C_X, const float* x, const float* y,
                                          const float* z, std::size_t n, float min_depth_m, std::uint32_t* index, float* u,
                                          float* v) const {
  const ProjectionKernel k(*this, T_C_X, min_depth_m);
#if SEMFUSE_HAVE_AVX2_KERNELS
  if (core::simdLevel() >= core::SimdLevel::kAvx2) return projectVisibleAvx2(k, x, y, z, n, index, u, v);
#endif
  return projectVisibleBaseline(k, x, y, z, n, index, u, v);
}

}  // namespace semfuse::geometry
