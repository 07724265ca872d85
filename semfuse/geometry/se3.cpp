#include "semfuse/geometry/se3.hpp"

#include <cmath>
#include <stdexcept>

namespace semfuse::geometry {

SE3::SE3(const Eigen::Quaterniond& q, const Eigen::Vector3d& t) : q_(q), t_(t) {
  const double n = q.norm();
  if (!std::isfinite(n) || n < 1e-12) {
    throw std::invalid_argument("SE3: rotation quaternion is zero or not finite");
  }
  if (!t.allFinite()) throw std::invalid_argument("SE3: translation is not finite");
  q_.coeffs() /= n;
}

SE3::SE3(const Eigen::Matrix3d& R, const Eigen::Vector3d& t)
    : SE3(fromMatrix((Eigen::Matrix<double, 3, 4>() << R, t).finished())) {}

SE3 SE3::fromMatrix(const Eigen::Matrix<double, 3, 4>& m) {
  const Eigen::Matrix3d R = m.leftCols<3>();
  if (!m.allFinite()) throw std::invalid_argument("SE3: matrix has non-finite entries");
  const double ortho = (R * R.transpose() - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (ortho > 1e-4 || R.determinant() < 0) {
    throw std::invalid_argument("SE3: rotation part is not a rotation (|R R^T - I| = " +
                                std::to_string(ortho) + ", det = " +
                                std::to_string(R.determinant()) + ")");
  }
  return SE3(Eigen::Quaterniond(R), m.col(3));
}

SE3 SE3::fromMatrix4(const Eigen::Matrix4d& m) {
  const Eigen::RowVector4d last(0, 0, 0, 1);
  if ((m.row(3) - last).cwiseAbs().maxCoeff() > 1e-9) {
    throw std::invalid_argument("SE3: last row of a homogeneous matrix must be 0 0 0 1");
  }
  return fromMatrix(m.topRows<3>());
}

SE3 SE3::fromYawPitchRoll(double yaw_rad, double pitch_rad, double roll_rad,
                          const Eigen::Vector3d& t) {
  const Eigen::Quaterniond q = Eigen::AngleAxisd(yaw_rad, Eigen::Vector3d::UnitZ()) *
                               Eigen::AngleAxisd(pitch_rad, Eigen::Vector3d::UnitY()) *
                               Eigen::AngleAxisd(roll_rad, Eigen::Vector3d::UnitX());
  return SE3(q, t);
}

Eigen::Matrix4d SE3::matrix() const {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = q_.toRotationMatrix();
  m.topRightCorner<3, 1>() = t_;
  return m;
}

SE3 SE3::inverse() const {
  const Eigen::Quaterniond qi = q_.conjugate();
  return SE3(qi, -(qi * t_));
}

SE3 interpolate(const SE3& a, const SE3& b, double s) {
  return SE3(a.rotation().slerp(s, b.rotation()),
             (1.0 - s) * a.translation() + s * b.translation());
}

}  // namespace semfuse::geometry
