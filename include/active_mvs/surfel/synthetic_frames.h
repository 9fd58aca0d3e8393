/// \file
/// Analytic depth maps of planar rectangles (ray-rectangle intersection, seeded Gaussian
/// depth noise, converged / interpolated flags in blocks), for the surfel module's tests,
/// benchmark and the surfel_node rostest.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "active_mvs/common/se3.h"
#include "active_mvs/surfel/surfel.h"

namespace active_mvs {
namespace surfel {

/// A planar rectangle in world: origin + s * axis_u + t * axis_v, s, t in [0, 1].
struct SyntheticRect {
  Eigen::Vector3d origin_W = Eigen::Vector3d::Zero();
  Eigen::Vector3d axis_u_W = Eigen::Vector3d::UnitX();  ///< full edge vector, metres
  Eigen::Vector3d axis_v_W = Eigen::Vector3d::UnitY();
};

/// Noise and flags of a synthetic depth map.
struct SyntheticNoise {
  double sigma_rel = 0.0;              ///< depth noise standard deviation / depth
  double interpolated_fraction = 0.0;  ///< share of 16x16 px blocks flagged interpolated only
  std::uint32_t seed = 1;
};

/// The depth map of rects seen by camera at T_W_C: depth (NaN where no rect), variance
/// (sigma_rel * depth)^2, flags (converged, or interpolated in the chosen blocks), a grey
/// checker image (0.5 m squares in world x, y, z).
DepthFrame renderSyntheticFrame(const common::PinholeCamera& camera, const common::Transform& T_W_C,
                                const std::vector<SyntheticRect>& rects,
                                const SyntheticNoise& noise, std::uint32_t keyframe_id,
                                double stamp_s);

/// Distance from p_W to the nearest rectangle (unbounded planes are not used: the point is
/// clamped onto each rectangle).
double distanceToRects(const Eigen::Vector3d& p_W, const std::vector<SyntheticRect>& rects);

/// A camera at c_W looking at target_W (common/se3.h).
using common::lookAt;

}  // namespace surfel
}  // namespace active_mvs
