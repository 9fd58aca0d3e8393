/// \file
/// Pose graph over keyframes (issue 14, loop closure): nodes are keyframe poses T_W_C,
/// edges measured relative poses T_i_j (odometry between consecutive keyframes,
/// covisibility, a verified loop); optimised with Ceres (auto-diff, a robust loss on the
/// loop edges) with the first node held fixed. The stereo rig gives metric scale, so the
/// graph is over SE(3), not Sim(3).
#pragma once

#include <string>
#include <vector>

#include "active_mvs/common/se3.h"

namespace active_mvs {
namespace slam {

struct PoseGraphEdge {
  int i = 0, j = 0;                                         ///< node indices
  common::Transform T_i_j = common::Transform::Identity();  ///< measured T_W_i^-1 * T_W_j
  double weight = 1.0;                                      ///< scales both residual parts
  bool robust = false;                                      ///< Cauchy loss (loop edges)
};

struct PoseGraphConfig {
  double translation_sigma_m = 0.02;  ///< edge noise: translation, metres
  double rotation_sigma_rad = 0.002;  ///< edge noise: rotation, radians
  double cauchy_scale = 1.0;          ///< robust loss width on normalised residuals
  int max_iterations = 50;            ///< Levenberg-Marquardt iterations
  double max_time_s = 2.0;            ///< wall-time limit, seconds
  bool isValid(std::string* why = nullptr) const;
};

struct PoseGraphResult {
  bool ok = false;
  double initial_cost = 0.0, final_cost = 0.0;
  int iterations = 0;
};

/// Optimises T_W_C (all nodes but those in `fixed`; with none given, node 0 is held).
PoseGraphResult optimisePoseGraph(const std::vector<PoseGraphEdge>& edges,
                                  const std::vector<int>& fixed, const PoseGraphConfig& config,
                                  std::vector<common::Transform>* T_W_C);

}  // namespace slam
}  // namespace active_mvs
