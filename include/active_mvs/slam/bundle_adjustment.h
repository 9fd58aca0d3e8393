/// \file
/// Bundle adjustment (issue 14): keyframe poses and map points refined together on their
/// mono or stereo reprojection errors (Ceres, Huber loss, auto-diff Jacobians), two rounds
/// with the outliers of the first dropped, as a local BA over a window of keyframes (the
/// others that see the window's points held fixed).
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "active_mvs/common/pinhole_camera.h"
#include "active_mvs/common/se3.h"

namespace active_mvs {
namespace slam {

/// The problem, refined in place.
struct BundleProblem {
  struct Camera {
    common::Transform T_C_W;
    bool fixed = false;
  };
  struct Observation {
    int camera;  ///< index into cameras
    int point;   ///< index into points
    Eigen::Vector2d uv;
    double u_right = -1.0;  ///< < 0: mono
    double sigma_px = 1.0;
  };
  std::vector<Camera> cameras;
  std::vector<Eigen::Vector3d> points_W;
  std::vector<Observation> observations;
};

struct BundleConfig {
  double huber_px = 2.45;             ///< Huber loss width (pixels)
  int max_iterations = 10;            ///< Levenberg-Marquardt iterations per round
  double max_time_s = 0.5;            ///< wall-time limit per round (seconds)
  double outlier_chi2_mono = 5.99;    ///< an observation above this is dropped after round 1
  double outlier_chi2_stereo = 7.81;  ///< (the same for a stereo observation, 3 dof)
  bool isValid(std::string* why = nullptr) const;
};

struct BundleResult {
  bool ok = false;            ///< false: nothing to optimise or the solver failed
  double initial_cost = 0.0;  ///< Ceres cost (0.5 * robustified squared error) before
  double final_cost = 0.0;    ///< and after
  int iterations = 0;
  std::vector<bool> outlier;  ///< per observation, after the last round
};

/// Refines problem->cameras (those not fixed) and problem->points_W. The gauge is fixed by
/// the fixed cameras (at least one is needed, else the first is held).
BundleResult solveBundle(const common::PinholeCamera& camera, double baseline_m,
                         const BundleConfig& config, BundleProblem* problem);

}  // namespace slam
}  // namespace active_mvs
