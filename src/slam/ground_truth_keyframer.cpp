#include "active_mvs/slam/ground_truth_keyframer.h"

#include <algorithm>
#include <cmath>

#include "active_mvs/common/validation.h"

namespace active_mvs {
namespace slam {

double viewOverlap(const common::Transform& T_W_A, const common::Transform& T_W_B,
                   const common::PinholeCamera& camera, double depth_m, int grid) {
  const common::Transform T_B_A = T_W_B.inverse(Eigen::Isometry) * T_W_A;
  int seen = 0;
  for (int i = 0; i < grid; ++i) {
    for (int j = 0; j < grid; ++j) {
      const Eigen::Vector2d uv((i + 0.5) * camera.width() / grid,
                               (j + 0.5) * camera.height() / grid);
      Eigen::Vector2d q;
      if (camera.projectToImage(T_B_A * camera.unproject(uv, depth_m), &q, 0.0, 0.05)) ++seen;
    }
  }
  return static_cast<double>(seen) / (grid * grid);
}

bool GroundTruthKeyframer::Config::isValid(std::string* why) const {
  if (frame_interval < 1) return common::invalid(why, "frame_interval must be >= 1");
  if (!(overlap_depth_m > 0.0)) return common::invalid(why, "overlap_depth_m must be > 0");
  if (!(min_overlap > 0.0 && min_overlap <= 1.0))
    return common::invalid(why, "min_overlap must be in (0, 1]");
  if (max_covisible < 0) return common::invalid(why, "max_covisible must be >= 0");
  if (max_history < 1) return common::invalid(why, "max_history must be >= 1");
  return true;
}

GroundTruthKeyframer::GroundTruthKeyframer(const Config& config) : config_(config) {}

bool GroundTruthKeyframer::addFrame(const common::Transform& T_W_C,
                                    const common::PinholeCamera& camera, Decision* decision,
                                    std::string* why) {
  *decision = Decision();
  std::string sub;
  if (!camera.isValid(&sub)) {
    if (why != nullptr) *why = "invalid camera: " + sub;
    return false;
  }
  if (!common::isValidTransform(T_W_C, 1e-4)) {
    if (why != nullptr) *why = "non-finite or invalid pose";
    return false;
  }
  const bool key = frames_ % static_cast<std::uint64_t>(config_.frame_interval) == 0;
  ++frames_;
  if (!key) return true;
  decision->is_keyframe = true;
  decision->id = next_id_++;
  // Covisibility by view overlap, both ways, at the nominal depth and at half of it.
  std::vector<std::pair<std::uint32_t, std::uint32_t>> scored;  // (weight, id)
  for (const Entry& e : history_) {
    const double o = std::min(viewOverlap(T_W_C, e.T_W_C, camera, config_.overlap_depth_m),
                              viewOverlap(e.T_W_C, T_W_C, camera, config_.overlap_depth_m));
    if (o < config_.min_overlap) continue;
    const double o_near = viewOverlap(T_W_C, e.T_W_C, camera, 0.5 * config_.overlap_depth_m);
    scored.emplace_back(static_cast<std::uint32_t>(std::lround(64.0 * (o + o_near))), e.id);
  }
  std::stable_sort(scored.begin(), scored.end(),
                   [](const auto& a, const auto& b) { return a.first > b.first; });
  for (const auto& [w, id] : scored) {
    if (static_cast<int>(decision->covisible_ids.size()) >= config_.max_covisible) break;
    decision->covisible_ids.push_back(id);
    decision->covisible_weights.push_back(w);
  }
  history_.push_back({decision->id, T_W_C});
  while (static_cast<int>(history_.size()) > config_.max_history) history_.pop_front();
  return true;
}

}  // namespace slam
}  // namespace active_mvs
