#include "active_mvs/planning/trajectory_optimizer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <unordered_map>
#include <utility>

#include "active_mvs/common/validation.h"
#include "active_mvs/planning/cmaes.h"

namespace active_mvs {
namespace planning {

namespace {

// Pairs scoring below this count 0 and cost no ray cast (f_src of a parallax 37 degrees off
// alpha_0 at sigma_prx = 10 degrees; negligible against the 0.1-1 of a good pair).
constexpr double kMinScore = 1e-3;
// Time tolerance of the budget and of the samples, s.
constexpr double kTimeEps = 1e-9;

double pointSegmentDistance(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                            const Eigen::Vector3d& b) {
  const Eigen::Vector3d ab = b - a;
  const double l2 = ab.squaredNorm();
  const double t = l2 > 0.0 ? std::clamp((p - a).dot(ab) / l2, 0.0, 1.0) : 0.0;
  return (a + t * ab - p).norm();
}

ViewPose interpolate(const ViewPose& a, const ViewPose& b, double f) {
  return {a.p_W + (b.p_W - a.p_W) * f, a.yaw_rad + f * angleDifference(b.yaw_rad, a.yaw_rad)};
}

bool finitePose(const ViewPose& q) { return q.p_W.allFinite() && std::isfinite(q.yaw_rad); }

}  // namespace

bool TrajectoryOptimizer::Config::isValid(std::string* why) const {
  std::ostringstream err;
  std::string sub;
  if (!camera.isValid(&sub))
    err << "camera/" << sub;
  else if (!heuristics.isValid(&sub))
    err << "heuristics/" << sub;
  else if (!motion.isValid(&sub))
    err << "motion/" << sub;
  else if (!paths.isValid(&sub))
    err << "paths/" << sub;
  else if (control_points < 1 || control_points > 16)
    err << "control_points must be in [1, 16]";
  else if (!(sample_interval_s > 0.0 && std::isfinite(sample_interval_s)))
    err << "sample_interval_s must be > 0";
  else if (!(budget_factor >= 1.0 && std::isfinite(budget_factor)))
    err << "budget_factor must be >= 1";
  else if (!(search_radius_m > 0.0 && std::isfinite(search_radius_m)))
    err << "search_radius_m must be > 0";
  else if (max_evaluations < 1)
    err << "max_evaluations must be >= 1";
  else if (!(time_budget_s > 0.0 && std::isfinite(time_budget_s)))
    err << "time_budget_s must be > 0";
  else if (!(occlusion_margin_m >= 0.0 && std::isfinite(occlusion_margin_m)))
    err << "occlusion_margin_m must be >= 0";
  if (err.tellp() == 0) return true;
  return common::invalid(why, err.str());
}

// The initial polyline with the control points' places inserted, each vertex with its
// arc-length fraction u in [0, 1]; and the budget.
struct TrajectoryOptimizer::Segment {
  ViewPose a, b;
  std::vector<Eigen::Vector3d> vertices_W;
  std::vector<double> u;          // per vertex
  std::vector<double> control_u;  // per control point, increasing in (0, 1)
  double turn_rad = 0.0;          // b's yaw less a's, the shorter way
};

// f_src sums over references for one call; caches ray casts per (reference, voxel) if asked.
class TrajectoryOptimizer::Scorer {
 public:
  Scorer(const TrajectoryOptimizer& owner, const volumetric::VolumetricMap& map,
         std::vector<ReferenceView> refs, bool cache)
      : owner_(owner), map_(map), refs_(std::move(refs)), cache_(cache ? refs_.size() : 0) {
    for (const ReferenceView& r : refs_) T_W_ref_.push_back(owner_.config_.camera.cameraPose(r.q));
  }

  double gain(const std::vector<ViewPose>& samples) {
    double ig = 0.0;
    for (const ViewPose& q : samples) ig += score(q);
    return ig;
  }

