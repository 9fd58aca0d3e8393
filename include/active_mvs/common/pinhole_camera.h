/// \file
/// Pinhole camera model without distortion, in the optical convention
/// (z forward, x right, y down). Pixel centres lie at integer coordinates, as in
/// OpenCV and sensor_msgs/CameraInfo: pixel (0, 0) covers [-0.5, 0.5]^2.
#pragma once

#include <string>

#include <Eigen/Core>

namespace active_mvs {
namespace common {

/// An undistorted pinhole camera. Plain value type; thread safe for reading.
class PinholeCamera {
 public:
  /// An invalid camera (zero size); check with isValid().
  PinholeCamera() = default;
  /// From intrinsics in pixels.
  PinholeCamera(int width_px, int height_px, double fx, double fy, double cx, double cy);

  /// Square pixels, principal point at the image centre, horizontal field of view
  /// hfov_rad in (0, pi).
  static PinholeCamera fromHorizontalFov(int width_px, int height_px, double hfov_rad);

  /// True when sizes are positive, focal lengths positive and all values finite;
  /// otherwise names the broken field in *why (if given).
  bool isValid(std::string* why = nullptr) const;

  int width() const { return width_; }
  int height() const { return height_; }
  double fx() const { return fx_; }
  double fy() const { return fy_; }
  double cx() const { return cx_; }
  double cy() const { return cy_; }
  /// The 3x3 intrinsic matrix K.
  Eigen::Matrix3d K() const;
  /// Horizontal and vertical field of view in radians (full angles).
  double horizontalFov() const;
  double verticalFov() const;

  /// Projects p_C (camera frame, metres) to pixel coordinates. Requires p_C.z() > 0.
  Eigen::Vector2d project(const Eigen::Vector3d& p_C) const {
    const double inv_z = 1.0 / p_C.z();
    return Eigen::Vector2d(fx_ * p_C.x() * inv_z + cx_, fy_ * p_C.y() * inv_z + cy_);
  }
  /// Projects and checks: false if p_C is behind the camera (z <= min_depth_m) or the
  /// pixel is farther than border_px inside the image edge. Writes *uv either way when
  /// z > min_depth_m.
  bool projectToImage(const Eigen::Vector3d& p_C, Eigen::Vector2d* uv, double border_px = 0.0,
                      double min_depth_m = 1e-6) const;
  /// The point at depth_m along the optical axis seen at pixel uv.
  Eigen::Vector3d unproject(const Eigen::Vector2d& uv, double depth_m) const {
    return Eigen::Vector3d((uv.x() - cx_) / fx_ * depth_m, (uv.y() - cy_) / fy_ * depth_m,
                           depth_m);
  }
  /// Unit bearing vector of pixel uv.
  Eigen::Vector3d bearing(const Eigen::Vector2d& uv) const {
    return Eigen::Vector3d((uv.x() - cx_) / fx_, (uv.y() - cy_) / fy_, 1.0).normalized();
  }
  /// True if uv lies inside the image with border_px to spare.
  bool inImage(const Eigen::Vector2d& uv, double border_px = 0.0) const {
    return uv.x() >= border_px - 0.5 && uv.y() >= border_px - 0.5 &&
           uv.x() <= width_ - 0.5 - border_px && uv.y() <= height_ - 0.5 - border_px;
  }
  /// The same camera at scale s (image pyramid level: s = 0.5 halves the size), keeping
  /// the pixel-centre convention.
  PinholeCamera scaled(double s) const;

 private:
  int width_ = 0;
  int height_ = 0;
  double fx_ = 0.0;
  double fy_ = 0.0;
  double cx_ = 0.0;
  double cy_ = 0.0;
};

}  // namespace common
}  // namespace active_mvs
