#include "active_mvs/planning/inspection_planner.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "active_mvs/common/stopwatch.h"
#include "active_mvs/common/validation.h"
#include "active_mvs/planning/gtsp.h"
#include "active_mvs/planning/rng.h"

namespace active_mvs {
namespace planning {
namespace {

using common::secondsSince;

/// A unit vector perpendicular to n.
Eigen::Vector3d perpendicular(const Eigen::Vector3d& n) {
  const Eigen::Vector3d a =
      std::abs(n.z()) < 0.9 ? Eigen::Vector3d::UnitZ() : Eigen::Vector3d::UnitX();
  return n.cross(a).normalized();
}

}  // namespace

const char* toString(InspectionStatus status) {
  switch (status) {
    case InspectionStatus::kPlanned:
      return "planned";
    case InspectionStatus::kNoTarget:
      return "no_target";
    case InspectionStatus::kNoView:
      return "no_view";
    case InspectionStatus::kNoPath:
      return "no_path";
    case InspectionStatus::kInvalid:
      return "invalid";
  }
  return "?";
}

bool InspectionPlanner::Config::isValid(std::string* why) const {
  std::ostringstream err;
  std::string sub;
  if (!camera.isValid(&sub))
    err << "camera/" << sub;
  else if (!paths.isValid(&sub))
    err << "paths/" << sub;
  else if (!motion.isValid(&sub))
    err << "motion/" << sub;
  else if (!(min_distance_m > 0.0 && std::isfinite(min_distance_m)))
    err << "min_distance_m must be > 0";
  else if (!(max_distance_m >= min_distance_m && max_distance_m <= camera.range_m))
    err << "max_distance_m must be in [min_distance_m, camera range " << camera.range_m << "]";
  else if (!(max_incidence_rad >= 0.0 && max_incidence_rad < M_PI / 2))
    err << "max_incidence must be in [0, 90) degrees";
  else if (candidates_per_target < 1 || candidates_per_target > 10000)
    err << "candidates_per_target must be in [1, 10000]";
  else if (max_views_per_target < 1 || max_views_per_target > 100)
    err << "max_views_per_target must be in [1, 100]";
  else if (!(gamma >= 1.0 && std::isfinite(gamma)))
    err << "gamma must be >= 1";
  else if (max_targets < 1 || max_targets > 100)
    err << "max_targets must be in [1, 100]";
  else if (gtsp_iterations < 0)
    err << "gtsp_iterations must be >= 0";
  else if (!(gtsp_time_s > 0.0 && gtsp_time_s <= 10.0))
    err << "gtsp_time_s must be in (0, 10]";
  if (err.tellp() == 0) return true;
  return common::invalid(why, err.str());
}

InspectionPlanner::InspectionPlanner(const Config& config)
    : config_(config), paths_(config.paths) {
  std::string why;
  if (!config_.isValid(&why)) throw std::invalid_argument("InspectionPlanner: " + why);
}

bool InspectionPlanner::withinDetour(const Eigen::Vector3d& a_W, const Eigen::Vector3d& q_W,
                                     const Eigen::Vector3d& b_W) const {
  return (q_W - a_W).norm() + (b_W - q_W).norm() <= config_.gamma * (b_W - a_W).norm() + 1e-9;
}

std::vector<InspectionView> InspectionPlanner::sampleViews(const volumetric::VolumetricMap& map,
                                                           const InspectionTarget& target,
                                                           int index, std::uint64_t seed,
                                                           InspectionPlan* stats) const {
  std::vector<InspectionView> views;
  if (!target.p_W.allFinite() || !target.n_W.allFinite() || target.n_W.norm() < 1e-6)
    return views;
  const Eigen::Vector3d n = target.n_W.normalized();
  const Eigen::Vector3d u = perpendicular(n);
  const Eigen::Vector3d v = n.cross(u);
  // The line of sight ends just in front of the surface: the target's own voxel is occupied
  // (or, in a hole Poisson closed, unknown), the one in front of it is what the camera sees.
  const Eigen::Vector3d probe_W = target.p_W + n * (0.5 * map.config().resolution_m);
  const double cos_max = std::cos(config_.max_incidence_rad);
  const double mid_distance = 0.5 * (config_.min_distance_m + config_.max_distance_m);
  Rng rng(seed);
  for (int k = 0; k < config_.candidates_per_target; ++k) {
    // Directions uniform over the spherical cap of the inverted frustum, distance uniform.
    const double c = 1.0 - rng.uniform() * (1.0 - cos_max);
    const double s = std::sqrt(std::max(0.0, 1.0 - c * c));
    const double phi = 2.0 * M_PI * rng.uniform();
    const Eigen::Vector3d d = c * n + s * (std::cos(phi) * u + std::sin(phi) * v);
    const double r =
        config_.min_distance_m + rng.uniform() * (config_.max_distance_m - config_.min_distance_m);
    ViewPose q;
    q.p_W = target.p_W + r * d;
    q.yaw_rad = yawToward(q.p_W, target.p_W, std::atan2(-d.y(), -d.x()));
    if (stats != nullptr) ++stats->candidates;
    if (!config_.camera.inFrustum(q, target.p_W)) {
      if (stats != nullptr) ++stats->not_in_view;
      continue;
    }
    if (!config_.paths.clearance.isFree(map, q.p_W)) {
      if (stats != nullptr) ++stats->not_free;
      continue;
    }
    if (!map.isSegmentFree(q.p_W, probe_W, /*unknown_blocks=*/true)) {
      if (stats != nullptr) ++stats->occluded;
      continue;
    }
    InspectionView view;
    view.q = q;
    view.target = index;
    // Facing the patch and at the middle of the working distance is best.
    view.score = c * std::min(r, mid_distance) / std::max(r, mid_distance);
    views.push_back(view);
  }
  std::stable_sort(views.begin(), views.end(),
                   [](const InspectionView& a, const InspectionView& b) { return a.score > b.score; });
  if (views.size() > static_cast<std::size_t>(config_.max_views_per_target))
    views.resize(static_cast<std::size_t>(config_.max_views_per_target));
  return views;
}

InspectionPlan InspectionPlanner::plan(const volumetric::VolumetricMap& map,
                                       const std::vector<InspectionTarget>& targets,
                                       const ViewPose& q_curr, const ViewPose& q_nbv) const {
  const auto t_start = std::chrono::steady_clock::now();
  InspectionPlan plan;
  plan.views.resize(targets.size());
  auto finish = [&](InspectionStatus status, const std::string& message) {
    plan.status = status;
    plan.message = message;
    plan.timing.total_s = secondsSince(t_start);
    return plan;
  };
  if (!q_curr.p_W.allFinite() || !std::isfinite(q_curr.yaw_rad) || !q_nbv.p_W.allFinite() ||
      !std::isfinite(q_nbv.yaw_rad))
    return finish(InspectionStatus::kInvalid, "q_curr or q_NBV is not finite");
  plan.direct_distance_m = (q_nbv.p_W - q_curr.p_W).norm();
  if (targets.empty()) return finish(InspectionStatus::kNoTarget, "no target surface");

  // Line 8: sample sets of the targets that can have a view within the detour bound (a view
  // is at most max_distance_m from its target), the least confident first.
  auto t = std::chrono::steady_clock::now();
  std::vector<int> order;
  for (std::size_t i = 0; i < targets.size(); ++i) {
    const InspectionTarget& target = targets[i];
    if (!target.p_W.allFinite() || !std::isfinite(target.confidence)) continue;
    const double via = (target.p_W - q_curr.p_W).norm() + (q_nbv.p_W - target.p_W).norm();
    if (via - 2.0 * config_.max_distance_m > config_.gamma * plan.direct_distance_m) continue;
    order.push_back(static_cast<int>(i));
  }
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
    return targets[static_cast<std::size_t>(a)].confidence <
           targets[static_cast<std::size_t>(b)].confidence;
  });
  plan.targets_considered = order.size();
  if (order.empty())
    return finish(InspectionStatus::kNoTarget,
                  "none of " + std::to_string(targets.size()) +
                      " targets is near enough to the path to q_NBV");
  std::vector<int> with_views;
  for (int i : order) {
    if (static_cast<int>(with_views.size()) >= config_.max_targets) break;
    std::vector<InspectionView> views = sampleViews(
        map, targets[static_cast<std::size_t>(i)], i,
        config_.seed * 0x9e3779b97f4a7c15ULL + static_cast<std::uint64_t>(i), &plan);
    std::vector<InspectionView> kept;
    for (const InspectionView& v : views) {
      if (withinDetour(q_curr.p_W, v.q.p_W, q_nbv.p_W))
        kept.push_back(v);
      else
        ++plan.detour;
    }
    if (!kept.empty()) with_views.push_back(i);
    plan.views[static_cast<std::size_t>(i)] = std::move(kept);
  }
  plan.timing.sampling_s = secondsSince(t);
  if (with_views.empty()) {
    std::ostringstream m;
    m << "no view of " << order.size() << " targets near the path (" << plan.candidates
      << " candidates: " << plan.not_in_view << " not framing the target, " << plan.not_free
      << " without clearance, " << plan.occluded << " occluded, " << plan.detour
      << " beyond gamma " << config_.gamma << " times the direct " << plan.direct_distance_m
      << " m)";
    return finish(InspectionStatus::kNoView, m.str());
  }

