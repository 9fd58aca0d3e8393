/// \file
/// Rigid-transform helpers on Eigen. Naming: T_A_B maps coordinates in frame B into
/// frame A (p_A = T_A_B * p_B). Rotations are proper (det = +1).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace active_mvs {
namespace common {

using Transform = Eigen::Isometry3d;

/// T from a translation and a (not necessarily normalised) quaternion; the
/// quaternion is normalised. Returns false (and leaves *T untouched) if any value is
/// non-finite or the quaternion has (near) zero norm.
bool makeTransform(const Eigen::Vector3d& t, const Eigen::Quaterniond& q, Transform* T);

/// True if every coefficient is finite and the rotation block is orthonormal with
/// det +1 to within tol.
bool isValidTransform(const Transform& T, double tol = 1e-6);

/// T_A_B = T_W_A^-1 * T_W_B: pose of B seen from A.
inline Transform relativeTransform(const Transform& T_W_A, const Transform& T_W_B) {
  return T_W_A.inverse(Eigen::Isometry) * T_W_B;
}

/// Skew-symmetric matrix [w]x with [w]x v = w x v.
Eigen::Matrix3d skew(const Eigen::Vector3d& w);

/// SO(3) exponential map: rotation by |w| radians about w/|w|.
Eigen::Matrix3d expSO3(const Eigen::Vector3d& w);

/// SO(3) logarithm: the rotation vector of R (angle in [0, pi]).
Eigen::Vector3d logSO3(const Eigen::Matrix3d& R);

/// Angle in radians of the rotation R_A^T R_B, in [0, pi].
double rotationAngle(const Eigen::Matrix3d& R_A, const Eigen::Matrix3d& R_B);

/// A camera at c_W looking at target_W: optical z towards it, x horizontal (z x world-up),
/// image y down as world -z; looking straight up or down, x is world x.
Transform lookAt(const Eigen::Vector3d& c_W, const Eigen::Vector3d& target_W);

/// Interpolates between T0 (s = 0) and T1 (s = 1): linear in translation, slerp in
/// rotation.
Transform interpolate(const Transform& T0, const Transform& T1, double s);

/// Rotation of the optical camera frame (z forward, x right, y down) in the body frame
/// (x forward, y left, z up) of a forward-looking camera pitched down by pitch_down_rad.
Eigen::Matrix3d R_body_optical(double pitch_down_rad);

}  // namespace common
}  // namespace active_mvs
