#include "active_mvs/planning/path_planner.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <sstream>

#include <ompl/base/ProblemDefinition.h>
#include <ompl/base/SpaceInformation.h>
#include <ompl/base/spaces/RealVectorStateSpace.h>
#include <ompl/geometric/PathGeometric.h>
#include <ompl/geometric/PathSimplifier.h>
#include <ompl/geometric/planners/rrt/RRTConnect.h>
#include <ompl/util/Console.h>
#include <ompl/util/RandomNumbers.h>

#include "active_mvs/common/validation.h"

namespace active_mvs {
namespace planning {

namespace ob = ompl::base;
namespace og = ompl::geometric;

namespace {

// OMPL's RNG takes its seed once, before the first generator exists: seed it on first use.
void seedOmplOnce(std::uint64_t seed) {
  static const bool seeded = [seed] {
    ompl::msg::setLogLevel(ompl::msg::LOG_WARN);
    ompl::RNG::setSeed(static_cast<std::uint_fast32_t>(seed & 0xffffffffu) | 1u);
    return true;
  }();
  (void)seeded;
}

}  // namespace

bool PathPlanner::Config::isValid(std::string* why) const {
  std::ostringstream err;
  std::string sub;
  if (!clearance.isValid(&sub))
    err << "clearance/" << sub;
  else if (!(start_relax_radius_m >= 0.0 && std::isfinite(start_relax_radius_m)))
    err << "start_relax_radius_m must be >= 0";
  else if (!(vehicle_radius_m > 0.0 && vehicle_radius_m <= clearance.radius_m))
    err << "vehicle_radius_m must be in (0, clearance/radius_m]";
  else if (!(check_step_m > 0.0 && check_step_m <= 1.0))
    err << "check_step_m must be in (0, 1]";
  else if (!(planning_time_s > 0.0 && planning_time_s <= 10.0))
    err << "planning_time_s must be in (0, 10]";
  else if (!(simplify_time_s >= 0.0 && simplify_time_s <= 10.0))
    err << "simplify_time_s must be in [0, 10]";
  else if (!(waypoint_spacing_m > 0.05 && std::isfinite(waypoint_spacing_m)))
    err << "waypoint_spacing_m must be > 0.05";
  if (err.tellp() == 0) return true;
  return common::invalid(why, err.str());
}

PathPlanner::PathPlanner(const Config& config) : config_(config) {
  std::string why;
  if (!config_.isValid(&why)) throw std::invalid_argument("PathPlanner: " + why);
}

bool PathPlanner::isFree(const volumetric::VolumetricMap& map, const Eigen::Vector3d& p_W,
                         const Eigen::Vector3d& relax_centre_W) const {
  if (config_.clearance.isFree(map, p_W)) return true;
  if ((p_W - relax_centre_W).norm() > config_.start_relax_radius_m) return false;
  // Near the vehicle: only occupied voxels within the vehicle's radius block, and the box
  // still bounds.
  const volumetric::BoundingBox& box = map.config().bbox;
  if (!box.contains(p_W)) return false;
  return !map.isSphereInCollision(p_W, config_.vehicle_radius_m, /*unknown_is_occupied=*/false);
}

bool PathPlanner::isSegmentFree(const volumetric::VolumetricMap& map, const Eigen::Vector3d& a_W,
                                const Eigen::Vector3d& b_W,
                                const Eigen::Vector3d& relax_centre_W) const {
  const double length = (b_W - a_W).norm();
  const int steps = std::max(1, static_cast<int>(std::ceil(length / config_.check_step_m)));
  for (int i = 0; i <= steps; ++i) {
    const Eigen::Vector3d p = a_W + (b_W - a_W) * (static_cast<double>(i) / steps);
    if (!isFree(map, p, relax_centre_W)) return false;
  }
  return true;
}

bool PathPlanner::isPathFree(const volumetric::VolumetricMap& map,
                             const std::vector<Eigen::Vector3d>& path_W, std::size_t from) const {
  if (from >= path_W.size()) return true;
  for (std::size_t i = from + 1; i < path_W.size(); ++i) {
    if (!isSegmentFree(map, path_W[i - 1], path_W[i], path_W[from])) return false;
  }
  return true;
}

bool PathPlanner::isRestFree(const volumetric::VolumetricMap& map,
                             const std::vector<Eigen::Vector3d>& path_W,
                             const Eigen::Vector3d& p_W) const {
  std::size_t nearest = 0;
  double best = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < path_W.size(); ++i) {
    const double d = (path_W[i] - p_W).norm();
    if (d < best) {
      best = d;
      nearest = i;
    }
  }
  std::vector<Eigen::Vector3d> rest{p_W};
  if (!path_W.empty())
    rest.insert(rest.end(), path_W.begin() + static_cast<std::ptrdiff_t>(nearest) + 1,
                path_W.end());
  return isPathFree(map, rest, 0);
}

bool PathPlanner::isPassFree(const volumetric::VolumetricMap& map,
                             const std::vector<ViewPose>& pass,
                             const Eigen::Vector3d& relax_centre_W) const {
  for (std::size_t i = 0; i < pass.size(); ++i) {
    if (!isFree(map, pass[i].p_W, relax_centre_W)) return false;
    if (i > 0 && !isSegmentFree(map, pass[i - 1].p_W, pass[i].p_W, relax_centre_W)) return false;
  }
  return true;
}

std::vector<ViewPose> PathPlanner::sidePass(const volumetric::VolumetricMap& map, const ViewPose& q,
                                            double length_m,
                                            const Eigen::Vector3d& toward_W) const {
  if (!(length_m > 0.0) || !q.p_W.allFinite() || !std::isfinite(q.yaw_rad)) return {q};
  const Eigen::Vector3d left = shiftedLeft(q, 1.0).p_W - q.p_W;  // unit, the body's +y
  const double first = (toward_W - q.p_W).dot(left) >= 0.0 ? 1.0 : -1.0;
  for (const double side : {first, -first}) {
    const std::vector<ViewPose> pass{q, shiftedLeft(q, side * length_m)};
    if (isPassFree(map, pass, q.p_W)) return pass;
  }
  return {q};
}

bool PathPlanner::plan(const volumetric::VolumetricMap& map, const Eigen::Vector3d& start_W,
                       const Eigen::Vector3d& goal_W, std::vector<Eigen::Vector3d>* path_W,
                       std::string* why, std::uint64_t seed) const {
  auto fail = [why](const std::string& reason) {
    if (why != nullptr) *why = reason;
    return false;
  };
  if (!start_W.allFinite() || !goal_W.allFinite()) return fail("non-finite start or goal");
  if (!isFree(map, start_W, start_W))
    return fail("the start is blocked: occupied space within the vehicle's radius");
  if (!config_.clearance.isFree(map, goal_W))
    return fail("the goal is not in known free space with the clearance");
  path_W->clear();
  if (isSegmentFree(map, start_W, goal_W, start_W)) {
    *path_W = {start_W, goal_W};
    return true;
  }
  seedOmplOnce(seed);
  const volumetric::BoundingBox& box = map.config().bbox;
  auto space = std::make_shared<ob::RealVectorStateSpace>(3);
  ob::RealVectorBounds bounds(3);
  for (int i = 0; i < 3; ++i) {
    bounds.setLow(i, box.min_W[i]);
    bounds.setHigh(i, box.max_W[i]);
  }
  space->setBounds(bounds);
  auto si = std::make_shared<ob::SpaceInformation>(space);
  auto toVec = [](const ob::State* s) {
    const auto* r = s->as<ob::RealVectorStateSpace::StateType>();
    return Eigen::Vector3d(r->values[0], r->values[1], r->values[2]);
  };
  si->setStateValidityChecker(
      [this, &map, &start_W, toVec](const ob::State* s) { return isFree(map, toVec(s), start_W); });
  si->setStateValidityCheckingResolution(config_.check_step_m / space->getMaximumExtent());
  si->setup();
  ob::ScopedState<ob::RealVectorStateSpace> start(space), goal(space);
  for (int i = 0; i < 3; ++i) {
    start[i] = start_W[i];
    goal[i] = goal_W[i];
  }
  auto pdef = std::make_shared<ob::ProblemDefinition>(si);
  pdef->setStartAndGoalStates(start, goal);
  auto planner = std::make_shared<og::RRTConnect>(si);
  planner->setRange(8.0);
  planner->setProblemDefinition(pdef);
  planner->setup();
  const ob::PlannerStatus status = planner->ob::Planner::solve(config_.planning_time_s);
  if (status != ob::PlannerStatus::EXACT_SOLUTION) {
    std::ostringstream m;
    m << "no collision-free path found in " << config_.planning_time_s << " s ("
      << status.asString() << ")";
    return fail(m.str());
  }
  auto* geometric = pdef->getSolutionPath()->as<og::PathGeometric>();
  if (config_.simplify_time_s > 0.0) {
    og::PathSimplifier simplifier(si);
    simplifier.shortcutPath(*geometric);
    simplifier.reduceVertices(*geometric);
  }
  for (std::size_t i = 0; i < geometric->getStateCount(); ++i)
    path_W->push_back(toVec(geometric->getState(i)));
  path_W->front() = start_W;
  path_W->back() = goal_W;
  // OMPL checks motions at a resolution relative to the box; confirm at ours.
  if (!isPathFree(map, *path_W, 0)) {
    path_W->clear();
    return fail("the path found is not free at the check resolution");
  }
  return true;
}

std::vector<ViewPose> PathPlanner::toWaypoints(const std::vector<Eigen::Vector3d>& path_W,
                                               double start_yaw_rad, double goal_yaw_rad) const {
  std::vector<ViewPose> out;
  if (path_W.empty()) return out;
  const double total = pathLength(path_W);
  const double turn = angleDifference(goal_yaw_rad, start_yaw_rad);
  auto yawAt = [&](double s) {
    return total > 1e-9 ? start_yaw_rad + turn * std::clamp(s / total, 0.0, 1.0) : goal_yaw_rad;
  };
  out.push_back({path_W.front(), start_yaw_rad});
  double s = 0.0;
  for (std::size_t i = 1; i < path_W.size(); ++i) {
    const Eigen::Vector3d& a = path_W[i - 1];
    const Eigen::Vector3d& b = path_W[i];
    const double len = (b - a).norm();
    const int pieces = std::max(1, static_cast<int>(std::ceil(len / config_.waypoint_spacing_m)));
    for (int k = 1; k <= pieces; ++k) {
      const double f = static_cast<double>(k) / pieces;
      out.push_back({a + (b - a) * f, yawAt(s + len * f)});
    }
    s += len;
  }
  out.back().yaw_rad = goal_yaw_rad;
  if (path_W.size() == 1) out.back().yaw_rad = goal_yaw_rad;
  return out;
}

std::vector<ViewPose> PathPlanner::toFixatingWaypoints(const std::vector<Eigen::Vector3d>& path_W,
                                                       double start_yaw_rad, double goal_yaw_rad,
                                                       const Eigen::Vector3d& look_at_W,
                                                       double min_range_m) const {
  std::vector<ViewPose> out = toWaypoints(path_W, start_yaw_rad, goal_yaw_rad);
  if (!look_at_W.allFinite()) return out;
  for (std::size_t i = 1; i + 1 < out.size(); ++i) {
    if ((look_at_W - out[i].p_W).head<2>().norm() >= min_range_m)
      out[i].yaw_rad = yawToward(out[i].p_W, look_at_W, out[i].yaw_rad);
  }
  return out;
}

}  // namespace planning
}  // namespace active_mvs
