// What the planner benchmarks (bench/planner.cpp, bench/explore.cpp) share: the scene, a
// renderer of its true depth for the planner's camera (scaled), and the volumetric map's
// settings of a ground-truth depth mission over the scene's box.
#pragma once

#include <algorithm>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "active_mvs/planning/exploration_planner.h"
#include "active_mvs/sim/renderer.h"
#include "active_mvs/sim/scene.h"

namespace active_mvs {
namespace bench {

struct PlannerBenchSetup {
  sim::Scene scene;
  planning::ExplorationPlanner::Config planner;  // the defaults are config/planner.yaml's
  common::PinholeCamera camera;                  // the rendered (and integrated) camera
  std::unique_ptr<sim::Renderer> renderer;
  volumetric::VolumetricMap::Config map;  // config/volumetric.yaml's, with the scene's box
};

/// Loads scenes/<scene_name>.yaml, makes a renderer for the planner's camera scaled to
/// width_px, and the map settings of a ground-truth depth mission (rays of pixels without
/// depth freed to the range; clusters no wider than cluster_extent_m). On failure prints
/// "bench NAME: why" and returns false.
inline bool setUpPlannerBench(const char* bench_name, const std::string& scene_name,
                              int width_px, double cluster_extent_m, PlannerBenchSetup* out) {
  std::string why;
  const std::string path = std::string(AMVS_SOURCE_DIR) + "/scenes/" + scene_name + ".yaml";
  if (!sim::loadScene(path, &out->scene, &why)) {
    std::fprintf(stderr, "bench %s: %s\n", bench_name, why.c_str());
    return false;
  }
  const common::PinholeCamera full = out->planner.sampling.camera.camera;
  out->camera = full.scaled(static_cast<double>(width_px) / full.width());
  out->renderer = sim::Renderer::create(out->camera, out->scene, sim::Renderer::Config{}, &why);
  if (!out->renderer) {
    std::fprintf(stderr, "bench %s: renderer: %s\n", bench_name, why.c_str());
    return false;
  }
  out->map.bbox.min_W = out->scene.bounding_box_W.min_W;
  out->map.bbox.max_W = out->scene.bounding_box_W.max_W;
  out->map.free_no_depth_range_m = out->map.max_range_m;  // true depth: no depth = nothing
  out->map.max_cluster_extent_m = cluster_extent_m;
  return true;
}

inline double median(std::vector<double> x) {
  if (x.empty()) return 0.0;
  std::nth_element(x.begin(), x.begin() + x.size() / 2, x.end());
  return x[x.size() / 2];
}

}  // namespace bench
}  // namespace active_mvs
