/// \file
/// The ground-truth depth mode (`scripts/mission --depth ground_truth`): the simulator's
/// true depth map of a keyframe goes where REMODE's would, so that planning is measured
/// apart from MVS errors. Every pixel with a depth in the estimator's range is "converged"
/// with a fixed small variance; the rest (sky, too near, too far) has no depth.
#pragma once

#include "active_mvs/depth/post_processing.h"

namespace active_mvs {
namespace depth {

struct GroundTruthDepthConfig {
  double min_depth_m = 0.5;  ///< the estimator's depth range (depth.yaml)
  double max_depth_m = 80.0;
  /// Variance given to every pixel: (1 cm)^2, far below theta_var, so the surfels get
  /// nearly the full weight sigma_max - sigma.
  double variance_m2 = 1e-4;
  bool isValid(std::string* why) const;
};

/// A ProcessedDepth from a CV_32FC1 true depth map (NaN / inf = nothing). Returns false
/// (and why) for another type or an empty map.
bool groundTruthDepth(const cv::Mat& depth_m, const GroundTruthDepthConfig& config,
                      ProcessedDepth* out, std::string* why);

}  // namespace depth
}  // namespace active_mvs
