/// \file
/// Local inspection path planning (PAPER.md V.C, Algorithm 1 lines 8-10): for each target
/// surface point (a low-confidence patch of the tentative surface, V.B), views from the
/// inverted frustum along its normal at a working distance (Song & Jo 2018, the paper's
/// [23]) that see it through the volumetric map from collision-free space; views whose
/// detour exceeds gamma times the direct q_curr -> q_NBV distance are rejected; a GTSP
/// tour from q_curr through one view per target to q_NBV picks the reference views Q_ref,
/// joined by collision-free paths into xi_local. Stateless: the loop keeps what was
/// visited.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "active_mvs/planning/path_planner.h"
#include "active_mvs/planning/view_pose.h"
#include "active_mvs/planning/view_sampling.h"
#include "active_mvs/volumetric/volumetric_map.h"

namespace active_mvs {
namespace planning {

/// A target surface point x̄_j to inspect: the mean of a low-confidence patch and its unit
/// normal out of the surface (toward the side it was seen from).
struct InspectionTarget {
  Eigen::Vector3d p_W = Eigen::Vector3d::Zero();
  Eigen::Vector3d n_W = Eigen::Vector3d::UnitZ();
  double confidence = 0.0;  ///< mean surfel weight near it (lower: inspected first)
};

/// A view configuration of a target's sample set Q̇_j.
struct InspectionView {
  ViewPose q;
  int target = -1;     ///< index into the targets passed to InspectionPlanner::plan
  double score = 0.0;  ///< cos(incidence) * distance term, in (0, 1]: higher is better
};

enum class InspectionStatus {
  kPlanned,   ///< Q_ref holds at least one view and xi_local reaches q_NBV
  kNoTarget,  ///< no target given, or none near enough to the direct path
  kNoView,    ///< targets, but none has a feasible view within the detour bound
  kNoPath,    ///< views, but no collision-free path through any of them to q_NBV
  kInvalid,   ///< q_curr or q_NBV not finite
};
const char* toString(InspectionStatus status);

/// What one local step produced.
struct InspectionPlan {
  InspectionStatus status = InspectionStatus::kInvalid;
  std::string message;
  std::vector<std::vector<InspectionView>> views;  ///< per target (empty: none feasible)
  std::vector<InspectionView> refs;                ///< Q_ref, in tour order
  std::vector<ViewPose> tour;                      ///< q_curr, the refs, q_NBV
  /// Collision-free polylines tour[k] -> tour[k + 1] (both ends included).
  std::vector<std::vector<Eigen::Vector3d>> legs_W;
  /// Each leg sampled into waypoints (both ends included), the yaw turning to the next view.
  std::vector<std::vector<ViewPose>> leg_waypoints;
  std::vector<ViewPose> waypoints;  ///< xi_local: the leg waypoints joined
  double direct_distance_m = 0.0;   ///< |q_NBV - q_curr|
  std::size_t targets_considered = 0;  ///< near enough to the direct path to have a view
  std::size_t candidates = 0, not_free = 0, not_in_view = 0, occluded = 0, detour = 0;
  std::size_t legs_failed = 0;  ///< refs dropped because no path reached them
  struct Timing {
    double sampling_s = 0.0, gtsp_s = 0.0, path_s = 0.0, total_s = 0.0;
  } timing;
};

class InspectionPlanner {
 public:
  struct Config {
    ViewCamera camera;
    PathPlanner::Config paths;  ///< its clearance is the views' too
    MotionLimits motion;
    /// Working distance of an inspection view from its target, m: nearer than the global
    /// views (6-18 m) because the MVS depth error grows with the square of the distance; 3
    /// m keeps the clearance and a 2 m patch inside the image, 8 m is where a pixel still
    /// spans about 1 cm.
    double min_distance_m = 3.0;
    double max_distance_m = 8.0;
    /// The inverted frustum: views within this angle of the target's normal (incidence). MVS
    /// matching degrades with the foreshortening of oblique patches; 60 degrees leaves room
    /// for the rig's fixed pitch, which cannot look steeply down at a roof.
    double max_incidence_rad = 60.0 * M_PI / 180.0;
    int candidates_per_target = 32;
    int max_views_per_target = 4;  ///< the best scored ones
    /// gamma (PAPER.md: 1.3): a view is rejected when q_curr -> view -> q_NBV is longer than
    /// gamma times q_curr -> q_NBV.
    double gamma = 1.3;
    /// The local tour visits at most this many targets, the least confident first: each one
    /// adds a GTSP set, paths and a CMA-ES segment to a step that must stay within a second.
    int max_targets = 6;
    std::int64_t gtsp_iterations = 100;
    double gtsp_time_s = 0.1;
    std::uint64_t seed = 1;
    bool isValid(std::string* why) const;
  };

  /// Throws std::invalid_argument naming a bad field.
  explicit InspectionPlanner(const Config& config);
  const Config& config() const { return config_; }

  /// Views of one target (best first, at most max_views_per_target), each in collision-free
  /// space, with the target in its frustum and in sight through the map. With `stats`,
  /// counts why candidates were dropped. Deterministic for a seed.
  std::vector<InspectionView> sampleViews(const volumetric::VolumetricMap& map,
                                          const InspectionTarget& target, int index,
                                          std::uint64_t seed, InspectionPlan* stats) const;

  /// Algorithm 1 lines 8-10 from q_curr to q_NBV. Never throws on bad input.
  InspectionPlan plan(const volumetric::VolumetricMap& map,
                      const std::vector<InspectionTarget>& targets, const ViewPose& q_curr,
                      const ViewPose& q_nbv) const;

  /// The detour test: |q - a| + |b - q| <= gamma |b - a| (positions).
  bool withinDetour(const Eigen::Vector3d& a_W, const Eigen::Vector3d& q_W,
                    const Eigen::Vector3d& b_W) const;

 private:
  Config config_;
  PathPlanner paths_;
};

}  // namespace planning
}  // namespace active_mvs
