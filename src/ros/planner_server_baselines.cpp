// planner_node modes nbv and subcov: the paper's explore-then-exploit baselines (issue 12,
// PAPER.md section VI; the planning itself is planning/baseline_planners.h). The scan is the
// circular path (planner_server.cpp's circularProgress calls scanDone at its end); then the
// coarse model is the tentative surface of the surfels (SurfaceWorker, as `ours` builds its
// targets) on the latest map, and
//  - nbv: the next best view on it, flown (path + capture pass), the model rebuilt, again,
//    until no view scores enough or nbv/max_iterations;
//  - subcov: one coverage tour on it, flown view after view without choosing again (each leg's
//    path is planned on the map of the moment, for safety, and re-planned when blocked).
#include <algorithm>
#include <cmath>
#include <numeric>
#include <sstream>

#include <visualization_msgs/MarkerArray.h>

#include "active_mvs/ros/log_throttle.h"
#include "active_mvs/ros/planner_server.h"

namespace active_mvs {

namespace {

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

}  // namespace

void PlannerServer::setUpBaseline() {
  const Config& c = config_;
  paths_ = std::make_unique<planning::PathPlanner>(c.exploration.paths);
  map_ = std::make_unique<volumetric::VolumetricMap>(c.map);
  surface_worker_ = std::make_unique<SurfaceWorker>(c.surface);
  if (mode_ == PlannerMode::kNbv)
    nbv_ = std::make_unique<planning::NbvPlanner>(c.nbv);
  else
    subcov_ = std::make_unique<planning::SubCovPlanner>(c.subcov);
  markers_pub_ = nh_.advertise<visualization_msgs::MarkerArray>("planner/markers", 2, true);
  octomap_sub_ = nh_.subscribe("octomap/binary", 2, &PlannerServer::octomapCallback, this);
  loop_timer_ = nh_.createTimer(ros::Duration(c.loop_period_s), &PlannerServer::loopTimer, this);
  const auto& cand = c.nbv.candidates;
  std::ostringstream m;
  m << "planner_node: mode " << toString(mode_) << ": the circular scan ("
    << c.circular.height_fractions.size() << " rings, camera pitched "
    << c.exploration.sampling.camera.pitch_down_rad * 180.0 / M_PI << " deg), then ";
  if (nbv_)
    m << "next best views (at most " << c.nbv_max_iterations << ", score >= " << c.nbv.min_score_m2
      << " m^2, overlap >= " << c.nbv.min_overlap << ")";
  else
    m << "one coverage tour of budget " << c.subcov.budget_s << " s (" << c.subcov.bins
      << " bins, disc " << c.subcov.disc_rad * 180.0 / M_PI << " deg)";
  m << "; candidates every " << cand.grid_spacing_m << " m on planes " << cand.plane_spacing_m
    << " m apart, samples seen at " << cand.min_distance_m << "-" << cand.max_distance_m
    << " m, captures " << c.capture_length_m << " m sideways";
  ROS_INFO_STREAM(m.str());
}

void PlannerServer::notePastView(const planning::ViewPose& q) {
  // Thinned: a pose counts as a new view 0.5 m or 15 degrees from the last one kept.
  if (!past_views_.empty()) {
    const planning::ViewPose& last = past_views_.back();
    if ((last.p_W - q.p_W).norm() < 0.5 &&
        std::abs(planning::angleDifference(last.yaw_rad, q.yaw_rad)) < 15.0 * M_PI / 180.0)
      return;
  }
  past_views_.push_back(q);
}

void PlannerServer::scanDone(const ros::Time& stamp) {
  std::ostringstream m;
  m << "circular scan flown (" << path_length_m_ << " m in " << (stamp - command_stamp_).toSec()
    << " s): building the coarse model";
  phase_ = BaselinePhase::kModel;
  model_stamp_ = stamp;
  surface_asked_ = false;
  setState(PlannerState::kExploring, m.str());
}

void PlannerServer::requestSurface() {
  // One cloud of the latched surfel/surfels for the worker (surfelsCallback submits it).
  if (!surfels_sub_)
    surfels_sub_ = nh_.subscribe("surfel/surfels", 1, &PlannerServer::surfelsCallback, this);
  surface_asked_ = true;
  surface_asked_at_ = last_stamp_;
  ++surface_attempts_;
}

void PlannerServer::baselineLoop() {
  if (state_ == PlannerState::kDone || state_ == PlannerState::kFailed || !have_first_pose_) return;
  if (phase_ == BaselinePhase::kScan) return;  // circularProgress flies the scan
  const ros::Time now = last_stamp_;
  if (!updateMap()) {
    setState(PlannerState::kExploring, "waiting for octomap/binary");
    return;
  }
  if (phase_ == BaselinePhase::kModel) {
    if (!surface_asked_) {
      // The map first holds the depth maps of where the vehicle is (as `ours` at a view).
      if (map_stamp_ < model_stamp_ && (now - model_stamp_).toSec() < config_.max_map_wait_s)
        return;
      requestSurface();
      return;
    }
    SurfaceWorker::Output out;
    if (!surface_worker_->latest(surface_serial_, &out)) {
      if ((now - surface_asked_at_).toSec() > 120.0) {
        // No cloud came (surfel_node silent): ask again.
        surfels_sub_ = ros::Subscriber();
        requestSurface();
      }
      return;
    }
    surface_serial_ = out.serial;
    surface_asked_ = false;
    if (!out.result.ok) {
      ++surface_failures_;
      if (surface_attempts_ >= 3) {
        finishBaseline(PlannerState::kFailed, "no coarse model after " +
                                                  std::to_string(surface_attempts_) +
                                                  " attempts: " + out.result.message);
        return;
      }
      ROS_WARN_STREAM("planner_node: no tentative surface (" << out.result.message
                                                             << "), asking again");
      requestSurface();
      return;
    }
    surface_attempts_ = 0;
    // The ground is not the structure (ours/ground_band_m, as the frontiers of `ours`).
    const std::vector<planning::ModelSample> samples =
        planning::modelSamples(out.result, config_.baseline_sample_spacing_m,
                               config_.box_min_W.z() + config_.exploration.ground_band_m);
    ROS_INFO_STREAM("planner_node: coarse model of "
                    << out.cloud_points << " surfels: " << samples.size() << " surface samples ("
                    << out.result.timing.total_s << " s)");
    planOnModel(samples);
    return;
  }
  // kFly: the leg done, given up, or blocked.
  if ((last_p_W_ - leg_goal_W_).norm() < config_.goal_tolerance_m) {
    legDone(false);
    return;
  }
  if (now > leg_deadline_) {
    ROS_WARN_STREAM("planner_node: the leg to the view at " << leg_view_.p_W.transpose()
                                                            << " took too long: giving it up");
    legDone(true);
    return;
  }
  if (map_fresh_) {
    map_fresh_ = false;
    if (!paths_->isRestFree(*map_, leg_path_W_, last_p_W_)) {
      ++leg_replans_;
      std::string why;
      if (!flyToView(leg_view_, &why)) {
        ROS_WARN_STREAM("planner_node: the path to the view at "
                        << leg_view_.p_W.transpose() << " is blocked and none other found (" << why
                        << "): giving it up");
        legDone(true);
      }
    }
  }
}

void PlannerServer::planOnModel(const std::vector<planning::ModelSample>& samples) {
  const planning::ViewPose q{last_p_W_, last_yaw_rad_};
  if (nbv_) {
    if (nbv_iterations_ >= config_.nbv_max_iterations) {
      finishBaseline(PlannerState::kDone, "NBV: " + std::to_string(nbv_iterations_) +
                                              " views flown (nbv/max_iterations)");
      return;
    }
    // A chosen view that no path reaches is marked visited and the next best one tried.
    for (int attempt = 0; attempt < config_.exploration.max_path_attempts; ++attempt) {
      const planning::NbvPlanner::Choice choice = nbv_->next(*map_, samples, past_views_, visited_);
      planning_times_s_.push_back(choice.time_s);
      ROS_INFO_STREAM("planner_node: NBV iteration " << nbv_iterations_ + 1 << ": "
                                                     << choice.message << " (" << choice.time_s
                                                     << " s)");
      if (!choice.ok) {
        finishBaseline(PlannerState::kDone, "NBV: " + choice.message);
        return;
      }
      visited_.push_back(choice.q);
      std::string why;
      if (flyToView(choice.q, &why)) {
        ++nbv_iterations_;
        publishBaselineMarkers({q, choice.q});
        std::ostringstream m;
        m << "NBV " << nbv_iterations_ << ": view at " << choice.q.p_W.transpose() << " scoring "
          << choice.score_m2 << " m^2";
        setState(PlannerState::kInspecting, m.str());
        return;
      }
      ++views_no_path_;
      ROS_WARN_STREAM("planner_node: no path to the NBV (" << why << "), the next best one");
    }
    finishBaseline(PlannerState::kDone, "NBV: no path to any of the best views");
    return;
  }
  const planning::SubCovPlanner::Tour tour = subcov_->plan(*map_, samples, q);
  planning_times_s_.push_back(tour.time_s);
  ROS_INFO_STREAM("planner_node: Sub-Cov: " << tour.message << " (" << tour.time_s << " s)");
  if (!tour.ok) {
    finishBaseline(PlannerState::kDone, "Sub-Cov: " + tour.message);
    return;
  }
  tour_ = tour.views;
  tour_next_ = 0;
  std::vector<planning::ViewPose> drawn{q};
  drawn.insert(drawn.end(), tour_.begin(), tour_.end());
  publishBaselineMarkers(drawn);
  if (!flyNextTourView()) finishBaseline(PlannerState::kDone, "Sub-Cov: no path to any tour view");
}

bool PlannerServer::flyNextTourView() {
  while (tour_next_ < tour_.size()) {
    const planning::ViewPose view = tour_[tour_next_++];
    std::string why;
    if (flyToView(view, &why)) {
      std::ostringstream m;
      m << "Sub-Cov view " << tour_next_ << " of " << tour_.size();
      setState(PlannerState::kInspecting, m.str());
      return true;
    }
    ++views_no_path_;
    ROS_WARN_STREAM("planner_node: Sub-Cov view " << tour_next_ << " skipped: " << why);
  }
  return false;
}

bool PlannerServer::flyToView(const planning::ViewPose& view, std::string* why) {
  std::vector<planning::ViewPose> pass = planning::capturePass(view, config_.capture_length_m);
  // The pass's ends must be free too (the view itself is, by its sampling); else the view
  // is taken from where it is.
  if (!paths_->isPassFree(*map_, pass, last_p_W_)) pass = {view};
  std::vector<Eigen::Vector3d> path;
  if (!paths_->plan(*map_, last_p_W_, pass.front().p_W, &path, why, config_.exploration.seed))
    return false;
  std::vector<planning::ViewPose> waypoints =
      paths_->toWaypoints(path, last_yaw_rad_, view.yaw_rad);
  for (std::size_t k = 1; k < pass.size(); ++k) {
    waypoints.push_back(pass[k]);
    path.push_back(pass[k].p_W);
  }
  sendWaypoints(waypoints);
  leg_view_ = view;
  leg_path_W_ = path;
  leg_goal_W_ = pass.back().p_W;
  const double s = planning::travelTime(waypoints, config_.exploration.motion);
  leg_deadline_ =
      last_stamp_ + ros::Duration(config_.leg_timeout_factor * s + config_.leg_timeout_margin_s);
  phase_ = BaselinePhase::kFly;
  return true;
}

void PlannerServer::legDone(bool given_up) {
  if (given_up)
    ++views_given_up_;
  else
    ++views_flown_;
  if (nbv_) {
    // The model is rebuilt with what the view added, then the next best view.
    hover();
    phase_ = BaselinePhase::kModel;
    model_stamp_ = last_stamp_;
    surface_asked_ = false;
    setState(PlannerState::kExploring,
             "NBV " + std::to_string(nbv_iterations_) + " flown: updating the model");
    return;
  }
  if (!flyNextTourView()) finishBaseline(PlannerState::kDone, "Sub-Cov tour flown");
}

void PlannerServer::finishBaseline(PlannerState state, const std::string& why) {
  done_stamp_ = last_stamp_;
  hover();
  const double total = std::accumulate(planning_times_s_.begin(), planning_times_s_.end(), 0.0);
  std::ostringstream m;
  m << why << "; " << views_flown_ << " views flown, " << views_given_up_ << " given up, "
    << views_no_path_ << " without a path, " << leg_replans_ << " leg re-plans; planning "
    << planning_times_s_.size() << " times, median " << median(planning_times_s_) << " s, total "
    << total << " s";
  if (map_ready_) m << "; explored " << map_->exploredFraction() << " of the box";
  setState(state, m.str());
}

void PlannerServer::publishBaselineMarkers(const std::vector<planning::ViewPose>& views) {
  planning::GlobalPlan plan;
  plan.tour = views;
  plan.path_W = leg_path_W_;
  for (const planning::ViewPose& v : views) {
    planning::ClusterView cv;
    cv.q = v;
    plan.views.push_back({cv});
  }
  publishMarkers(plan);
}

}  // namespace active_mvs
