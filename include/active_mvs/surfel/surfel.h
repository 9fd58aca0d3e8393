/// \file
/// The surfel: one disc of the surface model F of PAPER.md section IV.C (Whelan et al.,
/// ElasticFusion, IJRR 2016), and the depth frame surfels are made from.
#pragma once

#include <array>
#include <cstdint>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "active_mvs/common/pinhole_camera.h"
#include "active_mvs/common/se3.h"

namespace active_mvs {
namespace surfel {

/// One surfel: an oriented disc in world coordinates. Plain value type.
struct Surfel {
  Eigen::Vector3f p_W = Eigen::Vector3f::Zero();  ///< centre, world frame, metres
  Eigen::Vector3f n_W =
      Eigen::Vector3f::UnitZ();  ///< unit normal, world frame (towards the viewers)
  std::array<std::uint8_t, 3> rgb = {{128, 128, 128}};  ///< colour (grey images: r = g = b)
  float weight = 0.f;                     ///< confidence, sum of the fused weights (capped)
  float radius_m = 0.f;                   ///< disc radius, metres
  std::uint32_t created_keyframe = 0;     ///< keyframe id of the creating depth map
  std::uint32_t last_fused_keyframe = 0;  ///< keyframe id of the last depth map fused in
  /// Keyframe the surfel is anchored to for pose updates (PAPER.md IV.D, Wang et al. 2019):
  /// the keyframe of the last fused depth map.
  std::uint32_t anchor_keyframe = 0;
  std::uint32_t fused_count = 0;  ///< number of depth maps fused into it (1 at creation)
  /// Index (SurfelMap::frames() - 1 at the time) of the last depth map fused in; the map's
  /// clock for "inactive".
  std::uint32_t last_fused_frame = 0;
  double created_stamp_s = 0.0;  ///< stamp of the creating depth map, seconds
  double last_fused_stamp_s = 0.0;
};

/// Per-pixel flag bits of a depth map (as DepthMap.msg FLAG_CONVERGED / FLAG_INTERPOLATED and
/// depth::kFlagConverged / kFlagInterpolated).
constexpr std::uint8_t kFlagConverged = 1;
constexpr std::uint8_t kFlagInterpolated = 2;

/// One depth map to fuse (what depth_node publishes), in core types.
struct DepthFrame {
  std::uint32_t keyframe_id = 0;
  double stamp_s = 0.0;
  common::PinholeCamera camera;
  common::Transform T_W_C = common::Transform::Identity();  ///< camera (optical) to world
  cv::Mat depth_m;      ///< CV_32FC1, metres along the optical axis, NaN = none
  cv::Mat variance_m2;  ///< CV_32FC1, depth variance (m^2); used for converged pixels
  cv::Mat flags;        ///< CV_8UC1, kFlagConverged | kFlagInterpolated
  cv::Mat image;        ///< CV_8UC1 (grey) or CV_8UC3 (RGB order); may be empty (grey 128)
};

}  // namespace surfel
}  // namespace active_mvs
