/// \file
/// Trajectory optimisation of the paper's local path (PAPER.md V.D.2, Eqs. 6-7; Algorithm 1
/// line 11, OptimizePath): each segment xi_s between consecutive reference configurations
/// is refined to maximise IG(xi_s) / TIME(xi_s) subject to TIME(xi_s) <= B_s =
/// gamma' TIME(shortest) and a collision-free path, by CMA-ES (planning::Cmaes, the paper's
/// [44]). IG (Eq. 7) sums the stereo-pair score f_src of Eq. 5 (common::MvsHeuristics) over
/// the configurations q_i the vehicle passes every keyframe interval and over every
/// reference view q_r of Q_ref with its target surface point.
///
/// The segment's parametrisation (decided here; the paper leaves it open):
/// - The search space is control_points free (x, y, z, yaw) points per segment, at the
///   arc-length fractions k / (control_points + 1) of the initial polyline a -> b. Each has an
///   offset (dx, dy, dz) within +- search_radius_m of its point on the polyline and a yaw
///   offset within +- pi of the initial yaw there. CMA-ES works on offsets normalised to
///   [-1, 1] (metres / search_radius_m, radians / pi), sigma0 = 0.3, starting at zero.
/// - A candidate is the initial polyline with every vertex (and every control point's place
///   on it) moved by the offset interpolated linearly in arc length between the control
///   points (zero at a and b). Its yaw is the initial yaw (a's turning into b's in proportion
///   to the distance flown, as PathPlanner::toWaypoints) plus the interpolated yaw offset.
///   Zero offsets give the initial segment exactly, so CMA-ES starts from it; the vehicle
///   flies straight lines in (x, y, z, k yaw) between the vertices (the simulator's motion).
/// - TIME is planning::travelTime over the vertices (the 4-D metric the simulator flies).
/// - The configurations q_i of Eq. 7 are taken every sample_interval_s of flight along the
///   candidate, at t = dt, 2 dt, ... < TIME: the ends are the reference configurations
///   themselves, shared with the neighbouring segments, and the same for every candidate.
/// - f_vis of a pair: the target inside both images (Eq. 5's geometric test, facing the
///   camera), within the camera's range_m of q_i, and, with Config::occlusion, no occupied
///   or unknown voxel on the ray from q_i to the target (the last occlusion_margin_m before
///   the target unchecked: a target point averaged over a surface lies in, or just in front
///   of, its surface's voxels). References whose target is farther than range_m +
///   sqrt(3) search_radius_m from the initial polyline, or that do not see their own target,
///   score 0 everywhere on the segment and are left out of the sums (an exact shortcut).
///   Pairs scoring below 1e-3 count 0 and cost no ray cast.
/// - The objective (minimised): -IG / TIME for a feasible candidate; 1 + (TIME - B_s) / B_s
///   over the budget; 2 + the share of colliding edges for a collision. Infeasible values are
///   above every feasible one (<= 0) and graded, so CMA-ES is led back into the feasible set.
///   Collisions: PathPlanner::isSegmentFree on every edge, relaxed around a as
///   PathPlanner::plan relaxes around its start.
/// - Collision and ray casts are the cost. Within one optimizeSegment, the visibility of a
///   reference's target is cached per (reference, voxel of q_i), and each voxel that check
///   points fall into is tested once for "surely free" (no occupied or unknown voxel within
///   the clearance plus half a voxel diagonal of its centre); points not surely free get the
///   planner's own test, so collision verdicts are exactly PathPlanner::isSegmentFree's. The
///   returned figures (ig, time_s, improved) are evaluated again without the cache, so "never worse
///   than the initial segment" holds exactly.
/// - Deterministic for a seed: CMA-ES stops at max_evaluations; time_budget_s is a safety
///   deadline that only a slow machine reaches.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "active_mvs/common/mvs_heuristics.h"
#include "active_mvs/planning/path_planner.h"
#include "active_mvs/planning/view_pose.h"
#include "active_mvs/planning/view_sampling.h"
#include "active_mvs/volumetric/volumetric_map.h"

