/// \file
/// Conversions between ROS messages and the core types. Every function that can meet
/// bad data returns false and names the problem in *why; none throws.
#pragma once

#include <string>

#include <geometry_msgs/Pose.h>
#include <sensor_msgs/CameraInfo.h>
#include <std_msgs/Header.h>

#include "active_mvs/common/pinhole_camera.h"
#include "active_mvs/common/se3.h"

namespace active_mvs {
namespace ros_conv {

/// A pinhole camera from CameraInfo (K and the image size). Rejects a non-finite or
/// non-positive K, a zero size, non-zero distortion, binning or a region of interest,
/// none of which the core camera model represents.
bool cameraFromCameraInfo(const sensor_msgs::CameraInfo& info, common::PinholeCamera* camera,
                          std::string* why);

/// CameraInfo of an undistorted camera (plumb_bob, zero D, identity R, P = [K | 0]).
sensor_msgs::CameraInfo cameraInfoFromCamera(const common::PinholeCamera& camera,
                                             const std_msgs::Header& header);

/// T from a Pose; false if any field is non-finite or the quaternion is (near) zero.
/// The quaternion is normalised.
bool transformFromPose(const geometry_msgs::Pose& pose, common::Transform* T, std::string* why);

/// Pose of a transform (quaternion with w >= 0).
geometry_msgs::Pose poseFromTransform(const common::Transform& T);

}  // namespace ros_conv
}  // namespace active_mvs