 private:
  double score(const ViewPose& q) {
    const Config& c = owner_.config_;
    const common::Transform T_W_src = c.camera.cameraPose(q);
    double sum = 0.0;
    for (std::size_t r = 0; r < refs_.size(); ++r) {
      const ReferenceView& ref = refs_[r];
      if ((ref.target_W - q.p_W).norm() > c.camera.range_m) continue;
      const double s = owner_.heuristics_.sourceScore(T_W_src, T_W_ref_[r], c.camera.camera,
                                                      ref.target_W, &ref.target_normal_W);
      if (s < kMinScore) continue;
      if (c.occlusion && !visible(r, q.p_W)) continue;
      sum += s;
    }
    return sum;
  }

  bool visible(std::size_t r, const Eigen::Vector3d& from_W) {
    if (cache_.empty()) return castRay(r, from_W);
    const double inv_res = 1.0 / map_.config().resolution_m;
    auto key = [inv_res](double v) {
      return static_cast<std::uint64_t>(static_cast<std::int64_t>(std::floor(v * inv_res)) &
                                        0x1fffff);
    };
    const std::uint64_t k = (key(from_W.x()) << 42) | (key(from_W.y()) << 21) | key(from_W.z());
    auto it = cache_[r].find(k);
    if (it != cache_[r].end()) return it->second;
    const bool v = castRay(r, from_W);
    cache_[r].emplace(k, v);
    return v;
  }

  bool castRay(std::size_t r, const Eigen::Vector3d& from_W) const {
    const Eigen::Vector3d d = refs_[r].target_W - from_W;
    const double len = d.norm();
    const double margin = owner_.config_.occlusion_margin_m;
    if (len <= margin) return true;
    return map_.isSegmentFree(from_W, refs_[r].target_W - d * (margin / len),
                              /*unknown_blocks=*/true);
  }

