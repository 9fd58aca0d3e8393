/// \file
/// The vehicle half of the simulator without ROS: dynamics, controller and reference
/// generator stepped at a fixed physics rate on an integer tick clock, trajectory
/// validation and collision bookkeeping. The ROS node (ros/mav_simulator.h) and the
/// dynamics benchmark drive it; rendering is separate.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "active_mvs/common/se3.h"
#include "active_mvs/sim/geometric_controller.h"
#include "active_mvs/sim/reference_generator.h"
#include "active_mvs/sim/vehicle_dynamics.h"
#include "active_mvs/sim/vehicle_model.h"

namespace active_mvs {
namespace sim {

/// Fixed-step vehicle simulation. Sim time is ticks / physics_rate_hz exactly, so two runs
/// with the same inputs at the same ticks give bit-identical states. Not thread safe.
class VehicleSimulator {
 public:
  struct Config {
    double physics_rate_hz = 200.0;  ///< >= 200.
    VehicleDynamics::Config dynamics;
    GeometricController::Config controller;
    ReferenceGenerator::Config reference;
    /// Time constant of the ReferenceSmoother between the generator and the controller
    /// [s]; 0 = none.
    double reference_smoothing_s = 0.2;
    /// Waypoints must lie inside this box; an empty box (the default) accepts any finite point.
    Eigen::AlignedBox3d command_bounds_W;
    /// After the first collision the vehicle holds where it is (the mission has failed).
    bool hold_after_collision = true;
    bool isValid(std::string* why) const;
  };

  /// Starts hovering at T_W_B_start (rotors at hover speed). The model and config must be
  /// valid (asserted by the caller with isValid()).
  VehicleSimulator(const VehicleModel& model, const Config& config, const CollisionMesh& scene,
                   const common::Transform& T_W_B_start);
  ~VehicleSimulator();

  /// Checks and starts a trajectory from the current reference. Rejects (false, reason
  /// in *why, counted) an empty list, a non-finite value or a point outside
  /// command_bounds_W; the vehicle then holds its current position.
  bool setTrajectory(const std::vector<Waypoint>& waypoints, std::string* why);
  /// Holds at the current position and yaw.
  void holdPosition();

  /// One physics tick: reference, controller, dynamics, collision check.
  void step();

  uint64_t ticks() const { return ticks_; }
  double time_s() const { return static_cast<double>(ticks_) / config_.physics_rate_hz; }
  double dt_s() const { return 1.0 / config_.physics_rate_hz; }
  const VehicleState& state() const { return dynamics_->state(); }
  common::Transform T_W_B() const { return dynamics_->state().T_W_B(); }
  /// The reference the controller tracks at the current tick (generator, then smoother).
  const FlatReference& reference() const { return reference_; }
  /// The last waypoint of the current trajectory (or the hold point).
  FlatReference goal() const { return generator_.goal(); }
  bool trajectoryFinished() const { return generator_.finished(time_s()); }
  const VehicleModel& model() const { return model_; }
  const Config& config() const { return config_; }

  /// True once the vehicle has touched the scene or the ground (mission failed). Resting on
  /// the ground before the first lift-off does not count.
  bool collided() const { return collision_steps_ > 0; }
  const CollisionEvent& firstCollision() const { return first_collision_; }
  /// Physics ticks spent in contact.
  uint64_t collisionSteps() const { return collision_steps_; }
  double pathLength_m() const { return path_length_m_; }
  uint32_t acceptedTrajectories() const { return accepted_; }
  uint32_t rejectedTrajectories() const { return rejected_; }

 private:
  VehicleModel model_;
  Config config_;
  std::unique_ptr<VehicleDynamics> dynamics_;
  GeometricController controller_;
  ReferenceGenerator generator_;
  ReferenceSmoother smoother_;
  FlatReference reference_;
  uint64_t ticks_ = 0;
  uint64_t collision_steps_ = 0;
  bool airborne_ = false;
  CollisionEvent first_collision_;
  double path_length_m_ = 0.0;
  uint32_t accepted_ = 0;
  uint32_t rejected_ = 0;
};

/// Lockstep between the simulator and the reconstruction pipeline (docs/simulator.md):
/// - keyframes: sim time may advance only while at most max_keyframes_behind keyframes
///   (seen on `slam/keyframe`) are not yet acknowledged (on `depth/ack`, std_msgs/UInt32:
///   an ack of id N acknowledges one keyframe seen with id N, and nothing else);
/// - images (optional, max_images_ahead > 0): a new stereo frame may be rendered only while
///   at most max_images_ahead published frames are newer than the last one SLAM has
///   reported (the stamp of `slam/pose`); until SLAM has reported its first image, only
///   that one may be ahead. The first image's odometry can be published before slam_node's
///   subscription to it connects (another node's subscription let the clock start): SLAM
///   then rejects it, and the simulator sends it again with its odometry (waitForPipeline).
///   Were the next images rendered meanwhile, the frame counting of the keyframes (every N-th
///   image) would start one image later in some runs than in others.
/// - the planner (optional, max_planner_images_behind > 0): a new stereo frame may be rendered
///   only while fewer than max_planner_images_behind published frames are newer than the last
///   slam/pose the planner has acknowledged (`planner/ack`: the pose's stamp and how many
///   command/trajectory messages it had published by then), and only once every trajectory
///   it counted has been received. A trajectory the planner sent in answer to the pose of
///   stamp S is then applied at the first frame at or after S + max_planner_images_behind
///   camera periods, which the simulator cannot pass without it: the same sim time on any
///   machine (trajectoryApplyTime). Until the planner says it is ready (its first ack, stamp
///   0, once it is connected to slam/pose), no frame is rendered.
/// Only the ids the gate has seen move it: an ack of an id never seen (0xFFFFFFFF, an id far
/// ahead) releases nothing; it is remembered, a few at most, in case it overtook its
/// keyframe (the two topics come over separate connections). Ids need not increase (a SLAM
/// node that restarts counts from 0 again). Plain bookkeeping on ids and integer nanosecond
/// stamps, no clock; not thread safe.
class LockstepGate {
 public:
  struct Config {
    bool enabled = false;
    uint32_t max_keyframes_behind = 2;
    uint32_t max_images_ahead = 0;  ///< 0: do not wait for SLAM on every image.
    uint32_t max_planner_images_behind = 0;  ///< 0: do not wait for the planner.
    bool isValid(std::string* why) const;
  };
  /// Acks of unseen ids remembered (the oldest is forgotten first).
  static constexpr std::size_t kMaxEarlyAcks = 16;

