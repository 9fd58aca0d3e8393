/// \file
/// Turns a list of waypoints (position, yaw, optional velocity) into a time-parameterised
/// reference that never exceeds the speed, yaw-rate and acceleration limits: the path is a
/// polyline in (x, y, z, k yaw) with k = max_speed / max_yaw_rate, so that moving along it
/// at <= max_speed keeps both limits; speeds follow trapezoidal profiles with junction
/// speeds set by the corner angle (full stop at sharp corners and at the last waypoint).
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "active_mvs/sim/geometric_controller.h"

namespace active_mvs {
namespace sim {

/// One commanded waypoint in world (ENU).
struct Waypoint {
  Eigen::Vector3d p_W = Eigen::Vector3d::Zero();
  double yaw_rad = 0.0;
  /// When set, |v_W| caps the speed through this waypoint (0: stop there).
  bool has_velocity = false;
  Eigen::Vector3d v_W = Eigen::Vector3d::Zero();
};

/// Piecewise trapezoidal reference along a waypoint polyline. Not thread safe.
class ReferenceGenerator {
 public:
  struct Config {
    double max_speed_m_s = 0.5;
    double max_yaw_rate_rad_s = 0.25;
    double max_acceleration_m_s2 = 0.6;  ///< Along the path (yaw: scaled by 1/k).
    /// Corners sharper than this stop; gentler ones are passed at a proportionally lower speed.
    double stop_angle_rad = 0.5;
    /// Leading waypoints (not the last) closer than this to the start (in the scaled metric)
    /// are skipped: replanned trajectories often begin at the vehicle's current position.
    double skip_leading_within_m = 0.1;
    bool isValid(std::string* why) const;
  };

  explicit ReferenceGenerator(const Config& config);

  /// Holds still at (p_W, yaw_rad) from now on.
  void hold(const Eigen::Vector3d& p_W, double yaw_rad);
  /// Starts following `waypoints` at time t0_s from `start` (its velocity gives the initial
  /// speed where it points along the first segment). Leading waypoints within
  /// skip_leading_within_m + extra_skip_m of the start are skipped. The caller has validated
  /// the waypoints.
  void follow(double t0_s, const FlatReference& start, const std::vector<Waypoint>& waypoints,
              double extra_skip_m = 0.0);
  /// The reference at time t_s (>= t0_s; earlier times give the start).
  FlatReference sample(double t_s) const;
  /// True once the reference has reached the last waypoint (always true while holding).
  bool finished(double t_s) const;
  /// Time at which the last waypoint is reached.
  double endTime() const { return t_end_s_; }
  /// The final waypoint of the current path (the hold point while holding).
  FlatReference goal() const { return sample(t_end_s_); }

 private:
  struct Segment {
    Eigen::Vector3d p0_W, dp_W;  // start and displacement
    double yaw0_rad, dyaw_rad;
    double length;  // in the scaled 4-D metric
    double t0_s, t_acc_s, t_cruise_s, t_dec_s;
    double v_in, v_peak, v_out;
  };
  Config config_;
  std::vector<Segment> segments_;
  FlatReference hold_;
  double t_end_s_ = 0.0;
};

/// Critically damped second-order filter on the reference (position and unwrapped yaw):
/// x'' = w^2 (u - x) - 2 w x', w = 1 / time_constant_s. Its impulse response is positive,
/// so the filtered speed and yaw rate never exceed the input's maxima, while the
/// acceleration becomes continuous (no steps for the attitude loop to lag behind).
class ReferenceSmoother {
 public:
  /// time_constant_s <= 0 passes the input through.
  explicit ReferenceSmoother(double time_constant_s) : time_constant_s_(time_constant_s) {}
  /// Sets the filter state (no transient).
  void reset(const FlatReference& state);
  /// Advances by dt_s towards `input` and returns the filtered reference.
  const FlatReference& update(const FlatReference& input, double dt_s);
  const FlatReference& state() const { return state_; }

 private:
  double time_constant_s_;
  FlatReference state_;
  double yaw_unwrapped_rad_ = 0.0;
};

/// Wraps an angle to (-pi, pi].
double wrapAngle(double angle_rad);

}  // namespace sim
}  // namespace active_mvs
