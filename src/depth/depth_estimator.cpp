#include "active_mvs/depth/depth_estimator.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <limits>
#include <set>

#include <opencv2/imgproc.hpp>

#include "active_mvs/common/image.h"
#include "active_mvs/common/validation.h"

namespace active_mvs {
namespace depth {

namespace {
constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

double processCpuMs() {
  timespec ts;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

double msSince(const std::chrono::steady_clock::time_point& t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}
}  // namespace

bool DepthEstimator::Config::isValid(std::string* why) const {
  std::string sub;
  if (!filter.isValid(&sub)) return common::invalid(why, "filter." + sub);
  if (!tv.isValid(&sub)) return common::invalid(why, "tv." + sub);
  if (!post.isValid(&sub)) return common::invalid(why, "post." + sub);
  if (!heuristics.isValid(&sub)) return common::invalid(why, "heuristics." + sub);
  if (post.theta_var_m2 != filter.theta_var_m2)
    return common::invalid(why, "post.theta_var_m2 must equal filter.theta_var_m2");
  if (!(tv_unconverged_weight >= 0.0))
    return common::invalid(why, "tv_unconverged_weight must be >= 0");
  if (num_sources < 1 || num_sources > 100)
    return common::invalid(why, "num_sources must be in [1, 100]");
  if (wait_keyframes < 0) return common::invalid(why, "wait_keyframes must be >= 0");
  if (max_pending < 1) return common::invalid(why, "max_pending must be >= 1");
  if (max_keyframes < 2) return common::invalid(why, "max_keyframes must be >= 2");
  if (!(min_depth_m > 0.0) || !(max_depth_m > min_depth_m))
    return common::invalid(why, "depth range needs 0 < min_depth_m < max_depth_m");
  if (!(min_baseline_m >= 0.0)) return common::invalid(why, "min_baseline_m must be >= 0");
  if (!(min_overlap >= 0.0 && min_overlap <= 1.0))
    return common::invalid(why, "min_overlap must be in [0, 1]");
  if (!(target_match_dist_m > 0.0)) return common::invalid(why, "target_match_dist_m must be > 0");
  if (!(target_match_angle_rad > 0.0))
    return common::invalid(why, "target_match_angle_rad must be > 0");
  if (scene_memory_refs < 0) return common::invalid(why, "scene_memory_refs must be >= 0");
  if (scene_grid_cols < 1 || scene_grid_rows < 1)
    return common::invalid(why, "scene_grid_cols and scene_grid_rows must be >= 1");
  if (scene_min_cells < 1 || scene_min_cells > scene_grid_cols * scene_grid_rows)
    return common::invalid(why,
                           "scene_min_cells must be in [1, scene_grid_cols * scene_grid_rows]");
  if (scene_sample_px < 1) return common::invalid(why, "scene_sample_px must be >= 1");
  return true;
}

DepthEstimator::DepthEstimator(const Config& config)
    : config_(config), heuristics_(config.heuristics) {
  CV_Assert(config_.isValid());
}

bool DepthEstimator::addKeyframe(const KeyframeData& kf, std::string* why) {
  auto reject = [&](const std::string& msg) {
    if (why != nullptr) *why = "keyframe " + std::to_string(kf.id) + ": " + msg;
    ++counters_.bad_keyframes;
    return false;
  };
  std::string sub;
  if (!kf.camera.isValid(&sub)) return reject("invalid camera: " + sub);
  if (kf.gray.empty() || kf.gray.type() != CV_8UC1) return reject("image is not mono8");
  if (kf.gray.cols != kf.camera.width() || kf.gray.rows != kf.camera.height())
    return reject("image size " + std::to_string(kf.gray.cols) + "x" +
                  std::to_string(kf.gray.rows) + " differs from camera_info " +
                  std::to_string(kf.camera.width()) + "x" + std::to_string(kf.camera.height()));
  if (!common::isValidTransform(kf.T_W_C, 1e-4)) return reject("non-finite or invalid pose");
  if (common::isBlank(kf.gray, 2.0)) return reject("blank image");
  if (keyframes_.count(kf.id) > 0) return reject("duplicate id");
  KeyframeData copy = kf;
  copy.gray = kf.gray.clone();
  keyframes_[kf.id] = std::move(copy);
  order_.push_back(kf.id);
  arrival_[kf.id] = arrivals_++;
  pending_.push_back(kf.id);
  trimKeyframes();
  return true;
}

void DepthEstimator::trimKeyframes() {
  while (static_cast<int>(order_.size()) > config_.max_keyframes) {
    // Drop the oldest keyframe that is not a pending reference.
    auto it = std::find_if(order_.begin(), order_.end(), [&](std::uint32_t id) {
      return std::find(pending_.begin(), pending_.end(), id) == pending_.end();
    });
    if (it == order_.end()) break;
    keyframes_.erase(*it);
    arrival_.erase(*it);
    order_.erase(it);
  }
}

int DepthEstimator::updatePoses(const std::vector<std::uint32_t>& ids,
                                const std::vector<common::Transform>& T_W_C) {
  int applied = 0;
  for (std::size_t i = 0; i < ids.size() && i < T_W_C.size(); ++i) {
    auto it = keyframes_.find(ids[i]);
    if (it == keyframes_.end() || !common::isValidTransform(T_W_C[i], 1e-4)) {
      ++counters_.unknown_pose_updates;
      continue;
    }
    it->second.T_W_C = T_W_C[i];
    ++applied;
  }
  return applied;
}

double DepthEstimator::viewOverlap(const KeyframeData& ref, const KeyframeData& src) const {
  const common::Transform T_S_R = src.T_W_C.inverse(Eigen::Isometry) * ref.T_W_C;
  const double depths[2] = {0.5 * (config_.min_depth_m + config_.max_depth_m),
                            std::min(config_.max_depth_m, config_.min_depth_m * 4.0)};
  int seen = 0, total = 0;
  constexpr int kGrid = 6;
  for (double z : depths) {
    for (int i = 0; i < kGrid; ++i) {
      for (int j = 0; j < kGrid; ++j) {
        const Eigen::Vector2d uv((i + 0.5) * ref.camera.width() / kGrid,
                                 (j + 0.5) * ref.camera.height() / kGrid);
        Eigen::Vector2d q;
        ++total;
        if (src.camera.projectToImage(T_S_R * ref.camera.unproject(uv, z), &q, 4.0, 0.1)) ++seen;
      }
    }
  }
  return static_cast<double>(seen) / total;
}

bool DepthEstimator::sourceUsable(const KeyframeData& ref, const KeyframeData& src) const {
  if (src.camera.width() != ref.camera.width() || src.camera.height() != ref.camera.height())
    return false;
  if ((src.T_W_C.translation() - ref.T_W_C.translation()).norm() < config_.min_baseline_m)
    return false;
  return viewOverlap(ref, src) >= config_.min_overlap;
}

const ViewTargetData* DepthEstimator::matchTarget(const KeyframeData& ref) const {
  const ViewTargetData* best = nullptr;
  double best_dist = std::numeric_limits<double>::infinity();
  for (const auto& t : targets_) {
    const double dist = (t.T_W_ref.translation() - ref.T_W_C.translation()).norm();
    const double angle = common::rotationAngle(t.T_W_ref.linear(), ref.T_W_C.linear());
    if (dist <= config_.target_match_dist_m && angle <= config_.target_match_angle_rad &&
        dist < best_dist && heuristics_.isVisible(ref.T_W_C, ref.camera, t.target_W)) {
      best = &t;
      best_dist = dist;
    }
  }
  return best;
}

std::vector<std::uint32_t> DepthEstimator::selectSources(std::uint32_t reference_id,
                                                         bool* used_target) {
  *used_target = false;
  std::vector<std::uint32_t> out;
  auto rit = keyframes_.find(reference_id);
  if (rit == keyframes_.end()) return out;
  const KeyframeData& ref = rit->second;
  std::vector<std::pair<double, std::uint32_t>> ranked;  // (score, id), higher first
  const ViewTargetData* target = matchTarget(ref);
  if (target != nullptr) {
    // Section V.E with a view target: rank by f_src (Eq. 5) for the target point.
    const Eigen::Vector3d* normal = target->normal_W.norm() > 0.0 ? &target->normal_W : nullptr;
    for (const auto& [id, kf] : keyframes_) {
      if (id == reference_id) continue;
      const double s =
          heuristics_.sourceScore(kf.T_W_C, ref.T_W_C, ref.camera, target->target_W, normal);
      if (s > 0.0) ranked.emplace_back(s, id);
    }
    *used_target = !ranked.empty();
  }
  if (ranked.empty()) {
    // Without one: the keyframes that see the reference's scene points, by f_src over them.
    const std::vector<Eigen::Vector3d> points = visibleScenePoints(ref);
    if (!points.empty()) {
      for (const auto& [id, kf] : keyframes_) {
        if (id == reference_id) continue;
        double s = 0.0;
        for (const Eigen::Vector3d& p_W : points)
          s += heuristics_.sourceScore(kf.T_W_C, ref.T_W_C, ref.camera, p_W);
        if (s > 0.0) ranked.emplace_back(s / points.size(), id);
      }
    }
  }
  if (ranked.empty()) {
    // No scene points seen yet: the covisible neighbours (shared map points), both directions.
    std::map<std::uint32_t, double> weight;
    for (std::size_t i = 0; i < ref.covisible_ids.size(); ++i)
      weight[ref.covisible_ids[i]] +=
          i < ref.covisible_weights.size() ? ref.covisible_weights[i] : 1.0;
    for (const auto& [id, kf] : keyframes_) {
      for (std::size_t i = 0; i < kf.covisible_ids.size(); ++i) {
        if (kf.covisible_ids[i] == reference_id)
          weight[id] += i < kf.covisible_weights.size() ? kf.covisible_weights[i] : 1.0;
      }
    }
    for (const auto& [id, w] : weight) {
      if (id != reference_id && keyframes_.count(id) > 0 && w > 0.0) ranked.emplace_back(w, id);
    }
  }
  if (ranked.empty()) {
    // No covisibility either: f_src for the point on the optical axis at the prior's middle.
    const Eigen::Vector3d p_W =
        ref.T_W_C * Eigen::Vector3d(0, 0, 0.5 * (config_.min_depth_m + config_.max_depth_m));
    for (const auto& [id, kf] : keyframes_) {
      if (id == reference_id) continue;
      const double s = heuristics_.sourceScore(kf.T_W_C, ref.T_W_C, ref.camera, p_W);
      if (s > 0.0) ranked.emplace_back(s, id);
    }
  }
  std::stable_sort(ranked.begin(), ranked.end(),
                   [](const auto& a, const auto& b) { return a.first > b.first; });
  for (const auto& [score, id] : ranked) {
    if (static_cast<int>(out.size()) >= config_.num_sources) break;
    if (!sourceUsable(ref, keyframes_.at(id))) {
      ++counters_.rejected_sources;
      continue;
    }
    out.push_back(id);
  }
  return out;
}

std::vector<Eigen::Vector3d> DepthEstimator::visibleScenePoints(const KeyframeData& ref) const {
  std::vector<Eigen::Vector3d> out;
  if (config_.scene_memory_refs == 0 || scene_points_.empty()) return out;
  const int cols = config_.scene_grid_cols, rows = config_.scene_grid_rows;
  std::vector<double> best_z(static_cast<std::size_t>(cols * rows),
                             std::numeric_limits<double>::infinity());
  std::vector<Eigen::Vector3d> best(best_z.size());
  const common::Transform T_C_W = ref.T_W_C.inverse(Eigen::Isometry);
  const double w = ref.camera.width(), h = ref.camera.height();
  for (const auto& points : scene_points_) {
    for (const Eigen::Vector3d& p_W : points) {
      const Eigen::Vector3d p_C = T_C_W * p_W;
      if (!(p_C.z() >= config_.min_depth_m && p_C.z() <= config_.max_depth_m)) continue;
      const Eigen::Vector2d uv = ref.camera.project(p_C);
      if (!(uv.x() >= 0.0 && uv.x() < w && uv.y() >= 0.0 && uv.y() < h)) continue;
      const std::size_t cell = static_cast<std::size_t>(static_cast<int>(uv.y() * rows / h) * cols +
                                                        static_cast<int>(uv.x() * cols / w));
      // The nearest point of a cell: a point of another view behind the surface this one
      // sees there is occluded (a coarse z-buffer).
      if (p_C.z() < best_z[cell]) {
        best_z[cell] = p_C.z();
        best[cell] = p_W;
      }
    }
  }
  for (std::size_t i = 0; i < best.size(); ++i)
    if (std::isfinite(best_z[i])) out.push_back(best[i]);
  if (static_cast<int>(out.size()) < config_.scene_min_cells) out.clear();
  return out;
}

void DepthEstimator::rememberScenePoints(const DepthResult& result) {
  if (config_.scene_memory_refs == 0) return;
  std::vector<Eigen::Vector3d> points;
  const cv::Mat& d = result.depth.depth_m;
  const int s = config_.scene_sample_px;
  for (int y = s / 2; y < d.rows; y += s) {
    for (int x = s / 2; x < d.cols; x += s) {
      const float z = d.at<float>(y, x);
      if (std::isfinite(z) && z > 0.f)
        points.push_back(result.T_W_C * result.camera.unproject(Eigen::Vector2d(x, y), z));
    }
  }
  scene_points_.push_back(std::move(points));
  while (static_cast<int>(scene_points_.size()) > config_.scene_memory_refs)
    scene_points_.pop_front();
}

DepthResult DepthEstimator::processReference(std::uint32_t reference_id,
                                             const std::vector<std::uint32_t>& source_ids) {
  DepthResult res;
  const KeyframeData& ref = keyframes_.at(reference_id);
  res.keyframe_id = ref.id;
  res.stamp_s = ref.stamp_s;
  res.T_W_C = ref.T_W_C;
  res.camera = ref.camera;
  res.image = ref.gray;
  DepthFilter filter(config_.filter, ref.camera, ref.gray, config_.min_depth_m,
                     config_.max_depth_m);
  std::vector<std::uint32_t> order = source_ids;
  if (config_.sources_near_first) {
    auto baseline = [&](std::uint32_t id) {
      auto it = keyframes_.find(id);
      return it == keyframes_.end()
                 ? std::numeric_limits<double>::infinity()
                 : (it->second.T_W_C.translation() - ref.T_W_C.translation()).norm();
    };
    std::stable_sort(order.begin(), order.end(),
                     [&](std::uint32_t a, std::uint32_t b) { return baseline(a) < baseline(b); });
  }
  for (std::uint32_t sid : order) {
    auto it = keyframes_.find(sid);
    if (it == keyframes_.end()) continue;
    const auto stats =
        filter.update(it->second.gray, it->second.T_W_C.inverse(Eigen::Isometry) * ref.T_W_C);
    res.update_ms.push_back(stats.elapsed_ms);
    res.update_cpu_ms.push_back(stats.cpu_ms);
    res.source_ids.push_back(sid);
  }
  res.filter_converged = filter.countState(kConverged);
  res.filter_state = filter.state().clone();

  // REMODE's TV regularisation, weighted by convergence; then keep the converged pixels.
  const auto t_tv = std::chrono::steady_clock::now();
  const double cpu_tv = processCpuMs();
  const cv::Mat& state = filter.state();
  cv::Mat depth(ref.gray.size(), CV_32F, cv::Scalar(kNaN));
  cv::Mat smoothed = filter.mu();
  if (config_.tv_enabled && res.filter_converged > 0) {
    cv::Mat w(ref.gray.size(), CV_32F, cv::Scalar(0.f));
    for (int y = 0; y < w.rows; ++y) {
      for (int x = 0; x < w.cols; ++x) {
        const uchar s = state.at<uchar>(y, x);
        if (s == kConverged) {
          w.at<float>(y, x) = 1.f;
        } else if (s == kActive && filter.measurementCount().at<uchar>(y, x) > 1) {
          const float a = filter.a().at<float>(y, x), b = filter.b().at<float>(y, x);
          w.at<float>(y, x) = static_cast<float>(config_.tv_unconverged_weight) * a / (a + b);
        }
      }
    }
    // Only the converged pixels keep the TV depth: iterate around them only (same values).
    const cv::Rect converged_box = cv::boundingRect(state == kConverged);
    TvRegularizer tv(config_.tv);
    smoothed = tv.regularize(filter.mu(), w, tv.edgeWeights(ref.gray), converged_box);
  }
  cv::Mat variance(ref.gray.size(), CV_32F, cv::Scalar(kNaN));
  for (int y = 0; y < depth.rows; ++y) {
    for (int x = 0; x < depth.cols; ++x) {
      if (state.at<uchar>(y, x) != kConverged) continue;
      depth.at<float>(y, x) = smoothed.at<float>(y, x);
      variance.at<float>(y, x) = filter.sigma2().at<float>(y, x);
    }
  }
  res.tv_ms = msSince(t_tv);
  const auto t_post = std::chrono::steady_clock::now();
  res.depth = PostProcessor(config_.post).process(depth, variance, ref.gray, ref.camera);
  res.post_ms = msSince(t_post);
  res.tv_post_cpu_ms = processCpuMs() - cpu_tv;
  ++counters_.processed_references;
  return res;
}

std::vector<DepthResult> DepthEstimator::processReady() {
  std::vector<DepthResult> out;
  while (!pending_.empty()) {
    const std::uint32_t id = pending_.front();
    const std::uint64_t after = arrivals_ - 1 - arrival_.at(id);
    const bool too_many = static_cast<int>(pending_.size()) > config_.max_pending;
    if (static_cast<int>(after) < config_.wait_keyframes && !too_many) break;
    if (too_many && static_cast<int>(after) < config_.wait_keyframes)
      ++counters_.dropped_references;
    pending_.pop_front();
    out.push_back(processPending(id));
  }
  trimKeyframes();
  return out;
}

DepthResult DepthEstimator::processPending(std::uint32_t id) {
  bool used_target = false;
  const auto sources = selectSources(id, &used_target);
  DepthResult r = processReference(id, sources);
  r.used_view_target = used_target;
  rememberScenePoints(r);
  return r;
}

std::vector<DepthResult> DepthEstimator::flush() {
  std::vector<DepthResult> out;
  while (!pending_.empty()) {
    const std::uint32_t id = pending_.front();
    pending_.pop_front();
    out.push_back(processPending(id));
  }
  trimKeyframes();
  return out;
}

}  // namespace depth
}  // namespace active_mvs
