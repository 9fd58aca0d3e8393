/// \file
/// SurfelServer: surfel_node, the surface model F of PAPER.md section IV.C-D as a ROS node
/// around surfel::SurfelMap.
///
/// Subscribes: `depth/depth_map` (DepthMap), `slam/keyframe_poses` (KeyframePoses).
/// Publishes:  `surfel/surfels` (sensor_msgs/PointCloud2, latched, frame world, float32 fields
///             x y z normal_x normal_y normal_z rgb radius weight; rgb packed as in PCL),
///             after a fusion or a pose update, at most every publish_period_s;
///             `surfel/received` (std_msgs/UInt32, latched): how many depth maps it has
///             handled, fused or rejected, after each one (the mission waits for depth_node's
///             total before it saves).
/// Service:    `surfel/save_model` (SaveModel): writes the model as PLY (surfel/ply_io.h).
#pragma once

#include <cstdint>
#include <limits>
#include <memory>
#include <string>

#include <Eigen/Core>
#include <ros/ros.h>

#include "active_mvs/DepthMap.h"
#include "active_mvs/KeyframePoses.h"
#include "active_mvs/SaveModel.h"
#include "active_mvs/ros/checkpoint.h"
#include "active_mvs/surfel/surfel_map.h"

namespace active_mvs {

/// The surfel node. Single-threaded (callbacks run in the one spinner).
class SurfelServer {
 public:
  struct Config {
    surfel::SurfelMap::Config map;
    std::string world_frame = "world";
    double publish_period_s = 1.0;    ///< wall-clock throttle of surfel/surfels (0: every change)
    double publish_min_weight = 0.0;  ///< surfels lighter than this are not published
    double warn_period_s = 5.0;       ///< throttle of the bad-input warnings
    /// Checkpoint (issue 15): the whole map is written here every checkpoint_interval_s of
    /// sim time (stamps of the fused depth maps), and restored from it when the node starts
    /// and the file exists (a respawned node goes on where its last checkpoint left off).
    /// Empty: no checkpoints.
    std::string checkpoint_path;
    double checkpoint_interval_s = 30.0;
    /// The exploration box (~scene/bounding_box, or ~bbox; world frame): a depth map whose
    /// camera lies outside it is rejected (the vehicle flies inside the box; a corrupt pose
    /// 10,000 km away would put surfels there). Unset (NaN) when neither is given: no check.
    Eigen::Vector3d box_min_W = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
    Eigen::Vector3d box_max_W = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
    bool hasBox() const { return box_min_W.allFinite() && box_max_W.allFinite(); }
    bool isValid(std::string* why) const;
  };

  /// Loads and checks the parameters (logs the effective values); on an invalid value logs
  /// the field and throws std::invalid_argument.
  SurfelServer(const ros::NodeHandle& nh, const ros::NodeHandle& nh_private);

  const Config& config() const { return config_; }
  const surfel::SurfelMap& map() const { return *map_; }

 private:
  void depthCallback(const DepthMapConstPtr& msg);
  void fuseDepth(const DepthMap& msg);
  void posesCallback(const KeyframePosesConstPtr& msg);
  bool saveModel(SaveModel::Request& req, SaveModel::Response& res);
  void timerCallback(const ros::WallTimerEvent&);
  void maybePublish();
  void publish();
  void restoreCheckpoint();
  void maybeCheckpoint(const ros::Time& stamp);

  ros::NodeHandle nh_, nh_private_;
  Config config_;
  std::unique_ptr<surfel::SurfelMap> map_;
  ros::Subscriber depth_sub_, poses_sub_;
  ros::Publisher cloud_pub_;
  ros::ServiceServer save_srv_;
  ros::WallTimer publish_timer_;
  ros::WallTime last_publish_;
  ros::Time last_stamp_;
  ros_checkpoint::Checkpoint checkpoint_;
  bool dirty_ = false;
  std::uint64_t fused_maps_ = 0;
  std::uint32_t received_maps_ = 0;
  ros::Publisher received_pub_;
  std::uint64_t bad_depth_maps_ = 0;
  std::uint64_t bad_poses_ = 0;
  std::uint64_t published_ = 0;
};

}  // namespace active_mvs
