#include "active_mvs/ros/surfel_server.h"

#include <cmath>
#include <sstream>
#include <stdexcept>

#include <sensor_msgs/PointCloud2.h>
#include <sensor_msgs/image_encodings.h>
#include <std_msgs/UInt32.h>

#include "active_mvs/common/validation.h"
#include "active_mvs/ros/checkpoint.h"
#include "active_mvs/ros/cloud_conversions.h"
#include "active_mvs/ros/conversions.h"
#include "active_mvs/ros/image_conversions.h"
#include "active_mvs/ros/log_throttle.h"
#include "active_mvs/ros/ros_params.h"
#include "active_mvs/surfel/ply_io.h"

namespace active_mvs {

namespace enc = sensor_msgs::image_encodings;

bool SurfelServer::Config::isValid(std::string* why) const {
  if (!map.isValid(why)) return false;
  if (world_frame.empty()) return common::invalid(why, "world_frame must not be empty");
  if (!(publish_period_s >= 0.0) || !std::isfinite(publish_period_s))
    return common::invalid(why, "publish_period_s must be >= 0");
  if (!(publish_min_weight >= 0.0) || !std::isfinite(publish_min_weight))
    return common::invalid(why, "publish_min_weight must be >= 0");
  if (!(warn_period_s >= 0.0)) return common::invalid(why, "warn_period_s must be >= 0");
  if (!(checkpoint_interval_s > 0.0) || !std::isfinite(checkpoint_interval_s))
    return common::invalid(why, "checkpoint/interval_s must be > 0");
  const bool box_unset = box_min_W.array().isNaN().all() && box_max_W.array().isNaN().all();
  if (!box_unset && !(hasBox() && (box_min_W.array() < box_max_W.array()).all()))
    return common::invalid(why, "bbox/min must be below bbox/max in x, y and z");
  return true;
}

SurfelServer::SurfelServer(const ros::NodeHandle& nh, const ros::NodeHandle& nh_private)
    : nh_(nh), nh_private_(nh_private) {
  Config& c = config_;
  surfel::SurfelMap::Config& m = c.map;
  const ros::NodeHandle& p = nh_private_;
  std::string box_source;
  try {
    ros_params::read(p, "world_frame", &c.world_frame);
    ros_params::read(p, "publish_period_s", &c.publish_period_s);
    ros_params::read(p, "publish_min_weight", &c.publish_min_weight);
    ros_params::read(p, "warn_period_s", &c.warn_period_s);
    ros_params::read(p, "checkpoint/path", &c.checkpoint_path);
    ros_params::read(p, "checkpoint/interval_s", &c.checkpoint_interval_s);
    box_source = ros_params::readExplorationBox(p, "bbox", &c.box_min_W, &c.box_max_W);
    ros_params::read(p, "sigma_max_m", &m.sigma_max_m);
    ros_params::read(p, "theta_var_m2", &m.theta_var_m2);
    ros_params::read(p, "stride_px", &m.stride_px);
    ros_params::read(p, "normal_step_px", &m.normal_step_px);
    ros_params::read(p, "normal_smooth_px", &m.normal_smooth_px);
    ros_params::read(p, "max_depth_jump_rel", &m.max_depth_jump_rel);
    ros_params::read(p, "min_depth_m", &m.min_depth_m);
    ros_params::read(p, "max_depth_m", &m.max_depth_m);
    ros_params::readAngleDeg(p, "max_incidence_deg", &m.max_incidence_rad);
    double radius_angle_rad = std::acos(m.min_radius_cos);
    ros_params::readAngleDeg(p, "radius_max_angle_deg", &radius_angle_rad);
    m.min_radius_cos = std::cos(radius_angle_rad);
    ros_params::read(p, "fuse_depth_rel", &m.fuse_depth_rel);
    ros_params::read(p, "fuse_depth_min_m", &m.fuse_depth_min_m);
    ros_params::readAngleDeg(p, "fuse_normal_deg", &m.fuse_normal_rad);
    ros_params::read(p, "max_weight", &m.max_weight);
    ros_params::read(p, "inactive_frames", &m.inactive_frames);
    ros_params::read(p, "min_weight", &m.min_weight);
    ros_params::readCount(p, "max_surfels", &m.max_surfels, 1);
    ros_params::read(p, "num_threads", &m.num_threads);
    ros_params::rejectUnknown(p, {"scene"});  // of the scene file, only its box
  } catch (const std::invalid_argument& ex) {
    ROS_FATAL_STREAM("surfel_node: " << ex.what());
    throw;
  }
  std::string why;
  if (!c.isValid(&why)) {
    ROS_FATAL_STREAM("surfel_node: invalid parameter: " << why);
    throw std::invalid_argument(why);
  }
  ROS_INFO_STREAM("surfel_node: sigma_max "
                  << m.sigma_max_m << " m, theta_var " << m.theta_var_m2 << " m^2 (w_const "
                  << m.sigma_max_m - std::sqrt(m.theta_var_m2) << "), stride " << m.stride_px
                  << " px, normals: step " << m.normal_step_px << " px, box "
                  << 2 * m.normal_smooth_px + 1 << " px; depth [" << m.min_depth_m << ", "
                  << m.max_depth_m << "] m, fuse gates " << m.fuse_depth_rel
                  << " x depth (>= " << m.fuse_depth_min_m << " m), "
                  << m.fuse_normal_rad * 180.0 / M_PI << " deg; max weight " << m.max_weight
                  << "; inactive after " << m.inactive_frames << " maps, removed below weight "
                  << m.min_weight << "; cap " << m.max_surfels << " surfels; " << m.num_threads
                  << " threads; publish every " << c.publish_period_s << " s");
  if (c.hasBox()) {
    ROS_INFO_STREAM("surfel_node: depth maps with the camera outside the box ("
                    << box_source << ") [" << c.box_min_W.transpose() << "] - ["
                    << c.box_max_W.transpose() << "] m are rejected");
  } else {
    ROS_INFO_STREAM("surfel_node: no exploration box (~scene/bounding_box or ~bbox): camera "
                    "positions are not checked");
  }
  map_ = std::make_unique<surfel::SurfelMap>(m);
  checkpoint_ = ros_checkpoint::Checkpoint("surfel_node", c.checkpoint_path,
                                           c.checkpoint_interval_s, c.warn_period_s);
  restoreCheckpoint();
  cloud_pub_ = nh_.advertise<sensor_msgs::PointCloud2>("surfel/surfels", 1, true);
  save_srv_ = nh_.advertiseService("surfel/save_model", &SurfelServer::saveModel, this);
  received_pub_ = nh_.advertise<std_msgs::UInt32>("surfel/received", 1, true);
  depth_sub_ = nh_.subscribe("depth/depth_map", 10, &SurfelServer::depthCallback, this);
  poses_sub_ = nh_.subscribe("slam/keyframe_poses", 10, &SurfelServer::posesCallback, this);
  if (c.publish_period_s > 0.0) {
    publish_timer_ = nh_.createWallTimer(ros::WallDuration(c.publish_period_s),
                                         &SurfelServer::timerCallback, this);
  }
}

void SurfelServer::depthCallback(const DepthMapConstPtr& msg) {
  fuseDepth(*msg);
  std_msgs::UInt32 count;
  count.data = ++received_maps_;
  received_pub_.publish(count);
}

void SurfelServer::fuseDepth(const DepthMap& msg) {
  surfel::DepthFrame f;
  f.keyframe_id = msg.keyframe_id;
  f.stamp_s = msg.header.stamp.toSec();
  std::string why;
  bool ok = ros_conv::cameraFromCameraInfo(msg.camera_info, &f.camera, &why) &&
            ros_conv::transformFromPose(msg.pose, &f.T_W_C, &why);
  if (ok) {
    ok = ros_conv::imageFromMsg(msg.depth, "depth", {enc::TYPE_32FC1}, enc::TYPE_32FC1, &f.depth_m,
                                &why);
  }
  if (ok) {
    ok = ros_conv::imageFromMsg(msg.variance, "variance", {enc::TYPE_32FC1}, enc::TYPE_32FC1,
                                &f.variance_m2, &why);
  }
  if (ok) {
    ok = ros_conv::imageFromMsg(msg.flags, "flags", {enc::MONO8, enc::TYPE_8UC1}, enc::MONO8,
                                &f.flags, &why);
  }
  if (ok && !msg.image.data.empty()) {
    const bool colour = msg.image.encoding == enc::RGB8 || msg.image.encoding == enc::BGR8;
    ok = ros_conv::imageFromMsg(msg.image, "image",
                                {enc::MONO8, enc::TYPE_8UC1, enc::RGB8, enc::BGR8},
                                colour ? enc::RGB8 : enc::MONO8, &f.image, &why);
  }
  if (ok && config_.hasBox()) {
    const Eigen::Vector3d c_W = f.T_W_C.translation();
    if ((c_W.array() < config_.box_min_W.array()).any() ||
        (c_W.array() > config_.box_max_W.array()).any()) {
      std::ostringstream m;
      m << "the camera (" << c_W.transpose() << ") m lies outside the exploration box";
      why = m.str();
      ok = false;
    }
  }
  surfel::FuseStats st;
  if (ok) {
    st = map_->fuse(f, &why);
    ok = st.accepted;
  }
  if (!ok) {
    ++bad_depth_maps_;
    AMVS_WARN_STREAM_THROTTLE(config_.warn_period_s,
                              "surfel_node: rejected the depth map of keyframe "
                                  << msg.keyframe_id << ": " << why << " (" << bad_depth_maps_
                                  << " rejected so far)");
    return;
  }
  ++fused_maps_;
  last_stamp_ = msg.header.stamp;
  ROS_INFO_STREAM("surfel_node: keyframe "
                  << msg.keyframe_id << ": " << st.measurements << " measurements, " << st.fused
                  << " fused, " << st.created << " new, " << st.removed << " removed, "
                  << st.evicted + st.dropped_cap << " over the cap; " << map_->size()
                  << " surfels; " << st.total_ms << " ms");
  const std::size_t skipped = st.skipped_range + st.skipped_variance + st.skipped_weight;
  if (st.skipped_variance > 0) {
    AMVS_WARN_STREAM_THROTTLE(config_.warn_period_s, "surfel_node: keyframe "
                                                         << msg.keyframe_id << ": skipped "
                                                         << st.skipped_variance
                                                         << " pixels with a bad variance ("
                                                         << skipped << " pixels skipped in all)");
  }
  dirty_ = true;
  maybePublish();
  maybeCheckpoint(msg.header.stamp);
}

void SurfelServer::restoreCheckpoint() {
  auto read = [this](const std::string& path, std::string* why) {
    return map_->readCheckpoint(path, why);
  };
  if (!checkpoint_.restore(read, "an empty model")) return;
  ROS_WARN_STREAM("surfel_node: restored " << map_->size() << " surfels (" << map_->frames()
                                           << " depth maps fused) from the checkpoint "
                                           << checkpoint_.path());
  dirty_ = true;
}

void SurfelServer::maybeCheckpoint(const ros::Time& stamp) {
  checkpoint_.maybeWrite(stamp, [this](const std::string& path, std::string* why) {
    return map_->writeCheckpoint(path, why);
  });
}

void SurfelServer::posesCallback(const KeyframePosesConstPtr& msg) {
  std::vector<std::uint32_t> ids;
  std::vector<common::Transform> poses;
  if (msg->ids.size() != msg->poses.size()) {
    ++bad_poses_;
    AMVS_WARN_STREAM_THROTTLE(config_.warn_period_s, "surfel_node: keyframe_poses with "
                                                         << msg->ids.size() << " ids and "
                                                         << msg->poses.size()
                                                         << " poses: using the common part");
  }
  const std::size_t n = std::min(msg->ids.size(), msg->poses.size());
  for (std::size_t i = 0; i < n; ++i) {
    common::Transform T;
    std::string why;
    if (!ros_conv::transformFromPose(msg->poses[i], &T, &why)) {
      ++bad_poses_;
      AMVS_WARN_STREAM_THROTTLE(config_.warn_period_s, "surfel_node: bad pose of keyframe "
                                                           << msg->ids[i] << ": " << why << " ("
                                                           << bad_poses_ << " so far)");
      continue;
    }
    ids.push_back(msg->ids[i]);
    poses.push_back(T);
  }
  const std::size_t moved = map_->updatePoses(ids, poses);
  if (moved > 0) {
    ROS_INFO_STREAM("surfel_node: pose update" << (msg->loop_closure ? " (loop closure)" : "")
                                               << " moved " << moved << " surfels");
    dirty_ = true;
    maybePublish();
  }
}

bool SurfelServer::saveModel(SaveModel::Request& req, SaveModel::Response& res) {
  std::string why;
  if (req.path.empty()) {
    res.success = false;
    res.message = "empty path";
  } else if (surfel::writePly(req.path, *map_, &why)) {
    res.success = true;
    std::ostringstream os;
    os << "wrote " << map_->size() << " surfels to " << req.path;
    res.message = os.str();
    ROS_INFO_STREAM("surfel_node: " << res.message);
  } else {
    res.success = false;
    res.message = why;
    ROS_WARN_STREAM("surfel_node: save_model failed: " << why);
  }
  return true;  // the outcome is in the response
}

void SurfelServer::timerCallback(const ros::WallTimerEvent&) {
  if (dirty_) maybePublish();
}

void SurfelServer::maybePublish() {
  if (config_.publish_period_s > 0.0 && published_ > 0 &&
      (ros::WallTime::now() - last_publish_).toSec() < config_.publish_period_s) {
    return;  // the timer publishes later
  }
  publish();
}

void SurfelServer::publish() {
  dirty_ = false;
  last_publish_ = ros::WallTime::now();
  ++published_;
  std_msgs::Header header;
  header.stamp = last_stamp_;
  header.frame_id = config_.world_frame;
  const float min_w = static_cast<float>(config_.publish_min_weight);
  std::size_t n = 0;
  map_->forEach([&n, min_w](const surfel::Surfel& s) { n += s.weight >= min_w; });
  sensor_msgs::PointCloud2 cloud = ros_conv::surfelCloud(n, header);
  std::size_t i = 0;
  map_->forEach([&cloud, &i, min_w](const surfel::Surfel& s) {
    if (s.weight >= min_w) ros_conv::setSurfel(i++, s, &cloud);
  });
  cloud_pub_.publish(cloud);
}

}  // namespace active_mvs
