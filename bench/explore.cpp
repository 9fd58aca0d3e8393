// Closed-loop benchmark of the paper's planner, part 1 (scripts/bench explore [SCENE]
// [MAX_SIM_MIN] [WIDTH_PX]): the exploration loop of planner_node mode `ours` flown without
// ROS, with true depth. A kinematic vehicle follows the planner's waypoints under the motion
// limits (the simulator's 4-D reference metric); every keyframe period the scene's true depth
// map at the camera's pose is integrated into the volumetric map (as the volumetric node does
// with --depth ground_truth: rays of pixels without depth are freed to the range), then the
// loop runs as planner_node's does: look around, observe, check, re-plan the path or plan
// globally, done after the same confirmations. What it measures is the planner's own share of
// a mission: path length, flight time, the known share of the box, and how much of the
// target's visible surface was in view (at most 20 m away, facing the camera, not occluded),
// which bounds the model's completeness from above. Last line:
// `explore: end=... flight_min=... path_m=... explored=... target_seen=... target_seen3=...
// global_steps=... plan_s=... gtsp_iterations=... wall_s=...` (gtsp_iterations: the median per step).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "planner_bench_setup.h"

namespace c = active_mvs::common;
namespace p = active_mvs::planning;
namespace s = active_mvs::sim;
namespace v = active_mvs::volumetric;

