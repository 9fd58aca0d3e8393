/// \file
/// Analytic renders of textured planar rectangles (ray-plane intersection with a
/// procedural value-noise texture): images with exact depth, for the depth module's
/// tests, benchmarks and the depth_node rostest, independent of the OSMesa renderer.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "active_mvs/common/pinhole_camera.h"
#include "active_mvs/common/se3.h"

namespace active_mvs {
namespace depth {

/// A textured planar rectangle in world: origin + s * axis_u + t * axis_v, s, t in [0, 1].
struct TexturedRect {
  Eigen::Vector3d origin_W = Eigen::Vector3d::Zero();
  Eigen::Vector3d axis_u_W = Eigen::Vector3d::UnitX();  ///< full edge vector, metres
  Eigen::Vector3d axis_v_W = Eigen::Vector3d::UnitY();
  double texel_m = 0.02;  ///< finest texture feature size
  double contrast = 1.0;  ///< 0 = flat grey, 1 = full value-noise texture
  std::uint32_t seed = 1;
};

/// The rectangle origin + s * axis_u + t * axis_v with the texture of texel_m and seed.
TexturedRect texturedRect(const Eigen::Vector3d& origin_W, const Eigen::Vector3d& axis_u_W,
                          const Eigen::Vector3d& axis_v_W, double texel_m, std::uint32_t seed);

/// A rendered view: CV_8UC1 image and CV_32F depth along the optical axis (NaN = nothing).
struct SyntheticView {
  cv::Mat image;
  cv::Mat depth_m;
};

/// Renders the rectangles seen by camera at T_W_C (2x2 supersampled; the background is
/// a flat grey with depth NaN).
SyntheticView renderRects(const common::PinholeCamera& camera, const common::Transform& T_W_C,
                          const std::vector<TexturedRect>& rects);

/// A camera at c_W looking at target_W (common/se3.h).
using common::lookAt;

}  // namespace depth
}  // namespace active_mvs
