// gtsp_solve FILE [--time S] [--seed N] [--target C]: solves a GTSPLIB .gtsp instance with
// planning::GtspSolver and prints the tour (1-based node ids, as in the file) and its cost.
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include "active_mvs/common/parse.h"
#include "active_mvs/planning/gtsp.h"
#include "active_mvs/planning/gtsp_io.h"

namespace {

int usage() {
  std::fprintf(stderr,
               "usage: gtsp_solve FILE [--time S] [--seed N] [--target C]\n"
               "  --time S    time budget in seconds (default 1)\n"
               "  --seed N    random seed (default 1)\n"
               "  --target C  stop as soon as a tour of cost <= C is found\n");
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace active_mvs::planning;
  std::string path;
  double time_s = 1.0, seed = 1.0;
  GtspSolver::Config config;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if ((a == "--time" || a == "--seed" || a == "--target") && i + 1 < argc) {
      double v;
      if (!active_mvs::common::parseDouble(argv[++i], &v)) {
        std::fprintf(stderr, "gtsp_solve: %s needs a number, got '%s'\n", a.c_str(), argv[i]);
        return 2;
      }
      if (a == "--time")
        time_s = v;
      else if (a == "--seed")
        seed = v;
      else
        config.target_cost = v;
    } else if (a == "-h" || a == "--help") {
      return usage();
    } else if (!a.empty() && a[0] != '-' && path.empty()) {
      path = a;
    } else {
      std::fprintf(stderr, "gtsp_solve: unexpected argument '%s'\n", a.c_str());
      return usage();
    }
  }
  if (path.empty()) return usage();
  if (!(time_s > 0.0) || seed < 0) {
    std::fprintf(stderr, "gtsp_solve: --time must be > 0 and --seed >= 0\n");
    return 2;
  }
  GtspInstance inst;
  std::string error;
  if (!readGtsplib(path, &inst, &error)) {
    std::fprintf(stderr, "gtsp_solve: %s\n", error.c_str());
    return 1;
  }
  const GtspSolver solver(config);
  const GtspResult r = solver.solveFor(inst.problem, time_s, static_cast<uint64_t>(seed));
  if (!r.ok()) {
    std::fprintf(stderr, "gtsp_solve: %s: %s\n", toString(r.status), r.message.c_str());
    if (r.tour.empty()) return 1;
  }
  std::printf("name: %s\nclusters: %zu\nnodes: %d\n", inst.name.c_str(),
              inst.problem.clusters.size(), inst.problem.num_nodes);
  std::printf("tour:");
  for (int v : r.tour) std::printf(" %d", v + 1);
  std::printf("\nstatus: %s\niterations: %lld\ntime_to_best_s: %.4f\ntime_s: %.4f\n",
              toString(r.status), static_cast<long long>(r.iterations), r.time_to_best_s, r.time_s);
  std::printf("cost: %.10g\n", r.cost);
  return r.ok() ? 0 : 1;
}
