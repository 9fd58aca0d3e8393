#include "active_mvs/planning/baseline_planners.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <queue>
#include <sstream>
#include <stdexcept>
#include <unordered_set>

#include "active_mvs/common/stopwatch.h"
#include "active_mvs/common/validation.h"
#include "active_mvs/planning/gtsp.h"

namespace active_mvs {
namespace planning {
namespace {

using common::secondsSince;

std::uint64_t cellKey(const Eigen::Vector3d& p, double spacing) {
  const auto c = [&](double v) {
    return static_cast<std::uint64_t>(static_cast<std::int64_t>(std::floor(v / spacing)) +
                                      (std::int64_t{1} << 20)) &
           0x1fffff;
  };
  return (c(p.x()) << 42) | (c(p.y()) << 21) | c(p.z());
}

int popcount(std::uint64_t m) { return __builtin_popcountll(m); }

}  // namespace

std::vector<ModelSample> modelSamples(const TargetSurfaceExtractor::Result& surface,
                                      double spacing_m, double ground_top_z) {
  const double kUpCos = std::cos(M_PI / 4.0);
  std::vector<ModelSample> out;
  if (!(spacing_m > 0.0)) return out;
  std::unordered_set<std::uint64_t> cells;
  const std::size_t n = std::min(surface.points_W.size(), surface.normals_W.size());
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d& p = surface.points_W[i];
    const Eigen::Vector3d& nrm = surface.normals_W[i];
    if (!p.allFinite() || !nrm.allFinite() || nrm.norm() < 0.5) continue;
    if (p.z() < ground_top_z && nrm.normalized().z() > kUpCos) continue;
    if (!cells.insert(cellKey(p, spacing_m)).second) continue;
    ModelSample s;
    s.p_W = p;
    s.n_W = nrm.normalized();
    s.confidence = i < surface.point_confidence.size() ? surface.point_confidence[i] : 0.0;
    out.push_back(s);
  }
  return out;
}

// ------------------------------------------------------------------------ ViewCandidates

bool ViewCandidates::Config::isValid(std::string* why) const {
  std::ostringstream err;
  std::string sub;
  if (!camera.isValid(&sub))
    err << "camera/" << sub;
  else if (!clearance.isValid(&sub))
    err << "clearance/" << sub;
  else if (!(grid_spacing_m >= 0.2 && grid_spacing_m <= 50.0))
    err << "grid_spacing_m must be in [0.2, 50]";
  else if (!(plane_spacing_m >= 0.2 && plane_spacing_m <= 50.0))
    err << "plane_spacing_m must be in [0.2, 50]";
  else if (!(above_model_m >= 0.0 && above_model_m <= 100.0))
    err << "above_model_m must be in [0, 100]";
  else if (!(min_distance_m > 0.0 && max_distance_m > min_distance_m &&
             max_distance_m <= camera.range_m))
    err << "need 0 < min_distance_m < max_distance_m <= the camera range " << camera.range_m;
  else if (!(max_incidence_rad > 0.0 && max_incidence_rad < M_PI / 2))
    err << "max_incidence must be in (0, 90) degrees";
  else if (yaw_steps < 1 || yaw_steps > 64)
    err << "yaw_steps must be in [1, 64]";
  else if (min_seen_samples < 1)
    err << "min_seen_samples must be >= 1";
  if (err.tellp() == 0) return true;
  return common::invalid(why, err.str());
}

ViewCandidates::ViewCandidates(const Config& config) : config_(config) {
  std::string why;
  if (!config_.isValid(&why)) throw std::invalid_argument("ViewCandidates: " + why);
}

std::vector<int> ViewCandidates::visibleFrom(const volumetric::VolumetricMap& map,
                                             const std::vector<ModelSample>& samples,
                                             const Eigen::Vector3d& p_W) const {
  std::vector<int> out;
  const double lift = map.config().resolution_m;
  const double cos_max = std::cos(config_.max_incidence_rad);
  for (std::size_t i = 0; i < samples.size(); ++i) {
    const ModelSample& s = samples[i];
    const Eigen::Vector3d d = p_W - s.p_W;
    const double dist = d.norm();
    if (dist < config_.min_distance_m || dist > config_.max_distance_m) continue;
    if (s.n_W.dot(d) < cos_max * dist) continue;
    if (!map.isSegmentFree(p_W, s.p_W + lift * s.n_W, /*unknown_blocks=*/true)) continue;
    out.push_back(static_cast<int>(i));
  }
  return out;
}

std::vector<int> ViewCandidates::seenFrom(const volumetric::VolumetricMap& map,
                                          const std::vector<ModelSample>& samples,
                                          const ViewPose& q) const {
  std::vector<int> out;
  for (int i : visibleFrom(map, samples, q.p_W))
    if (config_.camera.inFrustum(q, samples[static_cast<std::size_t>(i)].p_W)) out.push_back(i);
  return out;
}

std::vector<ViewCandidates::View> ViewCandidates::generate(
    const volumetric::VolumetricMap& map, const std::vector<ModelSample>& samples) const {
  std::vector<View> views;
  if (samples.empty()) return views;
  const volumetric::BoundingBox& box = map.config().bbox;
  double top = -1e30;
  for (const ModelSample& s : samples) top = std::max(top, s.p_W.z());
  const double z0 =
      box.min_W.z() + std::max(config_.clearance.min_altitude_m, config_.clearance.radius_m);
  const double z1 =
      std::min(box.max_W.z() - config_.clearance.radius_m, top + config_.above_model_m);
  // A coarse grid of the samples, for the "near some sample" test of each position.
  const double cell = config_.max_distance_m;
  std::unordered_set<std::uint64_t> occupied_cells;
  for (const ModelSample& s : samples) occupied_cells.insert(cellKey(s.p_W, cell));
  auto nearSample = [&](const Eigen::Vector3d& p) {
    for (int dz = -1; dz <= 1; ++dz)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx)
          if (occupied_cells.count(cellKey(p + cell * Eigen::Vector3d(dx, dy, dz), cell)))
            return true;
    return false;
  };
  const double g = config_.grid_spacing_m;
  const Eigen::Vector3d c = 0.5 * (box.min_W + box.max_W);
  // The grids are centred on the box, so a symmetric box gives symmetric candidates.
  const int nx = static_cast<int>(std::floor(0.5 * (box.max_W.x() - box.min_W.x()) / g));
  const int ny = static_cast<int>(std::floor(0.5 * (box.max_W.y() - box.min_W.y()) / g));
  for (double z = z0; z <= z1 + 1e-9; z += config_.plane_spacing_m) {
    for (int iy = -ny; iy <= ny; ++iy) {
      for (int ix = -nx; ix <= nx; ++ix) {
        const Eigen::Vector3d p(c.x() + ix * g, c.y() + iy * g, z);
        if (!nearSample(p) || !config_.clearance.isFree(map, p)) continue;
        const std::vector<int> visible = visibleFrom(map, samples, p);
        if (static_cast<int>(visible.size()) < config_.min_seen_samples) continue;
        for (int k = 0; k < config_.yaw_steps; ++k) {
          View v;
          v.q.p_W = p;
          v.q.yaw_rad = angleDifference(2.0 * M_PI * k / config_.yaw_steps, 0.0);
          const common::Transform T_C_W = config_.camera.cameraPose(v.q).inverse(Eigen::Isometry);
          for (int i : visible) {
            if (config_.camera.inFrustum(T_C_W, samples[static_cast<std::size_t>(i)].p_W,
                                         config_.camera.border_px))
              v.samples.push_back(i);
          }
          if (static_cast<int>(v.samples.size()) >= config_.min_seen_samples)
            views.push_back(std::move(v));
        }
      }
    }
  }
  return views;
}

