/// \file
/// (mu/mu_w, lambda)-CMA-ES with the default strategy parameters of Hansen's tutorial ("The
/// CMA Evolution Strategy: A Tutorial", arXiv:1604.00772; Hansen 2006 is the paper's [44]):
/// weighted recombination, rank-one and rank-mu covariance updates with negative ("active")
/// weights, cumulative step-size adaptation (CSA), box bounds by repair + penalty, optional
/// IPOP restarts (Auger & Hansen 2005). Used by the planner for the informative path problem
/// of Eq. 6 (PAPER.md section V.D). Method notes: docs/solvers.md.
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <limits>
#include <string>

#include <Eigen/Core>

namespace active_mvs {
namespace planning {

/// A minimisation problem for Cmaes.
struct CmaesProblem {
  /// f(x) to minimise. NaN or +-inf results are treated as the worst value of their
  /// generation and counted (CmaesResult::nonfinite_evaluations). With Config::num_threads >
  /// 1 it is called concurrently from several threads and must be thread safe.
  using Objective = std::function<double(const Eigen::VectorXd& x)>;

  Objective objective;
  Eigen::VectorXd x0;   ///< initial mean (n >= 1); clipped into the box when bounds are set
  double sigma0 = 0.3;  ///< initial step size, same units as x (about 1/4 of the search range)
  /// Box bounds: both empty (unbounded) or both of size n with lower <= upper (entries may
  /// be -inf / +inf). The objective is only ever evaluated inside the box.
  Eigen::VectorXd lower, upper;

  /// False (and *why says what) for an empty objective, n == 0, a non-finite x0 or sigma0 <=
  /// 0, bounds of the wrong size, NaN or inverted (lower > upper) bounds.
  bool isValid(std::string* why) const;
};

/// How a CMA-ES solve ended.
enum class CmaesStatus {
  kTargetReached,       ///< f(x_best) < Config::target_value
  kDeadline,            ///< the deadline passed
  kEvaluationLimit,     ///< Config::max_evaluations used
  kConverged,           ///< a stopping tolerance triggered and no restart was left
  kObjectiveNotFinite,  ///< a whole generation evaluated to NaN / inf, 10 times in a row
  kInvalidProblem,      ///< CmaesProblem::isValid failed; message says why
  kInvalidConfig,       ///< Config::isValid failed or no stopping rule; message says why
};

/// Human-readable name of a status ("target_reached", ...).
const char* toString(CmaesStatus status);

/// The outcome of Cmaes::solve.
struct CmaesResult {
  CmaesStatus status = CmaesStatus::kInvalidProblem;
  Eigen::VectorXd x_best;  ///< best point evaluated (inside the box)
  double f_best = std::numeric_limits<double>::infinity();
  int64_t evaluations = 0;             ///< objective calls
  int64_t evaluations_to_target = -1;  ///< 1-based index of the first call below the target
  int64_t generations = 0;             ///< over all restarts
  int restarts = 0;                    ///< IPOP restarts done
  int final_population_size = 0;
  double final_sigma = 0.0;
  int64_t nonfinite_evaluations = 0;
  double time_s = 0.0;
  std::string message;
  /// True when x_best holds a finitely valued point (every status but the invalid ones and
  /// kObjectiveNotFinite without a finite value).
  bool ok() const {
    return status != CmaesStatus::kInvalidProblem && status != CmaesStatus::kInvalidConfig &&
           f_best < std::numeric_limits<double>::infinity();
  }
};

/// CMA-ES minimiser. Deterministic for a given seed: samples are drawn in the calling thread
/// in a fixed order, so the result does not depend on num_threads; a deadline only decides
/// where the search stops. solve() is const and re-entrant.
class Cmaes {
 public:
  struct Config {
    /// lambda; 0: 4 + floor(3 ln n) (the tutorial's default). mu = lambda / 2.
    int population_size = 0;
    /// Negative recombination weights for the rank-mu update (the tutorial's default since
    /// 2016, "active CMA"); false: only the mu best get (positive) weights.
    bool active = true;
    /// Stop after this many objective calls over all restarts (0: no limit; then a finite
    /// deadline is required).
    int64_t max_evaluations = 0;
    /// Stop as soon as an evaluation gives f < target_value.
    double target_value = -std::numeric_limits<double>::infinity();
    /// IPOP restarts after a tolerance stop: population size times restart_population_factor,
    /// new mean uniform in the box when it is finite, else x0.
    int max_restarts = 0;
    double restart_population_factor = 2.0;
    /// Tolerances of one run: range of the best values over the last 10 + 30 n / lambda
    /// generations < tol_fun; sigma * max(sqrt(diag C), |p_c|) < tol_x * sigma0; condition
    /// number of C > tol_condition; sigma * max sqrt(eig C) > tol_x_up * sigma0 (divergence).
    double tol_fun = 1e-12;
    double tol_x = 1e-12;
    double tol_condition = 1e14;
    double tol_x_up = 1e4;
    /// Bound handling penalty: f(repair(x)) + weight * IQR(f) * |x - repair(x)|^2 / (sigma^2
    /// mean(diag C)). See docs/solvers.md.
    double bound_penalty_weight = 1.0;
    /// Eigendecomposition of C every this many generations (0: automatic, the tutorial's
    /// lazy interval max(1, lambda / ((c1 + c_mu) n 10)), e.g. 2 for n = 10, 3 for n = 30).
    int eigen_interval = 0;
    /// Threads evaluating the objective (1: in the calling thread only).
    int num_threads = 1;

    /// False (and *why names the field) when a value is out of range.
    bool isValid(std::string* why) const;
  };

  Cmaes() = default;
  explicit Cmaes(const Config& config) : config_(config) {}
  const Config& config() const { return config_; }

  /// Minimises problem.objective until the target, the evaluation limit, the deadline or
  /// convergence (after the restarts). Never throws on bad input; see CmaesStatus.
  CmaesResult solve(const CmaesProblem& problem, std::chrono::steady_clock::time_point deadline,
                    uint64_t seed) const;

  /// Convenience: solve with a time budget in seconds from now.
  CmaesResult solveFor(const CmaesProblem& problem, double budget_s, uint64_t seed) const;

 private:
  Config config_;
};

}  // namespace planning
}  // namespace active_mvs
