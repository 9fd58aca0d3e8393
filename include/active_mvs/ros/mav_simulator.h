/// \file
/// MavSimulatorServer: the simulated world as a ROS node. Owns the sim clock (publishes
/// /clock), flies the hexacopter (sim::VehicleSimulator) along `command/trajectory`, renders
/// the stereo pair (sim::StereoRenderer) at the camera rate and publishes images,
/// camera_info, ground-truth odometry and depth, tf and `sim/status`. docs/simulator.md
/// lists topics and parameters.
#pragma once

#include <cstdint>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include <geometry_msgs/PoseStamped.h>
#include <nav_msgs/Odometry.h>
#include <ros/callback_queue.h>
#include <ros/ros.h>
#include <std_msgs/UInt32.h>
#include <tf2_ros/static_transform_broadcaster.h>
#include <tf2_ros/transform_broadcaster.h>
#include <trajectory_msgs/MultiDOFJointTrajectory.h>

#include "active_mvs/Keyframe.h"
#include "active_mvs/MissionStatus.h"
#include "active_mvs/PlannerAck.h"
#include "active_mvs/common/pinhole_camera.h"
#include "active_mvs/sim/reference_generator.h"
#include "active_mvs/sim/vehicle_simulator.h"

namespace active_mvs {

namespace sim {
class StereoRenderer;
struct Scene;
}  // namespace sim

/// The simulator's states on sim/status (MissionStatus's STATE_ constants, simStateName).
enum class SimState { kFlying, kHovering, kPaused, kFailed };
const std::string& simStateName(SimState state);

/// The simulator node. Single-threaded: run() steps the physics and spins the callbacks.
///
/// Subscribes: `command/trajectory`, `slam/keyframe` and `depth/ack` (std_msgs/UInt32,
///             lockstep), `slam/pose` (lockstep on images, optional).
/// Publishes:  `/clock`, `stereo/{left,right}/image_raw`, `stereo/{left,right}/camera_info`,
///             `ground_truth/odometry`, `ground_truth/depth` (optional), tf, `sim/status`.
class MavSimulatorServer {
 public:
  struct Config {
    std::string scene_path;           ///< scene YAML (required)
    std::string urdf_path;            ///< vehicle URDF (required)
    /// Camera pitch below the horizon, deg, over the URDF's mount (NaN: the URDF's, 5 deg):
    /// the paper's baselines fly with the rig pitched 20 degrees down.
    double camera_pitch_down_deg = std::numeric_limits<double>::quiet_NaN();
    double camera_rate_hz = 10.0;     ///< must divide physics_rate_hz
    double odometry_rate_hz = 100.0;  ///< odometry and world->base_link tf
    double clock_rate_hz = 100.0;     ///< /clock (also published before every image)
    double status_rate_hz = 2.0;      ///< sim/status (and at once on a collision)
    double real_time_factor = 1.0;    ///< sim s per wall s; <= 0: as fast as possible
    int image_width_px = 752;
    int image_height_px = 480;
    double hfov_deg = 90.0;
    bool rgb = false;  ///< rgb8 images; false: mono8
    bool publish_depth = true;
    double image_noise_stddev = 0.0;  ///< grey levels, Gaussian, seeded
    /// Motion blur (off by default): the exposure, centred on the image stamp, in sim s
    /// (0: off), and the number of poses averaged over it (constant-velocity extrapolation
    /// of the body from the tick's state).
    double motion_blur_exposure_s = 0.0;
    int motion_blur_samples = 8;
    uint32_t seed = 1;                ///< image noise and dynamics disturbance
    double lockstep_timeout_s = 0.0;  ///< wall s to wait before overriding; 0: forever
    /// Lockstep only: when `planner/status` says done or failed (its stamp: the sim time of
    /// the planner's decision), sim time stops this many sim seconds after that stamp, so
    /// that a mission ends with the same keyframes on any machine however late its end is
    /// noticed (the supervisor saves the model meanwhile). < 0: off (the vehicle flies on, e.g.
    /// home with the planner's return_home).
    double hold_after_done_s = -1.0;
    std::string world_frame = "world";
    std::string body_frame = "base_link";
    std::string left_frame = "camera_left_optical";
    std::string right_frame = "camera_right_optical";
    sim::VehicleSimulator::Config vehicle;
    sim::LockstepGate::Config lockstep;
    bool isValid(std::string* why) const;
  };

  /// Loads parameters, the URDF and the scene and creates the renderer; on any error logs
  /// it (file and field) and throws std::invalid_argument (the node exits non-zero).
  MavSimulatorServer(const ros::NodeHandle& nh, const ros::NodeHandle& nh_private);
  ~MavSimulatorServer();

  /// Runs the simulation until ROS shuts down.
  void run();

