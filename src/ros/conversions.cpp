#include "active_mvs/ros/conversions.h"

#include <cmath>
#include <sstream>

namespace active_mvs {
namespace ros_conv {

bool cameraFromCameraInfo(const sensor_msgs::CameraInfo& info, common::PinholeCamera* camera,
                          std::string* why) {
  std::ostringstream err;
  if (info.width == 0 || info.height == 0) {
    err << "camera_info has zero size (" << info.width << "x" << info.height << ")";
  } else if (info.K[8] != 1.0 || info.K[1] != 0.0 || info.K[3] != 0.0 || info.K[6] != 0.0 ||
             info.K[7] != 0.0) {
    err << "camera_info.K is not an upper-triangular intrinsic matrix with K[8] = 1";
  } else if (info.binning_x > 1 || info.binning_y > 1) {
    err << "camera_info binning is not supported (" << info.binning_x << ", " << info.binning_y
        << ")";
  } else if (info.roi.width != 0 || info.roi.height != 0 || info.roi.x_offset != 0 ||
             info.roi.y_offset != 0) {
    err << "camera_info region of interest is not supported";
  } else {
    for (const double d : info.D) {
      if (d != 0.0) {
        err << "camera_info.D is non-zero: distorted images must be rectified first";
        break;
      }
    }
  }
  if (err.tellp() == 0) {
    const common::PinholeCamera cam(static_cast<int>(info.width), static_cast<int>(info.height),
                                    info.K[0], info.K[4], info.K[2], info.K[5]);
    std::string reason;
    if (cam.isValid(&reason)) {
      *camera = cam;
      return true;
    }
    err << "camera_info.K: " << reason;
  }
  if (why != nullptr) *why = err.str();
  return false;
}

sensor_msgs::CameraInfo cameraInfoFromCamera(const common::PinholeCamera& camera,
                                             const std_msgs::Header& header) {
  sensor_msgs::CameraInfo info;
  info.header = header;
  info.width = static_cast<uint32_t>(camera.width());
  info.height = static_cast<uint32_t>(camera.height());
  info.distortion_model = "plumb_bob";
  info.D.assign(5, 0.0);
  info.K = {camera.fx(), 0.0, camera.cx(), 0.0, camera.fy(), camera.cy(), 0.0, 0.0, 1.0};
  info.R = {1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0};
  info.P = {camera.fx(), 0.0, camera.cx(), 0.0, 0.0, camera.fy(),
            camera.cy(), 0.0, 0.0, 0.0, 1.0, 0.0};
  return info;
}

bool transformFromPose(const geometry_msgs::Pose& pose, common::Transform* T, std::string* why) {
  const Eigen::Vector3d t(pose.position.x, pose.position.y, pose.position.z);
  const Eigen::Quaterniond q(pose.orientation.w, pose.orientation.x, pose.orientation.y,
                             pose.orientation.z);
  if (common::makeTransform(t, q, T)) return true;
  if (why != nullptr) {
    *why = t.allFinite() ? "pose orientation is not a finite non-zero quaternion"
                         : "pose position is not finite";
  }
  return false;
}

geometry_msgs::Pose poseFromTransform(const common::Transform& T) {
  Eigen::Quaterniond q(T.linear());
  if (q.w() < 0.0) q.coeffs() *= -1.0;
  geometry_msgs::Pose pose;
  pose.position.x = T.translation().x();
  pose.position.y = T.translation().y();
  pose.position.z = T.translation().z();
  pose.orientation.w = q.w();
  pose.orientation.x = q.x();
  pose.orientation.y = q.y();
  pose.orientation.z = q.z();
  return pose;
}

}  // namespace ros_conv
}  // namespace active_mvs