  explicit LockstepGate(const Config& config) : config_(config) {}

  /// A keyframe seen on slam/keyframe: pending until an ack of its id (each message with the
  /// id needs its own ack), unless such an ack came first.
  void keyframePublished(uint32_t id);
  /// An ack: releases one pending keyframe with this id and returns true; for an id not
  /// pending, releases nothing, remembers it as an early ack and returns false.
  bool keyframeAcknowledged(uint32_t id);
  void imagePublished(uint64_t stamp_ns);
  /// SLAM has processed every image up to stamp_ns.
  void imageProcessed(uint64_t stamp_ns);
  /// The planner has processed every slam/pose up to stamp_ns (0: it is ready, nothing
  /// processed yet) and had published `trajectories` command/trajectory messages by then.
  void plannerProcessed(uint64_t stamp_ns, uint32_t trajectories);
  /// A command/trajectory message has been received.
  void trajectoryReceived() { ++trajectories_received_; }
  /// The sim time (ns) at which a trajectory stamped stamp_ns takes effect, given the
  /// camera's frame period: stamp + max_planner_images_behind periods (the stamp itself
  /// when the planner gate is off).
  uint64_t trajectoryApplyTime(uint64_t stamp_ns, uint64_t frame_period_ns) const {
    return stamp_ns + static_cast<uint64_t>(config_.max_planner_images_behind) * frame_period_ns;
  }
  /// Gives up on the trajectories counted and not received (a message lost on the way).
  void forgetTrajectoriesInFlight() { trajectories_acked_ = trajectories_received_; }
  bool plannerGated() const { return config_.enabled && config_.max_planner_images_behind > 0; }
  /// Forgets every pending keyframe, image and early ack (a timeout override).
  void releaseAll() {
    pending_.clear();
    images_.clear();
    early_acks_.clear();
    image_processed_ = true;
    planner_images_.clear();
    planner_ready_ = true;
    trajectories_acked_ = trajectories_received_;
  }
  /// Keyframes seen and not acknowledged.
  size_t pending() const { return pending_.size(); }
  /// Acks so far whose id was not pending when they came.
  uint64_t unmatchedAcks() const { return unmatched_acks_; }
  /// Images published and not yet processed by SLAM.
  size_t imagesAhead() const { return images_.size(); }
  /// False while the pipeline is more than max_keyframes_behind keyframes behind.
  bool mayAdvance() const {
    return !config_.enabled || pending_.size() <= config_.max_keyframes_behind;
  }
  /// Images published and not yet acknowledged by the planner.
  size_t plannerImagesBehind() const { return planner_images_.size(); }
  /// Trajectories the planner has counted and the simulator not yet received.
  uint32_t trajectoriesInFlight() const {
    return trajectories_acked_ > trajectories_received_
               ? trajectories_acked_ - trajectories_received_
               : 0u;
  }
  /// False while SLAM lags more than max_images_ahead images, or the planner
  /// max_planner_images_behind (always true when off).
  bool mayRenderImage() const {
    if (!config_.enabled) return true;
    if (config_.max_images_ahead > 0 &&
        images_.size() >= (image_processed_ ? config_.max_images_ahead : 1u))
      return false;
    if (config_.max_planner_images_behind > 0 &&
        (!planner_ready_ || planner_images_.size() >= config_.max_planner_images_behind ||
         trajectoriesInFlight() > 0))
      return false;
    return true;
  }
  const Config& config() const { return config_; }

 private:
  Config config_;
  std::vector<uint32_t> pending_;     // ids in the order seen (a repeated id: once per message)
  std::vector<uint32_t> early_acks_;  // acks of ids not pending, oldest first
  uint64_t unmatched_acks_ = 0;
  std::vector<uint64_t> images_;  // stamps in publishing order
  bool image_processed_ = false;  // SLAM has reported an image
  std::vector<uint64_t> planner_images_;  // stamps the planner has not acknowledged
  bool planner_ready_ = false;
  uint32_t trajectories_acked_ = 0, trajectories_received_ = 0;
};

}  // namespace sim
}  // namespace active_mvs
