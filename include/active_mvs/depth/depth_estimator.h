/// \file
/// Online multi-view stereo over a stream of keyframes (PAPER.md sections IV.A, IV.B,
/// V.E): every keyframe becomes a reference; once enough keyframes have followed it, the
/// best N source keyframes are chosen (f_src ranking for a planner view target, else the
/// covisible neighbours), the REMODE filter runs over them, the map is regularised, post-
/// processed and handed out. Keyframe poses may be corrected at any time (SLAM bundle
/// adjustment / loop closure): pending references are processed lazily with the latest
/// poses, so a correction re-anchors them for free.
#pragma once

#include <cstdint>
#include <deque>
#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "active_mvs/common/mvs_heuristics.h"
#include "active_mvs/common/pinhole_camera.h"
#include "active_mvs/common/se3.h"
#include "active_mvs/depth/depth_filter.h"
#include "active_mvs/depth/post_processing.h"
#include "active_mvs/depth/tv_regularizer.h"

namespace active_mvs {
namespace depth {

/// One keyframe as the estimator stores it.
struct KeyframeData {
  std::uint32_t id = 0;
  double stamp_s = 0.0;
  common::Transform T_W_C = common::Transform::Identity();  ///< optical frame
  common::PinholeCamera camera;
  cv::Mat gray;  ///< CV_8UC1, camera size
  std::vector<std::uint32_t> covisible_ids;
  std::vector<std::uint32_t> covisible_weights;
};

/// A planned reference view and its target surface point (planner/view_targets).
struct ViewTargetData {
  std::uint32_t segment = 0;
  common::Transform T_W_ref = common::Transform::Identity();
  Eigen::Vector3d target_W = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal_W = Eigen::Vector3d::Zero();  ///< zero: unknown
};

/// The finished depth map of one reference keyframe.
struct DepthResult {
  std::uint32_t keyframe_id = 0;
  double stamp_s = 0.0;
  common::Transform T_W_C = common::Transform::Identity();
  common::PinholeCamera camera;
  cv::Mat image;  ///< the reference image (CV_8UC1)
  ProcessedDepth depth;
  std::vector<std::uint32_t> source_ids;
  bool used_view_target = false;
  int filter_converged = 0;           ///< converged pixels before post-processing
  cv::Mat filter_state;               ///< CV_8U PixelState of the filter at the end
  std::vector<double> update_ms;      ///< wall-clock per filter update
  std::vector<double> update_cpu_ms;  ///< process CPU time per filter update (all threads)
  double tv_ms = 0.0;
  double post_ms = 0.0;
  double tv_post_cpu_ms = 0.0;
};

/// Counters of rejected input (each one a reason the caller warns about).
struct EstimatorCounters {
  std::uint64_t bad_keyframes = 0;         ///< invalid camera / size / pose / blank image
  std::uint64_t rejected_sources = 0;      ///< zero baseline or no view overlap
  std::uint64_t unknown_pose_updates = 0;  ///< pose updates of keyframes we do not hold
  std::uint64_t dropped_references = 0;    ///< finalised early to bound memory
  std::uint64_t processed_references = 0;
};

/// The online MVS pipeline of depth_node, without ROS. Not thread safe.
class DepthEstimator {
 public:
  struct Config {
    DepthFilter::Config filter;
    TvRegularizer::Config tv;
    PostProcessor::Config post;
    common::MvsHeuristics::Config heuristics;
    bool tv_enabled = true;
    double tv_unconverged_weight = 0.1;  ///< TV data weight of measured, unconverged pixels (x rho)
    int num_sources = 10;                ///< N of section V.E
    int wait_keyframes = 5;              ///< keyframes after a reference before it is processed
    int max_pending = 10;                ///< more pending references: the oldest is processed now
    int max_keyframes = 200;             ///< keyframe images kept for use as sources
    double min_depth_m = 0.5;            ///< depth prior range (scene bounds)
    double max_depth_m = 80.0;
    double min_baseline_m = 0.05;          ///< sources closer to the reference are rejected
    double min_overlap = 0.05;             ///< fraction of a reference grid a source must see
    double target_match_dist_m = 1.5;      ///< a view target belongs to a keyframe this close ...
    double target_match_angle_rad = 0.35;  ///< ... and this well aligned
    /// The filter takes the sources in order of increasing baseline: its first search runs
    /// over the whole depth prior, and the shortest baseline gives the shortest epipolar
    /// segment (fewest ambiguous matches on repeated texture); each later, wider source then
    /// searches only mu +- k sigma. false: in the order given (ranked).
    bool sources_near_first = true;
    /// Without a view target the sources are ranked by f_src (Eq. 5) averaged over scene
    /// points that the reference sees: the nearest point of the last scene_memory_refs depth
    /// maps in each cell of a scene_grid_cols x scene_grid_rows grid over the reference image.
    /// These stand in for the map points a keyframe SLAM shares between keyframes (PAPER.md
    /// V.E: "N-neighbor keyframes that share most map-point observations"): a source counts
    /// for each point it sees, weighted by how good a stereo pair it makes there. 0: off (the
    /// keyframes' covisibility weights only; docs/depth.md says why it is off).
    int scene_memory_refs = 0;
    int scene_grid_cols = 8;
    int scene_grid_rows = 6;
    int scene_min_cells = 4;   ///< fewer cells with a point: covisibility as without memory
    int scene_sample_px = 16;  ///< a depth map's points are kept on a grid of this spacing
    bool isValid(std::string* why = nullptr) const;
  };