 private:
  void loadConfig();
  // The constructor's stages, in order; each logs what failed and throws
  // std::invalid_argument on an error.
  /// loadConfig(), then Config::isValid().
  void readConfig();
  /// model_ from config_.urdf_path.
  void loadVehicle();
  /// scene_ from config_.scene_path, and what the vehicle takes from it (ground plane,
  /// command bounds, into config_.vehicle); returns its collision mesh (all but the ground).
  sim::CollisionMesh loadScene();
  /// camera_ and renderer_ (after loadVehicle() and loadScene(): the rig and the scene).
  void createRenderer();
  /// camera_every_, odometry_every_, clock_every_, status_every_ from the rates.
  void setTickPeriods();
  /// The effective scene, vehicle and parameters (after the stages above).
  void logStartup(std::size_t collision_triangles) const;
  void advertiseTopics();
  /// command/trajectory (on trajectory_queue_ in lockstep mode) and the lockstep inputs.
  void subscribeTopics();
  /// body -> left and right camera frames.
  void publishStaticTransforms();
  void trajectoryCallback(const trajectory_msgs::MultiDOFJointTrajectoryConstPtr& msg);
  /// Follows a command/trajectory message now (or holds position when it is malformed).
  void applyTrajectory(const trajectory_msgs::MultiDOFJointTrajectory& msg);
  /// With the planner gate: the received trajectories whose time has come by stamp_ns.
  void applyDueTrajectories(uint64_t stamp_ns);
  void plannerAckCallback(const PlannerAckConstPtr& msg);
  void keyframeCallback(const KeyframeConstPtr& msg);
  void ackCallback(const std_msgs::UInt32ConstPtr& msg);
  void slamPoseCallback(const geometry_msgs::PoseStampedConstPtr& msg);
  /// Config::hold_after_done_s: sets hold_until_s_ from the planner's done or failed status.
  void plannerStatusCallback(const MissionStatusConstPtr& msg);
  /// In lockstep mode, blocks (spinning) until the pipeline is connected: a subscriber on
  /// stereo/left/image_raw (and a publisher on slam/pose with max_images_ahead > 0).
  bool waitForSubscribers();
  /// Blocks (spinning) while the lockstep gate holds sim time; false if ROS shut down.
  bool waitForPipeline(bool need_image);
  void publishClock(const ros::Time& stamp);
  /// Publishes the odometry (and the world -> base_link tf) of now; returns the message.
  nav_msgs::Odometry publishOdometry(const ros::Time& stamp);
  void publishImages(const ros::Time& stamp);
  /// The body pose dt_s from now at the tick's linear and angular velocity (motion blur).
  common::Transform extrapolatedBodyPose(double dt_s) const;
  void publishStatus(const ros::Time& stamp);
  ros::Time simTime() const;
  /// Sim time (ns) after `ticks` physics steps.
  uint64_t ticksToNs(uint64_t ticks) const;

  ros::NodeHandle nh_;
  ros::NodeHandle nh_private_;
  Config config_;
  sim::VehicleModel model_;
  std::unique_ptr<sim::Scene> scene_;
  std::unique_ptr<sim::VehicleSimulator> sim_;
  std::unique_ptr<sim::StereoRenderer> renderer_;
  sim::LockstepGate gate_{sim::LockstepGate::Config()};
  common::PinholeCamera camera_;

  /// In lockstep mode command/trajectory has its own queue, served only right before an
  /// image tick is stepped (after the gate has let the simulator go on): a command sent
  /// before the answer that opens the gate then takes effect at the same tick in every run,
  /// however the processes are scheduled.
  ros::CallbackQueue trajectory_queue_;
  ros::Subscriber trajectory_sub_, keyframe_sub_, ack_sub_, slam_pose_sub_, planner_status_sub_;
  ros::Subscriber planner_ack_sub_;
  /// The starts of the nodes between a keyframe and its ack (latched depth/started and
  /// volumetric/started): every message of a topic after its first is a respawned node, which
  /// holds none of the keyframes its predecessor had not passed on, so the keyframes pending
  /// then are released (counted in ack_node_restarts_).
  /// planner/started likewise releases the images the planner gate waited for.
  ros::Subscriber depth_started_sub_, volumetric_started_sub_, planner_started_sub_;
  std::uint32_t depth_starts_ = 0, volumetric_starts_ = 0, planner_starts_ = 0;
  std::uint32_t ack_node_restarts_ = 0;
  void nodeStarted(const char* node, std::uint32_t pid, std::uint32_t* starts);
  /// With the planner gate (LockstepGate::plannerGated): trajectories received, in order,
  /// with the sim time (ns) at which each takes effect.
  std::vector<std::pair<uint64_t, trajectory_msgs::MultiDOFJointTrajectoryConstPtr>>
      due_trajectories_;
  uint32_t late_trajectories_ = 0;  ///< taken after their time (sent outside a pose answer)
  /// Sim time does not pass this (Config::hold_after_done_s); infinite while not holding.
  double hold_until_s_ = std::numeric_limits<double>::infinity();
  bool holding_ = false;
  ros::WallTime holding_status_wall_;  ///< the last sim/status while holding
  ros::Publisher clock_pub_, left_pub_, right_pub_, left_info_pub_, right_info_pub_;
  ros::Publisher odometry_pub_, depth_pub_, status_pub_;
  tf2_ros::TransformBroadcaster tf_broadcaster_;
  tf2_ros::StaticTransformBroadcaster static_tf_broadcaster_;

  uint64_t camera_every_ = 1, odometry_every_ = 1, clock_every_ = 1, status_every_ = 1;
  uint64_t images_published_ = 0;
  uint32_t rejected_trajectories_ = 0;
  uint32_t lockstep_overrides_ = 0;
  /// The last image's left image, camera_info and the odometry of its tick: sent again when
  /// the gate has waited kResendAfterS for its pose (an image that slam_node lost, e.g. one
  /// published before its subscriptions had connected, would stop the mission for ever).
  sensor_msgs::ImageConstPtr last_left_;
  sensor_msgs::CameraInfo last_left_info_;
  nav_msgs::Odometry last_image_odometry_;
  uint32_t images_resent_ = 0;
  uint64_t lockstep_waits_ = 0;
  /// Wall time of the last warning about an ack whose keyframe the gate had not seen.
  ros::WallTime last_unmatched_ack_warning_;
  bool collision_reported_ = false;
  std::string last_rejection_;
};

}  // namespace active_mvs
