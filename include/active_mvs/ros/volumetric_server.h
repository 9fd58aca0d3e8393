/// \file
/// VolumetricServer: volumetric_node, the volumetric map M of PAPER.md (sections III, IV.D,
/// V.A) as a ROS node around volumetric::VolumetricMap.
///
/// Subscribes: `depth/depth_map` (DepthMap: integrated), `slam/keyframe_poses` (KeyframePoses:
///             the latest keyframe poses; on loop_closure the map is re-initialised from
///             the next reinit_clouds surfel clouds),
///             `surfel/surfels` (PointCloud2 with x y z ...: the latest is kept).
/// Publishes:  `octomap/binary` (Octomap, latched, after every change), `octomap/occupied`
///             (PointCloud2 of occupied voxel centres, when subscribed), `octomap/frontiers`
///             (MarkerArray, one CUBE_LIST per frontier cluster, when subscribed),
///             `volumetric/ack` (std_msgs/UInt32, the keyframe id of each integrated depth
///             map: the lockstep gate of ground-truth depth missions).
/// Services:   `octomap/save` (SaveModel: writes the map as an OctoMap .bt file).
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <ros/ros.h>
#include <sensor_msgs/PointCloud2.h>
#include <std_msgs/Header.h>
#include <std_msgs/UInt32.h>
#include <visualization_msgs/MarkerArray.h>

#include "active_mvs/DepthMap.h"
#include "active_mvs/KeyframePoses.h"
#include "active_mvs/Octomap.h"
#include "active_mvs/SaveModel.h"
#include "active_mvs/ros/checkpoint.h"
#include "active_mvs/volumetric/volumetric_map.h"

namespace active_mvs {

/// Octomap messages <-> VolumetricMap, for volumetric_node and its clients (the planner).
namespace volumetric_ros {

/// The map as an Octomap message (binary = true, id = "OcTree", OcTree::writeBinaryData).
Octomap toOctomapMsg(const volumetric::VolumetricMap& map, const std_msgs::Header& header);

/// Loads an Octomap message into *map (whose Config gives the box and the sensor model):
/// false with the reason for a non-binary message, an id other than "OcTree", a resolution
/// other than the map's, or corrupt data; *map is unchanged then.
bool fromOctomapMsg(const Octomap& msg, volumetric::VolumetricMap* map, std::string* why);

}  // namespace volumetric_ros

/// The volumetric node. Single-threaded (callbacks on the global queue).
class VolumetricServer {
 public:
  struct Config {
    volumetric::VolumetricMap::Config map;
    std::string world_frame = "world";
    double warn_period_s = 5.0;     ///< throttle of the bad-input warnings
    double marker_alpha = 0.8;      ///< frontier marker opacity
    bool publish_occupied = true;   ///< octomap/occupied (only built when subscribed)
    bool publish_frontiers = true;  ///< octomap/frontiers (only built when subscribed)
    int log_every_n = 20;           ///< INFO line every n integrated depth maps
    /// After a loop closure, re-initialise from each of the next n surfel clouds received
    /// (2: the first may have left surfel_node before it processed the loop closure).
    int reinit_clouds = 2;
    /// Checkpoint (issue 15): the octree with its probabilities is written here every
    /// checkpoint_interval_s of sim time (stamps of the integrated depth maps) and restored
    /// when the node starts and the file exists. Empty: none.
    std::string checkpoint_path;
    double checkpoint_interval_s = 30.0;
    bool isValid(std::string* why) const;
  };

  /// Loads and checks the parameters (logs the effective values); on an invalid value logs
  /// the field and throws std::invalid_argument.
  VolumetricServer(const ros::NodeHandle& nh, const ros::NodeHandle& nh_private);

  const Config& config() const { return config_; }
  const volumetric::VolumetricMap& map() const { return *map_; }

 private:
  void depthCallback(const DepthMapConstPtr& msg);
  /// depth/skipped (ground-truth depth mode): keyframes depth_node has no depth map for.
  void skippedCallback(const std_msgs::UInt32ConstPtr& msg);
  /// Publishes volumetric/ack for one keyframe (integrated, rejected or skipped upstream).
  void acknowledge(std::uint32_t keyframe_id);
  void posesCallback(const KeyframePosesConstPtr& msg);
  void surfelsCallback(const sensor_msgs::PointCloud2ConstPtr& msg);
  void reinitialize();
  void restoreCheckpoint();
  void maybeCheckpoint(const ros::Time& stamp);
  bool save(SaveModel::Request& req, SaveModel::Response& res);
  /// octomap/binary, and octomap/occupied and octomap/frontiers where subscribed, stamped
  /// stamp. A subscriber that connects later is sent the last two at once.
  void publish(const ros::Time& stamp);
  std_msgs::Header mapHeader() const;  ///< the world frame, the stamp of the last publish()
  sensor_msgs::PointCloud2 occupiedCloud() const;     ///< occupied voxel centres (world, m)
  visualization_msgs::MarkerArray frontierMarkers();  ///< DELETEALL, then a cube list per cluster

  ros::NodeHandle nh_, nh_private_;
  Config config_;
  std::unique_ptr<volumetric::VolumetricMap> map_;
  ros::Subscriber depth_sub_, skipped_sub_, poses_sub_, surfels_sub_;
  ros::Publisher binary_pub_, occupied_pub_, frontiers_pub_, ack_pub_;
  /// Latched once at start (the pid): the lockstep gate learns of a respawn (issue 15).
  ros::Publisher started_pub_;
  ros::ServiceServer save_srv_;

  common::PinholeCamera last_camera_;             ///< of the latest depth map (re-init view)
  std::vector<Eigen::Vector3d> surfel_points_W_;  ///< latest surfel positions
  ros::Time surfels_stamp_;
  /// Latest pose of every keyframe integrated (its depth map's, then keyframe pose updates);
  /// one entry per depth map integrated, poses of other ids are not kept.
  std::map<std::uint32_t, common::Transform> keyframe_T_W_C_;
  int reinit_clouds_left_ = 0;  ///< surfel clouds still to re-initialise from

  std::uint64_t integrated_ = 0;
  std::uint64_t rejected_depth_maps_ = 0;
  std::uint64_t rejected_pose_msgs_ = 0;
  std::uint64_t rejected_surfel_msgs_ = 0;
  std::uint64_t reinits_ = 0;
  std::size_t last_marker_count_ = 0;
  ros::Time published_stamp_;  ///< of the last publish()
  ros_checkpoint::Checkpoint checkpoint_;
};

}  // namespace active_mvs
