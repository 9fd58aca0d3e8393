#include "active_mvs/ros/depth_server.h"

#include <atomic>
#include <cmath>
#include <csignal>
#include <sstream>
#include <stdexcept>

#include <cv_bridge/cv_bridge.h>
#include <sensor_msgs/PointCloud2.h>
#include <sensor_msgs/image_encodings.h>
#include <std_msgs/UInt32.h>

#include "active_mvs/DepthMap.h"
#include "active_mvs/common/image.h"
#include "active_mvs/common/validation.h"
#include "active_mvs/ros/checkpoint.h"
#include "active_mvs/ros/cloud_conversions.h"
#include "active_mvs/ros/conversions.h"
#include "active_mvs/ros/image_conversions.h"
#include "active_mvs/ros/log_throttle.h"
#include "active_mvs/ros/ros_params.h"

namespace active_mvs {

namespace {

// Set by SIGINT / SIGTERM once flushOnShutdownSignal() installed the handler; polled by the
// shutdown timer (a signal handler may only set a lock-free atomic flag).
std::atomic<bool> g_shutdown_signal{false};
void onShutdownSignal(int) { g_shutdown_signal = true; }
constexpr double kShutdownPollPeriodS = 0.1;  // wall-clock poll of the flag
constexpr double kShutdownSendWaitS = 0.5;    // after the last flushed depth map

// Mono8 image of a Keyframe (mono8 / rgb8 / bgr8 / ...), or an empty Mat and the reason.
cv::Mat grayFromImage(const sensor_msgs::Image& image, std::string* why) {
  namespace enc = sensor_msgs::image_encodings;
  cv::Mat gray;
  ros_conv::imageFromMsg(image, "image",
                         {enc::MONO8, enc::TYPE_8UC1, enc::RGB8, enc::BGR8, enc::RGBA8, enc::BGRA8},
                         enc::MONO8, &gray, why);
  return gray;
}

}  // namespace

bool DepthServer::Config::isValid(std::string* why) const {
  if (!estimator.isValid(why)) return false;
  if (mode != "remode" && mode != "ground_truth")
    return common::invalid(why,
                           "mode must be \"remode\" or \"ground_truth\", got \"" + mode + "\"");
  if (!ground_truth.isValid(why)) return false;
  if (ground_truth_buffer < 1) return common::invalid(why, "ground_truth/buffer must be >= 1");
  if (world_frame.empty()) return common::invalid(why, "world_frame must not be empty");
  if (cloud_stride_px < 1) return common::invalid(why, "cloud_stride_px must be >= 1");
  if (!(warn_period_s >= 0.0)) return common::invalid(why, "warn_period_s must be >= 0");
  return true;
}

DepthServer::DepthServer(const ros::NodeHandle& nh, const ros::NodeHandle& nh_private)
    : nh_(nh), nh_private_(nh_private) {
  Config& c = config_;
  auto& e = c.estimator;
  const ros::NodeHandle& p = nh_private_;
  try {
    ros_params::read(p, "world_frame", &c.world_frame);
    ros_params::read(p, "mode", &c.mode);
    ros_params::read(p, "ground_truth/variance_m2", &c.ground_truth.variance_m2);
    ros_params::read(p, "ground_truth/buffer", &c.ground_truth_buffer);
    ros_params::read(p, "cloud_stride_px", &c.cloud_stride_px);
    ros_params::read(p, "warn_period_s", &c.warn_period_s);
    ros_params::read(p, "num_sources", &e.num_sources);
    ros_params::read(p, "wait_keyframes", &e.wait_keyframes);
    ros_params::read(p, "max_pending", &e.max_pending);
    ros_params::read(p, "max_keyframes", &e.max_keyframes);
    ros_params::read(p, "min_depth_m", &e.min_depth_m);
    ros_params::read(p, "max_depth_m", &e.max_depth_m);
    ros_params::read(p, "min_baseline_m", &e.min_baseline_m);
    ros_params::read(p, "min_overlap", &e.min_overlap);
    ros_params::read(p, "target_match_dist_m", &e.target_match_dist_m);
    ros_params::readAngleDeg(p, "target_match_angle_deg", &e.target_match_angle_rad);
    ros_params::read(p, "sources_near_first", &e.sources_near_first);
    ros_params::read(p, "scene_sources/memory_refs", &e.scene_memory_refs);
    ros_params::read(p, "scene_sources/grid_cols", &e.scene_grid_cols);
    ros_params::read(p, "scene_sources/grid_rows", &e.scene_grid_rows);
    ros_params::read(p, "scene_sources/min_cells", &e.scene_min_cells);
    ros_params::read(p, "scene_sources/sample_px", &e.scene_sample_px);
    ros_params::read(p, "tv/enabled", &e.tv_enabled);
    ros_params::read(p, "tv/unconverged_weight", &e.tv_unconverged_weight);
    ros_params::read(p, "tv/lambda", &e.tv.lambda);
    ros_params::read(p, "tv/huber_eps", &e.tv.huber_eps);
    ros_params::read(p, "tv/iterations", &e.tv.iterations);
    ros_params::read(p, "tv/edge_alpha", &e.tv.edge_alpha);
    ros_params::read(p, "tv/edge_beta", &e.tv.edge_beta);
    ros_params::read(p, "tv/num_threads", &e.tv.num_threads);
    ros_params::read(p, "filter/patch_half_px", &e.filter.patch_half_px);
    ros_params::read(p, "filter/k_sigma", &e.filter.k_sigma);
    ros_params::read(p, "filter/min_zncc", &e.filter.min_zncc);
    ros_params::read(p, "filter/min_zncc_coarse", &e.filter.min_zncc_coarse);
    ros_params::read(p, "filter/ambiguity_margin", &e.filter.ambiguity_margin);
    ros_params::read(p, "filter/min_patch_stddev", &e.filter.min_patch_stddev);
    ros_params::read(p, "filter/coarse_threshold_px", &e.filter.coarse_threshold_px);
    ros_params::read(p, "filter/a0", &e.filter.a0);
    ros_params::read(p, "filter/b0", &e.filter.b0);
    ros_params::read(p, "filter/theta_inlier", &e.filter.theta_inlier);
    ros_params::read(p, "filter/theta_outlier", &e.filter.theta_outlier);
    ros_params::read(p, "filter/theta_var_m2", &e.filter.theta_var_m2);
    ros_params::read(p, "filter/num_threads", &e.filter.num_threads);
    e.post.theta_var_m2 = e.filter.theta_var_m2;  // one theta_var (section IV.A / IV.C)
    c.ground_truth.min_depth_m = e.min_depth_m;   // one depth range for both modes
    c.ground_truth.max_depth_m = e.max_depth_m;
    ros_params::read(p, "post/support_radius_px", &e.post.support_radius_px);
    ros_params::read(p, "post/min_support", &e.post.min_support);
    ros_params::read(p, "post/support_rel_depth", &e.post.support_rel_depth);
    ros_params::read(p, "post/interpolate", &e.post.interpolate);
    ros_params::read(p, "post/planar_check", &e.post.planar_check);
    ros_params::read(p, "post/wls_lambda", &e.post.wls_lambda);
    ros_params::read(p, "post/wls_sigma_color", &e.post.wls_sigma_color);
    ros_params::read(p, "post/grid_cell_px", &e.post.grid_cell_px);
    ros_params::read(p, "post/max_edge_m", &e.post.max_edge_m);
    ros_params::read(p, "post/plane_thr_m", &e.post.plane_thr_m);
    ros_params::read(p, "post/plane_thr_rel", &e.post.plane_thr_rel);
    ros_params::read(p, "post/min_planarity", &e.post.min_planarity);
    ros_params::read(p, "post/sigma_max_m", &e.post.sigma_max_m);
    ros_params::readAngleDeg(p, "heuristics/alpha0_deg", &e.heuristics.alpha0_rad);
    ros_params::readAngleDeg(p, "heuristics/sigma_prx_deg", &e.heuristics.sigma_prx_rad);
    ros_params::readAngleDeg(p, "heuristics/sigma_foc_deg", &e.heuristics.sigma_foc_rad);
    ros_params::rejectUnknown(p);
  } catch (const std::invalid_argument& ex) {
    ROS_FATAL_STREAM("depth_node: " << ex.what());
    throw;
  }
  std::string why;
  if (!c.isValid(&why)) {
    ROS_FATAL_STREAM("depth_node: invalid parameter: " << why);
    throw std::invalid_argument(why);
  }
  ROS_INFO_STREAM("depth_node: num_sources="
                  << e.num_sources << " wait_keyframes=" << e.wait_keyframes
                  << " max_pending=" << e.max_pending << " depth range [" << e.min_depth_m << ", "
                  << e.max_depth_m << "] m, filter: patch " << 2 * e.filter.patch_half_px + 1
                  << " px, min_zncc " << e.filter.min_zncc << ", theta_inlier "
                  << e.filter.theta_inlier << ", theta_var " << e.filter.theta_var_m2
                  << " m^2, a0/b0 " << e.filter.a0 << "/" << e.filter.b0 << ", threads "
                  << e.filter.num_threads << "; tv " << (e.tv_enabled ? "on" : "off") << " ("
                  << e.tv.iterations << " it, " << e.tv.num_threads
                  << " threads); post: interpolate " << (e.post.interpolate ? "on" : "off")
                  << ", planar check " << (e.post.planar_check ? "on" : "off") << ", cell "
                  << e.post.grid_cell_px << " px, max edge " << e.post.max_edge_m
                  << " m, f_pl >= " << e.post.min_planarity);
  ground_truth_mode_ = c.mode == "ground_truth";
  if (ground_truth_mode_)
    ROS_INFO_STREAM(
        "depth_node: mode ground_truth: true depth maps (ground_truth/depth), "
        "variance "
        << c.ground_truth.variance_m2 << " m^2, range [" << c.ground_truth.min_depth_m << ", "
        << c.ground_truth.max_depth_m << "] m");
  estimator_ = std::make_unique<depth::DepthEstimator>(e);
  depth_pub_ = nh_.advertise<DepthMap>("depth/depth_map", 10);
  cloud_pub_ = nh_.advertise<sensor_msgs::PointCloud2>("depth/cloud", 2);
  ack_pub_ = nh_.advertise<std_msgs::UInt32>("depth/ack", 100);
  started_pub_ = ros_checkpoint::announceStart(nh_, "depth/started");
  flush_srv_ = nh_.advertiseService("depth/flush", &DepthServer::flushService, this);
  keyframe_sub_ = nh_.subscribe("slam/keyframe", 100, &DepthServer::keyframeCallback, this);
  poses_sub_ = nh_.subscribe("slam/keyframe_poses", 10, &DepthServer::posesCallback, this);
  targets_sub_ = nh_.subscribe("planner/view_targets", 10, &DepthServer::viewTargetsCallback, this);
  if (ground_truth_mode_) {
    true_depth_sub_ =
        nh_.subscribe("ground_truth/depth", 10, &DepthServer::trueDepthCallback, this);
    skipped_pub_ = nh_.advertise<std_msgs::UInt32>("depth/skipped", 100);
  }
}

void DepthServer::publishSkipped(std::uint32_t keyframe_id) {
  std_msgs::UInt32 id;
  id.data = keyframe_id;
  skipped_pub_.publish(id);
}

void DepthServer::trueDepthCallback(const sensor_msgs::ImageConstPtr& msg) {
  true_depths_.push_back(msg);
  while (true_depths_.size() > static_cast<std::size_t>(config_.ground_truth_buffer))
    true_depths_.pop_front();
  matchTrueDepth();
}

void DepthServer::matchTrueDepth() {
  while (!waiting_keyframes_.empty()) {
    const KeyframeConstPtr kf = waiting_keyframes_.front();
    const ros::Time stamp = kf->header.stamp;
    sensor_msgs::ImageConstPtr match;
    bool newer_seen = false;
    for (const auto& d : true_depths_) {
      if (std::abs((d->header.stamp - stamp).toSec()) < 1e-4) match = d;
      if (d->header.stamp > stamp + ros::Duration(1e-4)) newer_seen = true;
    }
    if (!match) {
      // A later true depth has arrived and this one has not: it never will (dropped).
      if (newer_seen ||
          waiting_keyframes_.size() > static_cast<std::size_t>(config_.ground_truth_buffer)) {
        ++unmatched_keyframes_;
        AMVS_WARN_STREAM_THROTTLE(config_.warn_period_s, "depth_node: no true depth for keyframe "
                                                             << kf->id << " at t=" << stamp.toSec()
                                                             << " s (" << unmatched_keyframes_
                                                             << " so far)");
        publishSkipped(kf->id);
        waiting_keyframes_.pop_front();
        continue;
      }
      return;
    }
    waiting_keyframes_.pop_front();
    depth::DepthResult r;
    r.keyframe_id = kf->id;
    r.stamp_s = stamp.toSec();
    std::string why;
    bool ok = ros_conv::cameraFromCameraInfo(kf->camera_info, &r.camera, &why) &&
              ros_conv::transformFromPose(kf->pose, &r.T_W_C, &why);
    if (ok) {
      r.image = grayFromImage(kf->image, &why);
      ok = !r.image.empty();
    }
    cv::Mat depth;
    if (ok) {
      try {
        depth = cv_bridge::toCvShare(match, sensor_msgs::image_encodings::TYPE_32FC1)->image;
      } catch (const std::exception& ex) {
        why = std::string("true depth conversion failed: ") + ex.what();
        ok = false;
      }
    }
    if (ok && (depth.cols != r.image.cols || depth.rows != r.image.rows)) {
      why = "true depth and keyframe image differ in size";
      ok = false;
    }
    if (ok) ok = depth::groundTruthDepth(depth, config_.ground_truth, &r.depth, &why);
    if (!ok) {
      ++bad_keyframes_;
      AMVS_WARN_STREAM_THROTTLE(config_.warn_period_s, "depth_node: skipped keyframe "
                                                           << kf->id << ": " << why << " ("
                                                           << bad_keyframes_ << " skipped so far)");
      publishSkipped(kf->id);
      continue;
    }
    publish(r);
  }
}

void DepthServer::keyframeCallback(const KeyframeConstPtr& msg) {
  if (ground_truth_mode_) {
    waiting_keyframes_.push_back(msg);
    matchTrueDepth();
    std_msgs::UInt32 ack;
    ack.data = msg->id;
    ack_pub_.publish(ack);
    return;
  }
  depth::KeyframeData kf;
  kf.id = msg->id;
  kf.stamp_s = msg->header.stamp.toSec();
  kf.covisible_ids = msg->covisible_ids;
  kf.covisible_weights = msg->covisible_weights;
  std::string why;
  bool ok = ros_conv::cameraFromCameraInfo(msg->camera_info, &kf.camera, &why) &&
            ros_conv::transformFromPose(msg->pose, &kf.T_W_C, &why);
  if (ok) {
    kf.gray = grayFromImage(msg->image, &why);
    ok = !kf.gray.empty();
  }
  if (ok) ok = estimator_->addKeyframe(kf, &why);
  if (!ok) {
    ++bad_keyframes_;
    AMVS_WARN_STREAM_THROTTLE(config_.warn_period_s, "depth_node: skipped keyframe "
                                                         << msg->id << ": " << why << " ("
                                                         << bad_keyframes_ << " skipped so far)");
  } else {
    for (const depth::DepthResult& r : estimator_->processReady()) publish(r);
  }
  std_msgs::UInt32 ack;
  ack.data = msg->id;
  ack_pub_.publish(ack);
}

void DepthServer::posesCallback(const KeyframePosesConstPtr& msg) {
  std::vector<std::uint32_t> ids;
  std::vector<common::Transform> poses;
  const std::size_t n = std::min(msg->ids.size(), msg->poses.size());
  if (msg->ids.size() != msg->poses.size()) ++bad_pose_updates_;
  for (std::size_t i = 0; i < n; ++i) {
    common::Transform T;
    std::string why;
    if (!ros_conv::transformFromPose(msg->poses[i], &T, &why)) {
      ++bad_pose_updates_;
      AMVS_WARN_STREAM_THROTTLE(config_.warn_period_s, "depth_node: bad pose of keyframe "
                                                           << msg->ids[i] << ": " << why << " ("
                                                           << bad_pose_updates_ << " so far)");
      continue;
    }
    ids.push_back(msg->ids[i]);
    poses.push_back(T);
  }
  estimator_->updatePoses(ids, poses);
}

void DepthServer::viewTargetsCallback(const ViewTargetsConstPtr& msg) {
  std::vector<depth::ViewTargetData> targets;
  for (const auto& t : msg->targets) {
    depth::ViewTargetData d;
    std::string why;
    const Eigen::Vector3d p(t.target.x, t.target.y, t.target.z);
    const Eigen::Vector3d n(t.normal.x, t.normal.y, t.normal.z);
    if (!ros_conv::transformFromPose(t.reference_view, &d.T_W_ref, &why) || !p.allFinite() ||
        !n.allFinite()) {
      ++bad_targets_;
      AMVS_WARN_STREAM_THROTTLE(config_.warn_period_s,
                                "depth_node: skipped a view target: "
                                    << (why.empty() ? "non-finite target or normal" : why) << " ("
                                    << bad_targets_ << " so far)");
      continue;
    }
    d.segment = t.segment;
    d.target_W = p;
    d.normal_W = n;
    targets.push_back(d);
  }
  estimator_->setViewTargets(targets);
}

std::size_t DepthServer::flush() {
  const std::vector<depth::DepthResult> results = estimator_->flush();
  for (const depth::DepthResult& r : results) publish(r);
  return results.size();
}

bool DepthServer::flushService(std_srvs::Trigger::Request&, std_srvs::Trigger::Response& res) {
  const std::size_t n = flush();
  res.success = true;
  // The total lets the mission wait until surfel_node has received every depth map
  // (surfel/received) before it saves: the maps and this answer travel on separate
  // connections.
  res.message = "published " + std::to_string(n) + " pending depth maps; " +
                std::to_string(published_) + " depth maps in all";
  ROS_INFO_STREAM("depth_node: depth/flush: " << res.message);
  return true;
}

void DepthServer::flushOnShutdownSignal() {
  std::signal(SIGINT, onShutdownSignal);
  std::signal(SIGTERM, onShutdownSignal);
  shutdown_timer_ = nh_.createWallTimer(ros::WallDuration(kShutdownPollPeriodS),
                                        &DepthServer::shutdownTimer, this);
}

void DepthServer::shutdownTimer(const ros::WallTimerEvent&) {
  if (!g_shutdown_signal) return;
  shutdown_timer_.stop();
  const std::size_t n = flush();
  ROS_INFO_STREAM("depth_node: shutting down: published " << n << " pending depth maps");
  // Give the transport a moment to send them before the connections close.
  if (n > 0) ros::WallDuration(kShutdownSendWaitS).sleep();
  ros::requestShutdown();
}

void DepthServer::publish(const depth::DepthResult& r) {
  std_msgs::Header header;
  header.stamp.fromSec(r.stamp_s);
  header.frame_id = config_.world_frame;
  DepthMap msg;
  msg.header = header;
  msg.keyframe_id = r.keyframe_id;
  msg.pose = ros_conv::poseFromTransform(r.T_W_C);
  msg.camera_info = ros_conv::cameraInfoFromCamera(r.camera, header);
  namespace enc = sensor_msgs::image_encodings;
  msg.depth = *cv_bridge::CvImage(header, enc::TYPE_32FC1, r.depth.depth_m).toImageMsg();
  msg.variance = *cv_bridge::CvImage(header, enc::TYPE_32FC1, r.depth.variance_m2).toImageMsg();
  msg.image = *cv_bridge::CvImage(header, enc::MONO8, r.image).toImageMsg();
  msg.flags = *cv_bridge::CvImage(header, enc::MONO8, r.depth.flags).toImageMsg();
  msg.source_ids = r.source_ids;
  depth_pub_.publish(msg);
  ++published_;
  double med_ms = 0.0;
  if (!r.update_ms.empty()) {
    std::vector<double> v = r.update_ms;
    std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
    med_ms = v[v.size() / 2];
  }
  ROS_INFO_STREAM("depth_node: keyframe "
                  << r.keyframe_id << ": " << r.source_ids.size() << " sources"
                  << (r.used_view_target ? " (view target)" : "") << ", converged "
                  << r.depth.converged << ", interpolated " << r.depth.interpolated << ", outliers "
                  << r.depth.removed_outliers << "; update " << med_ms << " ms (median), tv "
                  << r.tv_ms << " ms, post " << r.post_ms << " ms");

  if (cloud_pub_.getNumSubscribers() == 0) return;
  std::vector<Eigen::Vector3d> points_W;
  std::vector<float> intensity;
  const int s = config_.cloud_stride_px;
  for (int y = 0; y < r.depth.depth_m.rows; y += s) {
    for (int x = 0; x < r.depth.depth_m.cols; x += s) {
      const float d = r.depth.depth_m.at<float>(y, x);
      if (!std::isfinite(d)) continue;
      points_W.push_back(r.T_W_C * r.camera.unproject(Eigen::Vector2d(x, y), d));
      intensity.push_back(r.image.at<uchar>(y, x));
    }
  }
  cloud_pub_.publish(ros_conv::cloudFromPoints(points_W, intensity, header));
}

}  // namespace active_mvs