  // Line 9: GTSP from q_curr (node 0) through one view per target to q_NBV (node 1).
  t = std::chrono::steady_clock::now();
  std::vector<ViewPose> nodes{q_curr, q_nbv};
  std::vector<const InspectionView*> node_view{nullptr, nullptr};
  GtspProblem problem;
  for (int i : with_views) {
    std::vector<int> set;
    for (const InspectionView& v : plan.views[static_cast<std::size_t>(i)]) {
      set.push_back(static_cast<int>(nodes.size()));
      nodes.push_back(v.q);
      node_view.push_back(&v);
    }
    problem.clusters.push_back(std::move(set));
  }
  const std::size_t n = nodes.size();
  problem.num_nodes = static_cast<int>(n);
  problem.start_node = 0;
  problem.end_node = 1;
  problem.cost_matrix.assign(n * n, 0.0);
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = 0; j < n; ++j)
      if (i != j) problem.cost_matrix[i * n + j] = travelTime(nodes[i], nodes[j], config_.motion);
  GtspSolver::Config solver_config;
  solver_config.max_iterations = config_.gtsp_iterations;
  const GtspResult tour =
      GtspSolver(solver_config).solveFor(problem, config_.gtsp_time_s, config_.seed);
  plan.timing.gtsp_s = secondsSince(t);
  if (!tour.ok() || tour.tour.size() < 2) {
    return finish(InspectionStatus::kNoView,
                  std::string("GTSP failed: ") + toString(tour.status) + " " + tour.message);
  }

  // Line 10: collision-free legs; a view no path reaches is dropped and the next one is
  // joined to the last reached one.
  t = std::chrono::steady_clock::now();
  plan.tour.push_back(q_curr);
  std::string last_why;
  for (std::size_t k = 1; k < tour.tour.size(); ++k) {
    const int node = tour.tour[k];
    const ViewPose& goal = nodes[static_cast<std::size_t>(node)];
    std::vector<Eigen::Vector3d> leg;
    std::string why;
    if (paths_.plan(map, plan.tour.back().p_W, goal.p_W, &leg, &why, config_.seed + k)) {
      plan.legs_W.push_back(std::move(leg));
      plan.tour.push_back(goal);
      if (node_view[static_cast<std::size_t>(node)] != nullptr)
        plan.refs.push_back(*node_view[static_cast<std::size_t>(node)]);
      continue;
    }
    last_why = why;
    if (node == 1) {
      plan.timing.path_s = secondsSince(t);
      return finish(InspectionStatus::kNoPath, "no collision-free path on to q_NBV: " + why);
    }
    ++plan.legs_failed;
  }
  plan.timing.path_s = secondsSince(t);
  if (plan.refs.empty()) {
    return finish(InspectionStatus::kNoPath,
                  "no collision-free path reaches a view of the " +
                      std::to_string(with_views.size()) + " targets: " + last_why);
  }
  for (std::size_t k = 0; k < plan.legs_W.size(); ++k) {
    plan.leg_waypoints.push_back(
        paths_.toWaypoints(plan.legs_W[k], plan.tour[k].yaw_rad, plan.tour[k + 1].yaw_rad));
    const std::vector<ViewPose>& leg = plan.leg_waypoints.back();
    // Each leg starts where the last one ended: keep that waypoint once.
    plan.waypoints.insert(plan.waypoints.end(), leg.begin() + (k == 0 ? 0 : 1), leg.end());
  }
  std::ostringstream m;
  m << plan.refs.size() << " reference views for " << with_views.size() << " of "
    << plan.targets_considered << " targets near the path, " << plan.legs_failed
    << " unreachable; xi_local " << pathLength(plan.waypoints) << " m against "
    << plan.direct_distance_m << " m direct";
  return finish(InspectionStatus::kPlanned, m.str());
}

}  // namespace planning
}  // namespace active_mvs
