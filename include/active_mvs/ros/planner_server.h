/// \file
/// PlannerServer: planner_node. Four modes (PlannerMode):
/// - `circular`: the paper's Circular baseline (planning::CircularPlanner): once the
///   pipeline runs, it sends the rings around the exploration box as one
///   command/trajectory, follows the vehicle along it on slam/pose and says "done" at the end.
/// - `ours`: the paper's planner, part 1 (planning::ExplorationPlanner, docs/planner.md): a
///   turn on the spot to see around the start, then the online loop of Algorithm 1 on the
///   latest octomap/binary: GTSP coverage tour of the frontier clusters, q_NBV, an OMPL path
///   to it, re-planned every theta_time of flight and globally when q_NBV is reached, its
///   cluster seen or the path blocked; done when no reachable, viewable frontier cluster is
///   left, then hover or return to the start. Part 2 (planning::LocalPlanner, with
///   `ours/inspection/enabled`): every theta_time on the way to q_NBV, an inspection path
///   through reference views of the low-confidence target surfaces (rebuilt from the surfels
///   in a background thread, SurfaceWorker), its segments refined for MVS by CMA-ES, and the
///   reference views with their targets on planner/view_targets for depth_node's sources.
/// - `nbv` and `subcov`: the paper's explore-then-exploit baselines (issue 12,
///   planning/baseline_planners.h; planner_server_baselines.cpp): the circular path first (the
///   initial scan, flown with the camera pitched as the mission sets it, 20 degrees in the
///   paper), then NBV flies one next best view at a time on the updated model, Sub-Cov one
///   budgeted coverage tour of the coarse model, each view captured as a short sideways pass.
///
/// Subscribes: `slam/pose` (PoseStamped, T_world_camera), `octomap/binary` (Octomap, ours),
///             `surfel/surfels` (PointCloud2, ours with inspection: subscribed only while a
///             rebuild is due, every ours/surface/period_s; the topic is latched).
/// Publishes:  `command/trajectory` (MultiDOFJointTrajectory), `planner/status`
///             (MissionStatus, latched: the STATE_ constants), `planner/markers` (MarkerArray:
///             clusters, views, the tour, the path; targets, reference views and the local
///             path; ours), `planner/view_targets` (ViewTargets, latched; ours).
#pragma once

#include <deque>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include <geometry_msgs/PoseStamped.h>
#include <ros/ros.h>
#include <sensor_msgs/PointCloud2.h>
#include <trajectory_msgs/MultiDOFJointTrajectory.h>
#include <visualization_msgs/MarkerArray.h>

#include "active_mvs/Octomap.h"
#include "active_mvs/planning/baseline_planners.h"
#include "active_mvs/planning/circular_planner.h"
#include "active_mvs/planning/exploration_planner.h"
#include "active_mvs/planning/local_planner.h"
#include "active_mvs/planning/target_surface.h"
#include "active_mvs/ros/surface_worker.h"
#include "active_mvs/volumetric/volumetric_map.h"

namespace active_mvs {

/// The planners planner_node runs.
enum class PlannerMode { kCircular, kOurs, kNbv, kSubCov };
/// "circular", "ours", "nbv", "subcov".
const char* toString(PlannerMode mode);
/// The mode named `name`; false (and *why lists the known names) for any other.
bool plannerModeFromString(const std::string& name, PlannerMode* mode, std::string* why);

/// The planner's state on planner/status (the MissionStatus STATE_ constants).
enum class PlannerState { kWaiting, kFlying, kExploring, kInspecting, kDone, kFailed };
const char* toString(PlannerState state);

class PlannerServer {
 public:
  struct Config {
    std::string mode = "circular";
    /// The exploration box (the scene's bounding_box, world frame). No default: unset (NaN)
    /// until the scene or ~bounding_box gives it.
    Eigen::Vector3d box_min_W = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
    Eigen::Vector3d box_max_W = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
    double start_delay_s = 2.0;      ///< sim s after the first pose before the first command
    double goal_tolerance_m = 0.6;   ///< done within this of the last waypoint (camera position)
    double progress_window_m = 2.5;  ///< a waypoint counts as passed this close
    double status_rate_hz = 1.0;
    std::string world_frame = "world";
    planning::CircularPlanner::Config circular;

