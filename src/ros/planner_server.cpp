#include "active_mvs/ros/planner_server.h"

#include <cmath>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include <trajectory_msgs/MultiDOFJointTrajectory.h>
#include <visualization_msgs/MarkerArray.h>
#include <Eigen/Geometry>

#include "active_mvs/MissionStatus.h"
#include "active_mvs/PlannerAck.h"
#include "active_mvs/ViewTargets.h"
#include "active_mvs/common/atomic_file.h"
#include "active_mvs/common/validation.h"
#include "active_mvs/ros/checkpoint.h"
#include "active_mvs/ros/conversions.h"
#include "active_mvs/ros/log_throttle.h"
#include "active_mvs/ros/ros_params.h"
#include "active_mvs/ros/trajectory_conversions.h"
#include "active_mvs/ros/volumetric_server.h"

namespace active_mvs {

namespace {

struct ModeName {
  PlannerMode mode;
  const char* name;
};
const ModeName kModes[] = {{PlannerMode::kCircular, "circular"},
                           {PlannerMode::kOurs, "ours"},
                           {PlannerMode::kNbv, "nbv"},
                           {PlannerMode::kSubCov, "subcov"}};

// The MissionStatus constants, one per state.
const std::string& stateName(PlannerState s) {
  static const std::string names[] = {
      MissionStatus::STATE_WAITING,    MissionStatus::STATE_FLYING, MissionStatus::STATE_EXPLORING,
      MissionStatus::STATE_INSPECTING, MissionStatus::STATE_DONE,   MissionStatus::STATE_FAILED};
  return names[static_cast<int>(s)];
}

// Yaw of the body from a camera pose: the heading of the optical axis (the pitch is the
// rig's, about the body's y axis, so it does not change the heading).
double yawOfCamera(const common::Transform& T_W_C) {
  const Eigen::Vector3d z = T_W_C.linear().col(2);
  const Eigen::Vector3d x = T_W_C.linear().col(0);
  // Looking (nearly) straight down, use the image's right axis: body y = -optical x.
  if (z.head<2>().norm() < 1e-3) return std::atan2(x.x(), -x.y());
  return std::atan2(z.y(), z.x());
}

// The command/trajectory message of path[first..] (ros_conv holds the format).
trajectory_msgs::MultiDOFJointTrajectory trajectoryMsg(const std::vector<planning::ViewPose>& path,
                                                       std::size_t first, const std::string& frame,
                                                       const ros::Time& stamp) {
  std_msgs::Header header;
  header.stamp = stamp;
  header.frame_id = frame;
  return ros_conv::trajectoryFromViewPoses(path, first, header);
}

// One marker of planner/markers (id 0 of its namespace).
visualization_msgs::Marker marker(const std_msgs::Header& header, const std::string& ns, int type,
                                  double scale, float r, float g, float b) {
  visualization_msgs::Marker m;
  m.header = header;
  m.ns = ns;
  m.id = 0;
  m.type = type;
  m.action = visualization_msgs::Marker::ADD;
  m.pose.orientation.w = 1.0;
  m.scale.x = m.scale.y = m.scale.z = scale;
  m.color.r = r;
  m.color.g = g;
  m.color.b = b;
  m.color.a = 1.0f;
  return m;
}

geometry_msgs::Point point(const Eigen::Vector3d& p) {
  geometry_msgs::Point m;
  m.x = p.x();
  m.y = p.y();
  m.z = p.z();
  return m;
}

}  // namespace

const char* toString(PlannerMode mode) {
  for (const ModeName& m : kModes)
    if (m.mode == mode) return m.name;
  return "?";
}

bool plannerModeFromString(const std::string& name, PlannerMode* mode, std::string* why) {
  std::ostringstream known;
  for (const ModeName& m : kModes) {
    if (name == m.name) {
      *mode = m.mode;
      return true;
    }
    known << (known.tellp() == 0 ? "" : ", ") << m.name;
  }
  if (why != nullptr) *why = "mode \"" + name + "\" is not a planner; known: " + known.str();
  return false;
}

const char* toString(PlannerState state) { return stateName(state).c_str(); }

bool PlannerServer::Config::isValid(std::string* why) const {
  std::ostringstream err;
  std::string sub;
  PlannerMode m;
  if (!plannerModeFromString(mode, &m, &sub))
    err << sub;
  else if (!(start_delay_s >= 0.0))
    err << "start_delay_s must be >= 0";
  else if (!(goal_tolerance_m > 0.0))
    err << "goal_tolerance_m must be > 0";
  else if (!(progress_window_m > 0.0))
    err << "progress_window_m must be > 0";
  else if (!(status_rate_hz > 0.0 && status_rate_hz <= 100.0))
    err << "status_rate_hz must be in (0, 100]";
  else if (!circular.isValid(&sub))
    err << "circular/" << sub;
  else if (!exploration.isValid(&sub))
    err << "ours/" << sub;
  else if (box_min_W.array().isNaN().all() && box_max_W.array().isNaN().all())
    err << "bounding_box is not set";
  else if (!box_min_W.allFinite() || !box_max_W.allFinite() ||
           !(box_min_W.array() < box_max_W.array()).all())
    err << "bounding_box/min must be below bounding_box/max in x, y and z";
  else if (!map.isValid(&sub))
    err << "map/" << sub;
  else if (!(loop_period_s > 0.0 && loop_period_s <= 60.0))
    err << "ours/loop_period_s must be in (0, 60]";
  else if (!(map_period_s >= 0.0 && map_period_s <= 600.0))
    err << "ours/map_period_s must be in [0, 600]";
  else if (!(max_map_wait_s >= 0.0 && max_map_wait_s <= 600.0))
    err << "ours/max_map_wait_s must be in [0, 600]";
  else if (!(view_pass_m >= 0.0 && view_pass_m <= 10.0))
    err << "ours/view_pass_m must be in [0, 10]";
  else if (initial_turn_steps < 0 || initial_turn_steps > 64)
    err << "ours/initial_turn_steps must be in [0, 64]";
  else if (!(initial_circle_radius_m >= 0.0 && initial_circle_radius_m <= 5.0))
    err << "ours/initial_circle_radius_m must be in [0, 5]";
  else if (!(min_explored_fraction >= 0.0 && min_explored_fraction < 1.0))
    err << "ours/min_explored_fraction must be in [0, 1)";
  else if (max_look_arounds < 1)
    err << "ours/max_look_arounds must be >= 1";
  else if (done_confirmations < 1)
    err << "ours/done_confirmations must be >= 1";
  else if (!(surface_period_s > 0.0 && surface_period_s <= 3600.0))
    err << "ours/surface/period_s must be in (0, 3600]";
  else if (!surface.isValid(&sub))
    err << "ours/surface/" << sub;
  else if (!local.isValid(&sub))
    err << "ours/local/" << sub;
  else if (!(baseline_sample_spacing_m > 0.0 && baseline_sample_spacing_m <= 10.0))
    err << "baselines/sample_spacing_m must be in (0, 10]";
  else if (!(capture_length_m >= 0.0 && capture_length_m <= 20.0))
    err << "baselines/capture_length_m must be in [0, 20]";
  else if (!(leg_timeout_factor >= 1.0 && leg_timeout_margin_s >= 0.0))
    err << "baselines/leg_timeout_factor must be >= 1 and leg_timeout_margin_s >= 0";
  else if (!nbv.isValid(&sub))
    err << "nbv/" << sub;
  else if (nbv_max_iterations < 1)
    err << "nbv/max_iterations must be >= 1";
  else if (!subcov.isValid(&sub))
    err << "subcov/" << sub;
  if (err.tellp() == 0) return true;
  return common::invalid(why, err.str());
}

PlannerServer::PlannerServer(const ros::NodeHandle& nh, const ros::NodeHandle& nh_private)
    : nh_(nh), nh_private_(nh_private) {
  Config& c = config_;
  const ros::NodeHandle& p = nh_private_;
  auto& e = c.exploration;
  std::string box_source;
  try {
    ros_params::read(p, "mode", &c.mode);
    // The box from a scene YAML loaded under ~scene (mission.launch), or given directly.
    box_source = ros_params::readExplorationBox(p, "bounding_box", &c.box_min_W, &c.box_max_W);
    ros_params::read(p, "start_delay_s", &c.start_delay_s);
    ros_params::read(p, "checkpoint/path", &c.checkpoint_path);
    ros_params::read(p, "goal_tolerance_m", &c.goal_tolerance_m);
    ros_params::read(p, "progress_window_m", &c.progress_window_m);
    ros_params::read(p, "status_rate_hz", &c.status_rate_hz);
    ros_params::read(p, "world_frame", &c.world_frame);
    ros_params::read(p, "circular/margin_m", &c.circular.margin_m);
    ros_params::read(p, "circular/height_fractions", &c.circular.height_fractions);
    ros_params::read(p, "circular/squareness", &c.circular.squareness);
    ros_params::read(p, "circular/spacing_m", &c.circular.spacing_m);
    // The camera: its image and field of view, the rig's pitch, the map's range.
    int width = e.sampling.camera.camera.width(), height = e.sampling.camera.camera.height();
    double hfov_rad = e.sampling.camera.camera.horizontalFov();
    ros_params::read(p, "ours/camera/width_px", &width);
    ros_params::read(p, "ours/camera/height_px", &height);
    ros_params::readAngleDeg(p, "ours/camera/hfov_deg", &hfov_rad);
    if (width < 2 || height < 2 || !(hfov_rad > 0.0 && hfov_rad < M_PI))
      throw std::invalid_argument("parameter ~ours/camera: width/height_px >= 2, hfov in (0, 180)");
    e.sampling.camera.camera = common::PinholeCamera::fromHorizontalFov(width, height, hfov_rad);
    ros_params::readAngleDeg(p, "ours/camera/pitch_down_deg", &e.sampling.camera.pitch_down_rad);
    ros_params::read(p, "ours/camera/range_m", &e.sampling.camera.range_m);
    ros_params::read(p, "ours/camera/border_px", &e.sampling.camera.border_px);
    ros_params::read(p, "ours/clearance/radius_m", &e.sampling.clearance.radius_m);
    ros_params::read(p, "ours/clearance/min_altitude_m", &e.sampling.clearance.min_altitude_m);
    e.paths.clearance = e.sampling.clearance;
    ros_params::read(p, "ours/sampling/min_distance_m", &e.sampling.min_distance_m);
    ros_params::read(p, "ours/sampling/max_distance_m", &e.sampling.max_distance_m);
    ros_params::read(p, "ours/sampling/near_distance_m", &e.sampling.near_distance_m);
    ros_params::read(p, "ours/sampling/height_spread_m", &e.sampling.height_spread_m);
    ros_params::readAngleDeg(p, "ours/sampling/look_down_min_deg", &e.sampling.look_down_min_rad);
    ros_params::readAngleDeg(p, "ours/sampling/cone_half_angle_deg",
                             &e.sampling.cone_half_angle_rad);
    ros_params::read(p, "ours/sampling/cone_share", &e.sampling.cone_share);
    ros_params::read(p, "ours/sampling/candidates_per_cluster", &e.sampling.candidates_per_cluster);
    ros_params::read(p, "ours/sampling/min_seen_fraction", &e.sampling.min_seen_fraction);
    ros_params::read(p, "ours/sampling/max_views_per_cluster", &e.sampling.max_views_per_cluster);
    ros_params::read(p, "ours/sampling/max_checked_voxels", &e.sampling.max_checked_voxels);
    ros_params::read(p, "ours/paths/start_relax_radius_m", &e.paths.start_relax_radius_m);
    ros_params::read(p, "ours/paths/vehicle_radius_m", &e.paths.vehicle_radius_m);
    ros_params::read(p, "ours/paths/check_step_m", &e.paths.check_step_m);
    ros_params::read(p, "ours/paths/planning_time_s", &e.paths.planning_time_s);
    ros_params::read(p, "ours/paths/waypoint_spacing_m", &e.paths.waypoint_spacing_m);
    ros_params::read(p, "ours/motion/max_speed_m_s", &e.motion.max_speed_m_s);
    ros_params::read(p, "ours/motion/max_yaw_rate_rad_s", &e.motion.max_yaw_rate_rad_s);
    ros_params::readCount(p, "ours/min_cluster_voxels", &e.min_cluster_voxels, 1);
    ros_params::readCount(p, "ours/min_surface_voxels", &e.min_surface_voxels, 1);
    ros_params::read(p, "ours/gtsp_time_s", &e.gtsp_time_s);
    int gtsp_iterations = static_cast<int>(e.gtsp_iterations);
    ros_params::read(p, "ours/gtsp_iterations", &gtsp_iterations);
    e.gtsp_iterations = gtsp_iterations;
    ros_params::read(p, "ours/max_path_attempts", &e.max_path_attempts);
    ros_params::read(p, "ours/max_shared_views", &e.max_shared_views);
    ros_params::read(p, "ours/gain_points", &e.gain_points);
    ros_params::read(p, "ours/surface_distance_m", &e.surface_distance_m);
    ros_params::read(p, "ours/ground_band_m", &e.ground_band_m);
    ros_params::read(p, "ours/shared_checked_voxels", &e.shared_checked_voxels);
    ros_params::read(p, "ours/visit_radius_m", &e.visit_radius_m);
    ros_params::read(p, "ours/max_visits", &e.max_visits);
    ros_params::read(p, "ours/max_observations", &e.max_observations);
    ros_params::read(p, "ours/observe_min_move_m", &e.observe_min_move_m);
    ros_params::readAngleDeg(p, "ours/observe_min_turn_deg", &e.observe_min_turn_rad);
    ros_params::read(p, "ours/theta_time_s", &e.theta_time_s);
    ros_params::read(p, "ours/reach_tolerance_m", &e.reach_tolerance_m);
    ros_params::readAngleDeg(p, "ours/reach_tolerance_yaw_deg", &e.reach_tolerance_yaw_rad);
    ros_params::read(p, "ours/seen_share", &e.seen_share);
    ros_params::read(p, "ours/fixate_legs", &e.fixate_legs);
    ros_params::read(p, "ours/num_threads", &e.num_threads);
    int seed = static_cast<int>(e.seed);
    ros_params::read(p, "ours/seed", &seed);
    e.seed = static_cast<std::uint64_t>(seed);
    ros_params::read(p, "ours/cluster_extent_m", &c.cluster_extent_m);
    ros_params::read(p, "ours/loop_period_s", &c.loop_period_s);
    ros_params::read(p, "ours/map_period_s", &c.map_period_s);
    ros_params::read(p, "ours/max_map_wait_s", &c.max_map_wait_s);
    ros_params::read(p, "ours/view_pass_m", &c.view_pass_m);
    ros_params::read(p, "ours/fly_on_while_waiting", &c.fly_on_while_waiting);
    ros_params::read(p, "ours/initial_turn_steps", &c.initial_turn_steps);
    ros_params::read(p, "ours/initial_circle_radius_m", &c.initial_circle_radius_m);
    ros_params::read(p, "ours/min_explored_fraction", &c.min_explored_fraction);
    ros_params::read(p, "ours/max_look_arounds", &c.max_look_arounds);
    ros_params::read(p, "ours/return_home", &c.return_home);
    ros_params::read(p, "ours/done_confirmations", &c.done_confirmations);
    // Part 2: the inspection of low-confidence surfaces (PAPER.md V.B-V.D).
    auto& in = c.local.inspection;
    auto& opt = c.local.optimizer;
    auto& sf = c.surface;
    ros_params::read(p, "ours/inspection/enabled", &c.inspect);
    ros_params::read(p, "ours/inspection/min_distance_m", &in.min_distance_m);
    ros_params::read(p, "ours/inspection/max_distance_m", &in.max_distance_m);
    ros_params::readAngleDeg(p, "ours/inspection/max_incidence_deg", &in.max_incidence_rad);
    ros_params::read(p, "ours/inspection/candidates_per_target", &in.candidates_per_target);
    ros_params::read(p, "ours/inspection/max_views_per_target", &in.max_views_per_target);
    ros_params::read(p, "ours/inspection/gamma", &in.gamma);
    ros_params::read(p, "ours/inspection/max_targets", &in.max_targets);
    int local_gtsp_iterations = static_cast<int>(in.gtsp_iterations);
    ros_params::read(p, "ours/inspection/gtsp_iterations", &local_gtsp_iterations);
    in.gtsp_iterations = local_gtsp_iterations;
    ros_params::read(p, "ours/inspection/gtsp_time_s", &in.gtsp_time_s);
    ros_params::read(p, "ours/inspection/pass_tolerance_m", &c.local.pass_tolerance_m);
    ros_params::read(p, "ours/inspection/visit_radius_m", &c.local.visit_radius_m);
    ros_params::read(p, "ours/inspection/max_visits", &c.local.max_visits);
    ros_params::read(p, "ours/surface/period_s", &c.surface_period_s);
    ros_params::read(p, "ours/surface/downsample_voxel_m", &sf.downsample_voxel_m);
    ros_params::read(p, "ours/surface/poisson_cell_m", &sf.poisson_cell_m);
    ros_params::read(p, "ours/surface/max_poisson_depth", &sf.max_poisson_depth);
    ros_params::read(p, "ours/surface/poisson_tiles", &sf.poisson_tiles);
    ros_params::read(p, "ours/surface/poisson_point_weight", &sf.poisson_point_weight);
    ros_params::read(p, "ours/surface/poisson_samples_per_node", &sf.poisson_samples_per_node);
    ros_params::read(p, "ours/surface/trim_distance_m", &sf.trim_distance_m);
    ros_params::read(p, "ours/surface/sample_spacing_m", &sf.sample_spacing_m);
    ros_params::read(p, "ours/surface/neighbour_radius_m", &sf.neighbour_radius_m);
    ros_params::read(p, "ours/surface/cluster_radius_m", &sf.cluster_radius_m);
    ros_params::read(p, "ours/surface/cluster_normal_deg", &sf.cluster_normal_deg);
    ros_params::read(p, "ours/surface/min_cluster_points", &sf.min_cluster_points);
    ros_params::read(p, "ours/surface/theta_thr_conf", &sf.confidence_threshold);
    ros_params::read(p, "ours/surface/min_surfels", &sf.min_surfels);
    ros_params::read(p, "ours/trajectory/optimize", &c.local.optimize);
    ros_params::read(p, "ours/trajectory/control_points", &opt.control_points);
    ros_params::read(p, "ours/trajectory/sample_interval_s", &opt.sample_interval_s);
    ros_params::read(p, "ours/trajectory/gamma_prime", &opt.budget_factor);
    ros_params::read(p, "ours/trajectory/search_radius_m", &opt.search_radius_m);
    ros_params::read(p, "ours/trajectory/max_evaluations", &opt.max_evaluations);
    ros_params::read(p, "ours/trajectory/time_budget_s", &opt.time_budget_s);
    ros_params::read(p, "ours/trajectory/occlusion", &opt.occlusion);
    ros_params::read(p, "ours/trajectory/occlusion_margin_m", &opt.occlusion_margin_m);
    ros_params::readAngleDeg(p, "ours/trajectory/alpha0_deg", &opt.heuristics.alpha0_rad);
    ros_params::readAngleDeg(p, "ours/trajectory/sigma_prx_deg", &opt.heuristics.sigma_prx_rad);
    ros_params::readAngleDeg(p, "ours/trajectory/sigma_foc_deg", &opt.heuristics.sigma_foc_rad);
    // The volumetric node's map settings (mission.launch loads config/volumetric.yaml here).
    ros_params::read(p, "map/resolution_m", &c.map.resolution_m);
    ros_params::read(p, "map/prob_hit", &c.map.prob_hit);
    ros_params::read(p, "map/prob_miss", &c.map.prob_miss);
    ros_params::read(p, "map/clamping_min", &c.map.clamping_min);
    ros_params::read(p, "map/clamping_max", &c.map.clamping_max);
    ros_params::read(p, "map/occupancy_threshold", &c.map.occupancy_threshold);
    ros_params::read(p, "map/max_range_m", &c.map.max_range_m);
    ros_params::read(p, "map/frontiers/max_cluster_extent_m", &c.map.max_cluster_extent_m);
    ros_params::readCount(p, "map/frontiers/min_cluster_voxels", &c.map.min_cluster_voxels, 1);
    c.map.max_cluster_extent_m = c.cluster_extent_m;
    c.map.bbox.min_W = c.box_min_W;
    c.map.bbox.max_W = c.box_max_W;
    // One camera, clearance, path planner and motion model for both halves of the planner.
    in.camera = opt.camera = e.sampling.camera;
    in.paths = opt.paths = e.paths;
    in.motion = opt.motion = e.motion;
    in.seed = opt.seed = e.seed;
    sf.box_min_W = c.box_min_W;
    sf.box_max_W = c.box_max_W;
    // The baselines (issue 12): one candidate set for both.
    planning::ViewCandidates::Config cand;
    cand.camera = e.sampling.camera;
    cand.clearance = e.sampling.clearance;
    ros_params::read(p, "baselines/sample_spacing_m", &c.baseline_sample_spacing_m);
    ros_params::read(p, "baselines/capture_length_m", &c.capture_length_m);
    ros_params::read(p, "baselines/leg_timeout_factor", &c.leg_timeout_factor);
    ros_params::read(p, "baselines/leg_timeout_margin_s", &c.leg_timeout_margin_s);
    ros_params::read(p, "baselines/candidates/grid_spacing_m", &cand.grid_spacing_m);
    ros_params::read(p, "baselines/candidates/plane_spacing_m", &cand.plane_spacing_m);
    ros_params::read(p, "baselines/candidates/above_model_m", &cand.above_model_m);
    ros_params::read(p, "baselines/candidates/min_distance_m", &cand.min_distance_m);
    ros_params::read(p, "baselines/candidates/max_distance_m", &cand.max_distance_m);
    ros_params::readAngleDeg(p, "baselines/candidates/max_incidence_deg", &cand.max_incidence_rad);
    ros_params::read(p, "baselines/candidates/yaw_steps", &cand.yaw_steps);
    ros_params::read(p, "baselines/candidates/min_seen_samples", &cand.min_seen_samples);
    auto& nbv = c.nbv;
    nbv.candidates = cand;
    nbv.sample_spacing_m = c.baseline_sample_spacing_m;
    nbv.confidence_threshold = sf.confidence_threshold;
    ros_params::read(p, "nbv/good_min_distance_m", &nbv.good_min_distance_m);
    ros_params::read(p, "nbv/good_max_distance_m", &nbv.good_max_distance_m);
    ros_params::read(p, "nbv/min_overlap", &nbv.min_overlap);
    ros_params::read(p, "nbv/min_score_m2", &nbv.min_score_m2);
    ros_params::read(p, "nbv/visited_radius_m", &nbv.visited_radius_m);
    ros_params::readAngleDeg(p, "nbv/visited_yaw_deg", &nbv.visited_yaw_rad);
    ros_params::read(p, "nbv/max_iterations", &c.nbv_max_iterations);
    ros_params::read(p, "nbv/max_looks", &nbv.max_looks);
    auto& sc = c.subcov;
    sc.candidates = cand;
    sc.motion = e.motion;
    sc.sample_spacing_m = c.baseline_sample_spacing_m;
    sc.capture_length_m = c.capture_length_m;
    sc.seed = e.seed;
    ros_params::read(p, "subcov/budget_s", &sc.budget_s);
    ros_params::read(p, "subcov/bins", &sc.bins);
    ros_params::readAngleDeg(p, "subcov/disc_deg", &sc.disc_rad);
    ros_params::read(p, "subcov/min_gain_share", &sc.min_gain_share);
    ros_params::read(p, "subcov/max_views", &sc.max_views);
    ros_params::read(p, "subcov/rounds", &sc.rounds);
    ros_params::read(p, "subcov/gtsp_iterations", &sc.gtsp_iterations);
    // Of the scene file only its box; of the volumetric node's settings (~map) only what
    // decodes its map.
    ros_params::rejectUnknown(p, {"scene", "map"});
  } catch (const std::invalid_argument& ex) {
    ROS_FATAL_STREAM("planner_node: " << ex.what());
    throw;
  }
  std::string why;
  if (!c.isValid(&why)) {
    if (box_source == "default") why += ": " + ros_params::noExplorationBox("bounding_box");
    ROS_FATAL_STREAM("planner_node: parameter " << why);
    throw std::invalid_argument(why);
  }
  plannerModeFromString(c.mode, &mode_, nullptr);
  // A queue deep enough that no command is dropped: the simulator's planner gate counts them.
  trajectory_pub_ =
      nh_.advertise<trajectory_msgs::MultiDOFJointTrajectory>("command/trajectory", 100, true);
  ack_pub_ = nh_.advertise<PlannerAck>("planner/ack", 100);
  started_pub_ = ros_checkpoint::announceStart(nh_, "planner/started");
  ready_timer_ = nh_.createWallTimer(ros::WallDuration(0.1), [this](const ros::WallTimerEvent&) {
    if (have_first_pose_) {
      ready_timer_.stop();
      return;
    }
    if (pose_sub_.getNumPublishers() > 0) publishAck(ros::Time(0));
  });
  status_pub_ = nh_.advertise<MissionStatus>("planner/status", 5, true);
  pose_sub_ = nh_.subscribe("slam/pose", 50, &PlannerServer::poseCallback, this);
  if (mode_ == PlannerMode::kOurs) {
    explorer_ = std::make_unique<planning::ExplorationPlanner>(e);
    map_ = std::make_unique<volumetric::VolumetricMap>(c.map);
    markers_pub_ = nh_.advertise<visualization_msgs::MarkerArray>("planner/markers", 2, true);
    octomap_sub_ = nh_.subscribe("octomap/binary", 2, &PlannerServer::octomapCallback, this);
    loop_timer_ = nh_.createTimer(ros::Duration(c.loop_period_s), &PlannerServer::loopTimer, this);
    view_targets_pub_ = nh_.advertise<ViewTargets>("planner/view_targets", 2, true);
    if (c.inspect) {
      local_ = std::make_unique<planning::LocalPlanner>(c.local);
      surface_worker_ = std::make_unique<SurfaceWorker>(c.surface);
      surface_timer_ =
          nh_.createTimer(ros::Duration(c.surface_period_s), &PlannerServer::surfaceTimer, this);
      ROS_INFO_STREAM(
          "planner_node: inspection on: targets below confidence "
          << c.surface.confidence_threshold << ", views at " << c.local.inspection.min_distance_m
          << "-" << c.local.inspection.max_distance_m << " m, gamma " << c.local.inspection.gamma
          << ", CMA-ES " << (c.local.optimize ? "on" : "off") << " (gamma' "
          << c.local.optimizer.budget_factor << "), surface every " << c.surface_period_s << " s");
    }
    ROS_INFO_STREAM(
        "planner_node: mode ours, box ["
        << c.box_min_W.transpose() << "] .. [" << c.box_max_W.transpose() << "] m, camera "
        << e.sampling.camera.camera.width() << "x" << e.sampling.camera.camera.height()
        << " pitched " << e.sampling.camera.pitch_down_rad * 180.0 / M_PI << " deg, range "
        << e.sampling.camera.range_m << " m, clearance " << e.sampling.clearance.radius_m
        << " m, theta_time " << e.theta_time_s << " s, map " << c.map.resolution_m << " m");
  } else if (isBaseline()) {
    setUpBaseline();
  } else {
    ROS_INFO_STREAM("planner_node: mode circular, box ["
                    << c.box_min_W.transpose() << "] .. [" << c.box_max_W.transpose() << "] m, "
                    << c.circular.height_fractions.size() << " rings, margin "
                    << c.circular.margin_m << " m");
  }
  status_timer_ =
      nh_.createTimer(ros::Duration(1.0 / c.status_rate_hz), &PlannerServer::statusTimer, this);
  publishStatus();
}

void PlannerServer::setState(PlannerState state, const std::string& message) {
  const bool changed = state != state_ || message != message_;
  state_ = state;
  message_ = message;
  if (changed) {
    ROS_INFO_STREAM("planner_node: " << toString(state_) << ": " << message_);
    publishStatus();
  }
}

void PlannerServer::poseCallback(const geometry_msgs::PoseStampedConstPtr& msg) {
  common::Transform T_W_C;
  std::string why;
  if (!ros_conv::transformFromPose(msg->pose, &T_W_C, &why)) {
    ++rejected_poses_;
    AMVS_WARN_STREAM_THROTTLE(
        5.0, "planner_node: rejected slam/pose: " << why << " (" << rejected_poses_ << ")");
    publishAck(msg->header.stamp);  // processed all the same
    return;
  }
  handlePose(T_W_C, msg->header.stamp);
  publishAck(msg->header.stamp);  // after whatever command the pose led to
}

void PlannerServer::publishAck(const ros::Time& stamp) {
  PlannerAck ack;
  ack.stamp = stamp;
  ack.trajectories = trajectories_sent_;
  ack_pub_.publish(ack);
}

void PlannerServer::publishTrajectory(const trajectory_msgs::MultiDOFJointTrajectory& msg) {
  trajectory_pub_.publish(msg);
  ++trajectories_sent_;
}

void PlannerServer::handlePose(const common::Transform& T_W_C, const ros::Time& stamp) {
  const Eigen::Vector3d p_W = T_W_C.translation();
  last_p_W_ = p_W;
  last_yaw_rad_ = yawOfCamera(T_W_C);
  last_stamp_ = stamp;
  if (isBaseline()) notePastView(planning::ViewPose{p_W, last_yaw_rad_});
  if (mode_ == PlannerMode::kOurs) {
    // A clock that went back (a restarted simulation) invalidates the history.
    if (!pose_history_.empty() && pose_history_.back().first > last_stamp_) pose_history_.clear();
    while (!pose_history_.empty() && (last_stamp_ - pose_history_.front().first).toSec() > 60.0)
      pose_history_.pop_front();
    pose_history_.emplace_back(last_stamp_, planning::ViewPose{p_W, last_yaw_rad_});
  }
  if (have_flown_p_ && state_ != PlannerState::kWaiting) flown_m_ += (p_W - flown_last_p_W_).norm();
  flown_last_p_W_ = p_W;
  have_flown_p_ = true;
  if (!have_first_pose_) {
    have_first_pose_ = true;
    first_pose_stamp_ = stamp;
  }
  if (mode_ == PlannerMode::kCircular || (isBaseline() && phase_ == BaselinePhase::kScan))
    circularProgress(p_W, stamp);
}

void PlannerServer::circularProgress(const Eigen::Vector3d& p_W, const ros::Time& stamp) {
  if (state_ == PlannerState::kWaiting) {
    if ((stamp - first_pose_stamp_).toSec() < config_.start_delay_s) return;
    if (!planAndSend(p_W)) return;
  }
  if (state_ != PlannerState::kFlying) return;
  // Progress: the farthest waypoint within reach among the next few (the look-ahead spans
  // more waypoints than the progress window can hold at the ring spacing).
  constexpr std::size_t kLookAheadWaypoints = 12;
  const std::size_t look = std::min(path_.size(), progress_ + kLookAheadWaypoints);
  for (std::size_t i = progress_ + 1; i < look; ++i) {
    if ((path_[i].p_W - p_W).norm() < config_.progress_window_m) progress_ = i;
  }
  if (progress_ + 1 >= path_.size() && (path_.back().p_W - p_W).norm() < config_.goal_tolerance_m) {
    if (isBaseline()) {
      scanDone(stamp);
      return;
    }
    done_stamp_ = stamp;
    std::ostringstream m;
    m << "circular path flown: " << path_length_m_ << " m in " << (stamp - command_stamp_).toSec()
      << " s";
    setState(PlannerState::kDone, m.str());
  }
}

bool PlannerServer::planAndSend(const Eigen::Vector3d& p_W) {
  planning::CircularPlanner planner(config_.circular);
  std::string why;
  if (!planner.plan(Eigen::AlignedBox3d(config_.box_min_W, config_.box_max_W), p_W, &path_, &why)) {
    setState(PlannerState::kFailed, why);
    return false;
  }
  path_length_m_ = planning::pathLength(path_);
  // The first point is where the vehicle is: skip it, the controller starts from there.
  const auto traj = trajectoryMsg(path_, 1, config_.world_frame, last_stamp_);
  publishTrajectory(traj);
  command_stamp_ = last_stamp_;
  progress_ = 0;
  std::ostringstream m;
  m << "sent " << traj.points.size() << " waypoints, " << path_length_m_ << " m";
  setState(PlannerState::kFlying, m.str());
  return true;
}

void PlannerServer::octomapCallback(const OctomapConstPtr& msg) { pending_map_ = msg; }

bool PlannerServer::updateMap() {
  if (!pending_map_) return map_ready_;
  const ros::Time now = ros::Time::now();
  if (map_ready_ && (now - map_decoded_at_).toSec() < config_.map_period_s) return true;
  std::string why;
  if (!volumetric_ros::fromOctomapMsg(*pending_map_, map_.get(), &why)) {
    ++rejected_maps_;
    AMVS_WARN_STREAM_THROTTLE(5.0, "planner_node: rejected octomap/binary: "
                                       << why << " (" << rejected_maps_ << " so far)");
  } else {
    map_ready_ = true;
    map_decoded_at_ = now;
    map_fresh_ = true;
    if (pending_map_->header.stamp > map_stamp_) map_stamp_ = pending_map_->header.stamp;
  }
  pending_map_.reset();
  return map_ready_;
}

bool PlannerServer::awaitMap(const ros::Time& now, planning::ReplanReason reason) {
  if (!(map_stamp_ < now) || config_.max_map_wait_s <= 0.0) return false;
  awaiting_map_ = true;
  awaited_reason_ = reason;
  reached_stamp_ = now;
  ++map_waits_;
  setState(PlannerState::kExploring, "holding the view until the map holds its depth maps");
  return true;
}

void PlannerServer::flyWhileAwaiting(const planning::ViewPose& q, const planning::ViewPose* next) {
  const planning::PathPlanner& paths = explorer_->pathPlanner();
  std::vector<planning::ViewPose> waypoints{q};
  if (config_.view_pass_m > 0.0) {
    const std::vector<planning::ViewPose> pass =
        paths.sidePass(*map_, q, config_.view_pass_m, next != nullptr ? next->p_W : q.p_W);
    if (pass.size() < 2) {
      ++view_passes_blocked_;  // neither side free: from the view itself
    } else {
      ++view_passes_;
      waypoints = pass;
    }
  }
  bool flying_on = false;
  if (config_.fly_on_while_waiting && next != nullptr) {
    std::vector<Eigen::Vector3d> path;
    std::string why;
    const planning::ViewPose& from = waypoints.back();
    if (explorer_->pathTo(*map_, from, *next, &path, &why)) {
      const std::vector<planning::ViewPose> leg =
          paths.toWaypoints(path, from.yaw_rad, next->yaw_rad);
      waypoints.insert(waypoints.end(), leg.begin() + 1, leg.end());
      ++flights_on_;
      flying_on = true;
    }
  }
  if (waypoints.size() < 2) return;  // hold the view
  sendWaypoints(waypoints);
  setState(PlannerState::kExploring, flying_on ? "flying on along the tour until the map holds "
                                                 "the view's depth maps"
                                               : "flying the view's pass until the map holds "
                                                 "its depth maps");
}

planning::ViewPose PlannerServer::poseAt(const ros::Time& stamp) const {
  // The last pose at or before stamp (the current one if the history has none).
  for (auto it = pose_history_.rbegin(); it != pose_history_.rend(); ++it) {
    if (it->first <= stamp) return it->second;
  }
  return planning::ViewPose{last_p_W_, last_yaw_rad_};
}

void PlannerServer::loopTimer(const ros::TimerEvent&) {
  try {
    if (isBaseline())
      baselineLoop();
    else
      runLoop();
  } catch (const std::exception& ex) {
    // A planning error must not kill the node (nothing built would be lost, but the mission
    // would stall): hover and say so.
    ++failed_steps_;
    hover();
    ROS_ERROR_STREAM("planner_node: planning step failed: " << ex.what());
    message_ = std::string("planning step failed: ") + ex.what();
  }
}

void PlannerServer::sendWaypoints(const std::vector<planning::ViewPose>& waypoints) {
  // The first waypoint is where the vehicle was when planning started: skip it.
  const std::size_t first = waypoints.size() > 1 ? 1 : 0;
  publishTrajectory(trajectoryMsg(waypoints, first, config_.world_frame, last_stamp_));
  path_ = waypoints;
}

void PlannerServer::hover() { sendWaypoints({planning::ViewPose{last_p_W_, last_yaw_rad_}}); }

void PlannerServer::finish(const std::string& why) {
  done_stamp_ = last_stamp_;
  std::ostringstream m;
  m << why << "; explored " << map_->exploredFraction() << " of the box, " << global_steps_
    << " global steps, " << path_replans_ << " path re-plans, " << explorer_->exhaustedVoxels()
    << " frontier voxels exhausted, " << explorer_->regionsGivenUp() << " regions given up, "
    << map_waits_ << " waits at a view for its depth (" << map_wait_timeouts_ << " timed out), "
    << view_passes_ << " view passes flown (" << view_passes_blocked_ << " blocked), "
    << flights_on_ << " flights on along the tour while waiting";
  if (local_) {
    m << "; " << local_plans_ << " inspection paths, " << refs_passed_
      << " reference views flown through, " << local_fallbacks_ << " local steps without one";
  }
  if (config_.return_home) {
    std::vector<Eigen::Vector3d> path;
    std::string reason;
    if (explorer_->pathTo(*map_, {last_p_W_, last_yaw_rad_}, {start_p_W_, start_yaw_rad_}, &path,
                          &reason)) {
      sendWaypoints(explorer_->pathPlanner().toWaypoints(path, last_yaw_rad_, start_yaw_rad_));
      m << "; returning to the start";
    } else {
      hover();
      m << "; hovering (no path home: " << reason << ")";
    }
  } else {
    hover();
  }
  setState(PlannerState::kDone, m.str());
}

bool PlannerServer::readStartCheckpoint() {
  if (config_.checkpoint_path.empty()) return false;
  std::ifstream in(config_.checkpoint_path);
  if (!in) return false;
  std::string word;
  double x, y, z, yaw;
  if (!(in >> word >> x >> y >> z >> yaw) || word != "start" || !std::isfinite(x + y + z + yaw)) {
    ROS_ERROR_STREAM("planner_node: ignoring the checkpoint " << config_.checkpoint_path
                                                              << ": not 'start X Y Z YAW'");
    return false;
  }
  start_p_W_ = Eigen::Vector3d(x, y, z);
  start_yaw_rad_ = yaw;
  ROS_WARN_STREAM("planner_node: restarted; the checkpoint " << config_.checkpoint_path
                                                             << " says the look-around was done "
                                                                "(start "
                                                             << start_p_W_.transpose() << ")");
  return true;
}

void PlannerServer::writeStartCheckpoint() {
  if (config_.checkpoint_path.empty() || resumed_) return;
  std::string why;
  const bool ok = common::writeFileAtomically(
      config_.checkpoint_path,
      [&](std::ostream& out, std::string*) {
        out.precision(17);
        out << "start " << start_p_W_.x() << " " << start_p_W_.y() << " " << start_p_W_.z() << " "
            << start_yaw_rad_ << "\n";
        return static_cast<bool>(out);
      },
      &why);
  if (!ok) ROS_WARN_STREAM("planner_node: checkpoint failed: " << why);
}

void PlannerServer::startLookAround(const ros::Time& now, const std::string& why) {
  ++look_arounds_;
  const std::vector<planning::ViewPose> circle = planning::lookAroundPolygon(
      last_p_W_, last_yaw_rad_, config_.initial_circle_radius_m, config_.initial_turn_steps);
  double s = 0.0;
  if (config_.initial_turn_steps > 0) {
    sendWaypoints(circle);
    s = planning::travelTime(circle, config_.exploration.motion);
  }
  // Until the reference is through (the generator's stops add a little) and the last
  // keyframes are in the map.
  turn_end_ = now + ros::Duration(1.3 * s + 3.0);
  turning_ = true;
  setState(PlannerState::kExploring, why);
}

void PlannerServer::runLoop() {
  if (state_ == PlannerState::kDone || state_ == PlannerState::kFailed || !have_first_pose_) return;
  const ros::Time now = last_stamp_;
  if (state_ == PlannerState::kWaiting) {
    if ((now - first_pose_stamp_).toSec() < config_.start_delay_s) return;
    start_p_W_ = last_p_W_;
    start_yaw_rad_ = last_yaw_rad_;
    command_stamp_ = now;
    if (readStartCheckpoint()) {
      // Respawned mid-mission: the map (restored by volumetric_node) holds the look-around.
      resumed_ = true;
      setState(PlannerState::kExploring, "resuming from the map after a restart");
      awaitMap(now, planning::ReplanReason::kNoPlan);
      return;
    }
    // Look around first: the space around the vehicle is unknown, views must be in known
    // free space, and MVS needs baselines.
    startLookAround(now, "looking around the start");
    return;
  }
  if (turning_) {
    if (now < turn_end_) return;
    turning_ = false;
    writeStartCheckpoint();
    // The first step waits, like one at a reached view, for the look-around's depth.
    awaitMap(now, planning::ReplanReason::kNoPlan);
  }
  if (!updateMap()) {
    std::ostringstream m;
    m << "waiting for octomap/binary" << (rejected_maps_ > 0 ? " (rejected ones so far)" : "");
    setState(PlannerState::kExploring, m.str());
    return;
  }
  const planning::ViewPose q{last_p_W_, last_yaw_rad_};
  if (map_fresh_) {
    // Frontier voxels in view that a few distinct looks did not clear stop counting; the
    // look is from where the map's newest depth map was taken, whose rays the map holds.
    explorer_->observe(*map_, poseAt(map_stamp_));
    map_fresh_ = false;
  }
  if (awaiting_map_) {
    const bool timed_out = (now - reached_stamp_).toSec() > config_.max_map_wait_s;
    if (map_stamp_ < reached_stamp_ && !timed_out) return;
    awaiting_map_ = false;
    if (timed_out) {
      ++map_wait_timeouts_;
      ROS_WARN_STREAM("planner_node: the map holds no depth map from the reached view after "
                      << config_.max_map_wait_s << " s (newest keyframe in it "
                      << (now - map_stamp_).toSec() << " s old): planning on it anyway ("
                      << map_wait_timeouts_ << " times)");
    }
    globalStep(awaited_reason_);
    return;
  }
  if (!config_.map.bbox.contains(q.p_W)) {
    hover();
    setState(PlannerState::kExploring, "the vehicle is outside the exploration box: hovering");
    // Planning still runs: the path planner relaxes the start, and views lie in the box.
  }
  if (local_ && local_active_) {
    const int passed = local_->notePose(q);
    if (passed > 0) {
      refs_passed_ += static_cast<std::uint64_t>(passed);
      ROS_INFO_STREAM("planner_node: flew through "
                      << passed << " reference view(s) (" << refs_passed_ << " in all, "
                      << local_->currentRefs().size() << " left on this path)");
    }
  }
  // While reference views of an inspection path are left, its q_NBV's cluster being seen
  // does not end it (Algorithm 1 flies xi*_local to q_NBV); reaching q_NBV, a blocked path
  // and the periodic re-plan still do.
  const bool inspecting = local_active_ && !local_->currentRefs().empty();
  const planning::ReplanReason reason = explorer_->check(*map_, q, now.toSec(), !inspecting);
  if (reason == planning::ReplanReason::kNone) return;
  if (reason == planning::ReplanReason::kPeriodic) {
    if (localStep(q, now)) return;
    std::string why;
    if (explorer_->replanPath(*map_, q, now.toSec(), &why)) {
      ++path_replans_;
      sendWaypoints(explorer_->currentPlan().waypoints);
      publishMarkers(explorer_->currentPlan());
      return;
    }
    ROS_INFO_STREAM("planner_node: path re-plan failed (" << why << "): global step");
  }
  if (reason == planning::ReplanReason::kReached) {
    // The next view of the tour (after q_curr and q_NBV): the side of the view's pass and
    // where the vehicle flies on while it waits.
    const std::vector<planning::ViewPose> tour = explorer_->currentPlan().tour;
    explorer_->noteReached();
    // No global step until the view's depth is in the map; its pass and the tour meanwhile.
    if (awaitMap(now, reason)) {
      flyWhileAwaiting(q, tour.size() > 2 ? &tour[2] : nullptr);
      return;
    }
  }
  globalStep(reason);
}

void PlannerServer::globalStep(planning::ReplanReason reason) {
  endLocalPlan();
  const planning::ViewPose q{last_p_W_, last_yaw_rad_};
  const planning::GlobalPlan plan = explorer_->planGlobal(*map_, q, last_stamp_.toSec());
  ++global_steps_;
  ROS_INFO_STREAM("planner_node: global step "
                  << global_steps_ << " (" << planning::toString(reason)
                  << "): " << planning::toString(plan.status) << ", " << plan.clusters.size()
                  << " clusters, " << plan.timing.total_s * 1e3 << " ms (sampling "
                  << plan.timing.sampling_s * 1e3 << ", gtsp " << plan.timing.gtsp_s * 1e3
                  << ", path " << plan.timing.path_s * 1e3 << "): " << plan.message);
  publishMarkers(plan);
  switch (plan.status) {
    case planning::GlobalPlanStatus::kPlanned:
      nothing_left_count_ = 0;
      // Algorithm 1 line 6 on the new xi_global: an inspection path at once when theta_time
      // has passed since the last local step.
      if (local_ &&
          (last_local_step_s_ < 0.0 ||
           last_stamp_.toSec() - last_local_step_s_ >= config_.exploration.theta_time_s) &&
          localStep(q, last_stamp_))
        return;
      sendWaypoints(plan.waypoints);
      setState(PlannerState::kExploring, plan.message);
      return;
    case planning::GlobalPlanStatus::kNoFrontier:
    case planning::GlobalPlanStatus::kNoView:
      hover();
      if (map_->exploredFraction() < config_.min_explored_fraction) {
        // Nothing mapped yet (MVS depth maps come late, or not at all without a baseline):
        // not done, look around again.
        nothing_left_count_ = 0;
        if (look_arounds_ >= config_.max_look_arounds) {
          std::ostringstream m;
          m << "the map holds " << 100.0 * map_->exploredFraction() << " % of the box after "
            << look_arounds_ << " look-arounds: the depth maps build no map";
          failed_steps_++;
          setState(PlannerState::kFailed, m.str());
          return;
        }
        startLookAround(last_stamp_, "only " + std::to_string(100.0 * map_->exploredFraction()) +
                                         " % of the box known: looking around again");
        return;
      }
      if (++nothing_left_count_ >= config_.done_confirmations) {
        finish(std::string("exploration complete: ") + plan.message);
      } else {
        setState(PlannerState::kExploring, "confirming: " + plan.message);
      }
      return;
    case planning::GlobalPlanStatus::kNoPath:
      ++failed_steps_;
      hover();
      setState(PlannerState::kExploring, "hovering, re-planning: " + plan.message);
      return;
    case planning::GlobalPlanStatus::kInvalid:
      ++failed_steps_;
      hover();
      setState(PlannerState::kExploring, "hovering: " + plan.message);
      return;
  }
}

void PlannerServer::publishMarkers(const planning::GlobalPlan& plan) {
  // Built and latched whether or not anybody listens (the plan is small beside its planning): a
  // viewer that connects later (scripts/screenshot at a mission's end) gets the last plan.
  visualization_msgs::MarkerArray array;
  std_msgs::Header header;
  header.stamp = last_stamp_;
  header.frame_id = config_.world_frame;
  auto make = [&](const std::string& ns, int type, double scale, float r, float g, float b) {
    return marker(header, ns, type, scale, r, g, b);
  };
  auto clusters = make("clusters", visualization_msgs::Marker::POINTS, 0.15, 1.0f, 0.6f, 0.0f);
  for (const auto& c : plan.clusters)
    for (const auto& v : c.voxels_W) clusters.points.push_back(point(v));
  auto views = make("views", visualization_msgs::Marker::LINE_LIST, 0.05, 0.2f, 0.6f, 1.0f);
  for (const auto& set : plan.views) {
    for (const auto& v : set) {
      views.points.push_back(point(v.q.p_W));
      views.points.push_back(
          point(v.q.p_W + Eigen::Vector3d(std::cos(v.q.yaw_rad), std::sin(v.q.yaw_rad), 0.0)));
    }
  }
  auto tour = make("tour", visualization_msgs::Marker::LINE_STRIP, 0.08, 0.1f, 0.9f, 0.1f);
  for (const auto& v : plan.tour) tour.points.push_back(point(v.p_W));
  auto path = make("path", visualization_msgs::Marker::LINE_STRIP, 0.12, 1.0f, 0.1f, 0.1f);
  for (const auto& p : plan.path_W) path.points.push_back(point(p));
  for (auto* m : {&clusters, &views, &tour, &path}) {
    if (m->points.empty()) m->action = visualization_msgs::Marker::DELETE;
    array.markers.push_back(*m);
  }
  global_markers_ = array;
  publishAllMarkers();
}

void PlannerServer::publishAllMarkers() {
  visualization_msgs::MarkerArray all = global_markers_;
  all.markers.insert(all.markers.end(), local_markers_.markers.begin(),
                     local_markers_.markers.end());
  markers_pub_.publish(all);
}

void PlannerServer::publishLocalMarkers(const planning::LocalPlan* plan) {
  std_msgs::Header header;
  header.stamp = last_stamp_;
  header.frame_id = config_.world_frame;
  auto targets =
      marker(header, "targets", visualization_msgs::Marker::SPHERE_LIST, 0.4, 1.0f, 0.0f, 1.0f);
  for (const planning::InspectionTarget& t : targets_) targets.points.push_back(point(t.p_W));
  auto refs = marker(header, "refs", visualization_msgs::Marker::LINE_LIST, 0.06, 1.0f, 1.0f, 0.0f);
  auto local =
      marker(header, "local_path", visualization_msgs::Marker::LINE_STRIP, 0.12, 1.0f, 0.8f, 0.0f);
  if (plan != nullptr) {
    for (const planning::ReferenceView& r : plan->refs) {
      refs.points.push_back(point(r.q.p_W));  // the view, joined to its target
      refs.points.push_back(point(r.target_W));
    }
    for (const Eigen::Vector3d& p : plan->path_W) local.points.push_back(point(p));
  }
  local_markers_.markers.clear();
  for (auto* m : {&targets, &refs, &local}) {
    if (m->points.empty()) m->action = visualization_msgs::Marker::DELETE;
    local_markers_.markers.push_back(*m);
  }
  publishAllMarkers();
}

void PlannerServer::surfaceTimer(const ros::TimerEvent&) {
  // A rebuild is due: subscribe to the latched surfel/surfels for one cloud (a subscription
  // kept open would carry every cloud, megabytes a second, for one use in period_s).
  if (!surface_worker_ || surface_worker_->busy() || surfels_sub_) return;
  if (state_ == PlannerState::kDone || state_ == PlannerState::kFailed) return;
  surfels_sub_ = nh_.subscribe("surfel/surfels", 1, &PlannerServer::surfelsCallback, this);
}

void PlannerServer::surfelsCallback(const sensor_msgs::PointCloud2ConstPtr& msg) {
  surfels_sub_.shutdown();
  surfels_sub_ = ros::Subscriber();
  if (surface_worker_) surface_worker_->submit(msg);
}

bool PlannerServer::localStep(const planning::ViewPose& q, const ros::Time& now) {
  if (!local_ || !explorer_->hasPlan()) return false;
  last_local_step_s_ = now.toSec();
  SurfaceWorker::Output out;
  if (surface_worker_->latest(surface_serial_, &out)) {
    surface_serial_ = out.serial;
    if (out.result.ok) {
      targets_ = planning::inspectionTargets(out.result);
      ROS_INFO_STREAM("planner_node: tentative surface of "
                      << out.cloud_points << " surfels: " << out.result.clusters.size()
                      << " patches, " << targets_.size() << " below confidence "
                      << config_.surface.confidence_threshold << ", " << out.result.timing.total_s
                      << " s (Poisson " << out.result.timing.poisson_s << " s)");
    } else {
      // Keep the last surface (an empty model early in the flight, a Poisson failure).
      ++surface_failures_;
      AMVS_WARN_STREAM_THROTTLE(30.0, "planner_node: no tentative surface ("
                                          << out.result.message << "), keeping the last one ("
                                          << targets_.size() << " targets; " << surface_failures_
                                          << " failures so far)");
    }
  }
  if (targets_.empty()) return false;
  const planning::LocalPlan plan = local_->plan(*map_, targets_, q, explorer_->currentPlan().q_nbv);
  ROS_INFO_STREAM("planner_node: local step: " << plan.message << "; " << plan.timing.total_s * 1e3
                                               << " ms (inspection "
                                               << plan.timing.inspection_s * 1e3 << ", CMA-ES "
                                               << plan.timing.optimize_s * 1e3 << ")");
  if (!plan.ok || !explorer_->setLocalPath(plan.path_W, plan.waypoints, now.toSec())) {
    ++local_fallbacks_;
    if (local_active_) endLocalPlan();
    return false;
  }
  ++local_plans_;
  local_active_ = true;
  sendWaypoints(plan.waypoints);
  publishViewTargets(plan.refs);
  publishLocalMarkers(&plan);
  setState(PlannerState::kInspecting, plan.message);
  return true;
}

void PlannerServer::publishViewTargets(const std::vector<planning::ReferenceView>& refs) {
  ViewTargets msg;
  msg.header.stamp = last_stamp_;
  msg.header.frame_id = config_.world_frame;
  const planning::ViewCamera& camera = config_.exploration.sampling.camera;
  for (std::size_t k = 0; k < refs.size(); ++k) {
    ViewTarget t;
    t.segment = static_cast<std::uint32_t>(k);
    t.reference_view = ros_conv::poseFromTransform(camera.cameraPose(refs[k].q));
    t.target = point(refs[k].target_W);
    t.normal.x = refs[k].target_normal_W.x();
    t.normal.y = refs[k].target_normal_W.y();
    t.normal.z = refs[k].target_normal_W.z();
    msg.targets.push_back(t);
  }
  view_targets_pub_.publish(msg);
}

void PlannerServer::endLocalPlan() {
  if (!local_active_) return;
  local_active_ = false;
  local_->dropPlan();
  publishViewTargets({});  // back to the covisible sources (q_NBV has no target)
  publishLocalMarkers(nullptr);
}

void PlannerServer::statusTimer(const ros::TimerEvent&) { publishStatus(); }

void PlannerServer::publishStatus() {
  MissionStatus s;
  // Done: the stamp of the pose at which the planner decided, the same in every run of the
  // mission (the simulator's lockstep/hold_after_done_s counts from it).
  s.header.stamp =
      state_ == PlannerState::kDone && !done_stamp_.isZero() ? done_stamp_ : ros::Time::now();
  s.state = toString(state_);
  const bool started = state_ != PlannerState::kWaiting;
  if (mode_ == PlannerMode::kCircular) {
    s.path_length_m = static_cast<float>(path_length_m_);
  } else {
    s.path_length_m = static_cast<float>(flown_m_);
    if (map_ready_) s.explored_fraction = static_cast<float>(map_->exploredFraction());
  }
  if (started && !(state_ == PlannerState::kFailed && command_stamp_.isZero()))
    s.flight_time_s = static_cast<float>(
        ((state_ == PlannerState::kDone ? done_stamp_ : last_stamp_) - command_stamp_).toSec());
  std::ostringstream m;
  m << message_;
  if (state_ == PlannerState::kFlying)
    m << "; waypoint " << progress_ << " of " << path_.size() - 1;
  if (rejected_poses_ > 0) m << "; rejected poses " << rejected_poses_;
  if (rejected_maps_ > 0) m << "; rejected maps " << rejected_maps_;
  if (failed_steps_ > 0) m << "; failed planning steps " << failed_steps_;
  s.message = m.str();
  status_pub_.publish(s);
}

}  // namespace active_mvs
