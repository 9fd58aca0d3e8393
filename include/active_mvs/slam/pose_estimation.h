/// \file
/// Camera pose from 3D-2D matches (issue 14, tracking): PnP + RANSAC (OpenCV), then a
/// motion-only refinement of the pose with the points held fixed (Ceres, Huber loss) on
/// mono or stereo observations, with outliers dropped between rounds.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "active_mvs/common/pinhole_camera.h"
#include "active_mvs/common/se3.h"

namespace active_mvs {
namespace slam {

/// One 3D-2D match: a world point and its observation in the camera.
struct PointObservation {
  Eigen::Vector3d p_W;
  Eigen::Vector2d uv;
  double u_right = -1.0;  ///< matched right column (stereo), or < 0 (mono)
  double sigma_px = 1.0;  ///< observation noise (keypoint scale), pixels
};

struct PoseEstimationConfig {
  int ransac_iterations = 100;        ///< PnP RANSAC iterations
  double ransac_threshold_px = 3.0;   ///< PnP RANSAC inlier reprojection error
  double ransac_confidence = 0.99;    ///< PnP RANSAC confidence
  int min_matches = 12;               ///< fewer matches: no pose
  double huber_px = 2.45;             ///< refinement: Huber loss width (sqrt(5.99), pixels)
  double outlier_chi2_mono = 5.99;    ///< refinement: outlier above this squared error (2 dof)
  double outlier_chi2_stereo = 7.81;  ///< refinement: outlier above this squared error (3 dof)
  int refine_rounds = 3;              ///< refinement: optimise / drop outliers rounds
  int refine_iterations = 10;         ///< refinement: Levenberg-Marquardt iterations per round
  bool isValid(std::string* why = nullptr) const;
};

/// The result of a pose estimate.
struct PoseEstimate {
  bool ok = false;
  common::Transform T_C_W = common::Transform::Identity();
  std::vector<bool> inlier;  ///< per observation
  int inliers = 0;
};

/// PnP + RANSAC on the matches; with T_C_W_guess, it seeds the iterative solver (else EPnP
/// on the minimal sets). ok when at least config.min_matches inliers agree.
PoseEstimate solvePnpRansac(const std::vector<PointObservation>& obs,
                            const common::PinholeCamera& camera,
                            const common::Transform* T_C_W_guess,
                            const PoseEstimationConfig& config, unsigned seed = 0);

/// Motion-only refinement from T_C_W_init over the observations (stereo ones use the right
/// column too); `mask` (may be empty: all) selects which take part in the first round.
/// Returns the refined pose and the inliers after the last round.
PoseEstimate refinePose(const std::vector<PointObservation>& obs,
                        const common::PinholeCamera& camera, double baseline_m,
                        const common::Transform& T_C_W_init, const std::vector<bool>& mask,
                        const PoseEstimationConfig& config);

}  // namespace slam
}  // namespace active_mvs