std::vector<ViewPose> capturePass(const ViewPose& q, double length_m) {
  if (!(length_m > 0.0)) return {q};
  return {shiftedLeft(q, 0.5 * length_m), q, shiftedLeft(q, -0.5 * length_m)};
}

// ------------------------------------------------------------------------------------ NBV

bool NbvPlanner::Config::isValid(std::string* why) const {
  std::ostringstream err;
  std::string sub;
  if (!candidates.isValid(&sub))
    err << "candidates/" << sub;
  else if (!(confidence_threshold > 0.0 && std::isfinite(confidence_threshold)))
    err << "confidence_threshold must be > 0";
  else if (!(good_min_distance_m >= candidates.min_distance_m &&
             good_max_distance_m >= good_min_distance_m &&
             good_max_distance_m <= candidates.max_distance_m))
    err << "need min_distance_m <= good_min_distance_m <= good_max_distance_m <= max_distance_m";
  else if (!(min_overlap >= 0.0 && min_overlap <= 1.0))
    err << "min_overlap must be in [0, 1]";
  else if (!(min_score_m2 >= 0.0 && std::isfinite(min_score_m2)))
    err << "min_score_m2 must be >= 0";
  else if (!(visited_radius_m >= 0.0 && visited_yaw_rad >= 0.0))
    err << "visited_radius_m and visited_yaw must be >= 0";
  else if (!(sample_spacing_m > 0.0 && sample_spacing_m <= 10.0))
    err << "sample_spacing_m must be in (0, 10]";
  else if (max_looks < 0)
    err << "max_looks must be >= 0";
  if (err.tellp() == 0) return true;
  return common::invalid(why, err.str());
}