    // Mode `ours`.
    planning::ExplorationPlanner::Config exploration;
    /// The volumetric map the planner decodes octomap/binary into (the volumetric node's
    /// resolution and sensor model; the box is box_min/max).
    volumetric::VolumetricMap::Config map;
    /// Frontier clusters for planning are no wider than this (overrides the map's).
    double cluster_extent_m = 8.0;
    double loop_period_s = 0.5;  ///< sim s between checks of the loop
    double map_period_s = 1.0;   ///< decode octomap/binary at most this often (sim s)
    /// At a reached view, wait (at most this long, sim s) until the map holds the depth map
    /// of a keyframe taken there (the map's stamp is its newest depth map's keyframe stamp)
    /// before the next global step: MVS publishes a reference only after its sources, so a
    /// step on the map of the moment plans again for what the vehicle has just looked at.
    double max_map_wait_s = 15.0;
    /// At a reached view, while the map is awaited, fly this far sideways at the view's
    /// heading (planning::PathPlanner::sidePass, toward the next view of the tour): the
    /// keyframes after the view are its depth filter's sources, and a hold gives them no
    /// baseline. 0: hold still.
    double view_pass_m = 2.0;
    /// At a reached view, while the map is awaited, fly on (after the view's pass) toward the
    /// next view of the current tour, on a path free in the map of the moment, instead of
    /// hovering; the global step still waits for the map and then plans from where the
    /// vehicle is. With REMODE the wait is 5-15 s a view (10 s on average in the church
    /// flight of 2026-12-22: 10 of its 26 minutes).
    bool fly_on_while_waiting = true;
    /// Sides of the look-around polygon before exploring (planning::lookAroundPolygon; 0: none).
    int initial_turn_steps = 4;
    /// Radius of its corners' circle: MVS needs baselines across the view.
    double initial_circle_radius_m = 2.0;
    /// Done only once this share of the box is known; before, "nothing left" repeats the
    /// look-around (at most max_look_arounds times in all; then failed).
    double min_explored_fraction = 0.01;
    int max_look_arounds = 3;
    bool return_home = false;  ///< after done, fly back to the start (else hover)
    /// Checkpoint (issue 15): `ours` writes its start pose here once the look-around is
    /// done; a respawned planner that finds the file resumes from the map at once (no second
    /// look-around, the start kept for return_home). Empty: none.
    std::string checkpoint_path;
    /// Done only after this many consecutive global steps found nothing to explore, at least
    /// loop_period_s apart (one map update can hide a frontier for a moment).
    int done_confirmations = 2;
    /// Part 2: inspection of low-confidence surfaces and CMA-ES segments (false: part 1,
    /// exploration only).
    bool inspect = true;
    /// Sim s between rebuilds of the tentative surface (a rebuild starts only when the
    /// last one has finished).
    double surface_period_s = 10.0;
    planning::TargetSurfaceExtractor::Config surface;
    /// Its camera, clearance, paths and motion limits are the exploration's.
    planning::LocalPlanner::Config local;

    // Modes nbv and subcov (the scan is `circular`; camera, clearance, paths, motion and the
    // tentative surface are those of `ours`).
    double baseline_sample_spacing_m = 1.0;  ///< surface samples of the model, one per cell
    double capture_length_m = 2.0;           ///< the sideways pass at each view
    /// A leg (path + pass) not done within factor x its travel time + margin is given up.
    double leg_timeout_factor = 2.0;
    double leg_timeout_margin_s = 30.0;
    planning::NbvPlanner::Config nbv;
    int nbv_max_iterations = 30;
    planning::SubCovPlanner::Config subcov;
    bool isValid(std::string* why) const;
  };

  /// Loads and checks the parameters; throws std::invalid_argument naming a bad one.
  PlannerServer(const ros::NodeHandle& nh, const ros::NodeHandle& nh_private);