namespace active_mvs {
namespace planning {

/// A reference view configuration q_r of Q_ref and its target surface point x̄_r (PAPER.md V.C).
struct ReferenceView {
  ViewPose q;
  Eigen::Vector3d target_W = Eigen::Vector3d::Zero();
  Eigen::Vector3d target_normal_W = Eigen::Vector3d::UnitZ();  ///< unit, out of the surface
};

/// The informative path planner of PAPER.md V.D.2 for one segment at a time (Eq. 6 is a sum
/// over segments with a budget each, so the segments are independent problems). Const and
/// re-entrant: a call keeps its cache to itself; the map must not change during a call.
class TrajectoryOptimizer {
 public:
  struct Config {
    ViewCamera camera;                         ///< intrinsics, pitch, range of the forward camera
    common::MvsHeuristics::Config heuristics;  ///< Eqs. 2-5
    MotionLimits motion;                       ///< TIME's metric
    PathPlanner::Config paths;                 ///< the collision test (clearance, check step)
    /// Free (x, y, z, yaw) points per segment between its ends: 8 variables for 2, which
    /// CMA-ES handles in a few hundred evaluations (population 10).
    int control_points = 2;
    /// The discrete configurations q_i of Eq. 7: one per keyframe interval of flight.
    /// config/slam.yaml: a keyframe every 10 frames; config/simulator.yaml: camera at 10 Hz.
    double sample_interval_s = 1.0;
    /// gamma' of B_s = gamma' TIME(shortest). The paper gives no value. 1.5: a 10 m segment
    /// (20 s) may take 10 s more, enough to turn 90 degrees toward a target and back (2 pi s)
    /// and move ~1.8 m aside; the local path then costs at most half again its shortest time,
    /// in line with the paper's gamma = 1.3 on the distance of the detour in V.C.
    double budget_factor = 1.5;
    /// Bound of a control point's offset from its point on the initial polyline, m. 3 m at
    /// the working distance of ~10 m moves the parallax to a target by ~17 degrees, enough
    /// to reach alpha_0 = 15 degrees from the initial path.
    double search_radius_m = 3.0;
    /// Per segment: CMA-ES's evaluation limit (what stops it, so the result depends on the
    /// seed only) and a safety deadline. 300 evaluations: about 30 generations of 10.
    int max_evaluations = 300;
    double time_budget_s = 0.25;
    /// f_vis with a ray cast through the map (else frustum, range and facing only).
    bool occlusion = true;
    /// The ray cast stops this far before the target (2 voxels at 0.2 m), m.
    double occlusion_margin_m = 0.4;
    std::uint64_t seed = 1;
    /// False (and *why names the field) when a value is out of range.
    bool isValid(std::string* why) const;
  };

  /// The outcome of one segment.
  struct SegmentResult {
    /// From a to b (both included), collision-free: the vertices of the optimised segment
    /// (the initial polyline's and the control points'; the vehicle flies straight in
    /// (x, y, z, k yaw) between them), or of the initial one on fallback (empty only for
    /// bad input).
    std::vector<ViewPose> waypoints;
    double ig = 0, time_s = 0;  ///< Eq. 7 and TIME of the returned segment
    double ig_initial = 0, time_initial_s = 0, budget_s = 0;
    bool improved = false;         ///< IG/TIME better than the initial segment's, within the budget
    std::int64_t evaluations = 0;  ///< objective calls of CMA-ES
    double solve_s = 0;            ///< wall time of the whole call
    std::string message;           ///< e.g. "no feasible candidate: kept the initial segment"
  };

  /// Throws std::invalid_argument naming the field if config is invalid.
  explicit TrajectoryOptimizer(const Config& config);
  const Config& config() const { return config_; }

  /// Eq. 7: the sum over the configurations sampled every sample_interval_s along `path`
  /// (straight in (x, y, z, k yaw) between its poses, t = dt, 2 dt, ... < TIME) of the sum
  /// over refs of f_src(q_i, q_r, x̄_r) (Eq. 5; f_vis includes the range and, with
  /// Config::occlusion, a ray cast through the map). 0 for fewer than two poses or no refs.
  double informationGain(const volumetric::VolumetricMap& map, const std::vector<ViewPose>& path,
                         const std::vector<ReferenceView>& refs) const;

  /// One segment xi_s from a to b. initial_W: a collision-free polyline from a.p_W to b.p_W
  /// (e.g. PathPlanner::plan), the un-optimised segment of xi_local and the shortest path
  /// of the budget. Maximises IG / TIME subject to TIME <= B_s and a collision-free path;
  /// never returns something worse than the initial segment (then improved is false and the
  /// message says why). Bad input (non-finite a or b, an empty initial path or one that does
  /// not run from a to b) gives no waypoints and a message; never throws.
  SegmentResult optimizeSegment(const volumetric::VolumetricMap& map, const ViewPose& a,
                                const ViewPose& b, const std::vector<Eigen::Vector3d>& initial_W,
                                const std::vector<ReferenceView>& refs) const;

 private:
  struct Segment;
  class Scorer;
  class FreeSpace;

  /// The candidate of the normalised offsets x (size 4 control_points) on `segment`.
  std::vector<ViewPose> candidate(const Segment& segment, const Eigen::VectorXd& x) const;
  /// Every edge free (relaxed around the first pose); *blocked: how many are not.
  bool isFree(FreeSpace* space, const std::vector<ViewPose>& path, int* blocked) const;
  /// The poses every sample_interval_s along path (the ends excluded).
  std::vector<ViewPose> sampleConfigurations(const std::vector<ViewPose>& path) const;
  /// The refs that can score on a segment near polyline_W (see the file comment).
  std::vector<ReferenceView> relevantRefs(const std::vector<Eigen::Vector3d>& polyline_W,
                                          const std::vector<ReferenceView>& refs) const;

  Config config_;
  common::MvsHeuristics heuristics_;
  PathPlanner paths_;
};

}  // namespace planning
}  // namespace active_mvs