NbvPlanner::NbvPlanner(const Config& config) : config_(config), candidates_(config.candidates) {
  std::string why;
  if (!config_.isValid(&why)) throw std::invalid_argument("NbvPlanner: " + why);
}

double NbvPlanner::score(const std::vector<ModelSample>& samples, const std::vector<int>& seen,
                         const ViewPose& q, const std::vector<char>* exhausted) const {
  const auto& cc = config_.candidates;
  const double area = config_.sample_spacing_m * config_.sample_spacing_m;
  double total = 0.0;
  for (int i : seen) {
    const ModelSample& s = samples[static_cast<std::size_t>(i)];
    if (s.confidence >= config_.confidence_threshold) continue;
    if (exhausted != nullptr && (*exhausted)[static_cast<std::size_t>(i)]) continue;
    const Eigen::Vector3d d = q.p_W - s.p_W;
    const double dist = d.norm();
    if (!(dist > 0.0)) continue;
    const double cos_angle = std::max(0.0, s.n_W.dot(d) / dist);
    double w = 1.0;
    if (dist < config_.good_min_distance_m)
      w = (dist - cc.min_distance_m) /
          std::max(1e-9, config_.good_min_distance_m - cc.min_distance_m);
    else if (dist > config_.good_max_distance_m)
      w = (cc.max_distance_m - dist) /
          std::max(1e-9, cc.max_distance_m - config_.good_max_distance_m);
    total += area * cos_angle * std::clamp(w, 0.0, 1.0);
  }
  return total;
}

