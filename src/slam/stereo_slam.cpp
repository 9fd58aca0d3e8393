#include "active_mvs/slam/stereo_slam.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <unordered_map>

#include "active_mvs/common/validation.h"

namespace active_mvs {
namespace slam {

const char* const kTrackStateNames[3] = {"not_initialised", "tracking", "lost"};

namespace {

double msSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

/// Features of a frame by grid cell, for the search around a projected point.
class FeatureGrid {
 public:
  FeatureGrid(const StereoFeatures& f, int width, int height, int cell_px)
      : cell_(cell_px),
        cols_((width + cell_px - 1) / cell_px),
        rows_((height + cell_px - 1) / cell_px),
        cells_(cols_ * rows_) {
    for (std::size_t i = 0; i < f.size(); ++i) {
      const int cx = std::clamp(static_cast<int>(f.uv[i].x()) / cell_, 0, cols_ - 1);
      const int cy = std::clamp(static_cast<int>(f.uv[i].y()) / cell_, 0, rows_ - 1);
      cells_[cy * cols_ + cx].push_back(static_cast<int>(i));
    }
  }
  template <typename F>
  void forEachNear(const Eigen::Vector2d& uv, double r, F&& fn) const {
    const int x0 = std::max(0, static_cast<int>((uv.x() - r) / cell_));
    const int x1 = std::min(cols_ - 1, static_cast<int>((uv.x() + r) / cell_));
    const int y0 = std::max(0, static_cast<int>((uv.y() - r) / cell_));
    const int y1 = std::min(rows_ - 1, static_cast<int>((uv.y() + r) / cell_));
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x)
        for (int i : cells_[y * cols_ + x]) fn(i);
  }

