#include "active_mvs/slam/pose_estimation.h"

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/core/eigen.hpp>

#include "active_mvs/common/validation.h"
#include "active_mvs/slam/reprojection_error.h"

namespace active_mvs {
namespace slam {

bool PoseEstimationConfig::isValid(std::string* why) const {
  if (ransac_iterations < 1) return common::invalid(why, "ransac_iterations must be >= 1");
  if (!(ransac_threshold_px > 0.0)) return common::invalid(why, "ransac_threshold_px must be > 0");
  if (!(ransac_confidence > 0.0 && ransac_confidence < 1.0))
    return common::invalid(why, "ransac_confidence must be in (0, 1)");
  if (min_matches < 6) return common::invalid(why, "min_matches must be >= 6");
  if (!(huber_px > 0.0)) return common::invalid(why, "huber_px must be > 0");
  if (!(outlier_chi2_mono > 0.0 && outlier_chi2_stereo > 0.0))
    return common::invalid(why, "outlier_chi2_mono and outlier_chi2_stereo must be > 0");
  if (refine_rounds < 1 || refine_iterations < 1)
    return common::invalid(why, "refine_rounds and refine_iterations must be >= 1");
  return true;
}

PoseEstimate solvePnpRansac(const std::vector<PointObservation>& obs,
                            const common::PinholeCamera& camera,
                            const common::Transform* T_C_W_guess,
                            const PoseEstimationConfig& config, unsigned seed) {
  PoseEstimate est;
  est.inlier.assign(obs.size(), false);
  if (static_cast<int>(obs.size()) < config.min_matches) return est;
  std::vector<cv::Point3f> object;
  std::vector<cv::Point2f> image;
  object.reserve(obs.size());
  image.reserve(obs.size());
  for (const PointObservation& o : obs) {
    object.emplace_back(o.p_W.x(), o.p_W.y(), o.p_W.z());
    image.emplace_back(o.uv.x(), o.uv.y());
  }
  cv::Mat K;
  cv::eigen2cv(camera.K(), K);
  cv::Mat rvec, tvec;
  bool guess = false;
  if (T_C_W_guess != nullptr) {
    cv::Mat R;
    cv::eigen2cv(Eigen::Matrix3d(T_C_W_guess->linear()), R);
    cv::Rodrigues(R, rvec);
    cv::eigen2cv(Eigen::Vector3d(T_C_W_guess->translation()), tvec);
    guess = true;
  }
  cv::theRNG().state = 0x9E3779B97F4A7C15ULL + seed;  // RANSAC draws: reproducible
  std::vector<int> inliers;
  bool ok = false;
  try {
    ok = cv::solvePnPRansac(
        object, image, K, cv::noArray(), rvec, tvec, guess, config.ransac_iterations,
        static_cast<float>(config.ransac_threshold_px), config.ransac_confidence, inliers,
        guess ? cv::SOLVEPNP_ITERATIVE : cv::SOLVEPNP_EPNP);
  } catch (const cv::Exception&) {
    ok = false;  // degenerate sets (all points on a line, ...) throw in some solvers
  }
  if (!ok || static_cast<int>(inliers.size()) < config.min_matches) return est;
  cv::Mat R;
  cv::Rodrigues(rvec, R);
  Eigen::Matrix3d R_e;
  Eigen::Vector3d t_e;
  cv::cv2eigen(R, R_e);
  cv::cv2eigen(tvec, t_e);
  if (!R_e.allFinite() || !t_e.allFinite()) return est;
  est.T_C_W.linear() = R_e;
  est.T_C_W.translation() = t_e;
  for (int i : inliers) est.inlier[i] = true;
  est.inliers = static_cast<int>(inliers.size());
  est.ok = true;
  return est;
}

PoseEstimate refinePose(const std::vector<PointObservation>& obs,
                        const common::PinholeCamera& camera, double baseline_m,
                        const common::Transform& T_C_W_init, const std::vector<bool>& mask,
                        const PoseEstimationConfig& config) {
  const Intrinsics k{camera.fx(), camera.fy(), camera.cx(), camera.cy(), baseline_m};
  Eigen::Quaterniond q(T_C_W_init.linear());
  Eigen::Vector3d t = T_C_W_init.translation();
  std::vector<bool> use = mask.empty() ? std::vector<bool>(obs.size(), true) : mask;
  // The points stay fixed: copies, held constant.
  std::vector<Eigen::Vector3d> points(obs.size());
  for (std::size_t i = 0; i < obs.size(); ++i) points[i] = obs[i].p_W;
  PoseEstimate est;
  for (int round = 0; round < config.refine_rounds; ++round) {
    ceres::Problem::Options po;
    po.manifold_ownership = ceres::TAKE_OWNERSHIP;
    ceres::Problem problem(po);
    problem.AddParameterBlock(q.coeffs().data(), 4, new ceres::EigenQuaternionManifold);
    problem.AddParameterBlock(t.data(), 3);
    int n = 0;
    for (std::size_t i = 0; i < obs.size(); ++i) {
      if (!use[i]) continue;
      problem.AddResidualBlock(ReprojectionError::create(k, obs[i].uv.x(), obs[i].uv.y(),
                                                         obs[i].u_right, obs[i].sigma_px),
                               new ceres::HuberLoss(config.huber_px), q.coeffs().data(), t.data(),
                               points[i].data());
      problem.SetParameterBlockConstant(points[i].data());
      ++n;
    }
    if (n < config.min_matches) break;
    ceres::Solver::Options so;
    so.linear_solver_type = ceres::DENSE_QR;
    so.max_num_iterations = config.refine_iterations;
    so.num_threads = 1;
    ceres::Solver::Summary summary;
    ceres::Solve(so, &problem, &summary);
    // Classify every observation (a dropped one may come back) by its squared error.
    const common::Transform T = [&] {
      common::Transform X = common::Transform::Identity();
      X.linear() = q.normalized().toRotationMatrix();
      X.translation() = t;
      return X;
    }();
    int inl = 0;
    for (std::size_t i = 0; i < obs.size(); ++i) {
      const Eigen::Vector3d p_C = T * obs[i].p_W;
      bool good = p_C.z() > 1e-3;
      if (good) {
        const Eigen::Vector2d e = (camera.project(p_C) - obs[i].uv) / obs[i].sigma_px;
        double chi2 = e.squaredNorm();
        if (obs[i].u_right >= 0.0) {
          const double ur = camera.project(p_C).x() - camera.fx() * baseline_m / p_C.z();
          chi2 += std::pow((ur - obs[i].u_right) / obs[i].sigma_px, 2);
          good = chi2 < config.outlier_chi2_stereo;
        } else {
          good = chi2 < config.outlier_chi2_mono;
        }
      }
      use[i] = good;
      inl += good;
    }
    est.T_C_W = T;
    est.inliers = inl;
    est.inlier = use;
    est.ok = inl >= config.min_matches && T.matrix().allFinite();
  }
  return est;
}

}  // namespace slam
}  // namespace active_mvs