 private:
  void poseCallback(const geometry_msgs::PoseStampedConstPtr& msg);
  void octomapCallback(const OctomapConstPtr& msg);
  void statusTimer(const ros::TimerEvent&);
  void loopTimer(const ros::TimerEvent&);
  void publishStatus();
  bool planAndSend(const Eigen::Vector3d& p_W);  // circular
  void circularProgress(const Eigen::Vector3d& p_W, const ros::Time& stamp);

  // Mode ours.
  bool updateMap();
  void runLoop();
  void globalStep(planning::ReplanReason reason);
  void sendWaypoints(const std::vector<planning::ViewPose>& waypoints);
  void hover();
  void finish(const std::string& why);
  void setState(PlannerState state, const std::string& message);
  void publishMarkers(const planning::GlobalPlan& plan);
  void publishLocalMarkers(const planning::LocalPlan* plan);
  void publishAllMarkers();
  // Part 2.
  void surfaceTimer(const ros::TimerEvent&);
  void surfelsCallback(const sensor_msgs::PointCloud2ConstPtr& msg);
  /// Algorithm 1 lines 7-11 at a periodic re-plan; false: keep the global path.
  bool localStep(const planning::ViewPose& q, const ros::Time& now);
  void publishViewTargets(const std::vector<planning::ReferenceView>& refs);
  /// Back on the global path: the refs of the local plan are dropped.
  void endLocalPlan();

  // Modes nbv and subcov (planner_server_baselines.cpp).
  enum class BaselinePhase { kScan, kModel, kFly };
  bool isBaseline() const { return mode_ == PlannerMode::kNbv || mode_ == PlannerMode::kSubCov; }
  void setUpBaseline();
  void baselineLoop();
  /// The scan (circular path) is flown: wait for its depth, then build the coarse model.
  void scanDone(const ros::Time& stamp);
  void requestSurface();
  void planOnModel(const std::vector<planning::ModelSample>& samples);
  /// Path to the capture pass of `view` and the pass itself; false when no path.
  bool flyToView(const planning::ViewPose& view, std::string* why);
  bool flyNextTourView();
  void legDone(bool given_up);
  void finishBaseline(PlannerState state, const std::string& why);
  void notePastView(const planning::ViewPose& q);
  void publishBaselineMarkers(const std::vector<planning::ViewPose>& views);
  BaselinePhase phase_ = BaselinePhase::kScan;
  std::unique_ptr<planning::PathPlanner> paths_;
  std::unique_ptr<planning::NbvPlanner> nbv_;
  std::unique_ptr<planning::SubCovPlanner> subcov_;
  std::vector<planning::ViewPose> past_views_, visited_, tour_;
  std::size_t tour_next_ = 0;
  planning::ViewPose leg_view_;
  std::vector<Eigen::Vector3d> leg_path_W_;
  Eigen::Vector3d leg_goal_W_ = Eigen::Vector3d::Zero();
  ros::Time leg_deadline_, model_stamp_, surface_asked_at_;
  bool surface_asked_ = false;
  int nbv_iterations_ = 0, surface_attempts_ = 0;
  std::uint64_t views_flown_ = 0, views_given_up_ = 0, views_no_path_ = 0, leg_replans_ = 0;
  std::vector<double> planning_times_s_;

  ros::NodeHandle nh_, nh_private_;
  Config config_;
  PlannerMode mode_ = PlannerMode::kCircular;
  ros::Subscriber pose_sub_, octomap_sub_;
  ros::Publisher trajectory_pub_, status_pub_, markers_pub_;
  /// planner/ack (PlannerAck): after every slam/pose, its stamp and trajectories_sent_, for
  /// the simulator's lockstep with the planner; stamp 0 from ready_timer_ until the first
  /// pose, once slam/pose has a publisher.
  ros::Publisher ack_pub_;
  /// Latched once at start (the pid): the simulator's planner gate learns of a respawn.
  ros::Publisher started_pub_;
  ros::WallTimer ready_timer_;
  std::uint32_t trajectories_sent_ = 0;
  void publishAck(const ros::Time& stamp);
  /// The body of poseCallback for a valid pose.
  void handlePose(const common::Transform& T_W_C, const ros::Time& stamp);
  /// Publishes a command/trajectory message and counts it.
  void publishTrajectory(const trajectory_msgs::MultiDOFJointTrajectory& msg);
  ros::Timer status_timer_, loop_timer_;

