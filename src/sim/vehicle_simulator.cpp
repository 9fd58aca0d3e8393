#include "active_mvs/sim/vehicle_simulator.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "active_mvs/common/validation.h"

namespace active_mvs {
namespace sim {

namespace {
double yawOf(const Eigen::Quaterniond& q_W_B) {
  const Eigen::Vector3d x_W = q_W_B * Eigen::Vector3d::UnitX();
  return std::atan2(x_W.y(), x_W.x());
}
}  // namespace

bool VehicleSimulator::Config::isValid(std::string* why) const {
  std::string sub;
  if (!(std::isfinite(reference_smoothing_s) && reference_smoothing_s >= 0.0 &&
        reference_smoothing_s <= 2.0))
    return common::invalid(why, "reference_smoothing_s must be in [0, 2]");
  if (!(std::isfinite(physics_rate_hz) && physics_rate_hz >= 200.0 && physics_rate_hz <= 10000.0))
    return common::invalid(
        why, "physics_rate_hz must be in [200, 10000], got " + std::to_string(physics_rate_hz));
  if (!dynamics.isValid(&sub) || !controller.isValid(&sub) || !reference.isValid(&sub))
    return common::invalid(why, sub);
  if (!command_bounds_W.isEmpty() &&
      !(command_bounds_W.min().allFinite() && command_bounds_W.max().allFinite()))
    return common::invalid(why, "command_bounds_W must be finite");
  return true;
}

VehicleSimulator::VehicleSimulator(const VehicleModel& model, const Config& config,
                                   const CollisionMesh& scene, const common::Transform& T_W_B_start)
    : model_(model),
      config_(config),
      controller_(model, config.controller),
      generator_(config.reference),
      smoother_(config.reference_smoothing_s) {
  VehicleState initial;
  initial.p_W = T_W_B_start.translation();
  initial.q_W_B = Eigen::Quaterniond(T_W_B_start.linear()).normalized();
  dynamics_.reset(new VehicleDynamics(model_, config_.dynamics, scene, initial));
  generator_.hold(initial.p_W, yawOf(initial.q_W_B));
  smoother_.reset(generator_.sample(0.0));
  reference_ = smoother_.state();
}

VehicleSimulator::~VehicleSimulator() = default;

bool VehicleSimulator::setTrajectory(const std::vector<Waypoint>& waypoints, std::string* why) {
  std::ostringstream err;
  if (waypoints.empty()) err << "empty trajectory";
  for (size_t i = 0; i < waypoints.size() && err.str().empty(); ++i) {
    const Waypoint& w = waypoints[i];
    if (!w.p_W.allFinite() || !std::isfinite(w.yaw_rad) || (w.has_velocity && !w.v_W.allFinite())) {
      err << "point " << i << " has a non-finite value";
    } else if (!config_.command_bounds_W.isEmpty() && !config_.command_bounds_W.contains(w.p_W)) {
      err << "point " << i << " (" << w.p_W.transpose() << ") lies outside the bounding box ["
          << config_.command_bounds_W.min().transpose() << "] - ["
          << config_.command_bounds_W.max().transpose() << "]";
    }
  }
  if (err.str().empty() && collided() && config_.hold_after_collision) {
    err << "the vehicle has collided; it holds its position";
  }
  if (!err.str().empty()) {
    ++rejected_;
    if (why) *why = err.str();
    holdPosition();
    return false;
  }
  ++accepted_;
  // Continue from the generator's own reference, so the smoother's input does not jump back
  // (the smoothed reference lags it by about 2 tau v). Waypoints between the vehicle and that
  // point (a planner starting its trajectory at the vehicle's position) are skipped.
  const FlatReference raw = generator_.sample(time_s());
  const double lag_m = (raw.p_W - state().p_W).norm();
  generator_.follow(time_s(), raw, waypoints, lag_m);
  return true;
}

void VehicleSimulator::holdPosition() {
  const VehicleState& s = dynamics_->state();
  generator_.hold(s.p_W, yawOf(s.q_W_B));
}

void VehicleSimulator::step() {
  reference_ = smoother_.update(generator_.sample(time_s()), dt_s());
  dynamics_->setRotorSpeedCommands(controller_.rotorSpeeds(dynamics_->state(), reference_));
  const Eigen::Vector3d p_before = dynamics_->state().p_W;
  const bool touching = dynamics_->step(dt_s());
  ++ticks_;
  path_length_m_ += (dynamics_->state().p_W - p_before).norm();
  // Resting on the ground before the first lift-off (a start pose on the ground) is not a
  // collision; any contact once airborne is.
  const bool on_ground_at_start = touching && !airborne_ && dynamics_->lastContact().with_ground;
  if (!touching) airborne_ = true;
  if (touching && !on_ground_at_start) {
    if (collision_steps_ == 0) {
      first_collision_ = dynamics_->lastContact();
      first_collision_.time_s = time_s();
      if (config_.hold_after_collision) holdPosition();
    }
    ++collision_steps_;
  }
}

bool LockstepGate::Config::isValid(std::string* why) const {
  if (max_keyframes_behind > 1000)
    return common::invalid(why, "lockstep max_keyframes_behind must be <= 1000");
  if (max_images_ahead > 1000)
    return common::invalid(why, "lockstep max_images_ahead must be <= 1000");
  if (max_planner_images_behind > 1000)
    return common::invalid(why, "lockstep max_planner_images_behind must be <= 1000");
  return true;
}

void LockstepGate::keyframePublished(uint32_t id) {
  const auto early = std::find(early_acks_.begin(), early_acks_.end(), id);
  if (early != early_acks_.end()) {  // its ack overtook it
    early_acks_.erase(early);
    return;
  }
  pending_.push_back(id);
}

bool LockstepGate::keyframeAcknowledged(uint32_t id) {
  const auto it = std::find(pending_.begin(), pending_.end(), id);
  if (it != pending_.end()) {
    pending_.erase(it);
    return true;
  }
  ++unmatched_acks_;
  if (early_acks_.size() >= kMaxEarlyAcks) early_acks_.erase(early_acks_.begin());
  early_acks_.push_back(id);
  return false;
}

void LockstepGate::imagePublished(uint64_t stamp_ns) {
  images_.push_back(stamp_ns);
  if (config_.max_planner_images_behind > 0) planner_images_.push_back(stamp_ns);
}

void LockstepGate::plannerProcessed(uint64_t stamp_ns, uint32_t trajectories) {
  planner_ready_ = true;
  trajectories_acked_ = std::max(trajectories_acked_, trajectories);
  planner_images_.erase(planner_images_.begin(),
                        std::upper_bound(planner_images_.begin(), planner_images_.end(), stamp_ns));
}

void LockstepGate::imageProcessed(uint64_t stamp_ns) {
  image_processed_ = true;
  images_.erase(images_.begin(), std::upper_bound(images_.begin(), images_.end(), stamp_ns));
}

}  // namespace sim
}  // namespace active_mvs
