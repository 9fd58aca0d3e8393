#include "active_mvs/sim/reference_generator.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "active_mvs/common/validation.h"

namespace active_mvs {
namespace sim {

double wrapAngle(double angle_rad) {
  double a = std::fmod(angle_rad + M_PI, 2.0 * M_PI);
  if (a <= 0.0) a += 2.0 * M_PI;
  return a - M_PI;
}

bool ReferenceGenerator::Config::isValid(std::string* why) const {
  std::ostringstream err;
  if (!(std::isfinite(max_speed_m_s) && max_speed_m_s > 0.0))
    err << "max_speed_m_s must be > 0";
  else if (!(std::isfinite(max_yaw_rate_rad_s) && max_yaw_rate_rad_s > 0.0))
    err << "max_yaw_rate_rad_s must be > 0";
  else if (!(std::isfinite(max_acceleration_m_s2) && max_acceleration_m_s2 > 0.0))
    err << "max_acceleration_m_s2 must be > 0";
  else if (!(stop_angle_rad > 0.0 && stop_angle_rad <= M_PI))
    err << "stop_angle_rad must be in (0, pi]";
  if (err.str().empty()) return true;
  return common::invalid(why, err.str());
}

ReferenceGenerator::ReferenceGenerator(const Config& config) : config_(config) {}

void ReferenceGenerator::hold(const Eigen::Vector3d& p_W, double yaw_rad) {
  segments_.clear();
  hold_ = FlatReference();
  hold_.p_W = p_W;
  hold_.yaw_rad = yaw_rad;
  t_end_s_ = 0.0;
}

void ReferenceGenerator::follow(double t0_s, const FlatReference& start,
                                const std::vector<Waypoint>& waypoints, double extra_skip_m) {
  const double k = config_.max_speed_m_s / config_.max_yaw_rate_rad_s;  // metres per radian
  const double V = config_.max_speed_m_s;
  const double a = config_.max_acceleration_m_s2;

  // Polyline vertices (unwrapped yaw), dropping repeated points, and leading points next to
  // the start (a replanned trajectory that begins at the vehicle's position, which lags the
  // reference a little, must not turn into a tiny backward segment and a stop).
  std::vector<Eigen::Vector3d> points{start.p_W};
  std::vector<double> yaws{start.yaw_rad};
  std::vector<double> caps{0.0};
  for (size_t i = 0; i < waypoints.size(); ++i) {
    const Waypoint& w = waypoints[i];
    const double yaw = yaws.back() + wrapAngle(w.yaw_rad - yaws.back());
    const double length =
        std::sqrt((w.p_W - points.back()).squaredNorm() + std::pow(k * (yaw - yaws.back()), 2));
    const double cap = w.has_velocity ? std::min(V, w.v_W.norm()) : V;
    const bool leading = points.size() == 1 && i + 1 < waypoints.size();
    if (length < 1e-6 || (leading && length < config_.skip_leading_within_m + extra_skip_m)) {
      caps.back() = std::min(caps.back(), cap);
      continue;
    }
    points.push_back(w.p_W);
    yaws.push_back(yaw);
    caps.push_back(cap);
  }
  segments_.clear();
  hold_ = FlatReference();
  hold_.p_W = points.back();
  hold_.yaw_rad = wrapAngle(yaws.back());
  const size_t n = points.size() - 1;  // segments
  if (n == 0) {
    t_end_s_ = t0_s;
    return;
  }
  std::vector<Eigen::Vector4d> dirs(n);
  std::vector<double> lengths(n);
  for (size_t i = 0; i < n; ++i) {
    Eigen::Vector4d d;
    d << points[i + 1] - points[i], k * (yaws[i + 1] - yaws[i]);
    lengths[i] = d.norm();
    dirs[i] = d / lengths[i];
  }
  // Junction speeds: start, corners, end (stop).
  std::vector<double> u(n + 1, 0.0);
  {
    Eigen::Vector4d v0;
    v0 << start.v_W, k * start.yaw_rate_rad_s;
    u[0] = std::clamp(v0.dot(dirs[0]), 0.0, V);
  }
  const double cos_stop = std::cos(config_.stop_angle_rad);
  for (size_t i = 1; i < n; ++i) {
    const double c = std::clamp(dirs[i - 1].dot(dirs[i]), -1.0, 1.0);
    const double f = std::clamp((c - cos_stop) / (1.0 - cos_stop), 0.0, 1.0);
    u[i] = std::min(caps[i], V * f);
  }
  u[n] = 0.0;
  // Acceleration feasibility: backward then forward.
  for (size_t i = n; i-- > 0;)
    u[i] = std::min(u[i], std::sqrt(u[i + 1] * u[i + 1] + 2.0 * a * lengths[i]));
  for (size_t i = 0; i < n; ++i)
    u[i + 1] = std::min(u[i + 1], std::sqrt(u[i] * u[i] + 2.0 * a * lengths[i]));

  double t = t0_s;
  for (size_t i = 0; i < n; ++i) {
    Segment s;
    s.p0_W = points[i];
    s.dp_W = points[i + 1] - points[i];
    s.yaw0_rad = yaws[i];
    s.dyaw_rad = yaws[i + 1] - yaws[i];
    s.length = lengths[i];
    s.v_in = u[i];
    s.v_out = u[i + 1];
    const double L = s.length;
    s.v_peak =
        std::min(V, std::sqrt(std::max(0.0, a * L + 0.5 * (s.v_in * s.v_in + s.v_out * s.v_out))));
    s.v_peak = std::max({s.v_peak, s.v_in, s.v_out});
    const double d_acc = (s.v_peak * s.v_peak - s.v_in * s.v_in) / (2.0 * a);
    const double d_dec = (s.v_peak * s.v_peak - s.v_out * s.v_out) / (2.0 * a);
    const double d_cruise = std::max(0.0, L - d_acc - d_dec);
    s.t_acc_s = (s.v_peak - s.v_in) / a;
    s.t_dec_s = (s.v_peak - s.v_out) / a;
    s.t_cruise_s = s.v_peak > 1e-9 ? d_cruise / s.v_peak : 0.0;
    s.t0_s = t;
    t += s.t_acc_s + s.t_cruise_s + s.t_dec_s;
    segments_.push_back(s);
  }
  t_end_s_ = t;
}

FlatReference ReferenceGenerator::sample(double t_s) const {
  if (segments_.empty() || t_s >= t_end_s_) return hold_;
  const double a = config_.max_acceleration_m_s2;
  // Last segment starting at or before t_s (the first one for earlier times).
  auto it = std::upper_bound(segments_.begin(), segments_.end(), t_s,
                             [](double t, const Segment& s) { return t < s.t0_s; });
  const Segment& s = it == segments_.begin() ? segments_.front() : *(it - 1);
  const double tau = std::max(0.0, t_s - s.t0_s);
  double dist, speed, acc;
  if (tau < s.t_acc_s) {
    dist = s.v_in * tau + 0.5 * a * tau * tau;
    speed = s.v_in + a * tau;
    acc = a;
  } else if (tau < s.t_acc_s + s.t_cruise_s) {
    const double tc = tau - s.t_acc_s;
    dist = s.v_in * s.t_acc_s + 0.5 * a * s.t_acc_s * s.t_acc_s + s.v_peak * tc;
    speed = s.v_peak;
    acc = 0.0;
  } else {
    const double td = std::min(tau - s.t_acc_s - s.t_cruise_s, s.t_dec_s);
    dist = s.v_in * s.t_acc_s + 0.5 * a * s.t_acc_s * s.t_acc_s + s.v_peak * s.t_cruise_s +
           s.v_peak * td - 0.5 * a * td * td;
    speed = s.v_peak - a * td;
    acc = -a;
  }
  const double f = std::clamp(dist / s.length, 0.0, 1.0);
  FlatReference r;
  r.p_W = s.p0_W + f * s.dp_W;
  r.v_W = (speed / s.length) * s.dp_W;
  r.a_W = (acc / s.length) * s.dp_W;
  r.yaw_rad = wrapAngle(s.yaw0_rad + f * s.dyaw_rad);
  r.yaw_rate_rad_s = speed / s.length * s.dyaw_rad;
  return r;
}

void ReferenceSmoother::reset(const FlatReference& state) {
  state_ = state;
  yaw_unwrapped_rad_ = state.yaw_rad;
}

const FlatReference& ReferenceSmoother::update(const FlatReference& input, double dt_s) {
  if (!(time_constant_s_ > 0.0)) {
    state_ = input;
    yaw_unwrapped_rad_ = input.yaw_rad;
    return state_;
  }
  const double w = 1.0 / time_constant_s_;
  // Semi-implicit Euler (stable for w dt < 1; the callers use dt <= 5 ms, w ~ 10 rad/s).
  state_.a_W = w * w * (input.p_W - state_.p_W) - 2.0 * w * state_.v_W;
  state_.v_W += dt_s * state_.a_W;
  state_.p_W += dt_s * state_.v_W;
  const double yaw_in = yaw_unwrapped_rad_ + wrapAngle(input.yaw_rad - yaw_unwrapped_rad_);
  const double yaw_acc = w * w * (yaw_in - yaw_unwrapped_rad_) - 2.0 * w * state_.yaw_rate_rad_s;
  state_.yaw_rate_rad_s += dt_s * yaw_acc;
  yaw_unwrapped_rad_ += dt_s * state_.yaw_rate_rad_s;
  state_.yaw_rad = wrapAngle(yaw_unwrapped_rad_);
  return state_;
}

bool ReferenceGenerator::finished(double t_s) const { return segments_.empty() || t_s >= t_end_s_; }

}  // namespace sim
}  // namespace active_mvs
