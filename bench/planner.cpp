// Benchmark of the paper's planner, part 1 (scripts/bench planner [SCENE] [TRIALS]): a map
// recorded in the bench from a partial flight over the scene (the simulator's true depth
// maps along a look-around at the start and half a ring, integrated into the volumetric map
// as the volumetric node does), then global planning steps from points along that flight.
// Last line: `planner: global_step_s=... clusters_s=... sampling_s=... sharing_s=... gtsp_s=...
// path_s=... decode_s=... clusters=... views=...` (medians over the steps; decode_s:
// octomap/binary into the planner's map, which planner_node does before a step).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "planner_bench_setup.h"

namespace c = active_mvs::common;
namespace p = active_mvs::planning;
namespace s = active_mvs::sim;
namespace v = active_mvs::volumetric;
using active_mvs::bench::median;


int main(int argc, char** argv) {
  const std::string scene_name = argc > 1 ? argv[1] : "church";
  const int trials = argc > 2 ? std::max(1, std::atoi(argv[2])) : 7;
  active_mvs::bench::PlannerBenchSetup setup;
  // 752x480: the mission's camera; clusters as config/planner.yaml's ours/cluster_extent_m.
  if (!active_mvs::bench::setUpPlannerBench("planner", scene_name, 752,
                                            argc > 3 ? std::atof(argv[3]) : 8.0, &setup))
    return 1;
  const s::Scene& scene = setup.scene;
  const p::ExplorationPlanner::Config& pc = setup.planner;
  const c::PinholeCamera& cam = setup.camera;
  auto& renderer = setup.renderer;
  const v::VolumetricMap::Config& mc = setup.map;
  std::string why;
  v::VolumetricMap map(mc);
  // The recorded flight: a full turn at the start, then half a ring around the target at a
  // quarter of the box height, looking at the target's centre.
  std::vector<p::ViewPose> flight;
  const Eigen::Vector3d start = scene.T_W_B_start.translation();
  const Eigen::Vector3d fwd = scene.T_W_B_start.linear().col(0);
  const double yaw0 = std::atan2(fwd.y(), fwd.x());
  for (int k = 0; k < 8; ++k) flight.push_back({start, yaw0 + 2.0 * M_PI * k / 8});
  const Eigen::Vector3d centre = scene.target_box_W.center();
  const Eigen::Vector3d half = 0.5 * (mc.bbox.max_W - mc.bbox.min_W) - Eigen::Vector3d(4, 4, 0);
  const double z = mc.bbox.min_W.z() + 0.25 * (mc.bbox.max_W.z() - mc.bbox.min_W.z());
  const double a0 = std::atan2(start.y() - centre.y(), start.x() - centre.x());
  for (int k = 0; k <= 16; ++k) {
    const double a = a0 + M_PI * k / 16;
    const Eigen::Vector3d q(centre.x() + half.x() * std::cos(a),
                            centre.y() + half.y() * std::sin(a), z);
    flight.push_back({q, p::yawToward(q, centre, 0.0)});
  }
  const auto t_map = std::chrono::steady_clock::now();
  for (const p::ViewPose& q : flight) {
    const c::Transform T = pc.sampling.camera.cameraPose(q);
    const s::RenderedView view = renderer->render(T, true);
    map.integrateDepth(view.depth_m, cam, T);
  }
  const double map_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t_map).count();
  std::fprintf(stderr, "map of %s from %zu views in %.1f s: explored %.3f, %zu frontier voxels\n",
               scene_name.c_str(), flight.size(), map_s, map.exploredFraction(),
               map.numFrontiers());
  // Decoding octomap/binary as planner_node does.
  const std::string binary = map.toBinary();
  std::vector<double> decode;
  for (int k = 0; k < 3; ++k) {
    v::VolumetricMap copy(mc);
    const auto t0 = std::chrono::steady_clock::now();
    if (!copy.fromBinary(binary, mc.resolution_m, &why)) {
      std::fprintf(stderr, "bench planner: decode: %s\n", why.c_str());
      return 1;
    }
    decode.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
  std::vector<double> total, clusters_s, sampling, sharing, gtsp, path_s, n_clusters, n_views;
  int planned = 0;
  for (int k = 0; k < trials; ++k) {
    p::ExplorationPlanner planner(pc);
    const p::ViewPose& q = flight[8 + (k * 16) / std::max(1, trials - 1) % 17];
    const p::GlobalPlan plan = planner.planGlobal(map, q, 0.0);
    if (plan.status == p::GlobalPlanStatus::kPlanned) ++planned;
    std::size_t views = 0;
    for (const auto& set : plan.views) views += set.size();
    std::fprintf(stderr, "step %d from (%.1f %.1f %.1f): %s, %zu clusters, %zu views, %.3f s: %s\n",
                 k, q.p_W.x(), q.p_W.y(), q.p_W.z(), p::toString(plan.status), plan.clusters.size(),
                 views, plan.timing.total_s, plan.message.c_str());
    total.push_back(plan.timing.total_s);
    clusters_s.push_back(plan.timing.clusters_s);
    sampling.push_back(plan.timing.sampling_s);
    sharing.push_back(plan.timing.sharing_s);
    gtsp.push_back(plan.timing.gtsp_s);
    path_s.push_back(plan.timing.path_s);
    n_clusters.push_back(static_cast<double>(plan.clusters.size()));
    n_views.push_back(static_cast<double>(views));
  }
  std::printf(
      "planner: global_step_s=%.3f clusters_s=%.3f sampling_s=%.3f sharing_s=%.3f gtsp_s=%.3f "
      "path_s=%.3f "
      "decode_s=%.3f clusters=%.0f views=%.0f planned=%d/%d explored=%.3f\n",
      median(total), median(clusters_s), median(sampling), median(sharing), median(gtsp),
      median(path_s),
      median(decode), median(n_clusters), median(n_views), planned, trials, map.exploredFraction());
  return 0;
}
