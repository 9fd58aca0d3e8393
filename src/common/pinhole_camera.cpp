#include "active_mvs/common/pinhole_camera.h"

#include <cmath>
#include <sstream>

#include "active_mvs/common/validation.h"

namespace active_mvs {
namespace common {

PinholeCamera::PinholeCamera(int width_px, int height_px, double fx, double fy, double cx,
                             double cy)
    : width_(width_px), height_(height_px), fx_(fx), fy_(fy), cx_(cx), cy_(cy) {}

PinholeCamera PinholeCamera::fromHorizontalFov(int width_px, int height_px, double hfov_rad) {
  const double f = 0.5 * width_px / std::tan(0.5 * hfov_rad);
  return PinholeCamera(width_px, height_px, f, f, 0.5 * (width_px - 1), 0.5 * (height_px - 1));
}

bool PinholeCamera::isValid(std::string* why) const {
  std::ostringstream err;
  if (width_ <= 0 || height_ <= 0) {
    err << "image size must be positive, got " << width_ << "x" << height_;
  } else if (!(std::isfinite(fx_) && fx_ > 0.0)) {
    err << "fx must be finite and > 0, got " << fx_;
  } else if (!(std::isfinite(fy_) && fy_ > 0.0)) {
    err << "fy must be finite and > 0, got " << fy_;
  } else if (!std::isfinite(cx_) || !std::isfinite(cy_)) {
    err << "principal point must be finite, got (" << cx_ << ", " << cy_ << ")";
  } else {
    return true;
  }
  return common::invalid(why, err.str());
}

Eigen::Matrix3d PinholeCamera::K() const {
  Eigen::Matrix3d K;
  K << fx_, 0.0, cx_, 0.0, fy_, cy_, 0.0, 0.0, 1.0;
  return K;
}

double PinholeCamera::horizontalFov() const { return 2.0 * std::atan(0.5 * width_ / fx_); }

double PinholeCamera::verticalFov() const { return 2.0 * std::atan(0.5 * height_ / fy_); }

bool PinholeCamera::projectToImage(const Eigen::Vector3d& p_C, Eigen::Vector2d* uv,
                                   double border_px, double min_depth_m) const {
  if (!(p_C.z() > min_depth_m)) return false;
  *uv = project(p_C);
  return inImage(*uv, border_px);
}

PinholeCamera PinholeCamera::scaled(double s) const {
  // Pixel centres at integers: u' + 0.5 = s * (u + 0.5).
  return PinholeCamera(static_cast<int>(std::lround(width_ * s)),
                       static_cast<int>(std::lround(height_ * s)), fx_ * s, fy_ * s,
                       (cx_ + 0.5) * s - 0.5, (cy_ + 0.5) * s - 0.5);
}

}  // namespace common
}  // namespace active_mvs