  const TrajectoryOptimizer& owner_;
  const volumetric::VolumetricMap& map_;
  std::vector<ReferenceView> refs_;
  std::vector<common::Transform> T_W_ref_;
  std::vector<std::unordered_map<std::uint64_t, bool>> cache_;
};

TrajectoryOptimizer::TrajectoryOptimizer(const Config& config)
    : config_(config), heuristics_(config.heuristics), paths_([&config] {
        std::string why;
        if (!config.isValid(&why)) throw std::invalid_argument("TrajectoryOptimizer: " + why);
        return config.paths;
      }()) {}

std::vector<ViewPose> TrajectoryOptimizer::sampleConfigurations(
    const std::vector<ViewPose>& path) const {
  std::vector<ViewPose> out;
  const double dt = config_.sample_interval_s;
  double t0 = 0.0, t_next = dt;
  for (std::size_t j = 1; j < path.size(); ++j) {
    const double duration = travelTime(path[j - 1], path[j], config_.motion);
    for (; t_next < t0 + duration - kTimeEps; t_next += dt)
      out.push_back(interpolate(path[j - 1], path[j], (t_next - t0) / duration));
    t0 += duration;
  }
  return out;
}

double TrajectoryOptimizer::informationGain(const volumetric::VolumetricMap& map,
                                            const std::vector<ViewPose>& path,
                                            const std::vector<ReferenceView>& refs) const {
  if (path.size() < 2 || refs.empty()) return 0.0;
  for (const ViewPose& q : path)
    if (!finitePose(q)) return 0.0;
  Scorer scorer(*this, map, refs, /*cache=*/false);
  return scorer.gain(sampleConfigurations(path));
}

std::vector<ReferenceView> TrajectoryOptimizer::relevantRefs(
    const std::vector<Eigen::Vector3d>& polyline_W, const std::vector<ReferenceView>& refs) const {
  std::vector<ReferenceView> out;
  const double reach = config_.camera.range_m + std::sqrt(3.0) * config_.search_radius_m;
  for (const ReferenceView& r : refs) {
    if (!finitePose(r.q) || !r.target_W.allFinite() || !r.target_normal_W.allFinite()) continue;
    if (!heuristics_.isVisible(config_.camera.cameraPose(r.q), config_.camera.camera, r.target_W,
                               &r.target_normal_W))
      continue;
    double d = (polyline_W.front() - r.target_W).norm();
    for (std::size_t i = 1; i < polyline_W.size(); ++i)
      d = std::min(d, pointSegmentDistance(r.target_W, polyline_W[i - 1], polyline_W[i]));
    if (d <= reach) out.push_back(r);
  }
  return out;
}

std::vector<ViewPose> TrajectoryOptimizer::candidate(const Segment& s,
                                                     const Eigen::VectorXd& x) const {
  const int k_count = config_.control_points;
  // Offsets in metres and radians at the knots u = 0, control_u..., 1.
  std::vector<double> knot_u{0.0};
  std::vector<Eigen::Vector4d> knot_d{Eigen::Vector4d::Zero()};
  for (int k = 0; k < k_count; ++k) {
    knot_u.push_back(s.control_u[k]);
    Eigen::Vector4d d = x.segment<4>(4 * k);
    d.head<3>() *= config_.search_radius_m;
    d[3] *= M_PI;
    knot_d.push_back(d);
  }
  knot_u.push_back(1.0);
  knot_d.push_back(Eigen::Vector4d::Zero());
  std::vector<ViewPose> out;
  out.reserve(s.vertices_W.size());
  std::size_t knot = 0;
  for (std::size_t i = 0; i < s.vertices_W.size(); ++i) {
    const double u = s.u[i];
    while (knot + 2 < knot_u.size() && u > knot_u[knot + 1]) ++knot;
    const double span = knot_u[knot + 1] - knot_u[knot];
    const double f = span > 0.0 ? std::clamp((u - knot_u[knot]) / span, 0.0, 1.0) : 0.0;
    const Eigen::Vector4d d = knot_d[knot] + (knot_d[knot + 1] - knot_d[knot]) * f;
    out.push_back({s.vertices_W[i] + d.head<3>(), s.a.yaw_rad + s.turn_rad * u + d[3]});
  }
  out.front() = s.a;
  out.back() = s.b;
  return out;
}

// PathPlanner::isSegmentFree's test at its very check points, with a per-voxel cache of
// "surely free": no occupied or unknown voxel within the clearance plus half a voxel
// diagonal of the voxel's centre contains the clearance sphere of every point in the voxel.
// A point not surely free gets the planner's exact test, so the verdicts are the planner's.
class TrajectoryOptimizer::FreeSpace {
 public:
  FreeSpace(const TrajectoryOptimizer& owner, const volumetric::VolumetricMap& map, bool cache)
      : paths_(owner.paths_), map_(map), cache_(cache) {
    const Clearance& c = paths_.config().clearance;
    const volumetric::BoundingBox& box = map.config().bbox;
    lo_W_ = Eigen::Vector3d(box.min_W.x() + c.radius_m, box.min_W.y() + c.radius_m,
                            box.min_W.z() + std::max(c.radius_m, c.min_altitude_m));
    hi_W_ = box.max_W - Eigen::Vector3d::Constant(c.radius_m);
    sure_radius_m_ = c.radius_m + 0.5 * std::sqrt(3.0) * map.config().resolution_m;
  }

  bool segmentFree(const Eigen::Vector3d& a_W, const Eigen::Vector3d& b_W,
                   const Eigen::Vector3d& relax_centre_W) {
    if (!cache_) return paths_.isSegmentFree(map_, a_W, b_W, relax_centre_W);
    const double length = (b_W - a_W).norm();
    const int steps =
        std::max(1, static_cast<int>(std::ceil(length / paths_.config().check_step_m)));
    for (int i = 0; i <= steps; ++i) {
      const Eigen::Vector3d p = a_W + (b_W - a_W) * (static_cast<double>(i) / steps);
      if (!surelyFree(p) && !paths_.isFree(map_, p, relax_centre_W)) return false;
    }
    return true;
  }