 private:
  int cell_, cols_, rows_;
  std::vector<std::vector<int>> cells_;
};

}  // namespace

bool StereoSlam::Config::isValid(std::string* why) const {
  std::string sub;
  if (!features.isValid(&sub)) return common::invalid(why, "features: " + sub);
  if (!tracking.isValid(&sub)) return common::invalid(why, "tracking: " + sub);
  if (!bundle.isValid(&sub)) return common::invalid(why, "bundle: " + sub);
  if (!pose_graph.isValid(&sub)) return common::invalid(why, "pose_graph: " + sub);
  if (keyframe_interval < 1) return common::invalid(why, "keyframe_interval must be >= 1");
  if (min_inliers < tracking.min_matches)
    return common::invalid(why, "min_inliers must be >= tracking.min_matches");
  if (weak_inliers < min_inliers)
    return common::invalid(why, "weak_inliers must be >= min_inliers");
  if (min_init_stereo < min_inliers)
    return common::invalid(why, "min_init_stereo must be >= min_inliers");
  if (local_keyframes < 1 || local_covisible < 0)
    return common::invalid(why, "local_keyframes must be >= 1 and local_covisible >= 0");
  if (!(search_radius_px > 0.0 && refine_radius_px > 0.0))
    return common::invalid(why, "search_radius_px and refine_radius_px must be > 0");
  if (max_match_hamming < 1 || max_match_hamming > 256)
    return common::invalid(why, "max_match_hamming must be in [1, 256]");
  if (!(match_ratio > 0.0 && match_ratio <= 1.0))
    return common::invalid(why, "match_ratio must be in (0, 1]");
  if (!(max_new_point_depth_m > 0.0)) return common::invalid(why, "max_new_point_depth_m > 0");
  if (ba_window < 1 || ba_max_fixed < 0)
    return common::invalid(why, "ba_window >= 1, ba_max_fixed >= 0");
  if (max_covisible < 0) return common::invalid(why, "max_covisible must be >= 0");
  if (loop_min_gap < 1) return common::invalid(why, "loop_min_gap must be >= 1");
  if (!(loop_search_radius_m > 0.0 && loop_max_angle_rad > 0.0))
    return common::invalid(why, "loop_search_radius_m and loop_max_angle_rad must be > 0");
  if (loop_min_inliers < tracking.min_matches)
    return common::invalid(why, "loop_min_inliers must be >= tracking.min_matches");
  if (loop_max_candidates < 1) return common::invalid(why, "loop_max_candidates must be >= 1");
  if (!(relocalise_radius_m > 0.0)) return common::invalid(why, "relocalise_radius_m must be > 0");
  if (!(global_ba_max_time_s > 0.0))
    return common::invalid(why, "global_ba_max_time_s must be > 0");
  if (reinitialise_after_frames < 1)
    return common::invalid(why, "reinitialise_after_frames must be >= 1");
  return true;
}

StereoSlam::StereoSlam(const Config& config, const common::PinholeCamera& camera, double baseline_m)
    : config_(config),
      camera_(camera),
      baseline_m_(baseline_m),
      extractor_(config.features, camera, baseline_m) {
  if (config_.backend_thread) backend_ = std::thread([this] { backendLoop(); });
}

StereoSlam::~StereoSlam() {
  {
    std::lock_guard<std::mutex> l(queue_mutex_);
    stop_ = true;
  }
  queue_cv_.notify_all();
  if (backend_.joinable()) backend_.join();
}

double StereoSlam::scaleSigma(int octave) const {
  return std::pow(static_cast<double>(config_.features.scale_factor), octave);
}

// ---------------------------------------------------------------------------------------
// Tracking

bool StereoSlam::track(const cv::Mat& left, const cv::Mat& right, double stamp_s, FrameResult* r,
                       std::string* why) {
  *r = FrameResult();
  if (!std::isfinite(stamp_s) || !(stamp_s > last_stamp_s_)) {
    if (why != nullptr) *why = "frame time not after the previous frame's";
    return false;
  }
  StereoFeatures f;
  if (!extractor_.extract(left, right, &f, why)) return false;
  last_stamp_s_ = stamp_s;
  ++frame_index_;
  r->features = static_cast<int>(f.size());
  r->stereo = static_cast<int>(f.stereoCount());
  bool ok = false;
  if (state_ == TrackState::kNotInitialised) {
    ok = initialise(f, r);
  } else if (state_ == TrackState::kTracking) {
    ok = trackLocalMap(f, r);
    if (!ok) {
      state_ = TrackState::kLost;
      lost_frames_ = 0;
    }
  } else {
    ok = relocalise(f, r);
    if (!ok && ++lost_frames_ >= config_.reinitialise_after_frames) {
      // Lost too long: a new map part from this frame's stereo points at the last pose
      // (dead reckoning), so that the mission goes on; the loop closure may join it later.
      {
        std::lock_guard<std::mutex> l(map_mutex_);
        if (correction_pending_) T_W_last_ = correction_ * T_W_last_;
        correction_pending_ = false;
      }
      T_W_C0_ = T_W_last_;
      ok = initialise(f, r);
    }
  }
  r->state = state_;
  r->ok = ok && r->T_W_C.matrix().allFinite();
  std::lock_guard<std::mutex> l(map_mutex_);
  ++stats_.frames;
  if (r->ok)
    ++stats_.tracked;
  else
    ++stats_.lost;
  if (r->relocalised) ++stats_.relocalisations;
  return true;
}

bool StereoSlam::initialise(const StereoFeatures& f, FrameResult* r) {
  if (static_cast<int>(f.stereoCount()) < config_.min_init_stereo) return false;
  T_W_last_ = T_W_C0_;
  velocity_ = common::Transform::Identity();
  state_ = TrackState::kTracking;
  r->T_W_C = T_W_last_;
  r->inliers = r->stereo;
  insertKeyframe(f, T_W_last_, {}, {}, r);
  return true;
}

std::vector<StereoSlam::LocalPoint> StereoSlam::localMap(
    std::vector<std::array<unsigned char, 32>>* desc) {
  // Caller holds map_mutex_.
  std::vector<LocalPoint> local;
  const int n = static_cast<int>(keyframes_.size());
  if (n == 0) return local;
  std::vector<int> kfs;
  for (int k = std::max(0, n - config_.local_keyframes); k < n; ++k) kfs.push_back(k);
  // The best covisible keyframes of the newest one (after a loop closure: the old ones).
  std::unordered_map<int, int> shared;
  for (int pid : keyframes_[n - 1].point) {
    if (pid < 0 || points_[pid].bad) continue;
    for (const auto& o : points_[pid].obs)
      if (o.first < n - config_.local_keyframes) ++shared[o.first];
  }
  std::vector<std::pair<int, int>> cov(shared.begin(), shared.end());
  std::sort(cov.begin(), cov.end(), [](const auto& a, const auto& b) {
    return a.second != b.second ? a.second > b.second : a.first > b.first;
  });
  for (int i = 0; i < std::min<int>(config_.local_covisible, cov.size()); ++i)
    kfs.push_back(cov[i].first);
  std::vector<char> taken(points_.size(), 0);
  for (int k : kfs) {
    for (int pid : keyframes_[k].point) {
      if (pid < 0 || taken[pid] || points_[pid].bad) continue;
      taken[pid] = 1;
      local.push_back({pid, points_[pid].p_W, nullptr});
      desc->push_back(points_[pid].descriptor);
    }
  }
  for (std::size_t i = 0; i < local.size(); ++i) local[i].descriptor = (*desc)[i].data();
  return local;
}

std::vector<StereoSlam::Match> StereoSlam::matchProjected(const StereoFeatures& f,
                                                          const std::vector<LocalPoint>& local,
                                                          const common::Transform& T_W_C,
                                                          double radius_px) const {
  std::vector<Match> matches(f.size());
  std::vector<int> best_dist(f.size(), 1 << 20);
  const FeatureGrid grid(f, camera_.width(), camera_.height(), 24);
  const common::Transform T_C_W = T_W_C.inverse(Eigen::Isometry);
  const double r2 = radius_px * radius_px;
  for (const LocalPoint& lp : local) {
    const Eigen::Vector3d p_C = T_C_W * lp.p_W;
    if (p_C.z() < 0.1) continue;
    const Eigen::Vector2d uv = camera_.project(p_C);
    if (!camera_.inImage(uv, 2.0)) continue;
    int best = 1 << 20, second = 1 << 20, best_i = -1;
    grid.forEachNear(uv, radius_px, [&](int i) {
      if ((f.uv[i].cast<double>() - uv).squaredNorm() > r2) return;
      const int d = hammingDistance(lp.descriptor, f.descriptors.ptr<unsigned char>(i));
      if (d < best) {
        second = best;
        best = d;
        best_i = i;
      } else if (d < second) {
        second = d;
      }
    });
    if (best_i < 0 || best > config_.max_match_hamming || best >= config_.match_ratio * second)
      continue;
    if (best < best_dist[best_i]) {  // one point per feature: the closest descriptor
      best_dist[best_i] = best;
      matches[best_i].point = lp.id;
      matches[best_i].p_W = lp.p_W;
    }
  }
  return matches;
}

PoseEstimate StereoSlam::estimate(const StereoFeatures& f, const std::vector<Match>& matches,
                                  const common::Transform& T_W_C_guess, bool ransac,
                                  unsigned seed) const {
  std::vector<PointObservation> obs;
  std::vector<int> feature;
  for (std::size_t i = 0; i < matches.size(); ++i) {
    if (matches[i].point < 0) continue;
    PointObservation o;
    o.p_W = matches[i].p_W;
    o.uv = f.uv[i].cast<double>();
    o.u_right = f.u_right[i];
    o.sigma_px = scaleSigma(f.octave[i]);
    obs.push_back(o);
    feature.push_back(static_cast<int>(i));
  }
  PoseEstimate out;
  out.inlier.assign(f.size(), false);
  if (static_cast<int>(obs.size()) < config_.tracking.min_matches) return out;
  common::Transform T_init = T_W_C_guess.inverse(Eigen::Isometry);
  std::vector<bool> mask;
  if (ransac) {
    const PoseEstimate pnp = solvePnpRansac(obs, camera_, &T_init, config_.tracking, seed);
    if (pnp.ok) {
      T_init = pnp.T_C_W;
      mask = pnp.inlier;
    }
  }
  const PoseEstimate ref = refinePose(obs, camera_, baseline_m_, T_init, mask, config_.tracking);
  out.ok = ref.ok;
  out.T_C_W = ref.T_C_W;
  out.inliers = ref.inliers;
  for (std::size_t k = 0; k < obs.size() && k < ref.inlier.size(); ++k)
    out.inlier[feature[k]] = ref.inlier[k];
  return out;
}

bool StereoSlam::trackLocalMap(const StereoFeatures& f, FrameResult* r) {
  std::vector<std::array<unsigned char, 32>> desc;
  std::vector<LocalPoint> local;
  {
    std::lock_guard<std::mutex> l(map_mutex_);
    if (correction_pending_) T_W_last_ = correction_ * T_W_last_;
    correction_pending_ = false;
    desc.reserve(8192);
    local = localMap(&desc);
  }
  const common::Transform T_pred = T_W_last_ * velocity_;
  std::vector<Match> m = matchProjected(f, local, T_pred, config_.search_radius_px);
  PoseEstimate est = estimate(f, m, T_pred, true, static_cast<unsigned>(frame_index_));
  if (!est.ok || est.inliers < config_.min_inliers) {
    // A jump the motion model did not predict: wider, around the last pose.
    m = matchProjected(f, local, T_W_last_, 3.0 * config_.search_radius_px);
    est = estimate(f, m, T_W_last_, true, static_cast<unsigned>(frame_index_) + 7u);
  }
  r->matches = static_cast<int>(
      std::count_if(m.begin(), m.end(), [](const Match& x) { return x.point >= 0; }));
  if (!est.ok || est.inliers < config_.min_inliers) {
    r->inliers = est.inliers;
    return false;
  }
  // Second round: more matches, closer, at the refined pose.
  common::Transform T = est.T_C_W.inverse(Eigen::Isometry);
  std::vector<Match> m2 = matchProjected(f, local, T, config_.refine_radius_px);
  PoseEstimate est2 = estimate(f, m2, T, false, 0);
  if (est2.ok && est2.inliers >= est.inliers) {
    est = est2;
    m = m2;
    T = est.T_C_W.inverse(Eigen::Isometry);
  }
  r->inliers = est.inliers;
  r->T_W_C = T;
  velocity_ = T_W_last_.inverse(Eigen::Isometry) * T;
  T_W_last_ = T;
  ++frames_since_keyframe_;
  const bool weak = est.inliers < config_.weak_inliers && frames_since_keyframe_ >= 2;
  if (frames_since_keyframe_ >= config_.keyframe_interval || weak)
    insertKeyframe(f, T, m, est.inlier, r);
  return true;
}

std::vector<StereoSlam::LocalPoint> StereoSlam::keyframePoints(
    int kf, int span, std::vector<std::array<unsigned char, 32>>* desc) const {
  std::vector<LocalPoint> pts;
  std::vector<char> taken(points_.size(), 0);
  const int n = static_cast<int>(keyframes_.size());
  for (int k = std::max(0, kf - span); k <= std::min(n - 1, kf + span); ++k) {
    for (int pid : keyframes_[k].point) {
      if (pid < 0 || taken[pid] || points_[pid].bad) continue;
      taken[pid] = 1;
      pts.push_back({pid, points_[pid].p_W, nullptr});
      desc->push_back(points_[pid].descriptor);
    }
  }
  for (std::size_t i = 0; i < pts.size(); ++i) pts[i].descriptor = (*desc)[i].data();
  return pts;
}

PoseEstimate StereoSlam::matchPoints(const StereoFeatures& f, const std::vector<LocalPoint>& points,
                                     std::vector<Match>* matches, unsigned seed) const {
  matches->assign(f.size(), Match());
  std::vector<int> best_dist(f.size(), 1 << 20);
  std::vector<int> best_point(f.size(), -1);
  // For each feature its nearest point by descriptor, ratio-tested; one feature per point.
  for (std::size_t i = 0; i < f.size(); ++i) {
    const unsigned char* d = f.descriptors.ptr<unsigned char>(static_cast<int>(i));
    int best = 1 << 20, second = 1 << 20, bj = -1;
    for (std::size_t j = 0; j < points.size(); ++j) {
      const int h = hammingDistance(d, points[j].descriptor);
      if (h < best) {
        second = best;
        best = h;
        bj = static_cast<int>(j);
      } else if (h < second) {
        second = h;
      }
    }
    if (bj < 0 || best > 50 || best >= 0.8 * second) continue;
    best_dist[i] = best;
    best_point[i] = bj;
  }
  std::unordered_map<int, int> owner;  // point index -> feature
  for (std::size_t i = 0; i < f.size(); ++i) {
    if (best_point[i] < 0) continue;
    auto it = owner.find(best_point[i]);
    if (it == owner.end() || best_dist[i] < best_dist[it->second]) owner[best_point[i]] = i;
  }
  std::vector<PointObservation> obs;
  std::vector<int> feature;
  for (const auto& [j, i] : owner) {
    (*matches)[i].point = points[j].id;
    (*matches)[i].p_W = points[j].p_W;
  }
  for (std::size_t i = 0; i < f.size(); ++i) {
    if ((*matches)[i].point < 0) continue;
    obs.push_back(
        {(*matches)[i].p_W, f.uv[i].cast<double>(), f.u_right[i], scaleSigma(f.octave[i])});
    feature.push_back(static_cast<int>(i));
  }
  PoseEstimate out;
  out.inlier.assign(f.size(), false);
  const PoseEstimate pnp = solvePnpRansac(obs, camera_, nullptr, config_.tracking, seed);
  if (!pnp.ok) return out;
  const PoseEstimate ref =
      refinePose(obs, camera_, baseline_m_, pnp.T_C_W, pnp.inlier, config_.tracking);
  out.ok = ref.ok;
  out.T_C_W = ref.T_C_W;
  out.inliers = ref.inliers;
  for (std::size_t k = 0; k < feature.size(); ++k) out.inlier[feature[k]] = ref.inlier[k];
  return out;
}

PoseEstimate StereoSlam::matchKeyframe(const StereoFeatures& f, int kf,
                                       std::vector<Match>* matches, unsigned seed) const {
  // The points point into desc, which must outlive the matching.
  std::vector<std::array<unsigned char, 32>> desc;
  std::vector<LocalPoint> pts;
  {
    std::lock_guard<std::mutex> l(map_mutex_);
    desc.reserve(8192);
    pts = keyframePoints(kf, 2, &desc);
  }
  return matchPoints(f, pts, matches, seed);
}

bool StereoSlam::relocalise(const StereoFeatures& f, FrameResult* r) {
  if (f.size() < static_cast<std::size_t>(config_.min_inliers)) return false;
  std::vector<std::pair<double, int>> cand;
  {
    std::lock_guard<std::mutex> l(map_mutex_);
    if (correction_pending_) T_W_last_ = correction_ * T_W_last_;
    correction_pending_ = false;
    for (std::size_t k = 0; k < keyframes_.size(); ++k) {
      const double d = (keyframes_[k].T_W_C.translation() - T_W_last_.translation()).norm();
      if (d < config_.relocalise_radius_m) cand.emplace_back(d, static_cast<int>(k));
    }
  }
  std::sort(cand.begin(), cand.end());
  if (cand.size() > 3) cand.resize(3);
  for (const auto& [d, k] : cand) {
    std::vector<Match> m;
    const PoseEstimate est = matchKeyframe(f, k, &m, static_cast<unsigned>(frame_index_));
    if (!est.ok || est.inliers < config_.min_inliers) continue;
    // Found: continue against the local map from there.
    T_W_last_ = est.T_C_W.inverse(Eigen::Isometry);
    velocity_ = common::Transform::Identity();
    state_ = TrackState::kTracking;
    if (!trackLocalMap(f, r)) {
      state_ = TrackState::kLost;
      return false;
    }
    r->relocalised = true;
    return true;
  }
  return false;
}

// ---------------------------------------------------------------------------------------
// Keyframes

void StereoSlam::insertKeyframe(StereoFeatures f, const common::Transform& T_W_C_tracked,
                                const std::vector<Match>& matches, const std::vector<bool>& inlier,
                                FrameResult* r) {
  int k = 0;
  {
    std::lock_guard<std::mutex> l(map_mutex_);
    common::Transform T_W_C = T_W_C_tracked;
    if (correction_pending_) {  // a loop closure after this frame's local map was taken
      T_W_C = correction_ * T_W_C;
      T_W_last_ = correction_ * T_W_last_;
      correction_pending_ = false;
      r->T_W_C = T_W_C;
    }
    k = static_cast<int>(keyframes_.size());
    Keyframe kf;
    kf.T_W_C = T_W_C;
    kf.point.assign(f.size(), -1);
    for (std::size_t i = 0; i < f.size(); ++i) {
      const bool matched = i < matches.size() && matches[i].point >= 0 && i < inlier.size() &&
                           inlier[i] && !points_[matches[i].point].bad;
      if (matched) {
        kf.point[i] = matches[i].point;
        points_[matches[i].point].obs.emplace_back(k, static_cast<int>(i));
      } else if (f.depth_m[i] > 0.0f && f.depth_m[i] <= config_.max_new_point_depth_m) {
        MapPoint p;
        p.p_W =
            T_W_C * triangulateStereo(camera_, baseline_m_, f.uv[i].cast<double>(), f.u_right[i]);
        std::copy_n(f.descriptors.ptr<unsigned char>(static_cast<int>(i)), 32,
                    p.descriptor.begin());
        p.ref_keyframe = k;
        p.obs.emplace_back(k, static_cast<int>(i));
        kf.point[i] = static_cast<int>(points_.size());
        points_.push_back(std::move(p));
      }
    }
    kf.features = std::move(f);
    // Covisibility: keyframes sharing this one's map points, most shared first.
    std::unordered_map<int, int> shared;
    for (int pid : kf.point) {
      if (pid < 0) continue;
      for (const auto& o : points_[pid].obs)
        if (o.first != k) ++shared[o.first];
    }
    std::vector<std::pair<int, int>> cov(shared.begin(), shared.end());
    std::sort(cov.begin(), cov.end(), [](const auto& a, const auto& b) {
      return a.second != b.second ? a.second > b.second : a.first < b.first;
    });
    for (int i = 0; i < std::min<int>(config_.max_covisible, cov.size()); ++i) {
      r->covisible_ids.push_back(static_cast<std::uint32_t>(cov[i].first));
      r->covisible_weights.push_back(static_cast<std::uint32_t>(cov[i].second));
    }
    keyframes_.push_back(std::move(kf));
    stats_.keyframes = keyframes_.size();
    stats_.map_points = points_.size();
  }
  r->is_keyframe = true;
  r->keyframe_id = static_cast<std::uint32_t>(k);
  frames_since_keyframe_ = 0;
  if (config_.backend_thread) {
    {
      std::lock_guard<std::mutex> l(queue_mutex_);
      queue_.push_back(k);
    }
    queue_cv_.notify_one();
  } else {
    processKeyframe(k);
  }
}

// ---------------------------------------------------------------------------------------
// Back end

void StereoSlam::backendLoop() {
  while (true) {
    int k = -1;
    {
      std::unique_lock<std::mutex> l(queue_mutex_);
      queue_cv_.wait(l, [this] { return stop_ || !queue_.empty(); });
      if (stop_) return;
      k = queue_.back();  // behind: only the newest (its BA window covers the others)
      queue_.clear();
      busy_ = true;
    }
    processKeyframe(k);
    {
      std::lock_guard<std::mutex> l(queue_mutex_);
      busy_ = false;
    }
    idle_cv_.notify_all();
  }
}

void StereoSlam::waitIdle() {
  if (!config_.backend_thread) return;
  std::unique_lock<std::mutex> l(queue_mutex_);
  idle_cv_.wait(l, [this] { return queue_.empty() && !busy_; });
}

void StereoSlam::processKeyframe(int kf) {
  if (config_.local_bundle) localBundle(kf, config_.ba_window, config_.bundle);
  if (!config_.loop_closure || kf - last_loop_keyframe_ <= config_.loop_min_gap / 2) return;
  if (detectAndCloseLoop(kf) && config_.global_bundle_after_loop) {
    // The pose graph moved keyframes and points rigidly; a BA over everything makes the
    // map consistent again across the loop (the fused points now tie its two ends).
    BundleConfig global = config_.bundle;
    global.max_time_s = config_.global_ba_max_time_s;
    localBundle(kf, kf + 1, global);
  }
}

void StereoSlam::localBundle(int kf, int window, const BundleConfig& bundle_config) {
  const auto t0 = std::chrono::steady_clock::now();
  BundleProblem problem;
  std::vector<int> cam_kf, point_id;
  std::vector<std::pair<int, int>> obs_ref;  // (keyframe, feature) of each observation
  {
    std::lock_guard<std::mutex> l(map_mutex_);
    const int first = std::max(0, kf - window + 1);
    std::unordered_map<int, int> cam_index;
    for (int k = first; k <= kf; ++k) {
      cam_index[k] = static_cast<int>(cam_kf.size());
      cam_kf.push_back(k);
      problem.cameras.push_back({keyframes_[k].T_W_C.inverse(Eigen::Isometry), k == 0});
    }
    // The window's points, and the other keyframes that see them most (held fixed).
    std::vector<int> pts;
    std::vector<char> taken(points_.size(), 0);
    std::unordered_map<int, int> outside;
    for (int k = first; k <= kf; ++k) {
      for (int pid : keyframes_[k].point) {
        if (pid < 0 || taken[pid] || points_[pid].bad) continue;
        taken[pid] = 1;
        pts.push_back(pid);
        for (const auto& o : points_[pid].obs)
          if (o.first < first || o.first > kf) ++outside[o.first];
      }
    }
    std::vector<std::pair<int, int>> fixed(outside.begin(), outside.end());
    std::sort(fixed.begin(), fixed.end(), [](const auto& a, const auto& b) {
      return a.second != b.second ? a.second > b.second : a.first > b.first;
    });
    if (static_cast<int>(fixed.size()) > config_.ba_max_fixed) fixed.resize(config_.ba_max_fixed);
    for (const auto& [k, n] : fixed) {
      cam_index[k] = static_cast<int>(cam_kf.size());
      cam_kf.push_back(k);
      problem.cameras.push_back({keyframes_[k].T_W_C.inverse(Eigen::Isometry), true});
    }
    if (fixed.empty() && first > 0) problem.cameras[0].fixed = true;  // hold the gauge
    for (int pid : pts) {
      const int pi = static_cast<int>(problem.points_W.size());
      problem.points_W.push_back(points_[pid].p_W);
      point_id.push_back(pid);
      for (const auto& o : points_[pid].obs) {
        auto it = cam_index.find(o.first);
        if (it == cam_index.end()) continue;
        const StereoFeatures& f = keyframes_[o.first].features;
        BundleProblem::Observation ob;
        ob.camera = it->second;
        ob.point = pi;
        ob.uv = f.uv[o.second].cast<double>();
        ob.u_right = f.u_right[o.second];
        ob.sigma_px = scaleSigma(f.octave[o.second]);
        problem.observations.push_back(ob);
        obs_ref.push_back(o);
      }
    }
  }
  const BundleResult res = solveBundle(camera_, baseline_m_, bundle_config, &problem);
  if (!res.ok) return;
  PoseUpdate update;
  {
    std::lock_guard<std::mutex> l(map_mutex_);
    for (std::size_t c = 0; c < cam_kf.size(); ++c) {
      if (problem.cameras[c].fixed) continue;
      keyframes_[cam_kf[c]].T_W_C = problem.cameras[c].T_C_W.inverse(Eigen::Isometry);
      update.ids.push_back(static_cast<std::uint32_t>(cam_kf[c]));
      update.T_W_C.push_back(keyframes_[cam_kf[c]].T_W_C);
    }
    for (std::size_t i = 0; i < point_id.size(); ++i)
      if (!points_[point_id[i]].bad) points_[point_id[i]].p_W = problem.points_W[i];
    // Outlier observations leave their point; a point nobody sees any more is dropped.
    for (std::size_t i = 0; i < obs_ref.size(); ++i) {
      if (!res.outlier[i]) continue;
      const int pid = point_id[problem.observations[i].point];
      const auto [k, feat] = obs_ref[i];
      if (keyframes_[k].point[feat] != pid) continue;
      keyframes_[k].point[feat] = -1;
      auto& obs = points_[pid].obs;
      obs.erase(std::remove(obs.begin(), obs.end(), obs_ref[i]), obs.end());
      if (obs.empty()) points_[pid].bad = true;
    }
    ++stats_.bundle_runs;
    stats_.bundle_ms_total += msSince(t0);
    if (!update.ids.empty()) updates_.push_back(std::move(update));
    // Nobody taking them: keep the newest (a loop closure's update holds every keyframe).
    while (updates_.size() > 200) updates_.pop_front();
  }
}

bool StereoSlam::detectAndCloseLoop(int kf) {
  const auto t0 = std::chrono::steady_clock::now();
  StereoFeatures f;
  common::Transform T_W_kf;
  std::vector<std::pair<double, int>> cand;
  {
    std::lock_guard<std::mutex> l(map_mutex_);
    f = keyframes_[kf].features;
    T_W_kf = keyframes_[kf].T_W_C;
    const Eigen::Vector3d z = T_W_kf.linear().col(2);
    for (int j = 0; j + config_.loop_min_gap <= kf; ++j) {
      const common::Transform& T = keyframes_[j].T_W_C;
      const double d = (T.translation() - T_W_kf.translation()).norm();
      const double angle = std::acos(std::clamp(T.linear().col(2).dot(z), -1.0, 1.0));
      if (d < config_.loop_search_radius_m && angle < config_.loop_max_angle_rad)
        cand.emplace_back(d, j);
    }
  }
  std::sort(cand.begin(), cand.end());
  if (static_cast<int>(cand.size()) > config_.loop_max_candidates)
    cand.resize(config_.loop_max_candidates);
  int loop_kf = -1;
  PoseEstimate loop;
  std::vector<Match> loop_matches;
  for (const auto& [d, j] : cand) {
    std::vector<Match> m;
    const PoseEstimate est = matchKeyframe(f, j, &m, static_cast<unsigned>(kf));
    // Verified: enough inliers, and a correction no larger than the search radius.
    const bool plausible =
        est.ok && (est.T_C_W.inverse(Eigen::Isometry).translation() - T_W_kf.translation()).norm() <
                      config_.loop_search_radius_m;
    if (est.ok && est.inliers >= config_.loop_min_inliers && plausible) {
      loop_kf = j;
      loop = est;
      loop_matches = std::move(m);
      break;
    }
  }
  std::unique_lock<std::mutex> l(map_mutex_);
  if (loop_kf < 0) {
    stats_.loop_ms_total += msSince(t0);
    if (!cand.empty()) ++stats_.loop_candidates_rejected;
    return false;
  }
  // The pose graph over all keyframes so far: consecutive keyframes, the strongly
  // covisible pairs, and the loop (the keyframe's pose in the old map part).
  const int n = static_cast<int>(keyframes_.size());
  std::vector<common::Transform> before(n), after;
  for (int k = 0; k < n; ++k) before[k] = keyframes_[k].T_W_C;
  std::vector<PoseGraphEdge> edges;
  auto rel = [&](int i, int j) { return before[i].inverse(Eigen::Isometry) * before[j]; };
  for (int k = 0; k + 1 < n; ++k) edges.push_back({k, k + 1, rel(k, k + 1), 1.0, false});
  std::map<std::pair<int, int>, int> shared;
  for (const MapPoint& p : points_) {
    if (p.bad) continue;
    for (std::size_t a = 0; a < p.obs.size(); ++a)
      for (std::size_t b = a + 1; b < p.obs.size(); ++b) {
        const int i = std::min(p.obs[a].first, p.obs[b].first);
        const int j = std::max(p.obs[a].first, p.obs[b].first);
        if (j > i + 1) ++shared[{i, j}];
      }
  }
  for (const auto& [ij, count] : shared)
    if (count >= 100) edges.push_back({ij.first, ij.second, rel(ij.first, ij.second), 1.0, false});
  const common::Transform T_W_kf_loop = loop.T_C_W.inverse(Eigen::Isometry);
  edges.push_back(
      {loop_kf, kf, before[loop_kf].inverse(Eigen::Isometry) * T_W_kf_loop, 10.0, false});
  after = before;
  // Solved without the lock: the tracker goes on meanwhile; the keyframes it adds are
  // moved with the newest one of the graph.
  l.unlock();
  const PoseGraphResult pg = optimisePoseGraph(edges, {0}, config_.pose_graph, &after);
  l.lock();
  stats_.loop_ms_total += msSince(t0);
  if (!pg.ok) return false;
  const int n_now = static_cast<int>(keyframes_.size());
  std::vector<common::Transform> move(n_now);
  for (int k = 0; k < n_now; ++k) {
    move[k] = k < n ? after[k] * before[k].inverse(Eigen::Isometry) : move[n - 1];
    keyframes_[k].T_W_C = k < n ? after[k] : move[k] * keyframes_[k].T_W_C;
  }
  // Every map point moves with its reference keyframe.
  for (MapPoint& p : points_)
    if (p.ref_keyframe >= 0 && p.ref_keyframe < n_now) p.p_W = move[p.ref_keyframe] * p.p_W;
  // Fuse: the loop keyframe's features take the old points they matched.
  Keyframe& K = keyframes_[kf];
  for (std::size_t i = 0; i < loop_matches.size() && i < K.point.size(); ++i) {
    const int P = loop_matches[i].point;
    if (P < 0 || !loop.inlier[i] || points_[P].bad) continue;
    const int Q = K.point[i];
    if (Q == P) continue;
    if (Q >= 0) {
      for (const auto& o : points_[Q].obs) {
        Keyframe& other = keyframes_[o.first];
        const bool sees_P = std::any_of(points_[P].obs.begin(), points_[P].obs.end(),
                                        [&](const auto& x) { return x.first == o.first; });
        if (sees_P) {
          other.point[o.second] = -1;
        } else {
          other.point[o.second] = P;
          points_[P].obs.push_back(o);
        }
      }
      points_[Q].obs.clear();
      points_[Q].bad = true;
    } else {
      K.point[i] = P;
      points_[P].obs.emplace_back(kf, static_cast<int>(i));
    }
  }
  correction_ = move[n_now - 1] * correction_;
  correction_pending_ = true;
  PoseUpdate update;
  update.loop_closure = true;
  update.loop_keyframe = static_cast<std::uint32_t>(kf);
  update.loop_match = static_cast<std::uint32_t>(loop_kf);
  for (int k = 0; k < n_now; ++k) {
    update.ids.push_back(static_cast<std::uint32_t>(k));
    update.T_W_C.push_back(keyframes_[k].T_W_C);
  }
  updates_.push_back(std::move(update));
  ++stats_.loop_closures;
  last_loop_keyframe_ = kf;
  return true;
}

// ---------------------------------------------------------------------------------------
// Queries

bool StereoSlam::takePoseUpdate(PoseUpdate* update) {
  std::lock_guard<std::mutex> l(map_mutex_);
  if (updates_.empty()) return false;
  *update = std::move(updates_.front());
  updates_.pop_front();
  return true;
}

std::vector<common::Transform> StereoSlam::keyframePoses() const {
  std::lock_guard<std::mutex> l(map_mutex_);
  std::vector<common::Transform> out;
  for (const Keyframe& k : keyframes_) out.push_back(k.T_W_C);
  return out;
}

std::vector<Eigen::Vector3d> StereoSlam::mapPoints() const {
  std::lock_guard<std::mutex> l(map_mutex_);
  std::vector<Eigen::Vector3d> out;
  for (const MapPoint& p : points_)
    if (!p.bad) out.push_back(p.p_W);
  return out;
}

StereoSlam::Stats StereoSlam::stats() const {
  std::lock_guard<std::mutex> l(map_mutex_);
  return stats_;
}

}  // namespace slam
}  // namespace active_mvs
