/// \file
/// Ceres cost functors of the visual SLAM (issue 14): the reprojection error of a world
/// point in a camera, mono (u, v) or stereo (u, v, u_right), and the relative-pose error of
/// a pose graph edge. Poses are T_C_W (world to camera) as an Eigen quaternion (x, y, z, w
/// storage, ceres::EigenQuaternionManifold) and a translation. Auto-differentiated; the
/// unit tests check the Jacobians against central differences. Includes Ceres: keep it out
/// of widely included headers (only the slam sources and tests include it).
#pragma once

#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace active_mvs {
namespace slam {

/// Pinhole intrinsics and the stereo baseline as the functors need them.
struct Intrinsics {
  double fx, fy, cx, cy;
  double baseline_m;  ///< right camera at +baseline along the left camera's x
};

/// Residual (pixels, scaled by 1/sigma_px): the projection of p_W in the camera T_C_W minus
/// the observation; 2 values (u, v) when u_right < 0, else 3 (u, v, u_right).
struct ReprojectionError {
  ReprojectionError(const Intrinsics& k, double u, double v, double u_right, double sigma_px)
      : k_(k), u_(u), v_(v), ur_(u_right), inv_sigma_(1.0 / sigma_px) {}

  template <typename T>
  bool operator()(const T* q_C_W, const T* t_C_W, const T* p_W, T* residual) const {
    const Eigen::Map<const Eigen::Quaternion<T>> q(q_C_W);
    const Eigen::Map<const Eigen::Matrix<T, 3, 1>> t(t_C_W);
    const Eigen::Map<const Eigen::Matrix<T, 3, 1>> p(p_W);
    const Eigen::Matrix<T, 3, 1> p_C = q * p + t;
    // Behind the camera the residual is left large but finite (the robust loss caps it).
    const T z = p_C.z() > T(1e-3) ? p_C.z() : T(1e-3);
    const T inv_z = T(1.0) / z;
    const T u = T(k_.fx) * p_C.x() * inv_z + T(k_.cx);
    residual[0] = (u - T(u_)) * T(inv_sigma_);
    residual[1] = (T(k_.fy) * p_C.y() * inv_z + T(k_.cy) - T(v_)) * T(inv_sigma_);
    if (ur_ >= 0.0) residual[2] = (u - T(k_.fx * k_.baseline_m) * inv_z - T(ur_)) * T(inv_sigma_);
    return true;
  }

  /// The auto-diff cost with the residual size this observation has.
  static ceres::CostFunction* create(const Intrinsics& k, double u, double v, double u_right,
                                     double sigma_px) {
    if (u_right >= 0.0)
      return new ceres::AutoDiffCostFunction<ReprojectionError, 3, 4, 3, 3>(
          new ReprojectionError(k, u, v, u_right, sigma_px));
    return new ceres::AutoDiffCostFunction<ReprojectionError, 2, 4, 3, 3>(
        new ReprojectionError(k, u, v, u_right, sigma_px));
  }

 private:
  Intrinsics k_;
  double u_, v_, ur_, inv_sigma_;
};

/// Pose graph edge (6 residuals): the measured relative pose T_i_j = T_W_i^-1 T_W_j against
/// the estimate, with poses given as T_W_C (camera to world) here. Residual: translation
/// error (metres, times sqrt_weight_t) and twice the vector part of the rotation error
/// quaternion (radians for small errors, times sqrt_weight_r).
struct RelativePoseError {
  RelativePoseError(const Eigen::Quaterniond& q_i_j, const Eigen::Vector3d& t_i_j,
                    double sqrt_weight_t, double sqrt_weight_r)
      : q_ij_(q_i_j), t_ij_(t_i_j), wt_(sqrt_weight_t), wr_(sqrt_weight_r) {}

  template <typename T>
  bool operator()(const T* q_W_i, const T* t_W_i, const T* q_W_j, const T* t_W_j,
                  T* residual) const {
    const Eigen::Map<const Eigen::Quaternion<T>> qi(q_W_i), qj(q_W_j);
    const Eigen::Map<const Eigen::Matrix<T, 3, 1>> ti(t_W_i), tj(t_W_j);
    const Eigen::Quaternion<T> qi_inv = qi.conjugate();
    const Eigen::Quaternion<T> q_est = qi_inv * qj;
    const Eigen::Matrix<T, 3, 1> t_est = qi_inv * (tj - ti);
    const Eigen::Matrix<T, 3, 1> dt = t_est - t_ij_.cast<T>();
    const Eigen::Quaternion<T> dq = q_ij_.cast<T>().conjugate() * q_est;
    // The sign of a quaternion is arbitrary: take the one with w >= 0.
    const T s = dq.w() < T(0) ? T(-2.0) : T(2.0);
    for (int a = 0; a < 3; ++a) residual[a] = dt[a] * T(wt_);
    residual[3] = s * dq.x() * T(wr_);
    residual[4] = s * dq.y() * T(wr_);
    residual[5] = s * dq.z() * T(wr_);
    return true;
  }

  static ceres::CostFunction* create(const Eigen::Quaterniond& q_i_j, const Eigen::Vector3d& t_i_j,
                                     double sqrt_weight_t, double sqrt_weight_r) {
    return new ceres::AutoDiffCostFunction<RelativePoseError, 6, 4, 3, 4, 3>(
        new RelativePoseError(q_i_j, t_i_j, sqrt_weight_t, sqrt_weight_r));
  }

 private:
  Eigen::Quaterniond q_ij_;
  Eigen::Vector3d t_ij_;
  double wt_, wr_;
};

}  // namespace slam
}  // namespace active_mvs