 private:
  bool surelyFree(const Eigen::Vector3d& p_W) {
    if (!p_W.allFinite() || (p_W.array() < lo_W_.array()).any() ||
        (p_W.array() > hi_W_.array()).any())
      return false;
    const Eigen::Vector3d c_W = map_.voxelCentre(p_W);
    const double half = 0.5 * map_.config().resolution_m;
    auto key = [half](double v) {
      return static_cast<std::uint64_t>(std::llround(v / half)) & 0x1fffff;
    };
    const std::uint64_t k = (key(c_W.x()) << 42) | (key(c_W.y()) << 21) | key(c_W.z());
    auto it = sure_.find(k);
    if (it != sure_.end()) return it->second;
    const bool sure = !map_.isSphereInCollision(c_W, sure_radius_m_, /*unknown_is_occupied=*/true);
    sure_.emplace(k, sure);
    return sure;
  }

  const PathPlanner& paths_;
  const volumetric::VolumetricMap& map_;
  bool cache_;
  Eigen::Vector3d lo_W_, hi_W_;
  double sure_radius_m_ = 0.0;
  std::unordered_map<std::uint64_t, bool> sure_;
};

bool TrajectoryOptimizer::isFree(FreeSpace* space, const std::vector<ViewPose>& path,
                                 int* blocked) const {
  int n = 0;
  for (std::size_t j = 1; j < path.size(); ++j)
    n += space->segmentFree(path[j - 1].p_W, path[j].p_W, path.front().p_W) ? 0 : 1;
  if (blocked != nullptr) *blocked = n;
  return n == 0;
}

namespace {

// The segment's vertices and the control points' places on them (see the header).
bool buildSegment(const ViewPose& a, const ViewPose& b,
                  const std::vector<Eigen::Vector3d>& initial_W, int control_points,
                  std::vector<Eigen::Vector3d>* vertices_W, std::vector<double>* u,
                  std::vector<double>* control_u) {
  std::vector<double> s{0.0};
  for (std::size_t i = 1; i < initial_W.size(); ++i)
    s.push_back(s.back() + (initial_W[i] - initial_W[i - 1]).norm());
  const double total = s.back();
  std::vector<double> vu;
  for (double si : s) vu.push_back(total > 0.0 ? si / total : 0.0);
  control_u->clear();
  for (int k = 1; k <= control_points; ++k) control_u->push_back(k / (control_points + 1.0));
  // Merge the control points into the vertex list by u (a point at a vertex is not doubled).
  vertices_W->clear();
  u->clear();
  std::size_t c = 0;
  for (std::size_t i = 0; i < initial_W.size(); ++i) {
    while (c < control_u->size() && (*control_u)[c] < vu[i] - 1e-12 && i > 0) {
      const double span = vu[i] - vu[i - 1];
      const double f = span > 0.0 ? ((*control_u)[c] - vu[i - 1]) / span : 0.0;
      vertices_W->push_back(initial_W[i - 1] + (initial_W[i] - initial_W[i - 1]) * f);
      u->push_back((*control_u)[c]);
      ++c;
    }
    if (c < control_u->size() && std::abs((*control_u)[c] - vu[i]) <= 1e-12) ++c;
    vertices_W->push_back(initial_W[i]);
    u->push_back(vu[i]);
  }
  // A polyline of zero length (a turn on the spot): the control points at a's position.
  if (total <= 0.0) {
    vertices_W->assign(control_points + 2, initial_W.front());
    u->assign(1, 0.0);
    u->insert(u->end(), control_u->begin(), control_u->end());
    u->push_back(1.0);
  }
  vertices_W->front() = a.p_W;
  vertices_W->back() = b.p_W;
  return true;
}

std::string checkInput(const ViewPose& a, const ViewPose& b,
                       const std::vector<Eigen::Vector3d>& initial_W) {
  if (!finitePose(a) || !finitePose(b)) return "a or b is not finite";
  if (initial_W.empty()) return "the initial path is empty";
  for (const Eigen::Vector3d& p : initial_W)
    if (!p.allFinite()) return "the initial path is not finite";
  if ((initial_W.front() - a.p_W).norm() > 1e-3 || (initial_W.back() - b.p_W).norm() > 1e-3)
    return "the initial path does not run from a to b";
  return "";
}

}  // namespace

TrajectoryOptimizer::SegmentResult TrajectoryOptimizer::optimizeSegment(
    const volumetric::VolumetricMap& map, const ViewPose& a, const ViewPose& b,
    const std::vector<Eigen::Vector3d>& initial_W, const std::vector<ReferenceView>& refs) const {
  const auto start = std::chrono::steady_clock::now();
  SegmentResult result;
  auto finish = [&](std::string message) {
    result.message = std::move(message);
    result.solve_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return result;
  };
  const std::string bad = checkInput(a, b, initial_W);
  if (!bad.empty()) return finish(bad + ": no segment");

  // The initial segment: its time, budget and gain.
  Segment seg;
  seg.a = a;
  seg.b = b;
  seg.turn_rad = angleDifference(b.yaw_rad, a.yaw_rad);
  buildSegment(a, b, initial_W, config_.control_points, &seg.vertices_W, &seg.u, &seg.control_u);
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(4 * config_.control_points);
  const std::vector<ViewPose> initial = candidate(seg, zero);
  result.waypoints = initial;
  result.time_initial_s = result.time_s = travelTime(initial, config_.motion);
  result.budget_s = config_.budget_factor * result.time_initial_s;
  const std::vector<ReferenceView> relevant = relevantRefs(initial_W, refs);
  result.ig_initial = result.ig =
      Scorer(*this, map, relevant, false).gain(sampleConfigurations(initial));
  if (!(result.time_initial_s > kTimeEps))
    return finish("a and b coincide: kept the initial segment");
  FreeSpace exact(*this, map, /*cache=*/false);
  if (!isFree(&exact, initial, nullptr))
    return finish("the initial segment is not collision-free: kept it, not optimised");
  if (relevant.empty())
    return finish("no reference target within reach of the segment: kept the initial segment");

  // CMA-ES on the normalised offsets.
  Scorer cached(*this, map, relevant, /*cache=*/true);
  FreeSpace space(*this, map, /*cache=*/true);
  std::int64_t feasible = 0;
  CmaesProblem problem;
  problem.x0 = zero;
  problem.sigma0 = 0.3;
  problem.lower = Eigen::VectorXd::Constant(zero.size(), -1.0);
  problem.upper = Eigen::VectorXd::Constant(zero.size(), 1.0);
  problem.objective = [&](const Eigen::VectorXd& x) {
    const std::vector<ViewPose> path = candidate(seg, x);
    const double time_s = travelTime(path, config_.motion);
    if (time_s > result.budget_s + kTimeEps)
      return 1.0 + (time_s - result.budget_s) / result.budget_s;
    int blocked = 0;
    if (!isFree(&space, path, &blocked))
      return 2.0 + static_cast<double>(blocked) / (path.size() - 1);
    ++feasible;
    return -cached.gain(sampleConfigurations(path)) / time_s;
  };
  Cmaes::Config cc;
  cc.max_evaluations = config_.max_evaluations;
  const CmaesResult solved = Cmaes(cc).solveFor(problem, config_.time_budget_s, config_.seed);
  result.evaluations = solved.evaluations;
  if (feasible == 0) return finish("no feasible candidate: kept the initial segment");
  if (!solved.ok())
    return finish(std::string("CMA-ES: ") + solved.message + ": kept the initial segment");

  // The best candidate, checked again exactly (no cache) against the initial segment.
  const std::vector<ViewPose> best = candidate(seg, solved.x_best);
  const double time_s = travelTime(best, config_.motion);
  const double ig = Scorer(*this, map, relevant, false).gain(sampleConfigurations(best));
  const bool better =
      ig / time_s > result.ig_initial / result.time_initial_s * (1.0 + 1e-9) && ig > 0.0;
  if (!better || time_s > result.budget_s + kTimeEps || !isFree(&exact, best, nullptr))
    return finish("no better feasible candidate: kept the initial segment");
  result.waypoints = best;
  result.ig = ig;
  result.time_s = time_s;
  result.improved = true;
  std::ostringstream m;
  m << "optimised: IG/TIME " << result.ig_initial / result.time_initial_s << " -> " << ig / time_s
    << " (" << toString(solved.status) << ")";
  return finish(m.str());
}

}  // namespace planning
}  // namespace active_mvs
