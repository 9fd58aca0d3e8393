#include "active_mvs/common/se3.h"

#include <algorithm>
#include <cmath>

namespace active_mvs {
namespace common {

bool makeTransform(const Eigen::Vector3d& t, const Eigen::Quaterniond& q, Transform* T) {
  if (!t.allFinite() || !q.coeffs().allFinite()) return false;
  const double n = q.norm();
  if (!(n > 1e-9)) return false;
  T->setIdentity();
  T->linear() = Eigen::Quaterniond(q.coeffs() / n).toRotationMatrix();
  T->translation() = t;
  return true;
}

bool isValidTransform(const Transform& T, double tol) {
  if (!T.matrix().allFinite()) return false;
  const Eigen::Matrix3d R = T.linear();
  if (!(R.transpose() * R).isApprox(Eigen::Matrix3d::Identity(), tol)) return false;
  return std::abs(R.determinant() - 1.0) < tol * 10.0;
}

Eigen::Matrix3d skew(const Eigen::Vector3d& w) {
  Eigen::Matrix3d S;
  S << 0.0, -w.z(), w.y(), w.z(), 0.0, -w.x(), -w.y(), w.x(), 0.0;
  return S;
}

Eigen::Matrix3d expSO3(const Eigen::Vector3d& w) {
  const double theta = w.norm();
  if (theta < 1e-12) return Eigen::Matrix3d::Identity() + skew(w);
  return Eigen::AngleAxisd(theta, w / theta).toRotationMatrix();
}

Eigen::Vector3d logSO3(const Eigen::Matrix3d& R) {
  const Eigen::AngleAxisd aa(R);
  return aa.angle() * aa.axis();
}

double rotationAngle(const Eigen::Matrix3d& R_A, const Eigen::Matrix3d& R_B) {
  const double c = 0.5 * ((R_A.transpose() * R_B).trace() - 1.0);
  return std::acos(std::clamp(c, -1.0, 1.0));
}

Transform lookAt(const Eigen::Vector3d& c_W, const Eigen::Vector3d& target_W) {
  const Eigen::Vector3d z = (target_W - c_W).normalized();
  Eigen::Vector3d x = z.cross(Eigen::Vector3d::UnitZ());
  if (x.norm() < 1e-9) x = Eigen::Vector3d::UnitX();
  x.normalize();
  const Eigen::Vector3d y = z.cross(x);
  Transform T = Transform::Identity();
  T.linear().col(0) = x;
  T.linear().col(1) = y;
  T.linear().col(2) = z;
  T.translation() = c_W;
  return T;
}

Transform interpolate(const Transform& T0, const Transform& T1, double s) {
  const Eigen::Quaterniond q0(T0.linear());
  const Eigen::Quaterniond q1(T1.linear());
  Transform T = Transform::Identity();
  T.linear() = q0.slerp(s, q1).toRotationMatrix();
  T.translation() = (1.0 - s) * T0.translation() + s * T1.translation();
  return T;
}

Eigen::Matrix3d R_body_optical(double pitch_down_rad) {
  // Optical axes expressed in a level body frame: z_opt = x_body, x_opt = -y_body,
  // y_opt = -z_body.
  Eigen::Matrix3d R_level;
  R_level.col(0) = -Eigen::Vector3d::UnitY();
  R_level.col(1) = -Eigen::Vector3d::UnitZ();
  R_level.col(2) = Eigen::Vector3d::UnitX();
  // Pitching down is a positive rotation about body y (x towards -z).
  return Eigen::AngleAxisd(pitch_down_rad, Eigen::Vector3d::UnitY()).toRotationMatrix() * R_level;
}

}  // namespace common
}  // namespace active_mvs
