#include "active_mvs/planning/view_pose.h"

#include <cmath>
#include <sstream>

#include "active_mvs/common/validation.h"

namespace active_mvs {
namespace planning {

bool MotionLimits::isValid(std::string* why) const {
  std::ostringstream err;
  if (!(max_speed_m_s > 0.0 && std::isfinite(max_speed_m_s)))
    err << "max_speed_m_s must be > 0";
  else if (!(max_yaw_rate_rad_s > 0.0 && std::isfinite(max_yaw_rate_rad_s)))
    err << "max_yaw_rate_rad_s must be > 0";
  if (err.tellp() == 0) return true;
  return common::invalid(why, err.str());
}

double angleDifference(double a_rad, double b_rad) {
  double d = std::remainder(a_rad - b_rad, 2.0 * M_PI);
  if (d <= -M_PI) d += 2.0 * M_PI;
  return d;
}

ViewPose shiftedLeft(const ViewPose& q, double d_m) {
  ViewPose out = q;
  out.p_W += d_m * Eigen::Vector3d(-std::sin(q.yaw_rad), std::cos(q.yaw_rad), 0.0);
  return out;
}

double travelTime(const ViewPose& a, const ViewPose& b, const MotionLimits& limits) {
  const double d = (b.p_W - a.p_W).norm();
  const double turn = limits.yawScale() * std::abs(angleDifference(b.yaw_rad, a.yaw_rad));
  return std::sqrt(d * d + turn * turn) / limits.max_speed_m_s;
}

double travelTime(const std::vector<ViewPose>& path, const MotionLimits& limits) {
  double t = 0.0;
  for (std::size_t i = 1; i < path.size(); ++i) t += travelTime(path[i - 1], path[i], limits);
  return t;
}

double pathLength(const std::vector<ViewPose>& path) {
  double l = 0.0;
  for (std::size_t i = 1; i < path.size(); ++i) l += (path[i].p_W - path[i - 1].p_W).norm();
  return l;
}

double pathLength(const std::vector<Eigen::Vector3d>& path_W) {
  double l = 0.0;
  for (std::size_t i = 1; i < path_W.size(); ++i) l += (path_W[i] - path_W[i - 1]).norm();
  return l;
}

std::vector<ViewPose> lookAroundPolygon(const Eigen::Vector3d& centre_W, double yaw_rad,
                                        double radius_m, int sides) {
  std::vector<ViewPose> out{{centre_W, yaw_rad}};
  if (sides < 1) return out;
  const double half = M_PI / sides;  // half the angle a side subtends at the centre
  auto corner = [&](double a) {
    return Eigen::Vector3d(centre_W + radius_m * Eigen::Vector3d(std::cos(a), std::sin(a), 0.0));
  };
  for (int k = 0; k < sides; ++k) {
    const double heading = yaw_rad + 2.0 * M_PI * k / sides;  // the side's outward normal
    out.push_back({corner(heading - half), heading});         // (a turn on the spot at the corner)
    out.push_back({corner(heading + half), heading});
  }
  out.push_back({centre_W, yaw_rad + 2.0 * M_PI});
  return out;
}

double yawToward(const Eigen::Vector3d& from_W, const Eigen::Vector3d& to_W, double fallback_rad) {
  const Eigen::Vector2d d = (to_W - from_W).head<2>();
  if (d.norm() < 1e-6) return fallback_rad;
  return std::atan2(d.y(), d.x());
}

}  // namespace planning
}  // namespace active_mvs