NbvPlanner::Choice NbvPlanner::next(const volumetric::VolumetricMap& map,
                                    const std::vector<ModelSample>& samples,
                                    const std::vector<ViewPose>& past_views,
                                    const std::vector<ViewPose>& visited) const {
  const auto t0 = std::chrono::steady_clock::now();
  Choice c;
  c.samples = samples.size();
  for (const ModelSample& s : samples)
    if (s.confidence < config_.confidence_threshold) ++c.poor_samples;
  auto done = [&](bool ok, const std::string& message) {
    c.ok = ok;
    c.message = message;
    c.time_s = secondsSince(t0);
    return c;
  };
  if (samples.empty()) return done(false, "the model has no surface samples");
  if (c.poor_samples == 0) return done(false, "no poorly reconstructed surface is left");
  // Which samples a past pose had in view (frustum and range; the overlap MVS needs).
  std::vector<char> in_past(samples.size(), 0);
  for (const ViewPose& p : past_views) {
    const common::Transform T_C_W =
        candidates_.config().camera.cameraPose(p).inverse(Eigen::Isometry);
    for (std::size_t i = 0; i < samples.size(); ++i) {
      if (!in_past[i] && candidates_.config().camera.inFrustum(T_C_W, samples[i].p_W, 0.0))
        in_past[i] = 1;
    }
  }
  // The poor samples the flown views saw (on this model and map) max_looks times.
  std::vector<char> exhausted(samples.size(), 0);
  if (config_.max_looks > 0 && !visited.empty()) {
    std::vector<int> looks(samples.size(), 0);
    for (const ViewPose& u : visited)
      for (int i : candidates_.seenFrom(map, samples, u)) ++looks[static_cast<std::size_t>(i)];
    for (std::size_t i = 0; i < samples.size(); ++i) {
      if (looks[i] >= config_.max_looks && samples[i].confidence < config_.confidence_threshold) {
        exhausted[i] = 1;
        ++c.exhausted;
      }
    }
  }
  const std::vector<ViewCandidates::View> views = candidates_.generate(map, samples);
  c.candidates = views.size();
  double best = -1.0;
  for (const ViewCandidates::View& v : views) {
    bool near_visited = false;
    for (const ViewPose& u : visited)
      if ((u.p_W - v.q.p_W).norm() < config_.visited_radius_m &&
          std::abs(angleDifference(u.yaw_rad, v.q.yaw_rad)) < config_.visited_yaw_rad)
        near_visited = true;
    if (near_visited) continue;
    std::size_t shared = 0;
    for (int i : v.samples) shared += in_past[static_cast<std::size_t>(i)] ? 1 : 0;
    const double overlap = static_cast<double>(shared) / static_cast<double>(v.samples.size());
    if (overlap < config_.min_overlap) continue;
    ++c.scored;
    const double s = score(samples, v.samples, v.q, &exhausted);
    if (s > best) {
      best = s;
      c.q = v.q;
      c.score_m2 = s;
      c.overlap = overlap;
    }
  }
  std::ostringstream m;
  m << c.candidates << " candidate views, " << c.scored << " overlapping past views; "
    << c.poor_samples << " of " << c.samples << " samples below confidence "
    << config_.confidence_threshold << " (" << c.exhausted << " of them seen by "
    << config_.max_looks << " flown views already)";
  if (best < 0.0) return done(false, "no candidate view: " + m.str());
  m << "; best scores " << c.score_m2 << " m^2 (overlap " << c.overlap << ")";
  if (best < config_.min_score_m2)
    return done(false,
                "no view scores " + std::to_string(config_.min_score_m2) + " m^2: " + m.str());
  return done(true, m.str());
}

// -------------------------------------------------------------------------------- Sub-Cov

HemisphereCoverage::HemisphereCoverage(int bins, double disc_rad) : cos_disc_(std::cos(disc_rad)) {
  // A Fibonacci spiral over the hemisphere z >= 0: equal-area bands in z, golden-angle turns.
  const double golden = M_PI * (3.0 - std::sqrt(5.0));
  for (int i = 0; i < bins; ++i) {
    const double z = 1.0 - (i + 0.5) / bins;
    const double r = std::sqrt(std::max(0.0, 1.0 - z * z));
    dirs_.emplace_back(r * std::cos(golden * i), r * std::sin(golden * i), z);
  }
}

std::uint64_t HemisphereCoverage::mask(const Eigen::Vector3d& n_W,
                                       const Eigen::Vector3d& dir_W) const {
  if (n_W.dot(dir_W) <= 0.0) return 0;
  // The local frame of the sample: z along its normal.
  const Eigen::Vector3d a =
      std::abs(n_W.z()) < 0.9 ? Eigen::Vector3d::UnitZ() : Eigen::Vector3d::UnitX();
  const Eigen::Vector3d x = n_W.cross(a).normalized();
  const Eigen::Vector3d y = n_W.cross(x);
  const Eigen::Vector3d d(dir_W.dot(x), dir_W.dot(y), dir_W.dot(n_W));
  std::uint64_t m = 0;
  for (std::size_t b = 0; b < dirs_.size(); ++b)
    if (dirs_[b].dot(d) >= cos_disc_) m |= std::uint64_t{1} << b;
  return m;
}

