// Benchmark: planning::GtspSolver on GTSPLIB 39rat195 (optimum 854) and on planner-sized
// open-path instances (30 clusters x 20 views, 3D Euclidean).
//
// usage: bench_gtsp [FILE] [--seeds N] [--time S] [--quick]
//   FILE defaults to <repo>/../shared/data/gtsp/39rat195.gtsp. One run of S seconds
//   (default 10) per seed; since the search trajectory depends only on the seed, the best
//   cost at 1 s of that run is exactly what a 1 s run returns. --quick: 2 s runs, fewer
//   planner instances (for a smoke test).
// Runs on 39rat195 stop early once the optimum (854) is reached: a longer run cannot do
// better, so its gap is then 0. Planner instances: 4 instances (free / fixed end), a 10 s
// reference run each, then per seed the time to get within 1 % of the reference.
// Last line: `gtsp: gap_1s_pct=... gap_10s_pct=... ...` (medians over the seeds).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "active_mvs/planning/gtsp.h"
#include "active_mvs/planning/gtsp_io.h"
#include "active_mvs/planning/rng.h"

#ifndef AMVS_SOURCE_DIR
#define AMVS_SOURCE_DIR "."
#endif

namespace {

using namespace active_mvs::planning;

double median(std::vector<double> v) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  const size_t k = v.size();
  return k % 2 ? v[k / 2] : 0.5 * (v[k / 2 - 1] + v[k / 2]);
}

/// Best cost found by time t_s in a run's improvement history (inf if none yet).
double bestBy(const GtspResult& r, double t_s) {
  double best = std::numeric_limits<double>::infinity();
  for (const auto& e : r.improvements)
    if (e.time_s <= t_s) best = std::min(best, e.cost);
  return best;
}

/// First time the run's best cost was <= target (inf if never).
double timeTo(const GtspResult& r, double target) {
  for (const auto& e : r.improvements)
    if (e.cost <= target) return e.time_s;
  return std::numeric_limits<double>::infinity();
}

/// A planner-like instance: `clusters` target surfaces in a 40 x 30 x 20 m box, each seen
/// from `views` sampled viewpoints within 2-6 m of it; a start node (and maybe an end node)
/// outside the clusters; 3D Euclidean costs in metres.
GtspProblem plannerInstance(int clusters, int views, bool fixed_end, uint64_t seed) {
  Rng rng(seed);
  GtspProblem p;
  const int n = clusters * views + 2;
  std::vector<double> x(n), y(n), z(n);
  for (int c = 0; c < clusters; ++c) {
    const double cx = 40 * rng.uniform(), cy = 30 * rng.uniform(), cz = 2 + 18 * rng.uniform();
    std::vector<int> cl;
    for (int v = 0; v < views; ++v) {
      const int id = c * views + v;
      double dx, dy, dz, r2;
      do {
        dx = 2 * rng.uniform() - 1;
        dy = 2 * rng.uniform() - 1;
        dz = 2 * rng.uniform() - 1;
        r2 = dx * dx + dy * dy + dz * dz;
      } while (r2 > 1.0 || r2 < 1e-6);
      const double r = (2.0 + 4.0 * rng.uniform()) / std::sqrt(r2);
      x[id] = cx + r * dx;
      y[id] = cy + r * dy;
      z[id] = cz + r * dz;
      cl.push_back(id);
    }
    p.clusters.push_back(cl);
  }
  const int s = n - 2, t = n - 1;
  x[s] = 0.0, y[s] = 0.0, z[s] = 2.0;
  x[t] = 40.0, y[t] = 30.0, z[t] = 10.0;
  p.num_nodes = n;
  p.cost_matrix.resize(static_cast<size_t>(n) * n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      const double dx = x[i] - x[j], dy = y[i] - y[j], dz = z[i] - z[j];
      p.cost_matrix[static_cast<size_t>(i) * n + j] = std::sqrt(dx * dx + dy * dy + dz * dz);
    }
  p.start_node = s;
  p.end_node = fixed_end ? t : -1;
  return p;
}

}  // namespace

