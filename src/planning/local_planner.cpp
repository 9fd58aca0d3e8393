#include "active_mvs/planning/local_planner.h"

#include <chrono>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "active_mvs/common/stopwatch.h"
#include "active_mvs/common/validation.h"

namespace active_mvs {
namespace planning {
using common::secondsSince;

std::vector<InspectionTarget> inspectionTargets(const TargetSurfaceExtractor::Result& surface) {
  std::vector<InspectionTarget> out;
  if (!surface.ok) return out;
  for (int i : surface.targets) {
    if (i < 0 || static_cast<std::size_t>(i) >= surface.clusters.size()) continue;
    const TargetSurface& c = surface.clusters[static_cast<std::size_t>(i)];
    InspectionTarget t;
    t.p_W = c.mean_W;
    t.n_W = c.normal_W;
    t.confidence = c.confidence;
    out.push_back(t);
  }
  return out;
}

bool LocalPlanner::Config::isValid(std::string* why) const {
  std::ostringstream err;
  std::string sub;
  if (!inspection.isValid(&sub))
    err << "inspection/" << sub;
  else if (!optimizer.isValid(&sub))
    err << "optimizer/" << sub;
  else if (!(pass_tolerance_m > 0.0 && std::isfinite(pass_tolerance_m)))
    err << "pass_tolerance_m must be > 0";
  else if (!(visit_radius_m >= 0.0 && std::isfinite(visit_radius_m)))
    err << "visit_radius_m must be >= 0";
  else if (max_visits < 1)
    err << "max_visits must be >= 1";
  if (err.tellp() == 0) return true;
  return common::invalid(why, err.str());
}

LocalPlanner::LocalPlanner(const Config& config)
    : config_(config), inspection_(config.inspection), optimizer_(config.optimizer) {
  std::string why;
  if (!config_.isValid(&why)) throw std::invalid_argument("LocalPlanner: " + why);
}

bool LocalPlanner::givenUp(const Eigen::Vector3d& target_W) const {
  int near = 0;
  for (const Eigen::Vector3d& v : visited_)
    if ((v - target_W).norm() <= config_.visit_radius_m) ++near;
  return near >= config_.max_visits;
}

int LocalPlanner::notePose(const ViewPose& q) {
  int passed = 0;
  for (auto it = current_refs_.begin(); it != current_refs_.end();) {
    if ((it->q.p_W - q.p_W).norm() <= config_.pass_tolerance_m) {
      visited_.push_back(it->target_W);
      it = current_refs_.erase(it);
      ++passed;
    } else {
      ++it;
    }
  }
  return passed;
}

LocalPlan LocalPlanner::plan(const volumetric::VolumetricMap& map,
                             const std::vector<InspectionTarget>& targets, const ViewPose& q_curr,
                             const ViewPose& q_nbv) {
  const auto t_start = std::chrono::steady_clock::now();
  LocalPlan plan;
  plan.targets_in = targets.size();
  std::vector<InspectionTarget> open;
  for (const InspectionTarget& t : targets) {
    if (givenUp(t.p_W))
      ++plan.targets_given_up;
    else
      open.push_back(t);
  }
  // Lines 8-10: Q_ref and xi_local.
  plan.inspection = inspection_.plan(map, open, q_curr, q_nbv);
  plan.timing.inspection_s = secondsSince(t_start);
  if (plan.inspection.status != InspectionStatus::kPlanned) {
    plan.message = std::string(toString(plan.inspection.status)) + ": " + plan.inspection.message;
    if (plan.targets_given_up > 0)
      plan.message += " (" + std::to_string(plan.targets_given_up) + " targets given up on)";
    plan.timing.total_s = secondsSince(t_start);
    return plan;
  }
  for (const InspectionView& v : plan.inspection.refs) {
    const InspectionTarget& t = open[static_cast<std::size_t>(v.target)];
    ReferenceView r;
    r.q = v.q;
    r.target_W = t.p_W;
    r.target_normal_W = t.n_W.normalized();
    plan.refs.push_back(r);
  }
  // Line 11: each segment between consecutive configurations of the tour refined for MVS
  // (Eq. 6), or flown as joined.
  const auto t_opt = std::chrono::steady_clock::now();
  const std::vector<ViewPose>& tour = plan.inspection.tour;
  double ig = 0.0, ig_initial = 0.0;
  for (std::size_t k = 0; k + 1 < tour.size(); ++k) {
    TrajectoryOptimizer::SegmentResult seg;
    if (config_.optimize) {
      seg = optimizer_.optimizeSegment(map, tour[k], tour[k + 1], plan.inspection.legs_W[k],
                                       plan.refs);
    } else {
      seg.waypoints = plan.inspection.leg_waypoints[k];  // the leg as InspectionPlanner joined it
      seg.ig = seg.ig_initial = optimizer_.informationGain(map, seg.waypoints, plan.refs);
      seg.time_s = seg.time_initial_s = travelTime(seg.waypoints, config_.optimizer.motion);
      seg.message = "not optimised";
    }
    if (seg.waypoints.empty()) {
      plan.message = "segment " + std::to_string(k) + " has no waypoints: " + seg.message;
      plan.timing.total_s = secondsSince(t_start);
      return plan;
    }
    if (seg.improved) ++plan.segments_improved;
    ig += seg.ig;
    ig_initial += seg.ig_initial;
    plan.waypoints.insert(plan.waypoints.end(), seg.waypoints.begin() + (k == 0 ? 0 : 1),
                          seg.waypoints.end());
    plan.segments.push_back(std::move(seg));
  }
  plan.timing.optimize_s = secondsSince(t_opt);
  for (const ViewPose& w : plan.waypoints) plan.path_W.push_back(w.p_W);
  current_refs_ = plan.refs;
  plan.ok = true;
  std::ostringstream m;
  m << "inspecting " << plan.refs.size() << " targets on the way to q_NBV ("
    << plan.targets_given_up << " of " << plan.targets_in
    << " given up on): " << plan.segments_improved << " of " << plan.segments.size()
    << " segments improved by CMA-ES, IG " << ig_initial << " -> " << ig << ", "
    << pathLength(plan.waypoints) << " m against " << plan.inspection.direct_distance_m
    << " m direct";
  plan.message = m.str();
  plan.timing.total_s = secondsSince(t_start);
  return plan;
}

}  // namespace planning
}  // namespace active_mvs