bool SubCovPlanner::Config::isValid(std::string* why) const {
  std::ostringstream err;
  std::string sub;
  if (!candidates.isValid(&sub))
    err << "candidates/" << sub;
  else if (!motion.isValid(&sub))
    err << "motion/" << sub;
  else if (!(budget_s > 0.0 && std::isfinite(budget_s)))
    err << "budget_s must be > 0";
  else if (bins < 1 || bins > 64)
    err << "bins must be in [1, 64]";
  else if (!(disc_rad > 0.0 && disc_rad < M_PI / 2))
    err << "disc must be in (0, 90) degrees";
  else if (!(capture_length_m >= 0.0 && capture_length_m <= 20.0))
    err << "capture_length_m must be in [0, 20]";
  else if (!(min_gain_share >= 0.0 && min_gain_share < 1.0))
    err << "min_gain_share must be in [0, 1)";
  else if (max_views < 1)
    err << "max_views must be >= 1";
  else if (rounds < 1 || rounds > 10)
    err << "rounds must be in [1, 10]";
  else if (gtsp_iterations < 0)
    err << "gtsp_iterations must be >= 0";
  else if (!(sample_spacing_m > 0.0 && sample_spacing_m <= 10.0))
    err << "sample_spacing_m must be in (0, 10]";
  if (err.tellp() == 0) return true;
  return common::invalid(why, err.str());
}

SubCovPlanner::SubCovPlanner(const Config& config)
    : config_(config),
      candidates_(config.candidates),
      hemisphere_(std::clamp(config.bins, 1, 64), config.disc_rad) {
  std::string why;
  if (!config_.isValid(&why)) throw std::invalid_argument("SubCovPlanner: " + why);
}

std::vector<SubCovPlanner::Footprint> SubCovPlanner::footprints(
    const std::vector<ModelSample>& samples, const std::vector<ViewCandidates::View>& views) const {
  std::vector<Footprint> out(views.size());
  for (std::size_t v = 0; v < views.size(); ++v) {
    for (int i : views[v].samples) {
      const ModelSample& s = samples[static_cast<std::size_t>(i)];
      const Eigen::Vector3d d = (views[v].q.p_W - s.p_W).normalized();
      const std::uint64_t m = hemisphere_.mask(s.n_W, d);
      if (m != 0) out[v].emplace_back(i, m);
    }
  }
  return out;
}

double SubCovPlanner::coverage(const std::vector<ModelSample>& samples,
                               const std::vector<Footprint>& fp,
                               const std::vector<int>& chosen) const {
  std::vector<std::uint64_t> covered(samples.size(), 0);
  for (int v : chosen)
    for (const auto& [i, m] : fp[static_cast<std::size_t>(v)])
      covered[static_cast<std::size_t>(i)] |= m;
  double bins = 0.0;
  for (std::uint64_t m : covered) bins += popcount(m);
  const double area = config_.sample_spacing_m * config_.sample_spacing_m;
  return area * bins / hemisphere_.bins();
}

std::vector<int> SubCovPlanner::greedyOrder(const std::vector<ModelSample>& samples,
                                            const std::vector<Footprint>& fp,
                                            const std::vector<int>& first,
                                            std::vector<double>* gains) const {
  const double unit = config_.sample_spacing_m * config_.sample_spacing_m / hemisphere_.bins();
  std::vector<std::uint64_t> covered(samples.size(), 0);
  auto gainOf = [&](int v) {
    int bits = 0;
    for (const auto& [i, m] : fp[static_cast<std::size_t>(v)])
      bits += popcount(m & ~covered[static_cast<std::size_t>(i)]);
    return unit * bits;
  };
  auto take = [&](int v) {
    for (const auto& [i, m] : fp[static_cast<std::size_t>(v)])
      covered[static_cast<std::size_t>(i)] |= m;
  };
  std::vector<int> order;
  gains->clear();
  std::vector<char> used(fp.size(), 0);
  for (int v : first) {
    if (v < 0 || static_cast<std::size_t>(v) >= fp.size() || used[static_cast<std::size_t>(v)])
      continue;
    gains->push_back(gainOf(v));
    take(v);
    order.push_back(v);
    used[static_cast<std::size_t>(v)] = 1;
  }
  // Lazy greedy: a gain only shrinks as the set grows (submodularity), so a stale upper
  // bound that still tops the heap after re-evaluation is the true maximum.
  using Entry = std::pair<double, int>;  // (gain bound, -view): ties to the lower index
  std::priority_queue<Entry> heap;
  for (std::size_t v = 0; v < fp.size(); ++v)
    if (!used[v]) heap.emplace(gainOf(static_cast<int>(v)), -static_cast<int>(v));
  while (!heap.empty()) {
    const auto [bound, neg] = heap.top();
    heap.pop();
    const int v = -neg;
    const double g = gainOf(v);
    if (!heap.empty() && g < heap.top().first) {
      heap.emplace(g, neg);
      continue;
    }
    if (g <= 0.0) break;
    gains->push_back(g);
    take(v);
    order.push_back(v);
  }
  return order;
}

