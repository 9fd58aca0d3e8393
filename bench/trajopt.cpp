// Benchmark of the trajectory optimisation (PAPER.md V.D.2, Eqs. 6-7): a local inspection
// path around a synthetic building (a 10 x 6 x 6 m hall with a 10 m tower on a ground slab, in
// a 30 x 30 x 12 m box) mapped from true depth along a ring of look-arounds; reference views
// 6 m in front of targets on its faces, in tour order; each segment between consecutive
// references starts from PathPlanner::plan's path and is optimised by CMA-ES with every
// reference of Q_ref. Three runs (seeds 1, 2, 3) of all segments.
//
// usage: bench_trajopt [--runs N] [--evaluations E] [--no-occlusion] [--map FILE]
// (--map: read the map from FILE, OctoMap binary data, if it exists, else build it and
// write it there: the build takes 20-60 s on a loaded machine)
// Prints one line per segment of the first run and a last line
// `trajopt: segments=N solve_s_median=... cmaes_better_pct=... ig_gain_median=...`:
// the medians over the runs of the median solve time per segment, of the share of segments
// whose optimised IG/TIME beats the initial one, and of the median ratio of IG/TIME optimised
// over initial (over the segments whose initial IG is > 0); also local_step_s_median (all
// segments of a run, the planner's local step) and the segments whose initial IG was 0.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "active_mvs/planning/trajectory_optimizer.h"
#include "box_world.h"

namespace {

using namespace active_mvs;
using namespace active_mvs::planning;

double median(std::vector<double> v) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 == 1 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

test::BoxWorld building() {
  test::BoxWorld w;
  w.boxes.emplace_back(Eigen::Vector3d(-40, -40, -1), Eigen::Vector3d(40, 40, 0));
  w.boxes.emplace_back(Eigen::Vector3d(-5, -3, 0), Eigen::Vector3d(5, 3, 6));
  w.boxes.emplace_back(Eigen::Vector3d(-5, -3, 0), Eigen::Vector3d(-2, 0, 10));
  return w;
}

volumetric::VolumetricMap::Config mapConfig() {
  volumetric::VolumetricMap::Config c;
  c.bbox.min_W = Eigen::Vector3d(-15, -15, 0);
  c.bbox.max_W = Eigen::Vector3d(15, 15, 12);
  c.max_range_m = 20.0;
  c.free_no_depth_range_m = 20.0;  // true depth: no depth means nothing within range
  c.pixel_stride = 2;
  return c;
}

// Look-arounds (8 headings) on a ring around the hall at three heights.
void buildMap(const ViewCamera& camera, volumetric::VolumetricMap* map) {
  const test::BoxWorld world = building();
  for (double z : {2.5, 6.0, 9.0}) {
    for (int k = 0; k < 12; ++k) {
      const double phi = 2.0 * M_PI * k / 12.0;
      test::lookAround(world, camera, Eigen::Vector3d(11 * std::cos(phi), 9 * std::sin(phi), z),
                       map, 8);
    }
  }
}

// The map from `path` (OctoMap binary data) if it reads, else built (and written there).
void loadOrBuildMap(const std::string& path, const ViewCamera& camera,
                    volumetric::VolumetricMap* map) {
  if (!path.empty()) {
    std::ifstream in(path, std::ios::binary);
    std::stringstream data;
    data << in.rdbuf();
    if (in && map->fromBinary(data.str(), map->config().resolution_m)) return;
  }
  buildMap(camera, map);
  if (!path.empty()) std::ofstream(path, std::ios::binary) << map->toBinary();
}

// Targets on the faces (x, y, z, outward normal), in the order a tour around the hall visits
// them; each reference view 6 m out along the normal, looking at its target.
std::vector<ReferenceView> references(const ViewCamera& camera) {
  struct T {
    Eigen::Vector3d p, n;
  };
  const std::vector<T> targets{
      {{-2.5, -3, 3}, {0, -1, 0}}, {{2.5, -3, 2}, {0, -1, 0}}, {{5, -1, 4}, {1, 0, 0}},
      {{5, 1.5, 2}, {1, 0, 0}},    {{2, 3, 4}, {0, 1, 0}},     {{-2, 3, 2}, {0, 1, 0}},
      {{-5, 1, 3}, {-1, 0, 0}},    {{-5, -2, 8}, {-1, 0, 0}},  {{-3.5, -3, 8}, {0, -1, 0}},
  };
  std::vector<ReferenceView> refs;
  for (const T& t : targets) {
    ReferenceView r;
    r.target_W = t.p;
    r.target_normal_W = t.n;
    r.q.p_W = t.p + 6.0 * t.n;
    r.q.p_W.z() = std::max(2.0, t.p.z() - 6.0 * std::tan(camera.pitch_down_rad));
    r.q.yaw_rad = yawToward(r.q.p_W, t.p, 0.0);
    refs.push_back(r);
  }
  return refs;
}

}  // namespace

