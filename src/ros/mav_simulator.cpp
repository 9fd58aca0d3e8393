#include "active_mvs/ros/mav_simulator.h"

#include <cmath>
#include <sstream>
#include <stdexcept>

#include <cv_bridge/cv_bridge.h>
#include <geometry_msgs/TransformStamped.h>
#include <rosgraph_msgs/Clock.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/Image.h>
#include <sensor_msgs/image_encodings.h>

#include "active_mvs/MissionStatus.h"
#include "active_mvs/common/validation.h"
#include "active_mvs/ros/conversions.h"
#include "active_mvs/ros/log_throttle.h"
#include "active_mvs/ros/ros_params.h"
#include "active_mvs/ros/trajectory_conversions.h"
#include "active_mvs/sim/renderer.h"
#include "active_mvs/sim/scene.h"

namespace active_mvs {

namespace {

// Ticks between two events of rate_hz at the physics rate (at least 1).
uint64_t ticksPer(double physics_rate_hz, double rate_hz) {
  return std::max<uint64_t>(1, static_cast<uint64_t>(std::llround(physics_rate_hz / rate_hz)));
}

geometry_msgs::TransformStamped transformMsg(const common::Transform& T, const ros::Time& stamp,
                                             const std::string& parent, const std::string& child) {
  geometry_msgs::TransformStamped msg;
  msg.header.stamp = stamp;
  msg.header.frame_id = parent;
  msg.child_frame_id = child;
  const geometry_msgs::Pose pose = ros_conv::poseFromTransform(T);
  msg.transform.translation.x = pose.position.x;
  msg.transform.translation.y = pose.position.y;
  msg.transform.translation.z = pose.position.z;
  msg.transform.rotation = pose.orientation;
  return msg;
}

// A start-up failure: logs "mav_simulator: what: why" and throws std::invalid_argument(why)
// (the node exits non-zero).
[[noreturn]] void failStartup(const std::string& what, const std::string& why) {
  ROS_FATAL_STREAM("mav_simulator: " << what << ": " << why);
  throw std::invalid_argument(why);
}

}  // namespace

const std::string& simStateName(SimState state) {
  static const std::string names[] = {MissionStatus::STATE_FLYING, MissionStatus::STATE_HOVERING,
                                      MissionStatus::STATE_PAUSED, MissionStatus::STATE_FAILED};
  return names[static_cast<int>(state)];
}

bool MavSimulatorServer::Config::isValid(std::string* why) const {
  std::ostringstream err;
  const double physics = vehicle.physics_rate_hz;
  std::string sub;
  if (scene_path.empty())
    err << "~scene (the scene YAML path) is required";
  else if (urdf_path.empty())
    err << "~urdf (the vehicle URDF path) is required";
  else if (!std::isnan(camera_pitch_down_deg) && !(std::abs(camera_pitch_down_deg) < 90.0))
    err << "camera_pitch_down_deg must be in (-90, 90) (or unset: the URDF's)";
  else if (!vehicle.isValid(&sub))
    err << sub;
  else if (!lockstep.isValid(&sub))
    err << sub;
  else if (!(camera_rate_hz > 0.0 && camera_rate_hz <= physics))
    err << "camera_rate_hz must be in (0, physics_rate_hz], got " << camera_rate_hz;
  else if (std::abs(physics / camera_rate_hz - std::round(physics / camera_rate_hz)) > 1e-9)
    err << "camera_rate_hz (" << camera_rate_hz << ") must divide physics_rate_hz (" << physics
        << ")";
  else if (!(odometry_rate_hz > 0.0 && odometry_rate_hz <= physics))
    err << "odometry_rate_hz must be in (0, physics_rate_hz]";
  else if (!(clock_rate_hz > 0.0 && clock_rate_hz <= physics))
    err << "clock_rate_hz must be in (0, physics_rate_hz]";
  else if (!(status_rate_hz > 0.0 && status_rate_hz <= physics))
    err << "status_rate_hz must be in (0, physics_rate_hz]";
  else if (!std::isfinite(real_time_factor))
    err << "real_time_factor must be finite";
  else if (image_width_px < 16 || image_height_px < 16 || image_width_px > 8192 ||
           image_height_px > 8192)
    err << "image_width_px and image_height_px must be in [16, 8192]";
  else if (!(hfov_deg > 1.0 && hfov_deg < 179.0))
    err << "hfov_deg must be in (1, 179)";
  else if (!(image_noise_stddev >= 0.0 && image_noise_stddev < 100.0))
    err << "image_noise_stddev must be in [0, 100)";
  else if (!(motion_blur_exposure_s >= 0.0 && motion_blur_exposure_s <= 0.1))
    err << "motion_blur/exposure_s must be in [0, 0.1] s, got " << motion_blur_exposure_s;
  else if (motion_blur_samples < 2 || motion_blur_samples > 64)
    err << "motion_blur/samples must be in [2, 64], got " << motion_blur_samples;
  else if (!(lockstep_timeout_s >= 0.0))
    err << "lockstep/timeout_s must be >= 0";
  else if (!(hold_after_done_s < 3600.0))
    err << "lockstep/hold_after_done_s must be < 3600 s (< 0: off)";
  else if (world_frame.empty() || body_frame.empty() || left_frame.empty() || right_frame.empty())
    err << "frame names must not be empty";
  if (err.tellp() == 0) return true;
  return common::invalid(why, err.str());
}

void MavSimulatorServer::loadConfig() {
  const ros::NodeHandle& p = nh_private_;
  Config& c = config_;
  ros_params::read(p, "scene", &c.scene_path);
  ros_params::read(p, "urdf", &c.urdf_path);
  ros_params::read(p, "camera_pitch_down_deg", &c.camera_pitch_down_deg);
  ros_params::read(p, "camera_rate_hz", &c.camera_rate_hz);
  ros_params::read(p, "odometry_rate_hz", &c.odometry_rate_hz);
  ros_params::read(p, "clock_rate_hz", &c.clock_rate_hz);
  ros_params::read(p, "status_rate_hz", &c.status_rate_hz);
  ros_params::read(p, "real_time_factor", &c.real_time_factor);
  ros_params::read(p, "image_width_px", &c.image_width_px);
  ros_params::read(p, "image_height_px", &c.image_height_px);
  ros_params::read(p, "hfov_deg", &c.hfov_deg);
  ros_params::read(p, "rgb", &c.rgb);
  ros_params::read(p, "publish_depth", &c.publish_depth);
  ros_params::read(p, "image_noise_stddev", &c.image_noise_stddev);
  ros_params::read(p, "motion_blur/exposure_s", &c.motion_blur_exposure_s);
  ros_params::read(p, "motion_blur/samples", &c.motion_blur_samples);
  ros_params::readUnsigned(p, "seed", &c.seed);
  ros_params::read(p, "world_frame", &c.world_frame);
  ros_params::read(p, "body_frame", &c.body_frame);
  ros_params::read(p, "left_frame", &c.left_frame);
  ros_params::read(p, "right_frame", &c.right_frame);
  sim::VehicleSimulator::Config& v = c.vehicle;
  ros_params::read(p, "physics_rate_hz", &v.physics_rate_hz);
  ros_params::read(p, "max_speed_m_s", &v.reference.max_speed_m_s);
  ros_params::read(p, "max_yaw_rate_rad_s", &v.reference.max_yaw_rate_rad_s);
  ros_params::read(p, "max_acceleration_m_s2", &v.reference.max_acceleration_m_s2);
  ros_params::read(p, "stop_angle_rad", &v.reference.stop_angle_rad);
  ros_params::read(p, "skip_leading_within_m", &v.reference.skip_leading_within_m);
  ros_params::read(p, "reference_smoothing_s", &v.reference_smoothing_s);
  ros_params::read(p, "disturbance_force_stddev_N", &v.dynamics.disturbance_force_stddev_N);
  ros_params::read(p, "contact_distance_m", &v.dynamics.contact_distance_m);
  ros_params::read(p, "hold_after_collision", &v.hold_after_collision);
  ros_params::readVector3(p, "controller/position_gain", &v.controller.position_gain);
  ros_params::readVector3(p, "controller/velocity_gain", &v.controller.velocity_gain);
  ros_params::readVector3(p, "controller/attitude_gain", &v.controller.attitude_gain);
  ros_params::readVector3(p, "controller/angular_rate_gain", &v.controller.angular_rate_gain);
  ros_params::read(p, "controller/max_tilt_rad", &v.controller.max_tilt_rad);
  ros_params::read(p, "lockstep/enabled", &c.lockstep.enabled);
  ros_params::readUnsigned(p, "lockstep/max_keyframes_behind", &c.lockstep.max_keyframes_behind);
  ros_params::readUnsigned(p, "lockstep/max_images_ahead", &c.lockstep.max_images_ahead);
  ros_params::readUnsigned(p, "lockstep/max_planner_images_behind",
                           &c.lockstep.max_planner_images_behind);
  ros_params::read(p, "lockstep/timeout_s", &c.lockstep_timeout_s);
  ros_params::read(p, "lockstep/hold_after_done_s", &c.hold_after_done_s);
  v.dynamics.seed = c.seed;
  ros_params::rejectUnknown(p);
}

MavSimulatorServer::MavSimulatorServer(const ros::NodeHandle& nh, const ros::NodeHandle& nh_private)
    : nh_(nh), nh_private_(nh_private) {
  readConfig();
  loadVehicle();
  const sim::CollisionMesh collision = loadScene();
  sim_.reset(new sim::VehicleSimulator(model_, config_.vehicle, collision, scene_->T_W_B_start));
  createRenderer();
  gate_ = sim::LockstepGate(config_.lockstep);
  setTickPeriods();
  logStartup(collision.triangles.size());
  advertiseTopics();
  subscribeTopics();
  publishStaticTransforms();
}

void MavSimulatorServer::readConfig() {
  try {
    loadConfig();
  } catch (const std::invalid_argument& e) {
    ROS_FATAL_STREAM("mav_simulator: " << e.what());
    throw;
  }
  std::string why;
  if (!config_.isValid(&why)) failStartup("invalid parameter", why);
}

void MavSimulatorServer::loadVehicle() {
  std::string why;
  if (!sim::loadVehicleModelFromUrdfFile(config_.urdf_path, &model_, &why)) {
    failStartup("vehicle", why);
  }
  if (!std::isnan(config_.camera_pitch_down_deg)) {
    model_.setCameraPitchDown(config_.camera_pitch_down_deg * M_PI / 180.0);
    ROS_INFO_STREAM("mav_simulator: cameras pitched " << config_.camera_pitch_down_deg
                                                      << " deg down (camera_pitch_down_deg)");
  }
}

sim::CollisionMesh MavSimulatorServer::loadScene() {
  std::string why;
  scene_.reset(new sim::Scene);
  if (!sim::loadScene(config_.scene_path, scene_.get(), &why)) failStartup("scene", why);
  for (const std::string& note : scene_->notes) {
    ROS_INFO("scene %s: %s", config_.scene_path.c_str(), note.c_str());
  }
  // Collisions: every mesh but the ground, which is a Bullet plane.
  const sim::TriangleSoup soup =
      sim::mergeMeshes(*scene_, {sim::MeshRole::kTarget, sim::MeshRole::kOther});
  sim::CollisionMesh collision;
  collision.vertices_W = soup.positions_W;
  for (size_t i = 0; i + 2 < soup.indices.size(); i += 3) {
    collision.triangles.emplace_back(soup.indices[i], soup.indices[i + 1], soup.indices[i + 2]);
  }
  if (!collision.isValid(&why)) failStartup("scene " + config_.scene_path, why);
  config_.vehicle.dynamics.ground_plane = scene_->ground.enabled;
  config_.vehicle.dynamics.ground_height_m = scene_->ground.height_m;
  config_.vehicle.command_bounds_W =
      Eigen::AlignedBox3d(scene_->bounding_box_W.min_W, scene_->bounding_box_W.max_W);
  return collision;
}

void MavSimulatorServer::createRenderer() {
  camera_ = common::PinholeCamera::fromHorizontalFov(
      config_.image_width_px, config_.image_height_px, config_.hfov_deg * M_PI / 180.0);
  sim::StereoRigConfig rig;
  rig.camera = camera_;
  rig.T_B_CL = model_.T_B_Cl;
  rig.T_B_CR = model_.T_B_Cr;
  sim::Renderer::Config render_config;
  render_config.rgb = config_.rgb;
  render_config.noise_stddev = config_.image_noise_stddev;
  render_config.noise_seed = config_.seed;
  render_config.motion_blur_samples =
      config_.motion_blur_exposure_s > 0.0 ? config_.motion_blur_samples : 1;
  std::string why;
  renderer_ = sim::StereoRenderer::create(rig, *scene_, render_config, &why);
  if (!renderer_) failStartup("renderer", why);
}

void MavSimulatorServer::setTickPeriods() {
  const double physics = config_.vehicle.physics_rate_hz;
  camera_every_ = ticksPer(physics, config_.camera_rate_hz);
  odometry_every_ = ticksPer(physics, config_.odometry_rate_hz);
  clock_every_ = ticksPer(physics, config_.clock_rate_hz);
  status_every_ = ticksPer(physics, config_.status_rate_hz);
}

void MavSimulatorServer::logStartup(std::size_t collision_triangles) const {
  const double physics = config_.vehicle.physics_rate_hz;
  ROS_INFO_STREAM("mav_simulator: scene "
                  << scene_->name << " (" << config_.scene_path << ", " << scene_->triangleCount()
                  << " triangles, " << collision_triangles << " for collisions), vehicle "
                  << model_.name << " (" << config_.urdf_path << ", " << model_.mass_kg << " kg, "
                  << model_.rotors.size() << " rotors, baseline " << model_.baselineM() << " m)");
  ROS_INFO_STREAM("mav_simulator: physics "
                  << physics << " Hz, camera " << physics / camera_every_ << " Hz "
                  << camera_.width() << "x" << camera_.height() << " hfov " << config_.hfov_deg
                  << " deg, odometry " << physics / odometry_every_ << " Hz, clock "
                  << physics / clock_every_ << " Hz, real_time_factor " << config_.real_time_factor
                  << (config_.real_time_factor <= 0 ? " (as fast as possible)" : "") << ", limits "
                  << config_.vehicle.reference.max_speed_m_s << " m/s "
                  << config_.vehicle.reference.max_yaw_rate_rad_s << " rad/s, lockstep "
                  << (config_.lockstep.enabled ? "on" : "off") << " (max_keyframes_behind "
                  << config_.lockstep.max_keyframes_behind << ", max_images_ahead "
                  << config_.lockstep.max_images_ahead << ", max_planner_images_behind "
                  << config_.lockstep.max_planner_images_behind << ", timeout_s "
                  << config_.lockstep_timeout_s << "), seed " << config_.seed << ", GL "
                  << renderer_->renderer().glInfo());
}

void MavSimulatorServer::advertiseTopics() {
  clock_pub_ = nh_.advertise<rosgraph_msgs::Clock>("/clock", 10);
  left_pub_ = nh_.advertise<sensor_msgs::Image>("stereo/left/image_raw", 5);
  right_pub_ = nh_.advertise<sensor_msgs::Image>("stereo/right/image_raw", 5);
  left_info_pub_ = nh_.advertise<sensor_msgs::CameraInfo>("stereo/left/camera_info", 5);
  right_info_pub_ = nh_.advertise<sensor_msgs::CameraInfo>("stereo/right/camera_info", 5);
  // In lockstep the simulator runs ahead of slam_node by up to max_images_ahead images, and
  // as fast as that allows: 10 odometry messages per image at 100 Hz and 10 Hz. A queue
  // shorter than that run-ahead drops odometry whenever slam_node is slow to read (a loaded
  // machine), and the image between dropped messages gets no pose: which frames become
  // keyframes then depends on the load. 2 sim seconds of odometry cover the run-ahead.
  odometry_pub_ = nh_.advertise<nav_msgs::Odometry>("ground_truth/odometry", 200);
  if (config_.publish_depth)  // a depth map per image: as many as images may be ahead, and more
    depth_pub_ = nh_.advertise<sensor_msgs::Image>("ground_truth/depth", 20);
  status_pub_ = nh_.advertise<MissionStatus>("sim/status", 5, true);
}

void MavSimulatorServer::subscribeTopics() {
  if (!config_.lockstep.enabled) {
    trajectory_sub_ =
        nh_.subscribe("command/trajectory", 5, &MavSimulatorServer::trajectoryCallback, this);
    return;
  }
  ros::SubscribeOptions options =
      ros::SubscribeOptions::create<trajectory_msgs::MultiDOFJointTrajectory>(
          "command/trajectory", 5,
          [this](const trajectory_msgs::MultiDOFJointTrajectoryConstPtr& msg) {
            trajectoryCallback(msg);
          },
          ros::VoidPtr(), &trajectory_queue_);
  trajectory_sub_ = nh_.subscribe(options);
  keyframe_sub_ = nh_.subscribe("slam/keyframe", 100, &MavSimulatorServer::keyframeCallback, this);
  ack_sub_ = nh_.subscribe("depth/ack", 100, &MavSimulatorServer::ackCallback, this);
  depth_started_sub_ = nh_.subscribe<std_msgs::UInt32>(
      "depth/started", 10, [this](const std_msgs::UInt32ConstPtr& m) {
        nodeStarted("depth_node", m->data, &depth_starts_);
      });
  volumetric_started_sub_ = nh_.subscribe<std_msgs::UInt32>(
      "volumetric/started", 10, [this](const std_msgs::UInt32ConstPtr& m) {
        nodeStarted("volumetric_node", m->data, &volumetric_starts_);
      });
  planner_started_sub_ = nh_.subscribe<std_msgs::UInt32>(
      "planner/started", 10, [this](const std_msgs::UInt32ConstPtr& m) {
        nodeStarted("planner_node", m->data, &planner_starts_);
      });
  if (config_.lockstep.max_images_ahead > 0) {
    slam_pose_sub_ = nh_.subscribe("slam/pose", 100, &MavSimulatorServer::slamPoseCallback, this);
  }
  if (gate_.plannerGated()) {
    planner_ack_sub_ =
        nh_.subscribe("planner/ack", 100, &MavSimulatorServer::plannerAckCallback, this);
  }
  if (config_.hold_after_done_s >= 0.0)
    planner_status_sub_ =
        nh_.subscribe("planner/status", 10, &MavSimulatorServer::plannerStatusCallback, this);
}

void MavSimulatorServer::publishStaticTransforms() {
  // Cameras on the body.
  std::vector<geometry_msgs::TransformStamped> statics;
  statics.push_back(
      transformMsg(model_.T_B_Cl, ros::Time(0), config_.body_frame, config_.left_frame));
  statics.push_back(
      transformMsg(model_.T_B_Cr, ros::Time(0), config_.body_frame, config_.right_frame));
  static_tf_broadcaster_.sendTransform(statics);
}

MavSimulatorServer::~MavSimulatorServer() = default;

uint64_t MavSimulatorServer::ticksToNs(uint64_t ticks) const {
  return static_cast<uint64_t>(
      std::llround(static_cast<double>(ticks) * 1e9 / config_.vehicle.physics_rate_hz));
}

ros::Time MavSimulatorServer::simTime() const {
  ros::Time t;
  t.fromNSec(ticksToNs(sim_->ticks()));
  return t;
}

void MavSimulatorServer::trajectoryCallback(
    const trajectory_msgs::MultiDOFJointTrajectoryConstPtr& msg) {
  if (!gate_.plannerGated()) {
    applyTrajectory(*msg);
    return;
  }
  gate_.trajectoryReceived();
  due_trajectories_.emplace_back(
      gate_.trajectoryApplyTime(msg->header.stamp.toNSec(), ticksToNs(camera_every_)), msg);
}

void MavSimulatorServer::applyDueTrajectories(uint64_t stamp_ns) {
  std::size_t n = 0;
  while (n < due_trajectories_.size() && due_trajectories_[n].first <= stamp_ns) {
    if (due_trajectories_[n].first + 1000000 < stamp_ns) {  // more than 1 ms past its time
      ++late_trajectories_;
      AMVS_INFO_STREAM_THROTTLE(60.0, "mav_simulator: lockstep: a trajectory stamped "
                                          << due_trajectories_[n].second->header.stamp.toSec()
                                          << " s came after its time; following it at "
                                          << stamp_ns * 1e-9 << " s (" << late_trajectories_
                                          << " late so far: sent outside an answer to a pose, "
                                             "it is not in lockstep)");
    }
    applyTrajectory(*due_trajectories_[n].second);
    ++n;
  }
  due_trajectories_.erase(due_trajectories_.begin(),
                          due_trajectories_.begin() + static_cast<std::ptrdiff_t>(n));
}

void MavSimulatorServer::plannerAckCallback(const PlannerAckConstPtr& msg) {
  gate_.plannerProcessed(msg->stamp.toNSec(), msg->trajectories);
}

void MavSimulatorServer::applyTrajectory(const trajectory_msgs::MultiDOFJointTrajectory& msg) {
  std::vector<sim::Waypoint> waypoints;
  std::string why;
  bool ok = ros_conv::waypointsFromTrajectory(msg, &waypoints, &why);
  if (ok) {
    ok = sim_->setTrajectory(waypoints, &why);  // holds position itself when it rejects
  } else {
    sim_->holdPosition();
  }
  if (!ok) {
    ++rejected_trajectories_;
    last_rejection_ = why;
    AMVS_WARN_STREAM_THROTTLE(1.0, "mav_simulator: rejected command/trajectory: "
                                       << why << "; holding position (" << rejected_trajectories_
                                       << " rejected)");
    return;
  }
  ROS_INFO_STREAM("mav_simulator: t=" << sim_->time_s() << " s: following a trajectory of "
                                      << waypoints.size() << " points to ("
                                      << waypoints.back().p_W.transpose() << ")");
}

void MavSimulatorServer::keyframeCallback(const KeyframeConstPtr& msg) {
  gate_.keyframePublished(msg->id);
}

void MavSimulatorServer::nodeStarted(const char* node, std::uint32_t pid, std::uint32_t* starts) {
  if (++*starts == 1) return;  // its first start
  ++ack_node_restarts_;
  ROS_WARN_STREAM("mav_simulator: lockstep: " << node << " started again (pid " << pid
                                              << "): releasing the " << gate_.pending()
                                              << " keyframes and " << gate_.plannerImagesBehind()
                                              << " images not acknowledged before");
  gate_.releaseAll();
}

void MavSimulatorServer::ackCallback(const std_msgs::UInt32ConstPtr& msg) {
  if (gate_.keyframeAcknowledged(msg->data)) return;
  // Normal when an ack overtakes its keyframe; otherwise an id nobody published. Wall time:
  // sim time stands still while the gate pauses it.
  const ros::WallTime now = ros::WallTime::now();
  if (last_unmatched_ack_warning_.isZero() || (now - last_unmatched_ack_warning_).toSec() > 5.0) {
    last_unmatched_ack_warning_ = now;
    ROS_WARN_STREAM(
        "mav_simulator: lockstep: ack of keyframe "
        << msg->data << ", which is not pending (" << gate_.unmatchedAcks()
        << " such acks so far): it releases nothing (kept in case its keyframe comes later)");
  }
}

void MavSimulatorServer::slamPoseCallback(const geometry_msgs::PoseStampedConstPtr& msg) {
  gate_.imageProcessed(msg->header.stamp.toNSec());
}

namespace {
constexpr double kResendAfterS = 5.0;  // wall s without a pose for the images ahead
}  // namespace

bool MavSimulatorServer::waitForPipeline(bool need_image) {
  const ros::WallTime start = ros::WallTime::now();
  ros::WallTime last_log = start, last_resend = start;
  ++lockstep_waits_;
  publishStatus(simTime());
  while (ros::ok()) {
    ros::spinOnce();
    // With the planner gate the trajectories are taken in as they come (they take effect at
    // their own time), so that the gate sees them arrive.
    if (gate_.plannerGated()) trajectory_queue_.callAvailable();
    if (gate_.mayAdvance() && (!need_image || gate_.mayRenderImage())) return true;
    const ros::WallTime now = ros::WallTime::now();
    if (gate_.trajectoriesInFlight() > 0 && (now - start).toSec() > kResendAfterS) {
      ROS_WARN_STREAM("mav_simulator: lockstep: "
                      << gate_.trajectoriesInFlight()
                      << " command/trajectory messages the planner counted on planner/ack did "
                         "not arrive in "
                      << kResendAfterS << " s: going on without them");
      gate_.forgetTrajectoriesInFlight();
      continue;
    }
    if (config_.lockstep_timeout_s > 0.0 && (now - start).toSec() > config_.lockstep_timeout_s) {
      ++lockstep_overrides_;
      ROS_WARN_STREAM("mav_simulator: lockstep: no acknowledgement for "
                      << config_.lockstep_timeout_s << " s (" << gate_.pending()
                      << " keyframes pending, " << gate_.imagesAhead()
                      << " images ahead); going on (" << lockstep_overrides_
                      << " overrides; the run is no longer deterministic)");
      gate_.releaseAll();
      return true;
    }
    if (need_image && !gate_.mayRenderImage() && last_left_ &&
        (now - last_resend).toSec() > kResendAfterS) {
      // No pose for the images ahead: slam_node lost them (or their odometry). Its pose for
      // the last one releases all of them.
      last_resend = now;
      ++images_resent_;
      ROS_WARN_STREAM("mav_simulator: lockstep: no slam/pose for " << gate_.imagesAhead()
                      << " images for " << kResendAfterS << " s: sending the last one (t="
                      << last_left_->header.stamp.toSec() << " s) and its odometry again ("
                      << images_resent_ << " so far)");
      odometry_pub_.publish(last_image_odometry_);
      left_info_pub_.publish(last_left_info_);
      left_pub_.publish(last_left_);
    }
    if ((now - last_log).toSec() > 5.0) {
      last_log = now;
      ROS_INFO_STREAM("mav_simulator: lockstep: sim time paused at "
                      << simTime().toSec() << " s: " << gate_.pending()
                      << " keyframes not acknowledged on depth/ack, " << gate_.imagesAhead()
                      << " images ahead of slam/pose"
                      << (gate_.plannerGated()
                              ? ", " + std::to_string(gate_.plannerImagesBehind()) +
                                    " images not answered on planner/ack, " +
                                    std::to_string(gate_.trajectoriesInFlight()) +
                                    " trajectories on the way"
                              : std::string()));
    }
    ros::WallDuration(0.0005).sleep();
  }
  return false;
}

void MavSimulatorServer::publishClock(const ros::Time& stamp) {
  rosgraph_msgs::Clock clock;
  clock.clock = stamp;
  clock_pub_.publish(clock);
}

nav_msgs::Odometry MavSimulatorServer::publishOdometry(const ros::Time& stamp) {
  const sim::VehicleState& s = sim_->state();
  const common::Transform T_W_B = s.T_W_B();
  nav_msgs::Odometry odom;
  odom.header.stamp = stamp;
  odom.header.frame_id = config_.world_frame;
  odom.child_frame_id = config_.body_frame;
  odom.pose.pose = ros_conv::poseFromTransform(T_W_B);
  // REP-105: the twist is expressed in the child (body) frame.
  const Eigen::Vector3d v_B = T_W_B.linear().transpose() * s.v_W;
  odom.twist.twist.linear.x = v_B.x();
  odom.twist.twist.linear.y = v_B.y();
  odom.twist.twist.linear.z = v_B.z();
  odom.twist.twist.angular.x = s.omega_B.x();
  odom.twist.twist.angular.y = s.omega_B.y();
  odom.twist.twist.angular.z = s.omega_B.z();
  odometry_pub_.publish(odom);
  tf_broadcaster_.sendTransform(
      transformMsg(T_W_B, stamp, config_.world_frame, config_.body_frame));
  return odom;
}

common::Transform MavSimulatorServer::extrapolatedBodyPose(double dt_s) const {
  const sim::VehicleState& s = sim_->state();
  common::Transform T_W_B = s.T_W_B();
  T_W_B.translation() += dt_s * s.v_W;
  const double angle = s.omega_B.norm() * dt_s;
  if (std::abs(angle) > 0.0) {
    T_W_B.linear() =
        T_W_B.linear() * Eigen::AngleAxisd(angle, s.omega_B.normalized()).toRotationMatrix();
  }
  return T_W_B;
}

void MavSimulatorServer::publishImages(const ros::Time& stamp) {
  const bool want_depth = config_.publish_depth && depth_pub_.getNumSubscribers() > 0;
  const sim::StereoFrame frame =
      config_.motion_blur_exposure_s > 0.0
          ? renderer_->renderMotion(extrapolatedBodyPose(-0.5 * config_.motion_blur_exposure_s),
                                    extrapolatedBodyPose(0.5 * config_.motion_blur_exposure_s),
                                    want_depth)
          : renderer_->render(sim_->T_W_B(), want_depth);
  const std::string encoding =
      config_.rgb ? sensor_msgs::image_encodings::RGB8 : sensor_msgs::image_encodings::MONO8;
  std_msgs::Header left_header, right_header;
  left_header.stamp = right_header.stamp = stamp;
  left_header.frame_id = config_.left_frame;
  right_header.frame_id = config_.right_frame;
  left_header.seq = right_header.seq = static_cast<uint32_t>(images_published_);
  last_left_ = cv_bridge::CvImage(left_header, encoding, frame.left).toImageMsg();
  left_pub_.publish(last_left_);
  right_pub_.publish(cv_bridge::CvImage(right_header, encoding, frame.right).toImageMsg());
  last_left_info_ = ros_conv::cameraInfoFromCamera(camera_, left_header);
  left_info_pub_.publish(last_left_info_);
  // Rectified stereo convention (sensor_msgs/CameraInfo): the right P carries -fx * baseline.
  sensor_msgs::CameraInfo right_info = ros_conv::cameraInfoFromCamera(camera_, right_header);
  right_info.P[3] = -camera_.fx() * model_.baselineM();
  right_info_pub_.publish(right_info);
  if (want_depth && !frame.depth_left_m.empty()) {
    depth_pub_.publish(cv_bridge::CvImage(left_header, sensor_msgs::image_encodings::TYPE_32FC1,
                                          frame.depth_left_m)
                           .toImageMsg());
  }
  ++images_published_;
  gate_.imagePublished(stamp.toNSec());
}

void MavSimulatorServer::plannerStatusCallback(const MissionStatusConstPtr& msg) {
  const bool over =
      msg->state == MissionStatus::STATE_DONE || msg->state == MissionStatus::STATE_FAILED;
  if (!over) {
    hold_until_s_ = std::numeric_limits<double>::infinity();  // planning again
    return;
  }
  if (std::isfinite(hold_until_s_)) return;
  const double decided_s = msg->header.stamp.isZero() ? sim_->time_s() : msg->header.stamp.toSec();
  hold_until_s_ = decided_s + config_.hold_after_done_s;
  if (sim_->time_s() > hold_until_s_) {
    ROS_WARN_STREAM("mav_simulator: the planner's "
                    << msg->state << " (at t=" << decided_s << " s) came at t=" << sim_->time_s()
                    << " s, later than the hold of " << config_.hold_after_done_s
                    << " s after it: holding now (the end depends on the machine's load)");
    hold_until_s_ = sim_->time_s();
  }
}

void MavSimulatorServer::publishStatus(const ros::Time& stamp) {
  MissionStatus status;
  status.header.stamp = stamp;
  status.flight_time_s = static_cast<float>(sim_->time_s());
  status.path_length_m = static_cast<float>(sim_->pathLength_m());
  std::ostringstream msg;
  if (sim_->collided()) {
    const sim::CollisionEvent& c = sim_->firstCollision();
    status.state = simStateName(SimState::kFailed);
    msg << "collision with the " << (c.with_ground ? "ground" : "scene") << " at t=" << c.time_s
        << " s, contact (" << c.p_W.transpose() << "); ";
  } else if (holding_) {
    status.state = simStateName(SimState::kPaused);
    msg << "holding: the planner is done; ";
  } else if (!gate_.mayAdvance() || !gate_.mayRenderImage()) {
    status.state = simStateName(SimState::kPaused);
  } else {
    status.state = simStateName(sim_->trajectoryFinished() ? SimState::kHovering : SimState::kFlying);
  }
  const Eigen::Vector3d p = sim_->state().p_W;
  msg << "position (" << p.x() << " " << p.y() << " " << p.z() << ") images=" << images_published_
      << " trajectories_accepted=" << sim_->acceptedTrajectories()
      << " trajectories_rejected=" << rejected_trajectories_
      << " lockstep_pending=" << gate_.pending() << " lockstep_waits=" << lockstep_waits_
      << " lockstep_overrides=" << lockstep_overrides_
      << " lockstep_unmatched_acks=" << gate_.unmatchedAcks() << " images_resent=" << images_resent_
      << " ack_node_restarts=" << ack_node_restarts_;
  if (gate_.plannerGated())
    msg << " lockstep_planner_behind=" << gate_.plannerImagesBehind()
        << " late_trajectories=" << late_trajectories_;
  if (!last_rejection_.empty()) msg << " last_rejection=\"" << last_rejection_ << "\"";
  status.message = msg.str();
  status_pub_.publish(status);
}

bool MavSimulatorServer::waitForSubscribers() {
  if (!config_.lockstep.enabled) return true;
  const bool need_pose = config_.lockstep.max_images_ahead > 0;
  ros::WallTime last_log = ros::WallTime::now();
  while (ros::ok()) {
    ros::spinOnce();
    // With poses awaited, the odometry must have a subscriber too: an image whose odometry
    // was published before slam_node's subscription connected gets no pose (and if one is
    // lost all the same, waitForPipeline sends the last image again).
    if (left_pub_.getNumSubscribers() > 0 &&
        (!need_pose ||
         (slam_pose_sub_.getNumPublishers() > 0 && odometry_pub_.getNumSubscribers() > 0)))
      return true;
    const ros::WallTime now = ros::WallTime::now();
    if ((now - last_log).toSec() > 5.0) {
      last_log = now;
      ROS_INFO_STREAM(
          "mav_simulator: lockstep: sim time starts when stereo/left/image_raw has a "
          "subscriber"
          << (need_pose ? ", slam/pose a publisher and ground_truth/odometry a subscriber" : ""));
    }
    ros::WallDuration(0.005).sleep();
  }
  return false;
}

void MavSimulatorServer::run() {
  if (!waitForSubscribers()) return;
  ros::WallTime pace_wall = ros::WallTime::now();
  double pace_sim_s = sim_->time_s();
  while (ros::ok()) {
    ros::spinOnce();
    const uint64_t next = sim_->ticks() + 1;
    const bool image_tick = next % camera_every_ == 0;
    if (!gate_.mayAdvance() || (image_tick && !gate_.mayRenderImage())) {
      if (!waitForPipeline(image_tick)) break;
      pace_wall = ros::WallTime::now();
      pace_sim_s = sim_->time_s();
    }
    if (sim_->time_s() + sim_->dt_s() > hold_until_s_ + 1e-9) {
      // The mission is over (Config::hold_after_done_s): the world stops here. The status
      // every 0.2 wall s: its lockstep_pending shows the pipeline answering its last
      // keyframes (the supervisor saves the model once that has settled).
      const ros::WallTime now = ros::WallTime::now();
      if (!holding_) {
        holding_ = true;
        ROS_INFO_STREAM("mav_simulator: the planner is done: sim time holds at " << sim_->time_s()
                                                                                 << " s");
      }
      if (holding_status_wall_.isZero() || (now - holding_status_wall_).toSec() >= 0.2) {
        holding_status_wall_ = now;
        publishStatus(simTime());
      }
      ros::WallDuration(0.01).sleep();
      continue;
    }
    holding_ = false;
    if (image_tick && config_.lockstep.enabled) trajectory_queue_.callAvailable();
    if (image_tick && gate_.plannerGated()) applyDueTrajectories(ticksToNs(next));
    sim_->step();
    const uint64_t tick = sim_->ticks();
    const ros::Time stamp = simTime();
    if (sim_->collided() && !collision_reported_) {
      collision_reported_ = true;
      const sim::CollisionEvent& c = sim_->firstCollision();
      ROS_ERROR_STREAM("mav_simulator: COLLISION with the "
                       << (c.with_ground ? "ground" : "scene") << " at t=" << c.time_s
                       << " s, contact point (" << c.p_W.transpose() << "), vehicle at ("
                       << sim_->state().p_W.transpose() << "); mission failed"
                       << (config_.vehicle.hold_after_collision ? ", holding position" : ""));
      publishStatus(stamp);
    }
    if (tick % clock_every_ == 0 || image_tick) publishClock(stamp);
    if (tick % odometry_every_ == 0 || image_tick) {
      nav_msgs::Odometry odom = publishOdometry(stamp);
      // Kept with the image of this tick, to be sent again with it (waitForPipeline).
      if (image_tick) last_image_odometry_ = std::move(odom);
    }
    if (image_tick) publishImages(stamp);
    if (tick % status_every_ == 0) publishStatus(stamp);

    if (config_.real_time_factor > 0.0) {
      const ros::WallTime target =
          pace_wall + ros::WallDuration((sim_->time_s() - pace_sim_s) / config_.real_time_factor);
      const ros::WallTime now = ros::WallTime::now();
      if (target > now) {
        (target - now).sleep();
      } else if ((now - target).toSec() > 1.0) {
        // Far behind (rendering is slower than real time): do not try to catch up later.
        pace_wall = now;
        pace_sim_s = sim_->time_s();
      }
    }
  }
}

}  // namespace active_mvs
