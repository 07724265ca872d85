#pragma once
/// project() and inImage() of PinholeCamera in single precision on vectors of points, for
/// the vector kernels of fusion (core/simd.hpp): PinholeCamera::projectMany and the image
/// fusion's warping and thermal projection share it.

#include <Eigen/Core>
#include <limits>

#include "semfuse/core/fast_math.hpp"
#include "semfuse/geometry/pinhole_camera.hpp"

namespace semfuse::geometry {

struct ProjectionKernel {
  float T[12];  ///< T_C_X, row-major 3x4: points in a frame X go into the camera first
  float fx, fy, cx, cy, k1, k2, p1, p2, k3, max_r2, u_max, v_max, min_depth;
  bool distortion;

  ProjectionKernel(const PinholeCamera& camera, const Eigen::Matrix<float, 3, 4>& T_C_X, float min_depth_m);

  /// Pixel (u, v) and camera depth z of the points (X, Y, Z); u = v = NaN where project()
  /// gives none or the pixel lies outside the image.
  template <class V>
  SEMFUSE_INLINE void project(V X, V Y, V Z, V& u, V& v, V& z) const {
    using I = decltype(X < X);
    const V px = T[0] * X + T[1] * Y + T[2] * Z + T[3];
    const V py = T[4] * X + T[5] * Y + T[6] * Z + T[7];
    z = T[8] * X + T[9] * Y + T[10] * Z + T[11];
    I ok = z >= min_depth;  // false for NaN too
    const V inv = 1.0f / (ok ? z : core::splat<V>(1.0f));
    V xn = px * inv, yn = py * inv;
    const V r2 = xn * xn + yn * yn;
    ok &= r2 <= max_r2;  // where the distortion polynomial still describes the lens
    if (distortion) {
      const V radial = 1.0f + r2 * (k1 + r2 * (k2 + r2 * k3));
      const V xy2 = 2.0f * xn * yn;
      const V xd = xn * radial + p1 * xy2 + p2 * (r2 + 2.0f * xn * xn);
      const V yd = yn * radial + p1 * (r2 + 2.0f * yn * yn) + p2 * xy2;
      xn = xd, yn = yd;
    }
    u = fx * xn + cx, v = fy * yn + cy;
    ok &= (u >= -0.5f) & (u < u_max) & (v >= -0.5f) & (v < v_max);  // inImage()
    const V nan = core::splat<V>(std::numeric_limits<float>::quiet_NaN());
    u = ok ? u : nan;
    v = ok ? v : nan;
  }
};

}  // namespace semfuse::geometry