  PlannerState state_ = PlannerState::kWaiting;
  std::string message_;
  std::vector<planning::ViewPose> path_;
  double path_length_m_ = 0.0;
  std::size_t progress_ = 0;  ///< index of the last waypoint passed
  bool have_first_pose_ = false;
  ros::Time first_pose_stamp_, command_stamp_, last_stamp_, done_stamp_;
  Eigen::Vector3d last_p_W_ = Eigen::Vector3d::Zero();
  double last_yaw_rad_ = 0.0;
  std::uint64_t rejected_poses_ = 0;

  // Mode ours.
  std::unique_ptr<planning::ExplorationPlanner> explorer_;
  std::unique_ptr<volumetric::VolumetricMap> map_;
  OctomapConstPtr pending_map_;
  ros::Time map_decoded_at_;
  bool map_ready_ = false;
  bool map_fresh_ = false;  ///< decoded since the last observation
  /// The newest keyframe stamp in the decoded map (octomap/binary's header stamp).
  ros::Time map_stamp_;
  /// Poses of the last minute by stamp: where the vehicle was when the map's newest depth
  /// map was taken (what counts as a look at the frontier in observe()).
  std::deque<std::pair<ros::Time, planning::ViewPose>> pose_history_;
  planning::ViewPose poseAt(const ros::Time& stamp) const;
  /// Starts a wait for map_stamp_ >= now, after which runLoop takes the global step for
  /// reason; false (no wait) when the map is that fresh already or waits are off.
  bool awaitMap(const ros::Time& now, planning::ReplanReason reason);
  /// At a reached view q, while the map is awaited: its sideways pass (config view_pass_m),
  /// then (fly_on_while_waiting) on to next, the tour's next view, when a path to it is free.
  void flyWhileAwaiting(const planning::ViewPose& q, const planning::ViewPose* next);
  bool awaiting_map_ = false;  ///< at a reached view, waiting for map_stamp_ >= reached_stamp_
  planning::ReplanReason awaited_reason_ = planning::ReplanReason::kReached;
  ros::Time reached_stamp_;
  std::uint64_t map_waits_ = 0, map_wait_timeouts_ = 0;
  std::uint64_t view_passes_ = 0, view_passes_blocked_ = 0, flights_on_ = 0;
  std::uint64_t rejected_maps_ = 0;
  Eigen::Vector3d start_p_W_ = Eigen::Vector3d::Zero();
  double start_yaw_rad_ = 0.0;
  ros::Time turn_end_;
  bool turning_ = false;
  bool resumed_ = false;  ///< the checkpoint said the look-around was done before a respawn
  int look_arounds_ = 0;
  /// The start pose from the checkpoint of a planner that ran before this one (true: found).
  bool readStartCheckpoint();
  void writeStartCheckpoint();
  void startLookAround(const ros::Time& now, const std::string& why);
  int nothing_left_count_ = 0;
  std::uint64_t global_steps_ = 0, path_replans_ = 0, failed_steps_ = 0;
  double flown_m_ = 0.0;
  // Part 2.
  std::unique_ptr<planning::LocalPlanner> local_;
  std::unique_ptr<SurfaceWorker> surface_worker_;
  ros::Subscriber surfels_sub_;
  ros::Timer surface_timer_;
  ros::Publisher view_targets_pub_;
  std::uint64_t surface_serial_ = 0;
  std::vector<planning::InspectionTarget> targets_;
  bool local_active_ = false;
  double last_local_step_s_ = -1.0;  ///< sim s of the last local step (-1: none yet)
  std::uint64_t local_plans_ = 0, local_fallbacks_ = 0, surface_failures_ = 0, refs_passed_ = 0;
  visualization_msgs::MarkerArray global_markers_, local_markers_;
  bool have_flown_p_ = false;
  Eigen::Vector3d flown_last_p_W_ = Eigen::Vector3d::Zero();
};

}  // namespace active_mvs