int main(int argc, char** argv) {
  std::string path = std::string(AMVS_SOURCE_DIR) + "/../shared/data/gtsp/39rat195.gtsp";
  int seeds = 10;
  double run_s = 10.0;
  bool quick = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--seeds" && i + 1 < argc)
      seeds = std::atoi(argv[++i]);
    else if (a == "--time" && i + 1 < argc)
      run_s = std::atof(argv[++i]);
    else if (a == "--quick")
      quick = true;
    else
      path = a;
  }
  if (quick) run_s = std::min(run_s, 2.0);
  const double optimum = 854.0;
  GtspInstance inst;
  std::string error;
  if (!readGtsplib(path, &inst, &error)) {
    std::fprintf(stderr, "bench_gtsp: %s\n", error.c_str());
    return 1;
  }
  const GtspSolver solver;
  std::vector<double> gap1, gap10, t_opt, iters_per_s;  // iters_per_s: planner instances
  for (int s = 1; s <= seeds; ++s) {
    GtspSolver::Config cfg;
    cfg.target_cost = optimum;  // stop early once optimal: the later gaps are then 0
    const GtspResult r = GtspSolver(cfg).solveFor(inst.problem, run_s, s);
    const double c1 = bestBy(r, 1.0), c10 = bestBy(r, run_s);
    gap1.push_back(100.0 * (c1 - optimum) / optimum);
    gap10.push_back(100.0 * (c10 - optimum) / optimum);
    t_opt.push_back(timeTo(r, optimum));
    std::printf(
        "39rat195 seed %2d: cost@1s=%g cost@%gs=%g time_to_opt_s=%.4f iterations=%lld "
        "status=%s\n",
        s, c1, run_s, c10, t_opt.back(), static_cast<long long>(r.iterations), toString(r.status));
    std::fflush(stdout);
  }

  // Planner-sized open paths: reference = best cost of a long run; then the time each seed
  // needs to get within 1 % of it, and the gap reached at 50 ms.
  const int instances = quick ? 2 : 4;
  const double ref_s = quick ? 2.0 : 10.0;
  const double short_s = 0.2;
  std::vector<double> t_1pct_ms, gap50ms;
  for (int k = 0; k < instances; ++k) {
    const GtspProblem p = plannerInstance(30, 20, k % 2 == 1, 1000 + k);
    const GtspResult ref = solver.solveFor(p, ref_s, 99);
    iters_per_s.push_back(ref.iterations / std::max(ref.time_s, 1e-9));
    double best = ref.cost;
    int hits = 0;
    for (int s = 1; s <= seeds; ++s) {
      const GtspResult r = solver.solveFor(p, short_s, s);
      best = std::min(best, r.cost);
      t_1pct_ms.push_back(1e3 * timeTo(r, 1.01 * ref.cost));
      gap50ms.push_back(100.0 * (bestBy(r, 0.05) - ref.cost) / ref.cost);
      hits += t_1pct_ms.back() <= 50.0;
    }
    std::printf(
        "planner instance %d (%s end): ref_cost=%.3f (%.0f s run, %lld iterations) "
        "best_short=%.3f within_1pct_by_50ms=%d/%d\n",
        k, k % 2 ? "fixed" : "free", ref.cost, ref_s, static_cast<long long>(ref.iterations), best,
        hits, seeds);
    std::fflush(stdout);
  }
  int within = 0;
  for (double t : t_1pct_ms) within += t <= 50.0 ? 1 : 0;
  std::printf(
      "gtsp: gap_1s_pct=%.3f gap_10s_pct=%.3f time_to_opt_s=%.4f planner_ms_to_1pct=%.1f "
      "planner_within_1pct_at_50ms=%.2f planner_gap_50ms_pct=%.3f "
      "planner_iterations_per_s=%.0f seeds=%d run_s=%g\n",
      median(gap1), median(gap10), median(t_opt), median(t_1pct_ms),
      static_cast<double>(within) / t_1pct_ms.size(), median(gap50ms), median(iters_per_s), seeds,
      run_s);
  return 0;
}
