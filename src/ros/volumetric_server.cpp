#include "active_mvs/ros/volumetric_server.h"

#include <cmath>
#include <cstring>
#include <exception>
#include <sstream>
#include <stdexcept>

#include <sensor_msgs/image_encodings.h>
#include <std_msgs/UInt32.h>
#include <visualization_msgs/MarkerArray.h>

#include "active_mvs/common/validation.h"
#include "active_mvs/ros/checkpoint.h"
#include "active_mvs/ros/cloud_conversions.h"
#include "active_mvs/ros/conversions.h"
#include "active_mvs/ros/image_conversions.h"
#include "active_mvs/ros/log_throttle.h"
#include "active_mvs/ros/ros_params.h"

namespace active_mvs {

namespace {

// The finite positions of a surfel cloud (ros_conv reads the format); false with the reason
// for a malformed cloud, an empty one or one without a finite point.
bool surfelPositions(const sensor_msgs::PointCloud2& cloud, std::vector<Eigen::Vector3d>* points,
                     std::string* why) {
  std::vector<Eigen::Vector3d> all;
  if (!ros_conv::pointsFromCloud(cloud, &all, why)) return false;
  if (all.empty()) {
    *why = "empty cloud";
    return false;
  }
  points->clear();
  points->reserve(all.size());
  for (const Eigen::Vector3d& p : all)
    if (p.allFinite()) points->push_back(p);
  if (points->empty()) {
    *why = "no finite point";
    return false;
  }
  return true;
}

// A distinct colour per index (golden-ratio hues, full saturation).
std_msgs::ColorRGBA colour(std::size_t i, double alpha) {
  const double h = std::fmod(0.1 + 0.618033988749895 * static_cast<double>(i), 1.0) * 6.0;
  const double x = 1.0 - std::abs(std::fmod(h, 2.0) - 1.0);
  double r = 0, g = 0, b = 0;
  switch (static_cast<int>(h)) {
    case 0:
      r = 1;
      g = x;
      break;
    case 1:
      r = x;
      g = 1;
      break;
    case 2:
      g = 1;
      b = x;
      break;
    case 3:
      g = x;
      b = 1;
      break;
    case 4:
      r = x;
      b = 1;
      break;
    default:
      r = 1;
      b = x;
      break;
  }
  std_msgs::ColorRGBA c;
  c.r = static_cast<float>(r);
  c.g = static_cast<float>(g);
  c.b = static_cast<float>(b);
  c.a = static_cast<float>(alpha);
  return c;
}

}  // namespace

namespace volumetric_ros {

Octomap toOctomapMsg(const volumetric::VolumetricMap& map, const std_msgs::Header& header) {
  Octomap msg;
  msg.header = header;
  msg.binary = true;
  msg.id = "OcTree";
  msg.resolution = map.config().resolution_m;
  const std::string data = map.toBinary();
  msg.data.resize(data.size());
  if (!data.empty()) std::memcpy(msg.data.data(), data.data(), data.size());
  return msg;
}

bool fromOctomapMsg(const Octomap& msg, volumetric::VolumetricMap* map, std::string* why) {
  if (!msg.binary) {
    *why = "not a binary octomap";
    return false;
  }
  if (msg.id != "OcTree") {
    *why = "octomap id is '" + msg.id + "', not OcTree";
    return false;
  }
  const std::string data(reinterpret_cast<const char*>(msg.data.data()), msg.data.size());
  return map->fromBinary(data, msg.resolution, why);
}

}  // namespace volumetric_ros

bool VolumetricServer::Config::isValid(std::string* why) const {
  if (world_frame.empty()) return common::invalid(why, "world_frame must not be empty");
  if (!(warn_period_s >= 0.0)) return common::invalid(why, "warn_period_s must be >= 0");
  if (!(marker_alpha >= 0.0 && marker_alpha <= 1.0))
    return common::invalid(why, "marker_alpha must be in [0, 1]");
  if (reinit_clouds < 1) return common::invalid(why, "reinit_clouds must be >= 1");
  if (log_every_n < 1) return common::invalid(why, "log_every_n must be >= 1");
  if (!(checkpoint_interval_s > 0.0) || !std::isfinite(checkpoint_interval_s))
    return common::invalid(why, "checkpoint/interval_s must be > 0");
  return map.isValid(why);
}

VolumetricServer::VolumetricServer(const ros::NodeHandle& nh, const ros::NodeHandle& nh_private)
    : nh_(nh), nh_private_(nh_private) {
  Config& c = config_;
  auto& m = c.map;
  const ros::NodeHandle& p = nh_private_;
  std::string box_source;
  try {
    ros_params::read(p, "world_frame", &c.world_frame);
    ros_params::read(p, "warn_period_s", &c.warn_period_s);
    ros_params::read(p, "marker_alpha", &c.marker_alpha);
    ros_params::read(p, "checkpoint/path", &c.checkpoint_path);
    ros_params::read(p, "checkpoint/interval_s", &c.checkpoint_interval_s);
    ros_params::read(p, "publish_occupied", &c.publish_occupied);
    ros_params::read(p, "publish_frontiers", &c.publish_frontiers);
    ros_params::read(p, "log_every_n", &c.log_every_n);
    ros_params::read(p, "reinit_clouds", &c.reinit_clouds);
    ros_params::read(p, "resolution_m", &m.resolution_m);
    ros_params::read(p, "prob_hit", &m.prob_hit);
    ros_params::read(p, "prob_miss", &m.prob_miss);
    ros_params::read(p, "clamping_min", &m.clamping_min);
    ros_params::read(p, "clamping_max", &m.clamping_max);
    ros_params::read(p, "occupancy_threshold", &m.occupancy_threshold);
    ros_params::read(p, "max_range_m", &m.max_range_m);
    // The exploration box: ~scene/bounding_box, overridden by ~bbox. There is no default:
    // the space to explore is the scene's.
    box_source = ros_params::readExplorationBox(p, "bbox", &m.bbox.min_W, &m.bbox.max_W);
    ros_params::read(p, "pixel_stride", &m.pixel_stride);
    ros_params::read(p, "free_no_depth_range_m", &m.free_no_depth_range_m);
    ros_params::read(p, "free_fill/radius_deg", &m.free_fill_radius_deg);
    ros_params::read(p, "free_fill/margin_m", &m.free_fill_margin_m);
    ros_params::read(p, "free_fill/below", &m.free_fill_below);
    ros_params::read(p, "ray_block/probability", &m.ray_block_probability);
    ros_params::read(p, "ray_block/margin_m", &m.ray_block_margin_m);
    ros_params::read(p, "body_radius_m", &m.body_radius_m);
    ros_params::read(p, "frontiers/max_cluster_extent_m", &m.max_cluster_extent_m);
    std::uint32_t min_cluster = static_cast<std::uint32_t>(m.min_cluster_voxels);
    ros_params::readUnsigned(p, "frontiers/min_cluster_voxels", &min_cluster);
    m.min_cluster_voxels = min_cluster;
    ros_params::rejectUnknown(p, {"scene"});  // of the scene file, only its box
  } catch (const std::invalid_argument& ex) {
    ROS_FATAL_STREAM("volumetric_node: " << ex.what());
    throw;
  }
  std::string why;
  if (!c.isValid(&why)) {
    if (box_source == "default") why += ": " + ros_params::noExplorationBox("bbox");
    ROS_FATAL_STREAM("volumetric_node: invalid parameter: " << why);
    throw std::invalid_argument(why);
  }
  map_ = std::make_unique<volumetric::VolumetricMap>(m);
  checkpoint_ = ros_checkpoint::Checkpoint("volumetric_node", c.checkpoint_path,
                                           c.checkpoint_interval_s, c.warn_period_s);
  restoreCheckpoint();
  const volumetric::StateCounts box = map_->boxCounts();
  ROS_INFO_STREAM("volumetric_node: resolution "
                  << m.resolution_m << " m, hit/miss " << m.prob_hit << "/" << m.prob_miss
                  << ", clamping [" << m.clamping_min << ", " << m.clamping_max << "], threshold "
                  << m.occupancy_threshold << ", max range " << m.max_range_m << " m, stride "
                  << m.pixel_stride << " px, free rays without depth "
                  << (m.free_no_depth_range_m > 0.0
                          ? "up to " + std::to_string(m.free_no_depth_range_m) + " m"
                          : std::string("off"))
                  << ", free fill "
                  << (m.free_fill_radius_deg > 0.0
                          ? "within " + std::to_string(m.free_fill_radius_deg) + " deg, " +
                                std::to_string(m.free_fill_margin_m) + " m short" +
                                (m.free_fill_below ? ", or to the next depth below" : "")
                          : std::string("off"))
                  << ", rays stop at confirmed surfaces "
                  << (m.ray_block_probability > 0.0
                          ? "(P >= " + std::to_string(m.ray_block_probability) + ", farther than " +
                                std::to_string(m.ray_block_margin_m) + " m from their end)"
                          : std::string("off"))
                  << "; box (" << box_source << ") [" << m.bbox.min_W.transpose() << "] - ["
                  << m.bbox.max_W.transpose() << "] (" << box.total()
                  << " voxels); clusters <= " << m.max_cluster_extent_m
                  << " m, >= " << m.min_cluster_voxels << " voxels; re-init from the next "
                  << c.reinit_clouds << " surfel clouds after a loop closure");

  binary_pub_ = nh_.advertise<Octomap>("octomap/binary", 1, true);
  // A viewer that connects late (rviz, scripts/screenshot at a mission's end, when no depth map
  // comes any more) is sent the current map at once, only to itself.
  occupied_pub_ = nh_.advertise<sensor_msgs::PointCloud2>(
      "octomap/occupied", 1, [this](const ros::SingleSubscriberPublisher& sub) {
        if (config_.publish_occupied) sub.publish(occupiedCloud());
      });
  frontiers_pub_ = nh_.advertise<visualization_msgs::MarkerArray>(
      "octomap/frontiers", 1, [this](const ros::SingleSubscriberPublisher& sub) {
        if (config_.publish_frontiers) sub.publish(frontierMarkers());
      });
  save_srv_ = nh_.advertiseService("octomap/save", &VolumetricServer::save, this);
  ack_pub_ = nh_.advertise<std_msgs::UInt32>("volumetric/ack", 100);
  started_pub_ = ros_checkpoint::announceStart(nh_, "volumetric/started");
  depth_sub_ = nh_.subscribe("depth/depth_map", 10, &VolumetricServer::depthCallback, this);
  skipped_sub_ = nh_.subscribe("depth/skipped", 100, &VolumetricServer::skippedCallback, this);
  poses_sub_ = nh_.subscribe("slam/keyframe_poses", 10, &VolumetricServer::posesCallback, this);
  surfels_sub_ = nh_.subscribe("surfel/surfels", 2, &VolumetricServer::surfelsCallback, this);
  publish(ros::Time::now());  // the empty map, so that the planner starts from something
}

void VolumetricServer::depthCallback(const DepthMapConstPtr& msg) {
  std::string why;
  common::PinholeCamera camera;
  common::Transform T_W_C;
  bool ok = ros_conv::cameraFromCameraInfo(msg->camera_info, &camera, &why) &&
            ros_conv::transformFromPose(msg->pose, &T_W_C, &why);
  cv::Mat depth;
  ok = ok && ros_conv::imageFromMsg(msg->depth, "depth", {sensor_msgs::image_encodings::TYPE_32FC1},
                                    sensor_msgs::image_encodings::TYPE_32FC1, &depth, &why);
  volumetric::IntegrationStats st;
  if (ok) {
    try {
      ok = map_->integrateDepth(depth, camera, T_W_C, &st, &why);
    } catch (const std::exception& e) {  // e.g. bad_alloc: keep the node and its map
      why = std::string("integration failed: ") + e.what();
      ok = false;
    }
  }
  if (!ok) {
    ++rejected_depth_maps_;
    AMVS_WARN_STREAM_THROTTLE(config_.warn_period_s,
                              "volumetric_node: rejected depth map of keyframe "
                                  << msg->keyframe_id << ": " << why << " (" << rejected_depth_maps_
                                  << " rejected so far)");
    acknowledge(msg->keyframe_id);  // done with it: the gate acks exactly this id
    return;
  }
  last_camera_ = camera;
  keyframe_T_W_C_[msg->keyframe_id] = T_W_C;
  ++integrated_;
  if (integrated_ % static_cast<std::uint64_t>(config_.log_every_n) == 1 ||
      config_.log_every_n == 1) {
    ROS_INFO_STREAM("volumetric_node: depth map "
                    << integrated_ << " (keyframe " << msg->keyframe_id << "): " << st.rays
                    << " rays, " << st.changed_in_box << " voxels changed, "
                    << st.raycast_ms + st.update_ms << " ms (+ frontiers " << st.frontier_ms
                    << " ms); explored " << 100.0 * map_->exploredFraction() << " %, "
                    << map_->numFrontiers() << " frontier voxels");
  }
  publish(msg->header.stamp);
  acknowledge(msg->keyframe_id);
  maybeCheckpoint(msg->header.stamp);
}

void VolumetricServer::restoreCheckpoint() {
  auto read = [this](const std::string& path, std::string* why) {
    return map_->readCheckpoint(path, why);
  };
  if (!checkpoint_.restore(read, "an empty map")) return;
  ROS_WARN_STREAM("volumetric_node: restored the map from the checkpoint "
                  << checkpoint_.path() << ": explored " << 100.0 * map_->exploredFraction()
                  << " %, " << map_->numFrontiers() << " frontier voxels");
}

void VolumetricServer::maybeCheckpoint(const ros::Time& stamp) {
  checkpoint_.maybeWrite(stamp, [this](const std::string& path, std::string* why) {
    return map_->writeCheckpoint(path, why);
  });
}

void VolumetricServer::acknowledge(std::uint32_t keyframe_id) {
  // For a lockstep gate on the last node to finish a keyframe (ground-truth depth
  // missions). An ack releases only the keyframe of its own id (sim::LockstepGate), so a
  // rejected map with a stray id opens nothing else.
  std_msgs::UInt32 ack;
  ack.data = keyframe_id;
  ack_pub_.publish(ack);
}

void VolumetricServer::skippedCallback(const std_msgs::UInt32ConstPtr& msg) {
  acknowledge(msg->data);  // no depth map will come for it
}

void VolumetricServer::posesCallback(const KeyframePosesConstPtr& msg) {
  if (msg->ids.size() != msg->poses.size()) {
    ++rejected_pose_msgs_;
    AMVS_WARN_STREAM_THROTTLE(config_.warn_period_s,
                              "volumetric_node: rejected keyframe poses: "
                                  << msg->ids.size() << " ids, " << msg->poses.size() << " poses ("
                                  << rejected_pose_msgs_ << " rejected so far)");
    return;
  }
  // Every update (bundle adjustment or loop closure) refreshes the poses the next
  // re-initialisation casts its free rays from: of the keyframes this node integrated a
  // depth map of. Poses of other ids are not kept (they would pile up without bound: SLAM
  // sends every keyframe, and a malformed message any id).
  std::size_t good = 0, bad = 0, unknown = 0;
  for (std::size_t i = 0; i < msg->ids.size(); ++i) {
    const auto known = keyframe_T_W_C_.find(msg->ids[i]);
    if (known == keyframe_T_W_C_.end()) {
      ++unknown;
      continue;
    }
    common::Transform T;
    std::string why;
    if (ros_conv::transformFromPose(msg->poses[i], &T, &why)) {
      known->second = T;
      ++good;
    } else {
      ++bad;
    }
  }
  if (unknown > 0) {
    AMVS_INFO_STREAM_THROTTLE(config_.warn_period_s,
                              "volumetric_node: ignored " << unknown
                                                          << " pose(s) of keyframes without a "
                                                             "depth map here");
  }
  if (bad > 0) {
    AMVS_WARN_STREAM_THROTTLE(config_.warn_period_s,
                              "volumetric_node: skipped " << bad << " invalid keyframe poses");
  }
  if (!msg->loop_closure) return;  // only loop closures re-initialise (PAPER.md IV.D)
  if (good == 0) {
    ++rejected_pose_msgs_;
    AMVS_WARN_STREAM_THROTTLE(config_.warn_period_s,
                              "volumetric_node: loop closure without a valid pose ignored ("
                                  << rejected_pose_msgs_ << " rejected so far)");
    return;
  }
  // surfel_node deforms its surfels on the same message and then publishes them: the next
  // surfel clouds received carry the deformation.
  reinit_clouds_left_ = config_.reinit_clouds;
  ROS_INFO_STREAM("volumetric_node: loop closure ("
                  << good << " poses): re-initialising on the next " << config_.reinit_clouds
                  << " surfel cloud(s)");
}

void VolumetricServer::surfelsCallback(const sensor_msgs::PointCloud2ConstPtr& msg) {
  std::vector<Eigen::Vector3d> points;
  std::string why;
  if (!surfelPositions(*msg, &points, &why)) {
    ++rejected_surfel_msgs_;
    AMVS_WARN_STREAM_THROTTLE(config_.warn_period_s, "volumetric_node: rejected surfels: "
                                                         << why << " (" << rejected_surfel_msgs_
                                                         << " rejected so far)");
    return;
  }
  surfel_points_W_ = std::move(points);
  surfels_stamp_ = msg->header.stamp;
  if (reinit_clouds_left_ > 0) {
    --reinit_clouds_left_;
    reinitialize();
  }
}

void VolumetricServer::reinitialize() {
  std::vector<common::Transform> poses;
  poses.reserve(keyframe_T_W_C_.size());
  for (const auto& kv : keyframe_T_W_C_) poses.push_back(kv.second);
  volumetric::ReinitStats st;
  try {
    st = map_->reinitialize(surfel_points_W_, poses, last_camera_);
  } catch (const std::exception& e) {
    ROS_ERROR_STREAM("volumetric_node: re-initialisation failed: " << e.what());
    return;
  }
  ++reinits_;
  ROS_INFO_STREAM("volumetric_node: re-initialised from "
                  << st.points_used << " surfels (" << st.occupied_voxels
                  << " occupied voxels) and " << st.poses_used << " poses: " << st.rays
                  << " coarse rays (" << st.rays_blocked << " blocked), " << st.free_voxels
                  << " free voxels, " << st.ms << " ms");
  publish(surfels_stamp_);
}

bool VolumetricServer::save(SaveModel::Request& req, SaveModel::Response& res) {
  std::string why;
  if (req.path.empty()) {
    res.success = false;
    res.message = "empty path";
  } else if (map_->writeFile(req.path, &why)) {
    res.success = true;
    std::ostringstream os;
    os << "wrote " << map_->numLeafNodes() << " leaves to " << req.path;
    res.message = os.str();
    ROS_INFO_STREAM("volumetric_node: " << res.message);
  } else {
    res.success = false;
    res.message = why;
    ROS_WARN_STREAM("volumetric_node: octomap/save failed: " << why);
  }
  return true;  // the outcome is in the response
}

void VolumetricServer::publish(const ros::Time& stamp) {
  published_stamp_ = stamp;
  binary_pub_.publish(volumetric_ros::toOctomapMsg(*map_, mapHeader()));
  if (config_.publish_occupied && occupied_pub_.getNumSubscribers() > 0) {
    occupied_pub_.publish(occupiedCloud());
  }
  if (config_.publish_frontiers && frontiers_pub_.getNumSubscribers() > 0) {
    frontiers_pub_.publish(frontierMarkers());
  }
}

std_msgs::Header VolumetricServer::mapHeader() const {
  std_msgs::Header header;
  header.stamp = published_stamp_;
  header.frame_id = config_.world_frame;
  return header;
}

sensor_msgs::PointCloud2 VolumetricServer::occupiedCloud() const {
  return ros_conv::cloudFromPoints(map_->occupiedVoxels(false), mapHeader());
}

visualization_msgs::MarkerArray VolumetricServer::frontierMarkers() {
  const std_msgs::Header header = mapHeader();
  const std::vector<volumetric::FrontierCluster> clusters = map_->frontierClusters();
  visualization_msgs::MarkerArray array;
  visualization_msgs::Marker clear;
  clear.header = header;
  clear.ns = "frontiers";
  clear.action = visualization_msgs::Marker::DELETEALL;
  array.markers.push_back(clear);
  const double s = config_.map.resolution_m;
  for (std::size_t i = 0; i < clusters.size(); ++i) {
    visualization_msgs::Marker mk;
    mk.header = header;
    mk.ns = "frontiers";
    mk.id = static_cast<int>(i);
    mk.type = visualization_msgs::Marker::CUBE_LIST;
    mk.action = visualization_msgs::Marker::ADD;
    mk.pose.orientation.w = 1.0;
    mk.scale.x = mk.scale.y = mk.scale.z = s;
    mk.color = colour(i, config_.marker_alpha);
    mk.points.reserve(clusters[i].voxels_W.size());
    for (const Eigen::Vector3d& p : clusters[i].voxels_W) {
      geometry_msgs::Point q;
      q.x = p.x();
      q.y = p.y();
      q.z = p.z();
      mk.points.push_back(q);
    }
    array.markers.push_back(mk);
  }
  last_marker_count_ = clusters.size();
  return array;
}

}  // namespace active_mvs
