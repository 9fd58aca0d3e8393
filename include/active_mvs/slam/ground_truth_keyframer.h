/// \file
/// The ground-truth mode of slam_node (issue 4): keyframes at a regular frame interval
/// (PAPER.md section V.E: "keyframes are consistently extracted at a regular frame
/// interval") from ground-truth camera poses, with covisible keyframes found by view
/// overlap instead of shared map points.
#pragma once

#include <cstdint>
#include <deque>
#include <string>
#include <vector>

#include "active_mvs/common/pinhole_camera.h"
#include "active_mvs/common/se3.h"

namespace active_mvs {
namespace slam {

/// Fraction of a grid of pixels of camera A, placed at depth_m along A's optical axis,
/// that camera B sees (in front, inside the image). Both cameras use `camera`.
double viewOverlap(const common::Transform& T_W_A, const common::Transform& T_W_B,
                   const common::PinholeCamera& camera, double depth_m, int grid = 8);

/// Picks keyframes and their covisible keyframes from ground-truth poses. Not thread safe.
class GroundTruthKeyframer {
 public:
  struct Config {
    int frame_interval = 10;        ///< every N-th frame becomes a keyframe (the first too)
    double overlap_depth_m = 12.0;  ///< the assumed scene depth for the overlap test
    double min_overlap = 0.2;       ///< covisible when at least this fraction overlaps
    int max_covisible = 20;         ///< best-overlapping keyframes listed
    int max_history = 1000;         ///< keyframes remembered for covisibility
    bool isValid(std::string* why = nullptr) const;
  };

  /// The decision for one frame.
  struct Decision {
    bool is_keyframe = false;
    std::uint32_t id = 0;  ///< keyframe id (0, 1, 2, ...), when is_keyframe
    std::vector<std::uint32_t> covisible_ids;
    /// Overlap in grid points (of 64 per depth, two depths), as "shared map points".
    std::vector<std::uint32_t> covisible_weights;
  };

  explicit GroundTruthKeyframer(const Config& config);
  const Config& config() const { return config_; }

  /// One camera frame at T_W_C. Frames with a non-finite pose or an invalid camera are
  /// rejected (false, reason in *why) without counting towards the interval.
  bool addFrame(const common::Transform& T_W_C, const common::PinholeCamera& camera,
                Decision* decision, std::string* why);

  std::uint64_t framesSeen() const { return frames_; }
  std::uint32_t keyframeCount() const { return next_id_; }

 private:
  struct Entry {
    std::uint32_t id;
    common::Transform T_W_C;
  };
  Config config_;
  std::uint64_t frames_ = 0;
  std::uint32_t next_id_ = 0;
  std::deque<Entry> history_;
};

}  // namespace slam
}  // namespace active_mvs
