#include "active_mvs/planning/exploration_planner.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "active_mvs/common/parallel_for.h"
#include "active_mvs/common/stopwatch.h"
#include "active_mvs/common/validation.h"
#include "active_mvs/planning/gtsp.h"

namespace active_mvs {
namespace planning {

using common::secondsSince;

const char* toString(GlobalPlanStatus status) {
  switch (status) {
    case GlobalPlanStatus::kPlanned:
      return "planned";
    case GlobalPlanStatus::kNoFrontier:
      return "no_frontier";
    case GlobalPlanStatus::kNoView:
      return "no_view";
    case GlobalPlanStatus::kNoPath:
      return "no_path";
    case GlobalPlanStatus::kInvalid:
      return "invalid";
  }
  return "?";
}

const char* toString(ReplanReason reason) {
  switch (reason) {
    case ReplanReason::kNone:
      return "none";
    case ReplanReason::kNoPlan:
      return "no_plan";
    case ReplanReason::kReached:
      return "reached";
    case ReplanReason::kTargetSeen:
      return "target_seen";
    case ReplanReason::kPathBlocked:
      return "path_blocked";
    case ReplanReason::kPeriodic:
      return "periodic";
  }
  return "?";
}

bool ExplorationPlanner::Config::isValid(std::string* why) const {
  std::ostringstream err;
  std::string sub;
  if (!sampling.isValid(&sub))
    err << "sampling/" << sub;
  else if (!paths.isValid(&sub))
    err << "paths/" << sub;
  else if (!motion.isValid(&sub))
    err << "motion/" << sub;
  else if (min_cluster_voxels < 1)
    err << "min_cluster_voxels must be >= 1";
  else if (!(gtsp_time_s > 0.0 && gtsp_time_s <= 10.0))
    err << "gtsp_time_s must be in (0, 10]";
  else if (gtsp_iterations < 0)
    err << "gtsp_iterations must be >= 0";
  else if (max_path_attempts < 1)
    err << "max_path_attempts must be >= 1";
  else if (max_shared_views < 0 || max_shared_views > 64)
    err << "max_shared_views must be in [0, 64]";
  else if (shared_checked_voxels < 1)
    err << "shared_checked_voxels must be >= 1";
  else if (gain_points < 0 || gain_points > 100000)
    err << "gain_points must be in [0, 100000]";
  else if (!(surface_distance_m >= 0.0 && surface_distance_m <= 10.0))
    err << "surface_distance_m must be in [0, 10]";
  else if (min_surface_voxels < 1)
    err << "min_surface_voxels must be >= 1";
  else if (!(ground_band_m >= 0.0 && ground_band_m <= 10.0))
    err << "ground_band_m must be in [0, 10]";
  else if (!(visit_radius_m >= 0.0 && std::isfinite(visit_radius_m)))
    err << "visit_radius_m must be >= 0";
  else if (max_visits < 1)
    err << "max_visits must be >= 1";
  else if (!(theta_time_s > 0.0 && std::isfinite(theta_time_s)))
    err << "theta_time_s must be > 0";
  else if (!(reach_tolerance_m > 0.0 && std::isfinite(reach_tolerance_m)))
    err << "reach_tolerance_m must be > 0";
  else if (!(reach_tolerance_yaw_rad > 0.0 && reach_tolerance_yaw_rad <= M_PI))
    err << "reach_tolerance_yaw must be in (0, 180] degrees";
  else if (!(seen_share >= 0.0 && seen_share < 1.0))
    err << "seen_share must be in [0, 1)";
  else if (max_observations < 0)
    err << "max_observations must be >= 0";
  else if (!(observe_min_move_m >= 0.0 && std::isfinite(observe_min_move_m)))
    err << "observe_min_move_m must be >= 0";
  else if (!(observe_min_turn_rad >= 0.0 && observe_min_turn_rad <= M_PI))
    err << "observe_min_turn must be in [0, 180] degrees";
  else if (num_threads < 1 || num_threads > 64)
    err << "num_threads must be in [1, 64]";
  if (err.tellp() == 0) return true;
  return common::invalid(why, err.str());
}

ExplorationPlanner::ExplorationPlanner(const Config& config)
    : config_(config), sampler_(config.sampling), paths_(config.paths) {
  std::string why;
  if (!config_.isValid(&why)) throw std::invalid_argument("ExplorationPlanner: " + why);
}

double ExplorationPlanner::frontierShare(const volumetric::VolumetricMap& map,
                                         const std::vector<Eigen::Vector3d>& voxels_W) {
  if (voxels_W.empty()) return 0.0;
  const auto still = std::count_if(voxels_W.begin(), voxels_W.end(),
                                   [&map](const Eigen::Vector3d& v) { return map.isFrontier(v); });
  return static_cast<double>(still) / static_cast<double>(voxels_W.size());
}

std::uint64_t ExplorationPlanner::voxelKey(const volumetric::VolumetricMap& map,
                                           const Eigen::Vector3d& p_W) const {
  const double inv = 1.0 / map.config().resolution_m;
  // 21 bits per axis: +-1 M voxels (+-200 km at 0.2 m), far beyond any box.
  auto axis = [inv](double v) {
    return static_cast<std::uint64_t>(static_cast<std::int64_t>(std::floor(v * inv)) + (1 << 20)) &
           0x1fffffULL;
  };
  return (axis(p_W.x()) << 42) | (axis(p_W.y()) << 21) | axis(p_W.z());
}

bool ExplorationPlanner::exhausted(const volumetric::VolumetricMap& map,
                                   const Eigen::Vector3d& p_W) const {
  if (config_.max_observations <= 0) return false;
  const auto it = observations_.find(voxelKey(map, p_W));
  return it != observations_.end() && it->second >= config_.max_observations;
}

std::size_t ExplorationPlanner::exhaustedVoxels() const {
  if (config_.max_observations <= 0) return 0;
  return static_cast<std::size_t>(
      std::count_if(observations_.begin(), observations_.end(),
                    [this](const auto& kv) { return kv.second >= config_.max_observations; }));
}

std::size_t ExplorationPlanner::observe(const volumetric::VolumetricMap& map, const ViewPose& q) {
  if (config_.max_observations <= 0 || !q.p_W.allFinite() || !std::isfinite(q.yaw_rad)) return 0;
  if (have_observer_ && (q.p_W - last_observer_.p_W).norm() < config_.observe_min_move_m &&
      std::abs(angleDifference(q.yaw_rad, last_observer_.yaw_rad)) < config_.observe_min_turn_rad)
    return 0;
  have_observer_ = true;
  last_observer_ = q;
  const ViewCamera& camera = config_.sampling.camera;
  std::size_t counted = 0;
  for (const Eigen::Vector3d& v : map.frontierVoxels()) {
    if (!camera.inFrustum(q, v)) continue;
    if (!map.isSegmentFree(q.p_W, v, /*unknown_blocks=*/true)) continue;
    ++observations_[voxelKey(map, v)];
    ++counted;
  }
  return counted;
}

bool ExplorationPlanner::givenUp(const Eigen::Vector3d& centroid_W) const {
  for (const Region& r : regions_) {
    if (r.visits >= config_.max_visits &&
        (r.centroid_W - centroid_W).norm() <= config_.visit_radius_m)
      return true;
  }
  return false;
}

void ExplorationPlanner::visit(const Eigen::Vector3d& centroid_W) {
  for (Region& r : regions_) {
    if ((r.centroid_W - centroid_W).norm() <= config_.visit_radius_m) {
      ++r.visits;
      return;
    }
  }
  regions_.push_back({centroid_W, 1});
}

std::size_t ExplorationPlanner::regionsGivenUp() const {
  return static_cast<std::size_t>(
      std::count_if(regions_.begin(), regions_.end(),
                    [this](const Region& r) { return r.visits >= config_.max_visits; }));
}

double ExplorationPlanner::surfaceMinZ(const volumetric::VolumetricMap& map) {
  if (config_.ground_band_m <= 0.0) return -std::numeric_limits<double>::infinity();
  const volumetric::BoundingBox& box = map.config().bbox;
  const double top_of_band = box.min_W.z() + config_.ground_band_m;
  if (!structure_seen_) {
    volumetric::BoundingBox above = box;
    above.min_W.z() = std::min(top_of_band, box.max_W.z() - map.config().resolution_m);
    structure_seen_ = map.countInBox(above).occupied > 0;
  }
  return structure_seen_ ? top_of_band : -std::numeric_limits<double>::infinity();
}

bool ExplorationPlanner::nearSurface(const volumetric::VolumetricMap& map,
                                     const volumetric::FrontierCluster& cluster,
                                     double min_z_W) const {
  if (config_.surface_distance_m <= 0.0) return true;
  constexpr std::size_t kMaxChecked = 64;
  std::size_t near = 0;
  for (const Eigen::Vector3d& v : subsample(cluster.voxels_W, kMaxChecked)) {
    if (map.isOccupiedNear(v, config_.surface_distance_m, min_z_W) &&
        ++near >= config_.min_surface_voxels)
      return true;
  }
  return false;
}

std::size_t ExplorationPlanner::shareViews(const volumetric::VolumetricMap& map,
                                           GlobalPlan* plan) const {
  if (config_.max_shared_views <= 0) return 0;
  const std::size_t n = plan->clusters.size();
  const ViewCamera& camera = config_.sampling.camera;
  const double min_seen = config_.sampling.min_seen_fraction;
  std::vector<std::vector<ClusterView>> extra(n);
  common::parallelFor(n, config_.num_threads, [&](std::size_t j, int) {
    const volumetric::FrontierCluster& cj = plan->clusters[j];
    const std::vector<Eigen::Vector3d> checked =
        subsample(cj.voxels_W, static_cast<std::size_t>(config_.shared_checked_voxels));
    if (checked.empty()) return;
    for (std::size_t i = 0; i < n; ++i) {
      if (i == j) continue;
      for (const ClusterView& v : plan->views[i]) {
        // Cheap tests first: the cluster's centroid within range and in the frustum.
        if ((v.q.p_W - cj.centroid_W).norm() > camera.range_m) continue;
        if (!camera.inFrustum(v.q, cj.centroid_W)) continue;
        const double seen = static_cast<double>(countSeen(map, camera, v.q, checked)) /
                            static_cast<double>(checked.size());
        if (seen > min_seen) extra[j].push_back({v.q, seen, true});
      }
    }
    std::stable_sort(extra[j].begin(), extra[j].end(),
                     [](const ClusterView& a, const ClusterView& b) {
                       return a.seen_fraction > b.seen_fraction;
                     });
    if (extra[j].size() > static_cast<std::size_t>(config_.max_shared_views))
      extra[j].resize(static_cast<std::size_t>(config_.max_shared_views));
  });
  std::size_t added = 0;
  for (std::size_t j = 0; j < n; ++j) {
    added += extra[j].size();
    plan->views[j].insert(plan->views[j].end(), extra[j].begin(), extra[j].end());
  }
  return added;
}

bool ExplorationPlanner::pathTo(const volumetric::VolumetricMap& map, const ViewPose& q_curr,
                                const ViewPose& goal, std::vector<Eigen::Vector3d>* path_W,
                                std::string* why) const {
  return paths_.plan(map, q_curr.p_W, goal.p_W, path_W, why, config_.seed);
}

GlobalPlan ExplorationPlanner::planGlobal(const volumetric::VolumetricMap& map,
                                          const ViewPose& q_curr, double now_s) {
  const auto t0 = std::chrono::steady_clock::now();
  has_plan_ = false;
  GlobalPlan plan;
  if (!q_curr.p_W.allFinite() || !std::isfinite(q_curr.yaw_rad)) {
    plan.status = GlobalPlanStatus::kInvalid;
    plan.message = "the current configuration is not finite";
    return plan;
  }
  const std::uint64_t step = steps_++;
  // Line 1: frontier clusters, small ones and given-up regions dropped.
  auto t = std::chrono::steady_clock::now();
  std::vector<volumetric::FrontierCluster> all = map.frontierClusters();
  plan.clusters_total = all.size();
  const double surface_min_z = surfaceMinZ(map);
  // Per cluster (independent, in parallel): exhausted voxels dropped, then the tests.
  enum class Verdict : std::uint8_t { kKept, kSmall, kGivenUp, kOffSurface };
  std::vector<Verdict> verdict(all.size(), Verdict::kKept);
  std::vector<std::size_t> exhausted_count(all.size(), 0);
  common::parallelFor(all.size(), config_.num_threads, [&](std::size_t i, int) {
    volumetric::FrontierCluster& c = all[i];
    if (config_.max_observations > 0) {
      // Exhausted voxels no longer count; the cluster keeps the rest.
      std::vector<Eigen::Vector3d> kept;
      kept.reserve(c.voxels_W.size());
      for (const Eigen::Vector3d& v : c.voxels_W)
        if (!exhausted(map, v)) kept.push_back(v);
      if (kept.size() != c.voxels_W.size()) {
        exhausted_count[i] = c.voxels_W.size() - kept.size();
        c.voxels_W = std::move(kept);
        if (!c.voxels_W.empty()) {
          Eigen::Vector3d sum = Eigen::Vector3d::Zero();
          for (const Eigen::Vector3d& v : c.voxels_W) sum += v;
          c.centroid_W = sum / static_cast<double>(c.voxels_W.size());
        }
      }
    }
    if (c.voxels_W.size() < config_.min_cluster_voxels)
      verdict[i] = Verdict::kSmall;
    else if (givenUp(c.centroid_W))
      verdict[i] = Verdict::kGivenUp;
    else if (!nearSurface(map, c, surface_min_z))
      verdict[i] = Verdict::kOffSurface;
  });
  for (std::size_t i = 0; i < all.size(); ++i) {
    plan.voxels_exhausted += exhausted_count[i];
    if (verdict[i] == Verdict::kGivenUp) ++plan.clusters_given_up;
    if (verdict[i] == Verdict::kOffSurface) ++plan.clusters_off_surface;
    if (verdict[i] == Verdict::kKept) plan.clusters.push_back(std::move(all[i]));
  }
  plan.timing.clusters_s = secondsSince(t);
  auto finish = [&](GlobalPlanStatus status, const std::string& message) {
    plan.status = status;
    plan.message = message;
    plan.timing.total_s = secondsSince(t0);
    return plan;
  };
  if (plan.clusters.empty()) {
    std::ostringstream m;
    m << "no frontier cluster left (" << plan.clusters_total << " in the map, "
      << plan.clusters_given_up << " given up, " << plan.clusters_off_surface
      << " far from every surface, " << plan.voxels_exhausted << " frontier voxels exhausted)";
    return finish(GlobalPlanStatus::kNoFrontier, m.str());
  }
  // Line 2: views per cluster.
  t = std::chrono::steady_clock::now();
  plan.views.resize(plan.clusters.size());
  // Each cluster with its own seed: the same views for any thread count.
  std::vector<SamplingStats> stats(plan.clusters.size());
  std::vector<Eigen::Vector3d> gain_points;
  if (config_.gain_points > 0) {
    std::vector<Eigen::Vector3d> all_voxels;
    for (const volumetric::FrontierCluster& c : plan.clusters)
      all_voxels.insert(all_voxels.end(), c.voxels_W.begin(), c.voxels_W.end());
    gain_points = subsample(all_voxels, static_cast<std::size_t>(config_.gain_points));
  }
  const std::vector<Eigen::Vector3d>* gain = gain_points.empty() ? nullptr : &gain_points;
  auto sampleAll = [&](bool nearer) {
    common::parallelFor(plan.clusters.size(), config_.num_threads, [&](std::size_t i, int) {
      plan.views[i] =
          sampler_.sample(map, plan.clusters[i], config_.seed * 1000003ULL + step * 7919ULL + i,
                          &stats[i], gain, nearer);
    });
  };
  sampleAll(false);
  // At the working distance (sampling min .. max_distance_m) while any cluster has a view
  // there; only when none has, nearer (near_distance_m .. min_distance_m): a building too
  // small for its box to hold views at the working distance. Per cluster, nearer views
  // would send the vehicle close to walls it sees better from farther away (scripts/bench
  // explore church: 414 and 475 m against 399 and 411 m).
  const auto anyViews = [&plan] {
    return std::any_of(plan.views.begin(), plan.views.end(),
                       [](const std::vector<ClusterView>& v) { return !v.empty(); });
  };
  if (!anyViews() && config_.sampling.near_distance_m < config_.sampling.min_distance_m)
    sampleAll(true);
  for (const SamplingStats& s : stats) plan.sampling += s;
  plan.timing.sampling_s = secondsSince(t);
  t = std::chrono::steady_clock::now();
  plan.views_shared = shareViews(map, &plan);
  plan.timing.sharing_s = secondsSince(t);
  std::vector<int> with_views;
  for (std::size_t i = 0; i < plan.clusters.size(); ++i)
    if (!plan.views[i].empty()) with_views.push_back(static_cast<int>(i));
  if (with_views.empty()) {
    std::ostringstream m;
    m << "none of " << plan.clusters.size() << " frontier clusters can be seen from free space ("
      << plan.sampling.candidates << " candidate views: " << plan.sampling.not_free
      << " without clearance in known free space, " << plan.sampling.too_little_seen
      << " seeing too little of their cluster)";
    return finish(GlobalPlanStatus::kNoView, m.str());
  }
  // No path can leave a vehicle in collision: say so before solving a tour for nothing.
  if (!paths_.isFree(map, q_curr.p_W, q_curr.p_W)) {
    return finish(GlobalPlanStatus::kNoPath,
                  "the vehicle is in collision with occupied space in the map: no path from it");
  }
  // Line 3: GTSP over the view sets, an open path from q_curr (node 0).
  t = std::chrono::steady_clock::now();
  std::vector<ViewPose> nodes{q_curr};
  std::vector<int> node_cluster{-1};
  GtspProblem problem;
  for (int ci : with_views) {
    std::vector<int> set;
    for (const ClusterView& v : plan.views[static_cast<std::size_t>(ci)]) {
      set.push_back(static_cast<int>(nodes.size()));
      nodes.push_back(v.q);
      node_cluster.push_back(ci);
    }
    problem.clusters.push_back(std::move(set));
  }
  problem.num_nodes = static_cast<int>(nodes.size());
  problem.start_node = 0;
  const std::size_t n = nodes.size();
  problem.cost_matrix.assign(n * n, 0.0);
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = 0; j < n; ++j)
      if (i != j) problem.cost_matrix[i * n + j] = travelTime(nodes[i], nodes[j], config_.motion);
  GtspSolver::Config solver_config;
  solver_config.max_iterations = config_.gtsp_iterations;
  const GtspResult result =
      GtspSolver(solver_config).solveFor(problem, config_.gtsp_time_s, config_.seed + step);
  plan.timing.gtsp_s = secondsSince(t);
  plan.gtsp_iterations = result.iterations;
  if (!result.ok() || result.tour.size() < 2) {
    return finish(GlobalPlanStatus::kNoView,
                  std::string("GTSP failed: ") + toString(result.status) + " " + result.message);
  }
  plan.tour_time_s = result.cost;
  for (int node : result.tour) plan.tour.push_back(nodes[static_cast<std::size_t>(node)]);
  // Line 4: a path to the first view of the tour; if none, the next ones.
  t = std::chrono::steady_clock::now();
  std::string last_why;
  const int attempts =
      std::min<int>(config_.max_path_attempts, static_cast<int>(result.tour.size()) - 1);
  for (int k = 1; k <= attempts; ++k) {
    const int node = result.tour[static_cast<std::size_t>(k)];
    const ViewPose& goal = nodes[static_cast<std::size_t>(node)];
    std::vector<Eigen::Vector3d> path;
    if (pathTo(map, q_curr, goal, &path, &last_why)) {
      plan.q_nbv = goal;
      plan.target_cluster = node_cluster[static_cast<std::size_t>(node)];
      plan.path_W = std::move(path);
      plan.waypoints = legWaypoints(plan, q_curr);
      plan.timing.path_s = secondsSince(t);
      std::ostringstream m;
      m << "q_NBV (" << goal.p_W.transpose() << ") for cluster of "
        << plan.clusters[static_cast<std::size_t>(plan.target_cluster)].voxels_W.size()
        << " voxels, " << with_views.size() << " of " << plan.clusters.size()
        << " clusters viewable, tour " << plan.tour_time_s << " s";
      if (k > 1) m << " (tour view " << k << ": earlier ones unreachable)";
      plan_ = plan;
      has_plan_ = true;
      plan_time_s_ = now_s;
      return finish(GlobalPlanStatus::kPlanned, m.str());
    }
    visit(plan.clusters[static_cast<std::size_t>(node_cluster[static_cast<std::size_t>(node)])]
              .centroid_W);
  }
  plan.timing.path_s = secondsSince(t);
  return finish(GlobalPlanStatus::kNoPath, "no collision-free path to the first " +
                                               std::to_string(attempts) +
                                               " views of the tour: " + last_why);
}

std::vector<ViewPose> ExplorationPlanner::legWaypoints(const GlobalPlan& plan,
                                                       const ViewPose& q_curr) const {
  const bool has_target =
      plan.target_cluster >= 0 && plan.target_cluster < static_cast<int>(plan.clusters.size());
  if (!config_.fixate_legs || !has_target)
    return paths_.toWaypoints(plan.path_W, q_curr.yaw_rad, plan.q_nbv.yaw_rad);
  // Within v / yaw rate of the target the bearing turns faster than the yaw may.
  const double min_range_m = config_.motion.max_speed_m_s / config_.motion.max_yaw_rate_rad_s;
  return paths_.toFixatingWaypoints(
      plan.path_W, q_curr.yaw_rad, plan.q_nbv.yaw_rad,
      plan.clusters[static_cast<std::size_t>(plan.target_cluster)].centroid_W, min_range_m);
}

bool ExplorationPlanner::replanPath(const volumetric::VolumetricMap& map, const ViewPose& q_curr,
                                    double now_s, std::string* why) {
  if (!has_plan_) {
    if (why != nullptr) *why = "no current plan";
    return false;
  }
  std::vector<Eigen::Vector3d> path;
  if (!pathTo(map, q_curr, plan_.q_nbv, &path, why)) {
    has_plan_ = false;
    return false;
  }
  plan_.path_W = std::move(path);
  plan_.waypoints = legWaypoints(plan_, q_curr);
  plan_time_s_ = now_s;
  return true;
}

bool ExplorationPlanner::setLocalPath(const std::vector<Eigen::Vector3d>& path_W,
                                      const std::vector<ViewPose>& waypoints, double now_s) {
  if (!has_plan_ || path_W.empty() || waypoints.empty() ||
      (path_W.back() - plan_.q_nbv.p_W).norm() > 1e-6)
    return false;
  plan_.path_W = path_W;
  plan_.waypoints = waypoints;
  plan_time_s_ = now_s;
  return true;
}

ReplanReason ExplorationPlanner::check(const volumetric::VolumetricMap& map, const ViewPose& q_curr,
                                       double now_s, bool target_seen_ends_path) const {
  if (!has_plan_) return ReplanReason::kNoPlan;
  if ((q_curr.p_W - plan_.q_nbv.p_W).norm() < config_.reach_tolerance_m &&
      std::abs(angleDifference(q_curr.yaw_rad, plan_.q_nbv.yaw_rad)) <
          config_.reach_tolerance_yaw_rad)
    return ReplanReason::kReached;
  if (target_seen_ends_path && plan_.target_cluster >= 0 &&
      frontierShare(map, plan_.clusters[static_cast<std::size_t>(plan_.target_cluster)].voxels_W) <
          config_.seen_share)
    return ReplanReason::kTargetSeen;
  if (!paths_.isRestFree(map, plan_.path_W, q_curr.p_W)) return ReplanReason::kPathBlocked;
  if (now_s - plan_time_s_ >= config_.theta_time_s) return ReplanReason::kPeriodic;
  return ReplanReason::kNone;
}

void ExplorationPlanner::noteReached() {
  if (has_plan_ && plan_.target_cluster >= 0)
    visit(plan_.clusters[static_cast<std::size_t>(plan_.target_cluster)].centroid_W);
  has_plan_ = false;
}

}  // namespace planning
}  // namespace active_mvs
