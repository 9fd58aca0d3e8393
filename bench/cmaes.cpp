// Benchmark binary for CMA-ES: evaluations to reach f < target on one test function, over
// several seeds. bench/cmaes.py runs it next to python3-cmaes with the same functions, start
// points and step sizes (`scripts/bench cmaes`).
//
// usage: bench_cmaes --function sphere|ellipsoid|rosenbrock --dim N --x0 V --sigma S
//                    [--seeds K] [--target T] [--budget E] [--threads P]
//                    [--eigen-interval G]
// Prints one line per seed and a last line
// `cmaes_cpp: function=... dim=... median_evals=... us_per_generation=... failures=...`
// (a seed that does not reach the target within the budget counts as a failure, inf evals).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "active_mvs/planning/cmaes.h"

namespace {

double sphere(const Eigen::VectorXd& x) { return x.squaredNorm(); }

double ellipsoid(const Eigen::VectorXd& x) {
  const int n = static_cast<int>(x.size());
  double f = 0.0;
  for (int i = 0; i < n; ++i) f += std::pow(1e6, n > 1 ? i / (n - 1.0) : 0.0) * x[i] * x[i];
  return f;
}

double rosenbrock(const Eigen::VectorXd& x) {
  double f = 0.0;
  for (int i = 0; i + 1 < x.size(); ++i) {
    const double a = x[i + 1] - x[i] * x[i], b = 1.0 - x[i];
    f += 100.0 * a * a + b * b;
  }
  return f;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const size_t k = v.size();
  return k % 2 ? v[k / 2] : 0.5 * (v[k / 2 - 1] + v[k / 2]);
}

}  // namespace

int main(int argc, char** argv) {
  using namespace active_mvs::planning;
  std::string function = "sphere";
  int dim = 10, seeds = 10, threads = 1, eigen_interval = 0;
  double x0 = 3.0, sigma = 2.0, target = 1e-8, budget = 1e5;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i];
    const char* v = argv[i + 1];
    if (a == "--function")
      function = v;
    else if (a == "--dim")
      dim = std::atoi(v);
    else if (a == "--x0")
      x0 = std::atof(v);
    else if (a == "--sigma")
      sigma = std::atof(v);
    else if (a == "--seeds")
      seeds = std::atoi(v);
    else if (a == "--target")
      target = std::atof(v);
    else if (a == "--budget")
      budget = std::atof(v);
    else if (a == "--threads")
      threads = std::atoi(v);
    else if (a == "--eigen-interval")
      eigen_interval = std::atoi(v);
    else {
      std::fprintf(stderr, "bench_cmaes: unknown argument %s\n", a.c_str());
      return 2;
    }
  }
  CmaesProblem problem;
  if (function == "sphere")
    problem.objective = sphere;
  else if (function == "ellipsoid")
    problem.objective = ellipsoid;
  else if (function == "rosenbrock")
    problem.objective = rosenbrock;
  else {
    std::fprintf(stderr, "bench_cmaes: unknown function %s\n", function.c_str());
    return 2;
  }
  problem.x0 = Eigen::VectorXd::Constant(dim, x0);
  problem.sigma0 = sigma;
  Cmaes::Config config;
  config.target_value = target;
  config.max_evaluations = static_cast<int64_t>(budget);
  config.num_threads = threads;
  config.eigen_interval = eigen_interval;
  const Cmaes cmaes(config);
  std::vector<double> evals, us_per_gen;
  int failures = 0;
  for (int s = 1; s <= seeds; ++s) {
    const CmaesResult r = cmaes.solveFor(problem, 600.0, s);
    const double e = r.evaluations_to_target > 0 ? static_cast<double>(r.evaluations_to_target)
                                                 : std::numeric_limits<double>::infinity();
    failures += std::isfinite(e) ? 0 : 1;
    evals.push_back(e);
    us_per_gen.push_back(1e6 * r.time_s / std::max<int64_t>(r.generations, 1));
    std::printf("seed %d: evals_to_target=%g f_best=%.3g generations=%lld status=%s\n", s, e,
                r.f_best, static_cast<long long>(r.generations), toString(r.status));
  }
  std::printf("cmaes_cpp: function=%s dim=%d median_evals=%g us_per_generation=%.2f failures=%d\n",
              function.c_str(), dim, median(evals), median(us_per_gen), failures);
  return 0;
}