double SubCovPlanner::tourCost(const ViewPose& start, const std::vector<ViewPose>& views,
                               const std::vector<int>& order) const {
  const double capture = config_.capture_length_m / config_.motion.max_speed_m_s;
  double cost = 0.0;
  const ViewPose* prev = &start;
  for (int v : order) {
    const ViewPose& q = views[static_cast<std::size_t>(v)];
    cost += travelTime(*prev, q, config_.motion) + capture;
    prev = &q;
  }
  return cost;
}

std::vector<int> SubCovPlanner::budgetedTour(const ViewPose& start,
                                             const std::vector<ViewPose>& views,
                                             const std::vector<double>& rewards,
                                             double* cost_s) const {
  const double capture = config_.capture_length_m / config_.motion.max_speed_m_s;
  const std::size_t n = views.size();
  auto edge = [&](int a, int b) {  // -1: the start
    const ViewPose& pa = a < 0 ? start : views[static_cast<std::size_t>(a)];
    return travelTime(pa, views[static_cast<std::size_t>(b)], config_.motion);
  };
  std::vector<int> tour;
  std::vector<char> in(n, 0);
  double cost = 0.0;
  // Cost-benefit insertion: the view of the best reward per added second whose cheapest
  // insertion keeps the tour within the budget; after each pass the order is improved by
  // the GTSP solver, which frees budget for another pass.
  for (int pass = 0; pass < 4; ++pass) {
    bool inserted_any = false;
    while (true) {
      int best_v = -1;
      std::size_t best_pos = 0;
      double best_ratio = 0.0, best_delta = 0.0;
      for (std::size_t v = 0; v < n; ++v) {
        if (in[v] || !(rewards[v] > 0.0)) continue;
        const int vi = static_cast<int>(v);
        // Insert before tour[pos] (pos = tour.size(): append).
        double delta_min = std::numeric_limits<double>::infinity();
        std::size_t pos_min = 0;
        for (std::size_t pos = 0; pos <= tour.size(); ++pos) {
          const int a = pos == 0 ? -1 : tour[pos - 1];
          double d = edge(a, vi) + capture;
          if (pos < tour.size()) d += edge(vi, tour[pos]) - edge(a, tour[pos]);
          if (d < delta_min) {
            delta_min = d;
            pos_min = pos;
          }
        }
        if (cost + delta_min > config_.budget_s) continue;
        const double ratio = rewards[v] / std::max(delta_min, 1e-6);
        if (ratio > best_ratio) {
          best_ratio = ratio;
          best_v = vi;
          best_pos = pos_min;
          best_delta = delta_min;
        }
      }
      if (best_v < 0) break;
      tour.insert(tour.begin() + static_cast<std::ptrdiff_t>(best_pos), best_v);
      in[static_cast<std::size_t>(best_v)] = 1;
      cost += best_delta;
      inserted_any = true;
    }
    if (tour.size() < 3) break;
    // Re-order: an open path from the start through singleton sets.
    GtspProblem problem;
    const std::size_t m = tour.size() + 1;
    problem.num_nodes = static_cast<int>(m);
    problem.start_node = 0;
    for (std::size_t k = 1; k < m; ++k) problem.clusters.push_back({static_cast<int>(k)});
    problem.cost_matrix.assign(m * m, 0.0);
    for (std::size_t i = 0; i < m; ++i)
      for (std::size_t j = 1; j < m; ++j)
        if (i != j)
          problem.cost_matrix[i * m + j] = edge(i == 0 ? -1 : tour[i - 1], tour[j - 1]) + capture;
    GtspSolver::Config sc;
    sc.max_iterations = config_.gtsp_iterations;
    const GtspResult r = GtspSolver(sc).solveFor(problem, 2.0, config_.seed);
    if (r.ok() && r.tour.size() == m && r.cost < cost - 1e-9) {
      std::vector<int> reordered;
      for (std::size_t k = 1; k < r.tour.size(); ++k)
        reordered.push_back(tour[static_cast<std::size_t>(r.tour[k]) - 1]);
      tour = reordered;
      cost = tourCost(start, views, tour);
    } else if (!inserted_any) {
      break;
    }
  }
  *cost_s = cost;
  return tour;
}