  explicit DepthEstimator(const Config& config);
  const Config& config() const { return config_; }

  /// Adds a keyframe (and makes it a pending reference). Rejects (false, reason in *why,
  /// counted) an invalid camera, an image of another size or type, a non-finite pose or a
  /// blank image, and a duplicate id.
  bool addKeyframe(const KeyframeData& keyframe, std::string* why);

  /// Corrected poses (T_W_C) of held keyframes; unknown ids are counted and ignored.
  /// Returns how many were applied.
  int updatePoses(const std::vector<std::uint32_t>& ids,
                  const std::vector<common::Transform>& T_W_C);

  /// Replaces the planner's view targets.
  void setViewTargets(const std::vector<ViewTargetData>& targets) { targets_ = targets; }

  /// Processes every reference that is ready (wait_keyframes have followed it, or too
  /// many are pending).
  std::vector<DepthResult> processReady();
  /// Processes all pending references now (end of a flight, tests).
  std::vector<DepthResult> flush();

  /// The source keyframes chosen for reference id (section V.E); *used_target tells
  /// whether a view target drove the choice.
  std::vector<std::uint32_t> selectSources(std::uint32_t reference_id, bool* used_target);

  /// Runs the filter, TV and post-processing for reference_id with the given sources.
  DepthResult processReference(std::uint32_t reference_id,
                               const std::vector<std::uint32_t>& source_ids);

  const EstimatorCounters& counters() const { return counters_; }
  /// Adds a finished depth map's points to the scene memory (done for every processed
  /// reference; public for tests).
  void rememberScenePointsForTest(const DepthResult& result) { rememberScenePoints(result); }
  std::size_t pendingCount() const { return pending_.size(); }
  std::size_t keyframeCount() const { return keyframes_.size(); }
  bool hasKeyframe(std::uint32_t id) const { return keyframes_.count(id) > 0; }

 private:
  /// Fraction of a grid of reference pixels (at the prior's mid depth and at a near depth)
  /// that the source sees.
  double viewOverlap(const KeyframeData& ref, const KeyframeData& src) const;
  bool sourceUsable(const KeyframeData& ref, const KeyframeData& src) const;
  const ViewTargetData* matchTarget(const KeyframeData& ref) const;
  /// The scene points that reference ref sees (one per grid cell, the nearest), from the
  /// depth maps already estimated; empty if fewer than scene_min_cells cells have one.
  std::vector<Eigen::Vector3d> visibleScenePoints(const KeyframeData& ref) const;
  /// Keeps a sparse sample of a finished depth map's points for visibleScenePoints.
  void rememberScenePoints(const DepthResult& result);
  /// Selects the sources of a reference taken off the pending queue and processes it.
  DepthResult processPending(std::uint32_t reference_id);
  void trimKeyframes();

  Config config_;
  common::MvsHeuristics heuristics_;
  std::map<std::uint32_t, KeyframeData> keyframes_;
  std::deque<std::uint32_t> order_;  ///< keyframe ids in arrival order
  std::deque<std::uint32_t> pending_;
  std::map<std::uint32_t, std::uint64_t> arrival_;  ///< arrival index of each keyframe
  std::uint64_t arrivals_ = 0;
  std::vector<ViewTargetData> targets_;
  std::deque<std::vector<Eigen::Vector3d>> scene_points_;  ///< per recent depth map, world
  EstimatorCounters counters_;
};

}  // namespace depth
}  // namespace active_mvs