int main(int argc, char** argv) {
  int runs = 3, evaluations = 300;
  bool occlusion = true;
  std::string map_path;
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--no-occlusion") == 0) occlusion = false;
    if (i + 1 >= argc) continue;
    if (std::strcmp(argv[i], "--runs") == 0) runs = std::atoi(argv[i + 1]);
    if (std::strcmp(argv[i], "--evaluations") == 0) evaluations = std::atoi(argv[i + 1]);
    if (std::strcmp(argv[i], "--map") == 0) map_path = argv[i + 1];
  }
  // The mission's camera (config/planner.yaml) for the optimiser; a quarter-size one with
  // the same field of view renders the map's depth.
  TrajectoryOptimizer::Config config;
  config.max_evaluations = evaluations;
  config.occlusion = occlusion;
  ViewCamera mapping = config.camera;
  mapping.camera = common::PinholeCamera::fromHorizontalFov(188, 120, M_PI / 2);
  mapping.border_px = 2.0;

  volumetric::VolumetricMap map(mapConfig());
  const auto t_map = std::chrono::steady_clock::now();
  loadOrBuildMap(map_path, mapping, &map);
  std::printf("map: %.1f s, %.1f %% of the box known\n",
              std::chrono::duration<double>(std::chrono::steady_clock::now() - t_map).count(),
              100.0 * map.exploredFraction());

  const std::vector<ReferenceView> refs = references(config.camera);
  PathPlanner planner(config.paths);
  struct Seg {
    ViewPose a, b;
    std::vector<Eigen::Vector3d> initial_W;
  };
  std::vector<Seg> segs;
  for (std::size_t i = 0; i < refs.size(); ++i) {
    const ReferenceView& a = refs[i];
    const ReferenceView& b = refs[(i + 1) % refs.size()];
    Seg s{a.q, b.q, {}};
    std::string why;
    if (!planner.plan(map, a.q.p_W, b.q.p_W, &s.initial_W, &why, 7)) {
      std::printf("segment %zu: no initial path (%s), skipped\n", i, why.c_str());
      continue;
    }
    segs.push_back(s);
  }

  std::vector<double> solve_medians, better_pcts, gain_medians, steps;
  int zero_initial = 0;
  for (int run = 0; run < runs; ++run) {
    config.seed = static_cast<std::uint64_t>(run + 1);
    TrajectoryOptimizer opt(config);
    std::vector<double> solve_s, gains;
    int better = 0;
    zero_initial = 0;
    double step_s = 0.0;
    for (std::size_t i = 0; i < segs.size(); ++i) {
      const auto r = opt.optimizeSegment(map, segs[i].a, segs[i].b, segs[i].initial_W, refs);
      solve_s.push_back(r.solve_s);
      step_s += r.solve_s;
      const double before = r.time_initial_s > 0 ? r.ig_initial / r.time_initial_s : 0.0;
      const double after = r.time_s > 0 ? r.ig / r.time_s : 0.0;
      if (r.improved && after > before) ++better;
      if (r.ig_initial > 0.0)
        gains.push_back(after / before);
      else
        ++zero_initial;
      if (run == 0)
        std::printf(
            "segment %zu: initial %zu vertices, TIME %.1f s (budget %.1f) IG %.3f -> TIME %.1f s "
            "IG %.3f, IG/TIME x%.2f, %lld evaluations, %.3f s: %s\n",
            i, segs[i].initial_W.size(), r.time_initial_s, r.budget_s, r.ig_initial, r.time_s, r.ig,
            before > 0 ? after / before : std::nan(""), static_cast<long long>(r.evaluations),
            r.solve_s, r.message.c_str());
    }
    solve_medians.push_back(median(solve_s));
    better_pcts.push_back(segs.empty() ? 0.0 : 100.0 * better / segs.size());
    gain_medians.push_back(median(gains));
    steps.push_back(step_s);
    std::printf(
        "run %d (seed %d): solve_s_median=%.3f local_step_s=%.3f better=%d/%zu "
        "ig_gain_median=%.4f\n",
        run, run + 1, solve_medians.back(), step_s, better, segs.size(), gain_medians.back());
  }
  std::printf(
      "trajopt: segments=%zu refs=%zu runs=%d evaluations=%d zero_initial_ig=%d "
      "local_step_s_median=%.3f solve_s_median=%.3f cmaes_better_pct=%.1f ig_gain_median=%.3f\n",
      segs.size(), refs.size(), runs, evaluations, zero_initial, median(steps),
      median(solve_medians), median(better_pcts), median(gain_medians));
  return 0;
}