SubCovPlanner::Tour SubCovPlanner::plan(const volumetric::VolumetricMap& map,
                                        const std::vector<ModelSample>& samples,
                                        const ViewPose& start) const {
  const auto t0 = std::chrono::steady_clock::now();
  Tour out;
  auto done = [&](bool ok, const std::string& message) {
    out.ok = ok;
    out.message = message;
    out.time_s = secondsSince(t0);
    return out;
  };
  if (samples.empty()) return done(false, "the coarse model has no surface samples");
  const std::vector<ViewCandidates::View> views = candidates_.generate(map, samples);
  out.candidates = views.size();
  if (views.empty()) return done(false, "no candidate view in known free space sees the model");
  const std::vector<Footprint> fp = footprints(samples, views);
  std::vector<int> all(views.size());
  for (std::size_t v = 0; v < views.size(); ++v) all[v] = static_cast<int>(v);
  out.total_coverage_m2 = coverage(samples, fp, all);

  std::vector<int> best_tour;
  double best_cov = -1.0, best_cost = 0.0;
  std::vector<int> first;
  for (int round = 0; round < config_.rounds; ++round) {
    std::vector<double> gains;
    const std::vector<int> order = greedyOrder(samples, fp, first, &gains);
    if (order.empty()) break;
    const double top = *std::max_element(gains.begin(), gains.end());
    // The rewarded views: the greedy prefix above min_gain_share of the best gain (the
    // first round's tour views always), at most max_views.
    std::vector<ViewPose> poses;
    std::vector<double> rewards;
    std::vector<int> index;
    for (std::size_t k = 0; k < order.size() && static_cast<int>(poses.size()) < config_.max_views;
         ++k) {
      if (k >= first.size() && gains[k] < config_.min_gain_share * top) continue;
      poses.push_back(views[static_cast<std::size_t>(order[k])].q);
      rewards.push_back(gains[k]);
      index.push_back(order[k]);
    }
    out.rewarded = std::max(out.rewarded, poses.size());
    double cost = 0.0;
    const std::vector<int> tour = budgetedTour(start, poses, rewards, &cost);
    std::vector<int> chosen;
    for (int k : tour) chosen.push_back(index[static_cast<std::size_t>(k)]);
    const double cov = coverage(samples, fp, chosen);
    if (cov > best_cov) {
      best_cov = cov;
      best_tour = chosen;
      best_cost = cost;
    }
    first = chosen;  // the next round's greedy order starts with this tour
  }
  if (best_tour.empty())
    return done(false, "no view fits the budget of " + std::to_string(config_.budget_s) + " s");
  for (int v : best_tour) out.views.push_back(views[static_cast<std::size_t>(v)].q);
  out.cost_s = best_cost;
  out.coverage_m2 = best_cov;
  std::ostringstream m;
  m << out.views.size() << " views of " << out.candidates << " candidates (" << out.rewarded
    << " rewarded), " << out.cost_s << " s of " << config_.budget_s << " s budget, coverage "
    << out.coverage_m2 << " of " << out.total_coverage_m2 << " m^2";
  return done(true, m.str());
}

}  // namespace planning
}  // namespace active_mvs
