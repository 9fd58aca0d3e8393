/// \file
/// The local half of the paper's planner (PAPER.md V.B-V.D, Algorithm 1 lines 6-12), the slot
/// between q_curr and q_NBV that ExplorationPlanner leaves open: the low-confidence target
/// surfaces (TargetSurfaceExtractor's), an inspection tour through one reference view per
/// target (InspectionPlanner), and each segment between consecutive reference views refined
/// for MVS by CMA-ES (TrajectoryOptimizer). It also remembers which targets have been
/// inspected, so that a patch MVS cannot improve (the sky's edge, a hole under an eave) is
/// given up on instead of visited at every step.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "active_mvs/planning/inspection_planner.h"
#include "active_mvs/planning/target_surface.h"
#include "active_mvs/planning/trajectory_optimizer.h"
#include "active_mvs/planning/view_pose.h"
#include "active_mvs/volumetric/volumetric_map.h"

namespace active_mvs {
namespace planning {

/// The targets of an extraction, as inspection targets (mean point, normal, confidence).
std::vector<InspectionTarget> inspectionTargets(const TargetSurfaceExtractor::Result& surface);

/// One local step's result.
struct LocalPlan {
  bool ok = false;  ///< xi*_local found (else the caller keeps the global path)
  std::string message;
  InspectionPlan inspection;
  std::vector<ReferenceView> refs;  ///< Q_ref with their targets, in flying order
  std::vector<TrajectoryOptimizer::SegmentResult> segments;  ///< q_curr -> ref 1 -> ... -> q_NBV
  std::vector<ViewPose> waypoints;                           ///< xi*_local
  std::vector<Eigen::Vector3d> path_W;                       ///< its positions
  std::size_t targets_in = 0, targets_given_up = 0;
  int segments_improved = 0;
  struct Timing {
    double inspection_s = 0.0, optimize_s = 0.0, total_s = 0.0;
  } timing;
};

class LocalPlanner {
 public:
  struct Config {
    InspectionPlanner::Config inspection;
    TrajectoryOptimizer::Config optimizer;
    /// False: xi_local as InspectionPlanner joins it (the ablation without CMA-ES).
    bool optimize = true;
    /// A reference view counts as flown through within this distance (a keyframe is taken
    /// every sample_interval of flight, so passing near it gives its reference image).
    double pass_tolerance_m = 1.0;
    /// A target within visit_radius_m of max_visits flown-through reference views' targets
    /// is given up on: one close look that did not raise its confidence will not be improved
    /// by more of the same.
    double visit_radius_m = 1.5;
    int max_visits = 1;
    bool isValid(std::string* why) const;
  };

  /// Throws std::invalid_argument naming a bad field.
  explicit LocalPlanner(const Config& config);
  const Config& config() const { return config_; }

  /// Algorithm 1 lines 8-11 from q_curr to q_NBV over `targets` (those given up on are
  /// skipped). On ok, the plan becomes the current one (notePose watches its refs).
  LocalPlan plan(const volumetric::VolumetricMap& map, const std::vector<InspectionTarget>& targets,
                 const ViewPose& q_curr, const ViewPose& q_nbv);

  /// The vehicle is at q: a reference view of the current plan it has flown through counts
  /// one visit of its target. Returns how many refs were passed now.
  int notePose(const ViewPose& q);
  /// Forgets the current plan (the loop went back to the global path).
  void dropPlan() { current_refs_.clear(); }

  bool givenUp(const Eigen::Vector3d& target_W) const;
  std::size_t visits() const { return visited_.size(); }
  const std::vector<ReferenceView>& currentRefs() const { return current_refs_; }

 private:
  Config config_;
  InspectionPlanner inspection_;
  TrajectoryOptimizer optimizer_;
  std::vector<ReferenceView> current_refs_;
  std::vector<Eigen::Vector3d> visited_;  ///< targets of the refs flown through
};

}  // namespace planning
}  // namespace active_mvs
