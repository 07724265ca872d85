#pragma once
/// Rigid transforms. Naming (docs/frames.md): T_A_B maps points from frame B into frame A,
/// p_A = T_A_B * p_B, and T_A_C = T_A_B * T_B_C. Rotation as a unit quaternion, translation
/// in metres.

#include <Eigen/Geometry>
#include <string>

namespace semfuse::geometry {

class SE3 {
 public:
  SE3() : q_(Eigen::Quaterniond::Identity()), t_(Eigen::Vector3d::Zero()) {}
  /// The quaternion is normalised; a zero or non-finite one throws std::invalid_argument.
  SE3(const Eigen::Quaterniond& q, const Eigen::Vector3d& t);
  SE3(const Eigen::Matrix3d& R, const Eigen::Vector3d& t);
  /// From a 3x4 [R|t] or 4x4 homogeneous matrix. R must be a rotation (orthonormal,
  /// det +1, within 1e-4): otherwise std::invalid_argument.
  static SE3 fromMatrix(const Eigen::Matrix<double, 3, 4>& m);
  static SE3 fromMatrix4(const Eigen::Matrix4d& m);
  /// Rotation about z (yaw), y (pitch), x (roll), applied in that order (R = Rz Ry Rx).
  static SE3 fromYawPitchRoll(double yaw_rad, double pitch_rad, double roll_rad,
                              const Eigen::Vector3d& t);
  static SE3 identity() { return SE3(); }

  const Eigen::Quaterniond& rotation() const { return q_; }
  Eigen::Matrix3d rotationMatrix() const { return q_.toRotationMatrix(); }
  const Eigen::Vector3d& translation() const { return t_; }
  Eigen::Matrix4d matrix() const;
  Eigen::Matrix<double, 3, 4> matrix3x4() const { return matrix().topRows<3>(); }

  SE3 inverse() const;
  SE3 operator*(const SE3& other) const { return SE3(q_ * other.q_, q_ * other.t_ + t_); }
  /// Transforms a point (any 3-vector expression). Float points are transformed in double
  /// and rounded once; the result has the point's scalar type.
  template <typename Derived>
  Eigen::Matrix<typename Derived::Scalar, 3, 1> operator*(const Eigen::MatrixBase<Derived>& p) const {
    static_assert(Derived::RowsAtCompileTime == 3 && Derived::ColsAtCompileTime == 1, "SE3 transforms 3-vectors");
    const Eigen::Vector3d pd = p.template cast<double>();
    return (q_ * pd + t_).template cast<typename Derived::Scalar>();
  }

  /// Rotation angle between the two rotations, radians, in [0, pi].
  double angularDistance(const SE3& other) const { return q_.angularDistance(other.q_); }

 private:
  Eigen::Quaterniond q_;
  Eigen::Vector3d t_;
};

/// Interpolation on SE(3) as used by Trajectory: slerp of the rotation and linear
/// interpolation of the translation, s in [0, 1] (s = 0 gives a, s = 1 gives b).
SE3 interpolate(const SE3& a, const SE3& b, double s);

}  // namespace semfuse::geometry
