#include "active_mvs/ros/slam_server.h"

#include <cmath>
#include <stdexcept>

#include <geometry_msgs/PoseStamped.h>
#include <std_msgs/String.h>

#include "active_mvs/Keyframe.h"
#include "active_mvs/KeyframePoses.h"
#include "active_mvs/common/validation.h"
#include "active_mvs/ros/cloud_conversions.h"
#include "active_mvs/ros/conversions.h"
#include "active_mvs/ros/image_conversions.h"
#include "active_mvs/ros/log_throttle.h"
#include "active_mvs/ros/ros_params.h"

namespace active_mvs {

bool SlamServer::Config::isValid(std::string* why) const {
  slam::SlamMode m;
  if (!slam::parseSlamMode(mode, &m, why)) return false;
  std::string sub;
  if (!keyframer.isValid(&sub)) return common::invalid(why, "keyframer: " + sub);
  if (!noise.isValid(&sub)) return common::invalid(why, "noise: " + sub);
  if (!visual.isValid(&sub)) return common::invalid(why, "visual: " + sub);
  if (world_frame.empty()) return common::invalid(why, "world_frame must not be empty");
  if (!(max_odometry_dt_s > 0.0)) return common::invalid(why, "max_odometry_dt_s must be > 0");
  if (max_queued_images < 1) return common::invalid(why, "max_queued_images must be >= 1");
  if (!(max_stereo_dt_s >= 0.0)) return common::invalid(why, "max_stereo_dt_s must be >= 0");
  if (!(map_points_period_s >= 0.0))
    return common::invalid(why, "map_points_period_s must be >= 0");
  return true;
}

void SlamServer::readParameters() {
  Config& c = config_;
  ros_params::read(nh_private_, "mode", &c.mode);
  ros_params::read(nh_private_, "keyframe_interval", &c.keyframer.frame_interval);
  ros_params::read(nh_private_, "overlap_depth_m", &c.keyframer.overlap_depth_m);
  ros_params::read(nh_private_, "min_overlap", &c.keyframer.min_overlap);
  ros_params::read(nh_private_, "max_covisible", &c.keyframer.max_covisible);
  ros_params::read(nh_private_, "world_frame", &c.world_frame);
  ros_params::read(nh_private_, "max_odometry_dt_s", &c.max_odometry_dt_s);
  ros_params::read(nh_private_, "warn_period_s", &c.warn_period_s);
  // noisy_ground_truth
  int seed = static_cast<int>(c.noise.seed);
  ros_params::read(nh_private_, "noise/drift_m_per_sqrt_m", &c.noise.drift_m_per_sqrt_m);
  ros_params::read(nh_private_, "noise/yaw_drift_rad_per_sqrt_m",
                   &c.noise.yaw_drift_rad_per_sqrt_m);
  ros_params::read(nh_private_, "noise/noise_m", &c.noise.noise_m);
  ros_params::read(nh_private_, "noise/noise_rad", &c.noise.noise_rad);
  ros_params::read(nh_private_, "noise/seed", &seed);
  c.noise.seed = static_cast<std::uint32_t>(seed);
  // visual
  slam::StereoSlam::Config& v = c.visual;
  v.keyframe_interval = c.keyframer.frame_interval;  // the same policy as the other modes
  v.max_covisible = c.keyframer.max_covisible;
  ros_params::read(nh_private_, "max_stereo_dt_s", &c.max_stereo_dt_s);
  ros_params::read(nh_private_, "map_points_period_s", &c.map_points_period_s);
  ros_params::read(nh_private_, "visual/backend_thread", &v.backend_thread);
  ros_params::read(nh_private_, "visual/features/max_features", &v.features.max_features);
  ros_params::read(nh_private_, "visual/features/fast_threshold", &v.features.fast_threshold);
  ros_params::read(nh_private_, "visual/features/min_depth_m", &v.features.min_depth_m);
  ros_params::read(nh_private_, "visual/features/max_depth_m", &v.features.max_depth_m);
  ros_params::read(nh_private_, "visual/weak_inliers", &v.weak_inliers);
  ros_params::read(nh_private_, "visual/min_inliers", &v.min_inliers);
  ros_params::read(nh_private_, "visual/local_keyframes", &v.local_keyframes);
  ros_params::read(nh_private_, "visual/search_radius_px", &v.search_radius_px);
  ros_params::read(nh_private_, "visual/max_new_point_depth_m", &v.max_new_point_depth_m);
  ros_params::read(nh_private_, "visual/local_bundle", &v.local_bundle);
  ros_params::read(nh_private_, "visual/ba_window", &v.ba_window);
  ros_params::read(nh_private_, "visual/ba_max_fixed", &v.ba_max_fixed);
  ros_params::read(nh_private_, "visual/ba_max_time_s", &v.bundle.max_time_s);
  ros_params::read(nh_private_, "visual/loop_closure", &v.loop_closure);
  ros_params::read(nh_private_, "visual/global_bundle_after_loop", &v.global_bundle_after_loop);
  ros_params::read(nh_private_, "visual/global_ba_max_time_s", &v.global_ba_max_time_s);
  ros_params::read(nh_private_, "visual/loop_min_gap", &v.loop_min_gap);
  ros_params::read(nh_private_, "visual/loop_search_radius_m", &v.loop_search_radius_m);
  ros_params::read(nh_private_, "visual/loop_min_inliers", &v.loop_min_inliers);
  ros_params::read(nh_private_, "visual/relocalise_radius_m", &v.relocalise_radius_m);
  ros_params::read(nh_private_, "visual/reinitialise_after_frames", &v.reinitialise_after_frames);
}

SlamServer::SlamServer(const ros::NodeHandle& nh, const ros::NodeHandle& nh_private)
    : nh_(nh), nh_private_(nh_private), tf_listener_(tf_buffer_) {
  Config& c = config_;
  try {
    readParameters();
    ros_params::rejectUnknown(nh_private_);
  } catch (const std::invalid_argument& e) {
    ROS_FATAL_STREAM("slam_node: " << e.what());
    throw;
  }
  std::string why;
  if (!c.isValid(&why)) {
    ROS_FATAL_STREAM("slam_node: invalid parameter: " << why);
    throw std::invalid_argument(why);
  }
  slam::parseSlamMode(c.mode, &mode_, &why);
  ROS_INFO_STREAM("slam_node: mode " << c.mode << ", keyframe every " << c.keyframer.frame_interval
                                     << " frames, covisibility at " << c.keyframer.overlap_depth_m
                                     << " m with overlap >= " << c.keyframer.min_overlap
                                     << " (at most " << c.keyframer.max_covisible << ")");
  keyframer_ = std::make_unique<slam::GroundTruthKeyframer>(c.keyframer);
  pose_pub_ = nh_.advertise<geometry_msgs::PoseStamped>("slam/pose", 10);
  keyframe_pub_ = nh_.advertise<Keyframe>("slam/keyframe", 10);
  info_sub_ = nh_.subscribe("stereo/left/camera_info", 5, &SlamServer::cameraInfoCallback, this);
  odom_sub_ = nh_.subscribe("ground_truth/odometry", 200, &SlamServer::odometryCallback, this);
  if (mode_ == slam::SlamMode::kNoisyGroundTruth) {
    ROS_INFO_STREAM("slam_node: drift " << c.noise.drift_m_per_sqrt_m << " m/sqrt(m), yaw drift "
                                        << c.noise.yaw_drift_rad_per_sqrt_m
                                        << " rad/sqrt(m), noise " << c.noise.noise_m << " m, "
                                        << c.noise.noise_rad << " rad, seed " << c.noise.seed);
    noise_ = std::make_unique<slam::NoisyPoseModel>(c.noise);
  }
  if (mode_ == slam::SlamMode::kVisual) {
    const slam::StereoSlam::Config& v = c.visual;
    ROS_INFO_STREAM("slam_node: visual: "
                    << v.features.max_features << " ORB features, depth " << v.features.min_depth_m
                    << "-" << v.features.max_depth_m << " m, lost below " << v.min_inliers
                    << " inliers, keyframe below " << v.weak_inliers << ", local BA "
                    << (v.local_bundle ? "on" : "off") << " (window " << v.ba_window
                    << "), loop closure " << (v.loop_closure ? "on" : "off") << ", back end "
                    << (v.backend_thread ? "threaded" : "inline"));
    keyframe_poses_pub_ = nh_.advertise<KeyframePoses>("slam/keyframe_poses", 10, true);
    track_state_pub_ = nh_.advertise<std_msgs::String>("slam/track_state", 10);
    map_points_pub_ = nh_private_.advertise<sensor_msgs::PointCloud2>("map_points", 1, true);
    right_info_sub_ =
        nh_.subscribe("stereo/right/camera_info", 5, &SlamServer::rightCameraInfoCallback, this);
    right_sub_ = nh_.subscribe("stereo/right/image_raw", 20, &SlamServer::rightImageCallback, this);
    backend_timer_ = nh_.createWallTimer(
        ros::WallDuration(0.02), [this](const ros::WallTimerEvent&) { publishBackendOutput(); });
  }
  image_sub_ = nh_.subscribe("stereo/left/image_raw", 20, &SlamServer::imageCallback, this);
  retry_timer_ = nh_.createWallTimer(ros::WallDuration(0.05),
                                     [this](const ros::WallTimerEvent&) { processPending(); });
}

void SlamServer::processPending() {
  if (mode_ == slam::SlamMode::kVisual) {
    processStereoQueue();
  } else {
    processQueue();
  }
}

void SlamServer::cameraInfoCallback(const sensor_msgs::CameraInfoConstPtr& msg) {
  camera_info_ = msg;
  processPending();
}

void SlamServer::rightCameraInfoCallback(const sensor_msgs::CameraInfoConstPtr& msg) {
  right_camera_info_ = msg;
  processStereoQueue();
}

void SlamServer::odometryCallback(const nav_msgs::OdometryConstPtr& msg) {
  odometry_.push_back(msg);
  while (odometry_.size() > 400) odometry_.pop_front();
  if (mode_ == slam::SlamMode::kVisual) {
    if (!visual_) processStereoQueue();  // the first pair waits for its pose
  } else {
    processQueue();
  }
}

void SlamServer::imageCallback(const sensor_msgs::ImageConstPtr& msg) {
  queue_.push_back(msg);
  while (static_cast<int>(queue_.size()) > config_.max_queued_images) {
    ++rejected_;
    AMVS_WARN_STREAM_THROTTLE(config_.warn_period_s,
                              "slam_node: dropped an image still waiting for its "
                                  << (mode_ == slam::SlamMode::kVisual
                                          ? "right image, camera_info or first pose"
                                          : "ground-truth odometry, camera_info or camera mount "
                                            "transform")
                                  << " (" << rejected_ << " so far)");
    queue_.pop_front();
  }
  processPending();
}

void SlamServer::rightImageCallback(const sensor_msgs::ImageConstPtr& msg) {
  right_queue_.push_back(msg);
  while (static_cast<int>(right_queue_.size()) > config_.max_queued_images) {
    ++rejected_;
    AMVS_WARN_STREAM_THROTTLE(
        config_.warn_period_s,
        "slam_node: dropped a right image without its left one (" << rejected_ << " so far)");
    right_queue_.pop_front();
  }
  processStereoQueue();
}

void SlamServer::processQueue() {
  while (!queue_.empty() && processImage(queue_.front()) == 1) queue_.pop_front();
}

int SlamServer::reject(const std::string& why) {
  ++rejected_;
  AMVS_WARN_STREAM_THROTTLE(
      config_.warn_period_s,
      "slam_node: skipped an image: " << why << " (" << rejected_ << " skipped so far)");
  return 1;
}

int SlamServer::bodyPoseAt(const ros::Time& stamp, common::Transform* T_W_B,
                           nav_msgs::OdometryConstPtr* odom_out, std::string* why) {
  // The body pose at the image time: the odometry at that stamp, else interpolated
  // between the two around it (at most 0.05 s apart).
  nav_msgs::OdometryConstPtr odom, before, after;
  double best = config_.max_odometry_dt_s;
  for (const auto& o : odometry_) {
    const double dt = std::abs((o->header.stamp - stamp).toSec());
    if (o->header.stamp <= stamp && (!before || o->header.stamp > before->header.stamp)) before = o;
    if (o->header.stamp >= stamp && (!after || o->header.stamp < after->header.stamp)) after = o;
    if (dt <= best) {
      best = dt;
      odom = o;
    }
  }
  if (odom) {
    if (!ros_conv::transformFromPose(odom->pose.pose, T_W_B, why)) return -1;
  } else if (before && after && (after->header.stamp - before->header.stamp).toSec() < 0.05) {
    common::Transform T0, T1;
    if (!ros_conv::transformFromPose(before->pose.pose, &T0, why) ||
        !ros_conv::transformFromPose(after->pose.pose, &T1, why))
      return -1;
    const double span = (after->header.stamp - before->header.stamp).toSec();
    *T_W_B = common::interpolate(T0, T1,
                                 span > 0.0 ? (stamp - before->header.stamp).toSec() / span : 0.0);
    odom = before;
  } else {
    if (after) *why = "no ground-truth odometry at the image time";
    return after ? -1 : 0;
  }
  *odom_out = odom;
  return 1;
}

void SlamServer::publishKeyframe(const sensor_msgs::Image& image, std::uint32_t id,
                                 const geometry_msgs::Pose& pose,
                                 const std::vector<std::uint32_t>& covisible_ids,
                                 const std::vector<std::uint32_t>& covisible_weights) {
  Keyframe kf;
  kf.header.stamp = image.header.stamp;
  kf.header.frame_id = config_.world_frame;
  kf.id = id;
  kf.pose = pose;
  kf.image = image;
  kf.camera_info = *camera_info_;
  kf.covisible_ids = covisible_ids;
  kf.covisible_weights = covisible_weights;
  keyframe_pub_.publish(kf);
}

int SlamServer::mountTransform(const std::string& body_frame, const std::string& camera_frame,
                               common::Transform* T_B_C, std::string* why) {
  try {
    const geometry_msgs::TransformStamped tf =
        tf_buffer_.lookupTransform(body_frame, camera_frame, ros::Time(0));
    geometry_msgs::Pose p;
    p.position.x = tf.transform.translation.x;
    p.position.y = tf.transform.translation.y;
    p.position.z = tf.transform.translation.z;
    p.orientation = tf.transform.rotation;
    if (!ros_conv::transformFromPose(p, T_B_C, why)) return -1;
    mount_seen_ = true;
    return 1;
  } catch (const tf2::TransformException& e) {
    // Before the first mount transform arrives, wait; after it, a frame without one is bad input.
    if (mount_seen_) {
      *why = std::string("no camera mount transform: ") + e.what();
      return -1;
    }
    AMVS_INFO_STREAM_THROTTLE(config_.warn_period_s, "slam_node: waiting for the camera mount "
                                                     "transform ("
                                                         << body_frame << " -> " << camera_frame
                                                         << "): " << e.what());
    return 0;
  }
}

int SlamServer::processImage(const sensor_msgs::ImageConstPtr& msg) {
  const ros::Time stamp = msg->header.stamp;
  nav_msgs::OdometryConstPtr odom;
  std::string why;
  common::Transform T_W_B;
  const int found = bodyPoseAt(stamp, &T_W_B, &odom, &why);
  if (found < 0) return reject(why);
  if (found == 0) return 0;
  if (!camera_info_) {
    AMVS_INFO_STREAM_THROTTLE(config_.warn_period_s, "slam_node: waiting for camera_info");
    return 0;
  }
  common::PinholeCamera camera;
  if (!ros_conv::cameraFromCameraInfo(*camera_info_, &camera, &why)) return reject(why);
  if (static_cast<int>(msg->width) != camera.width() ||
      static_cast<int>(msg->height) != camera.height())
    return reject("image size differs from camera_info");
  common::Transform T_B_C;
  const int mount = mountTransform(odom->child_frame_id, msg->header.frame_id, &T_B_C, &why);
  if (mount < 0) return reject(why);
  if (mount == 0) return 0;
  common::Transform T_W_C = T_W_B * T_B_C;
  const bool repeated = !last_frame_stamp_.isZero() && stamp <= last_frame_stamp_;
  if (noise_) {  // noisy_ground_truth: the drift advances once per new frame
    if (!repeated) last_noisy_T_W_C_ = noise_->apply(T_W_C);
    T_W_C = last_noisy_T_W_C_;
  }
  geometry_msgs::PoseStamped pose;
  pose.header.stamp = stamp;
  pose.header.frame_id = config_.world_frame;
  pose.pose = ros_conv::poseFromTransform(T_W_C);
  pose_pub_.publish(pose);
  if (repeated) return 1;  // sent again

  slam::GroundTruthKeyframer::Decision d;
  if (!keyframer_->addFrame(T_W_C, camera, &d, &why)) return reject(why);
  last_frame_stamp_ = stamp;
  if (!d.is_keyframe) return 1;
  publishKeyframe(*msg, d.id, pose.pose, d.covisible_ids, d.covisible_weights);
  return 1;
}

// ---------------------------------------------------------------------------------------
// Visual mode

void SlamServer::processStereoQueue() {
  if (mode_ != slam::SlamMode::kVisual) return;
  while (!queue_.empty() && !right_queue_.empty()) {
    const sensor_msgs::ImageConstPtr& l = queue_.front();
    const sensor_msgs::ImageConstPtr& r = right_queue_.front();
    const double dt = (l->header.stamp - r->header.stamp).toSec();
    if (std::abs(dt) > config_.max_stereo_dt_s) {
      // Unsynchronised: the older one has no partner (its partner was dropped or is late
      // beyond the queue), drop it.
      reject(std::string("unsynchronised stereo pair: the ") + (dt < 0 ? "left" : "right") +
             " image has no partner within " + std::to_string(config_.max_stereo_dt_s) + " s");
      if (dt < 0) {
        queue_.pop_front();
      } else {
        right_queue_.pop_front();
      }
      continue;
    }
    if (processStereoPair(l, r) == 0) return;
    queue_.pop_front();
    right_queue_.pop_front();
  }
}

int SlamServer::processStereoPair(const sensor_msgs::ImageConstPtr& left,
                                  const sensor_msgs::ImageConstPtr& right) {
  std::string why;
  if (!camera_info_ || !right_camera_info_) {
    AMVS_INFO_STREAM_THROTTLE(config_.warn_period_s,
                              "slam_node: waiting for the left and right camera_info");
    return 0;
  }
  common::PinholeCamera camera;
  if (!ros_conv::cameraFromCameraInfo(*camera_info_, &camera, &why)) return reject(why);
  for (const auto* m : {left.get(), right.get()})
    if (static_cast<int>(m->width) != camera.width() ||
        static_cast<int>(m->height) != camera.height())
      return reject("image size " + std::to_string(m->width) + "x" + std::to_string(m->height) +
                    " differs from camera_info's");
  const ros::Time stamp = left->header.stamp;
  if (have_pose_ && stamp == last_frame_stamp_) {  // sent again: the same answer again
    geometry_msgs::PoseStamped pose;
    pose.header.stamp = stamp;
    pose.header.frame_id = config_.world_frame;
    pose.pose = last_pose_;
    pose_pub_.publish(pose);
    return 1;
  }
  if (!last_frame_stamp_.isZero() && stamp < last_frame_stamp_)
    return reject("time went backwards (" + std::to_string(stamp.toSec()) + " s after " +
                  std::to_string(last_frame_stamp_.toSec()) + " s)");
  cv::Mat L, R;
  if (!ros_conv::imageFromMsg(*left, "left image", {"mono8", "8UC1", "rgb8", "bgr8"}, "mono8", &L,
                              &why) ||
      !ros_conv::imageFromMsg(*right, "right image", {"mono8", "8UC1", "rgb8", "bgr8"}, "mono8", &R,
                              &why))
    return reject(why);
  if (!visual_) {
    // The baseline from the right camera_info (P[3] = -fx * baseline, rectified pair), the
    // map's start from the true pose of this first frame.
    const double baseline_m = -right_camera_info_->P[3] / camera.fx();
    if (!(baseline_m > 0.0 && baseline_m < 10.0))
      return reject("right camera_info P[3] gives no usable baseline (" +
                    std::to_string(baseline_m) + " m)");
    common::Transform T_W_B;
    nav_msgs::OdometryConstPtr odom;
    const int found = bodyPoseAt(stamp, &T_W_B, &odom, &why);
    if (found < 0) return reject("the first pair needs its true pose: " + why);
    if (found == 0) return 0;
    common::Transform T_B_C;
    const int mount = mountTransform(odom->child_frame_id, left->header.frame_id, &T_B_C, &why);
    if (mount < 0) return reject(why);
    if (mount == 0) return 0;
    ROS_INFO_STREAM("slam_node: visual SLAM starts at t="
                    << stamp.toSec() << " s, baseline " << baseline_m << " m, camera "
                    << camera.width() << "x" << camera.height());
    visual_ = std::make_unique<slam::StereoSlam>(config_.visual, camera, baseline_m);
    visual_->setInitialPose(T_W_B * T_B_C);
  }
  slam::StereoSlam::FrameResult res;
  if (!visual_->track(L, R, stamp.toSec(), &res, &why)) return reject(why);
  last_frame_stamp_ = stamp;
  std_msgs::String state;
  state.data = slam::kTrackStateNames[static_cast<int>(res.state)];
  track_state_pub_.publish(state);
  if (res.ok && res.T_W_C.matrix().allFinite()) {
    last_pose_ = ros_conv::poseFromTransform(res.T_W_C);
    have_pose_ = true;
  } else {
    AMVS_WARN_STREAM_THROTTLE(config_.warn_period_s,
                              "slam_node: visual tracking "
                                  << state.data << " at t=" << stamp.toSec() << " s ("
                                  << res.features << " features, " << res.inliers
                                  << " inliers); slam/pose repeats the last "
                                     "tracked pose, slam/track_state says so");
  }
  // In lockstep the simulator waits for a pose of every image: while lost it gets the last
  // tracked one (said so on slam/track_state); before the start none.
  if (have_pose_) {
    geometry_msgs::PoseStamped pose;
    pose.header.stamp = stamp;
    pose.header.frame_id = config_.world_frame;
    pose.pose = last_pose_;
    pose_pub_.publish(pose);
  }
  if (res.is_keyframe && res.ok) {
    publishKeyframe(*left, res.keyframe_id, ros_conv::poseFromTransform(res.T_W_C),
                    res.covisible_ids, res.covisible_weights);
  }
  return 1;
}

void SlamServer::publishBackendOutput() {
  if (!visual_) return;
  slam::StereoSlam::PoseUpdate u;
  while (visual_->takePoseUpdate(&u)) {
    KeyframePoses msg;
    msg.header.stamp = last_frame_stamp_;
    msg.header.frame_id = config_.world_frame;
    msg.loop_closure = u.loop_closure;
    for (std::size_t i = 0; i < u.ids.size(); ++i) {
      if (!u.T_W_C[i].matrix().allFinite()) continue;  // never a NaN pose
      msg.ids.push_back(u.ids[i]);
      msg.poses.push_back(ros_conv::poseFromTransform(u.T_W_C[i]));
    }
    if (u.loop_closure)
      ROS_INFO_STREAM("slam_node: loop closed (keyframe " << u.loop_keyframe << " to "
                                                          << u.loop_match << "): " << msg.ids.size()
                                                          << " keyframe poses corrected");
    keyframe_poses_pub_.publish(msg);
  }
  const ros::WallTime now = ros::WallTime::now();
  if (config_.map_points_period_s > 0.0 && map_points_pub_.getNumSubscribers() > 0 &&
      (now - last_map_points_).toSec() >= config_.map_points_period_s) {
    last_map_points_ = now;
    std_msgs::Header h;
    h.stamp = last_frame_stamp_;
    h.frame_id = config_.world_frame;
    map_points_pub_.publish(ros_conv::cloudFromPoints(visual_->mapPoints(), h));
  }
}

}  // namespace active_mvs