namespace {

constexpr double kDt = 0.1;               // s, vehicle integration step
constexpr double kKeyframePeriod = 1.0;   // s: a keyframe every 10 frames at 10 Hz (mission)
constexpr double kSeenRange = 20.0;       // m: the depth maps' and the map's range
constexpr double kSeenMinCos = 0.26;      // surface within 75 degrees of facing the camera
constexpr double kTargetSpacing = 0.25;   // m, target sample spacing for the coverage count
constexpr int kDoneConfirmations = 2;     // config/planner.yaml ours/done_confirmations
constexpr int kMaxLookArounds = 3;
constexpr double kMinExplored = 0.01;

double seconds(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

/// The vehicle: moves along its waypoints in (x, y, z, k yaw) at the speed limit.
struct Vehicle {
  p::ViewPose q;
  std::vector<p::ViewPose> waypoints;
  std::size_t next = 0;
  double path_m = 0.0;

  void command(const std::vector<p::ViewPose>& w) {
    waypoints = w;
    next = w.size() > 1 ? 1 : 0;  // the first waypoint is where planning started
  }
  bool idle() const { return next >= waypoints.size(); }
  void step(double dt, const p::MotionLimits& limits) {
    double budget = limits.max_speed_m_s * dt;  // metres in the 4-D metric
    const double k = limits.yawScale();
    while (budget > 1e-9 && !idle()) {
      const p::ViewPose& w = waypoints[next];
      const Eigen::Vector3d d = w.p_W - q.p_W;
      const double dyaw = p::angleDifference(w.yaw_rad, q.yaw_rad);
      const double dist = std::sqrt(d.squaredNorm() + k * k * dyaw * dyaw);
      if (dist <= budget) {
        path_m += d.norm();
        q = w;
        ++next;
        budget -= dist;
      } else {
        const double f = budget / dist;
        path_m += f * d.norm();
        q.p_W += f * d;
        q.yaw_rad += f * dyaw;
        budget = 0.0;
      }
    }
  }
};

/// Where the frontier is: counts of frontier voxels by height band (a sixth of the box each)
/// and by horizontal distance outside the target's box (diagnostic: the planner does not
/// know the target box).
void printFrontierHistogram(const v::VolumetricMap& map, const s::AlignedBox& target) {
  const auto& box = map.config().bbox;
  const double band = (box.max_W.z() - box.min_W.z()) / 6.0;
  int z_hist[6] = {0}, d_hist[4] = {0};
  for (const Eigen::Vector3d& f : map.frontierVoxels()) {
    const int zi = std::min(5, std::max(0, static_cast<int>((f.z() - box.min_W.z()) / band)));
    ++z_hist[zi];
    const double dx = std::max({target.min_W.x() - f.x(), 0.0, f.x() - target.max_W.x()});
    const double dy = std::max({target.min_W.y() - f.y(), 0.0, f.y() - target.max_W.y()});
    const double d = std::hypot(dx, dy);
    ++d_hist[d <= 0.0 ? 0 : d < 4.0 ? 1 : d < 8.0 ? 2 : 3];
  }
  std::fprintf(stderr, "  frontier by height band of %.0f m:", band);
  for (int n : z_hist) std::fprintf(stderr, " %d", n);
  std::fprintf(stderr, "; outside the target box by 0 / <4 / <8 / >=8 m: %d %d %d %d\n",
               d_hist[0], d_hist[1], d_hist[2], d_hist[3]);
}

}  // namespace

int main(int argc, char** argv) {
  const std::string scene_name = argc > 1 ? argv[1] : "church";
  const double max_sim_min = argc > 2 ? std::atof(argv[2]) : 40.0;
  const int width = argc > 3 ? std::max(64, std::atoi(argv[3])) : 376;
  const auto t_wall = std::chrono::steady_clock::now();
  active_mvs::bench::PlannerBenchSetup setup;
  // Clusters as config/planner.yaml's ours/cluster_extent_m.
  if (!active_mvs::bench::setUpPlannerBench("explore", scene_name, width, 8.0, &setup)) return 1;
  // Planner parameters to compare, after the positional arguments: NAME=VALUE.
  for (int i = 4; i < argc; ++i) {
    const std::string arg = argv[i];
    const std::size_t eq = arg.find('=');
    const std::string name = arg.substr(0, eq);
    const double value = eq == std::string::npos ? std::nan("") : std::atof(arg.c_str() + eq + 1);
    if (name == "ground_band_m" && std::isfinite(value)) {
      setup.planner.ground_band_m = value;
    } else if (name == "surface_distance_m" && std::isfinite(value)) {
      setup.planner.surface_distance_m = value;
    } else if (name == "gtsp_iterations" && value >= 0.0 && value < 1e9) {
      setup.planner.gtsp_iterations = static_cast<std::int64_t>(value);
    } else if (name == "gtsp_time_s" && std::isfinite(value)) {
      setup.planner.gtsp_time_s = value;
    } else if (name == "min_distance_m" && std::isfinite(value)) {
      setup.planner.sampling.min_distance_m = value;
    } else if (name == "max_distance_m" && std::isfinite(value)) {
      setup.planner.sampling.max_distance_m = value;
    } else if (name == "height_spread_m" && std::isfinite(value)) {
      setup.planner.sampling.height_spread_m = value;
    } else if (name == "gain_points" && std::isfinite(value)) {
      setup.planner.gain_points = static_cast<int>(value);
    } else if (name == "min_cluster_voxels" && std::isfinite(value) && value >= 1.0) {
      setup.planner.min_cluster_voxels = static_cast<std::size_t>(value);
    } else if (name == "seen_share" && std::isfinite(value)) {
      setup.planner.seen_share = value;
    } else if (name == "max_views_per_cluster" && value >= 1.0 && value <= 1000.0) {
      setup.planner.sampling.max_views_per_cluster = static_cast<int>(value);
    } else if (name == "candidates_per_cluster" && value >= 1.0 && value <= 10000.0) {
      setup.planner.sampling.candidates_per_cluster = static_cast<int>(value);
    } else if (name == "max_shared_views" && value >= 0.0 && value <= 1000.0) {
      setup.planner.max_shared_views = static_cast<int>(value);
    } else if (name == "look_down_min_deg" && value >= 0.0 && value < 90.0) {
      setup.planner.sampling.look_down_min_rad = value * M_PI / 180.0;
    } else if (name == "visit_radius_m" && value >= 0.0 && value <= 100.0) {
      setup.planner.visit_radius_m = value;
    } else if (name == "max_visits" && value >= 1.0 && value <= 1000.0) {
      setup.planner.max_visits = static_cast<int>(value);
    } else if (name == "seed" && value >= 0.0 && value < 1e9) {
      setup.planner.seed = static_cast<std::uint64_t>(value);
    } else {
      std::fprintf(
          stderr,
          "bench explore: unknown argument '%s' (after SCENE MAX_SIM_MIN WIDTH_PX: "
          "ground_band_m=, surface_distance_m=, gtsp_time_s=, gtsp_iterations=, min_distance_m=, "
          "max_distance_m=, height_spread_m=, gain_points=, min_cluster_voxels=, "
          "seen_share=, max_views_per_cluster=, candidates_per_cluster=, "
          "max_shared_views=, look_down_min_deg=, visit_radius_m=, max_visits=, seed=)\n",
          arg.c_str());
      return 2;
    }
    std::printf("bench explore: %s\n", arg.c_str());
  }
  const s::Scene& scene = setup.scene;
  const p::ExplorationPlanner::Config& pc = setup.planner;
  const c::PinholeCamera& cam = setup.camera;
  auto& renderer = setup.renderer;
  const v::VolumetricMap::Config& mc = setup.map;
  std::string why;
  v::VolumetricMap map(mc);
  p::ExplorationPlanner planner(pc);

  // The target's visible surface, sparsely, for the coverage count.
  s::SurfaceSample target = s::sampleTargetSurface(scene, kTargetSpacing);
  if (!s::filterVisibleSamples(scene, &target, &why)) {
    std::fprintf(stderr, "bench explore: %s\n", why.c_str());
    return 1;
  }
  std::vector<int> looks(target.points_W.size(), 0);
  auto countLooks = [&](const c::Transform& T_W_C, const cv::Mat& depth) {
    const c::Transform T_C_W = T_W_C.inverse();
    const Eigen::Vector3d c_W = T_W_C.translation();
    for (std::size_t i = 0; i < target.points_W.size(); ++i) {
      const Eigen::Vector3d x = target.points_W[i].cast<double>();
      const Eigen::Vector3d ray = x - c_W;
      const double r = ray.norm();
      if (r > kSeenRange || r < 0.3) continue;
      if (-ray.dot(target.normals_W[i].cast<double>()) < kSeenMinCos * r) continue;
      const Eigen::Vector3d x_C = T_C_W * x;
      Eigen::Vector2d uv;
      if (!cam.projectToImage(x_C, &uv)) continue;
      const float d = depth.at<float>(static_cast<int>(uv.y()), static_cast<int>(uv.x()));
      if (!std::isfinite(d) || std::abs(d - x_C.z()) > 0.05 + 0.01 * x_C.z()) continue;
      ++looks[i];
    }
  };

  Vehicle vehicle;
  const Eigen::Vector3d start = scene.T_W_B_start.translation();
  const Eigen::Vector3d fwd = scene.T_W_B_start.linear().col(0);
  vehicle.q = {start, std::atan2(fwd.y(), fwd.x())};
  const double turn_radius = 2.0, look_steps = 4;  // config/planner.yaml ours/initial_*
  int look_arounds = 0, nothing_left = 0, global_steps = 0, path_replans = 0;
  double look_end = 0.0;
  auto lookAround = [&](double now) {
    ++look_arounds;
    const auto circle = p::lookAroundPolygon(vehicle.q.p_W, vehicle.q.yaw_rad, turn_radius,
                                             static_cast<int>(look_steps));
    vehicle.command(circle);
    look_end = now + p::travelTime(circle, pc.motion) + 3.0;
  };
  lookAround(0.0);
  std::vector<double> plan_s, gtsp_iterations;
  std::string end = "timeout";
  double render_s = 0.0, integrate_s = 0.0, last_report = -1e9;
  const double max_t = max_sim_min * 60.0;
  double t = 0.0, next_keyframe = 0.0;
  // AMVS_EXPLORE_TRAJECTORY=FILE: the keyframe poses as CSV (t, x, y, z, yaw, path, the share
  // of the target seen so far).
  std::FILE* trajectory = nullptr;
  if (const char* name = std::getenv("AMVS_EXPLORE_TRAJECTORY")) {
    trajectory = std::fopen(name, "w");
    if (trajectory != nullptr)
      std::fprintf(trajectory, "t_s,x_m,y_m,z_m,yaw_rad,path_m,target_seen\n");
  }
  // AMVS_EXPLORE_STEPS=FILE: per global step, the clusters considered (centroid, voxels) and
  // the tour's views in order, as CSV rows (t, path, kind, x, y, z, n).
  std::FILE* steps = nullptr;
  if (const char* name = std::getenv("AMVS_EXPLORE_STEPS")) {
    steps = std::fopen(name, "w");
    if (steps != nullptr) std::fprintf(steps, "t_s,path_m,kind,x_m,y_m,z_m,n\n");
  }
  for (; t < max_t; t += kDt) {
    vehicle.step(kDt, pc.motion);
    if (t + 1e-9 < next_keyframe) continue;
    next_keyframe += kKeyframePeriod;
    const c::Transform T_W_C = pc.sampling.camera.cameraPose(vehicle.q);
    auto t0 = std::chrono::steady_clock::now();
    const s::RenderedView view = renderer->render(T_W_C, true);
    render_s += seconds(t0);
    t0 = std::chrono::steady_clock::now();
    map.integrateDepth(view.depth_m, cam, T_W_C);
    integrate_s += seconds(t0);
    countLooks(T_W_C, view.depth_m);
    if (trajectory != nullptr) {
      const auto seen_now = std::count_if(looks.begin(), looks.end(), [](int n) { return n > 0; });
      std::fprintf(trajectory, "%.1f,%.3f,%.3f,%.3f,%.4f,%.2f,%.4f\n", t, vehicle.q.p_W.x(),
                   vehicle.q.p_W.y(), vehicle.q.p_W.z(), vehicle.q.yaw_rad, vehicle.path_m,
                   static_cast<double>(seen_now) / static_cast<double>(looks.size()));
    }
    if (map.isSphereInCollision(vehicle.q.p_W, 0.32, false)) {
      end = "collision";
      break;
    }
    if (t < look_end) continue;
    planner.observe(map, vehicle.q);
    const p::ReplanReason reason = planner.check(map, vehicle.q, t);
    if (reason == p::ReplanReason::kNone) continue;
    if (reason == p::ReplanReason::kPeriodic) {
      if (planner.replanPath(map, vehicle.q, t, &why)) {
        ++path_replans;
        vehicle.command(planner.currentPlan().waypoints);
        continue;
      }
    }
    if (reason == p::ReplanReason::kReached) planner.noteReached();
    const p::GlobalPlan plan = planner.planGlobal(map, vehicle.q, t);
    ++global_steps;
    plan_s.push_back(plan.timing.total_s);
    if (plan.gtsp_iterations > 0) gtsp_iterations.push_back(static_cast<double>(plan.gtsp_iterations));
    if (steps != nullptr) {
      for (const auto& cl : plan.clusters)
        std::fprintf(steps, "%.1f,%.2f,cluster,%.2f,%.2f,%.2f,%zu\n", t, vehicle.path_m,
                     cl.centroid_W.x(), cl.centroid_W.y(), cl.centroid_W.z(), cl.voxels_W.size());
      for (std::size_t k = 0; k < plan.tour.size(); ++k)
        std::fprintf(steps, "%.1f,%.2f,tour,%.2f,%.2f,%.2f,%zu\n", t, vehicle.path_m,
                     plan.tour[k].p_W.x(), plan.tour[k].p_W.y(), plan.tour[k].p_W.z(), k);
    }
    if (t - last_report >= 60.0) {
      last_report = t;
      std::size_t seen = 0;
      for (int n : looks) seen += n > 0;
      std::fprintf(stderr,
                   "t=%5.0f s path %5.0f m explored %.3f target seen %.3f: step %d (%s) %s, %zu "
                   "clusters (%zu in map), %zu views shared, tour %.0f s, %.3f s (clusters %.3f sampling %.3f sharing %.3f gtsp %.3f, %lld it, path %.3f)\n",
                   t, vehicle.path_m, map.exploredFraction(),
                   static_cast<double>(seen) / looks.size(), global_steps, p::toString(reason),
                   p::toString(plan.status), plan.clusters.size(), plan.clusters_total,
                   plan.views_shared, plan.tour_time_s, plan.timing.total_s,
                   plan.timing.clusters_s, plan.timing.sampling_s, plan.timing.sharing_s,
                   plan.timing.gtsp_s, static_cast<long long>(plan.gtsp_iterations),
                   plan.timing.path_s);
      printFrontierHistogram(map, scene.target_box_W);
    }
    if (plan.status == p::GlobalPlanStatus::kPlanned) {
      nothing_left = 0;
      vehicle.command(plan.waypoints);
      continue;
    }
    vehicle.command({vehicle.q});  // hover
    if (plan.status == p::GlobalPlanStatus::kNoFrontier ||
        plan.status == p::GlobalPlanStatus::kNoView) {
      if (map.exploredFraction() < kMinExplored) {
        nothing_left = 0;
        if (look_arounds >= kMaxLookArounds) {
          end = "failed";
          break;
        }
        lookAround(t);
        continue;
      }
      if (++nothing_left >= kDoneConfirmations) {
        std::fprintf(stderr, "done: %s\n", plan.message.c_str());
        end = "done";
        break;
      }
    }
  }
  std::size_t seen = 0, seen3 = 0;
  for (int n : looks) {
    seen += n > 0;
    seen3 += n >= 3;
  }
  if (trajectory != nullptr) std::fclose(trajectory);
  if (steps != nullptr) std::fclose(steps);
  printFrontierHistogram(map, scene.target_box_W);
  if (const char* dump = std::getenv("AMVS_EXPLORE_MAP")) {
    std::FILE* f = std::fopen(dump, "wb");
    const std::string bin = map.toBinary();
    if (f != nullptr) {
      std::fwrite(bin.data(), 1, bin.size(), f);
      std::fclose(f);
    }
  }
  std::fprintf(stderr, "render %.1f s, integrate %.1f s, %d path re-plans, %zu regions given up\n",
               render_s, integrate_s, path_replans, planner.regionsGivenUp());
  std::printf(
      "explore: end=%s flight_min=%.2f path_m=%.1f explored=%.3f target_seen=%.3f "
      "target_seen3=%.3f global_steps=%d plan_s=%.3f gtsp_iterations=%.0f wall_s=%.0f\n",
      end.c_str(), t / 60.0, vehicle.path_m, map.exploredFraction(),
      static_cast<double>(seen) / std::max<std::size_t>(1, looks.size()),
      static_cast<double>(seen3) / std::max<std::size_t>(1, looks.size()), global_steps,
      active_mvs::bench::median(plan_s),
      gtsp_iterations.empty() ? 0.0 : active_mvs::bench::median(gtsp_iterations), seconds(t_wall));
  return end == "done" ? 0 : 1;
}
