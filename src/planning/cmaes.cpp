// CMA-ES, see include/active_mvs/planning/cmaes.h. Equations refer to Hansen, "The CMA
// Evolution Strategy: A Tutorial" (arXiv:1604.00772), Appendix A and Table 1.
#include "active_mvs/planning/cmaes.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <condition_variable>
#include <memory>
#include <mutex>
#include <numeric>
#include <thread>
#include <vector>

#include <Eigen/Eigenvalues>

#include "active_mvs/common/validation.h"
#include "active_mvs/planning/rng.h"

namespace active_mvs {
namespace planning {

namespace {

using Clock = std::chrono::steady_clock;
constexpr double kInf = std::numeric_limits<double>::infinity();

/// A fixed set of worker threads that run job(i) for i in [0, count) together with the
/// calling thread; run() returns when every index is done.
class EvalPool {
 public:
  explicit EvalPool(int threads) {
    for (int i = 1; i < threads; ++i) workers_.emplace_back([this] { work(); });
  }
  ~EvalPool() {
    {
      std::lock_guard<std::mutex> lock(mu_);
      quit_ = true;
    }
    start_cv_.notify_all();
    for (auto& t : workers_) t.join();
  }
  void run(int count, const std::function<void(int)>& job) {
    {
      std::lock_guard<std::mutex> lock(mu_);
      job_ = &job;
      count_ = count;
      next_.store(0);
      busy_ = static_cast<int>(workers_.size());
      ++batch_;
    }
    start_cv_.notify_all();
    drain(job, count);
    std::unique_lock<std::mutex> lock(mu_);
    done_cv_.wait(lock, [this] { return busy_ == 0; });
  }

 private:
  void drain(const std::function<void(int)>& job, int count) {
    for (int i = next_.fetch_add(1); i < count; i = next_.fetch_add(1)) job(i);
  }
  void work() {
    uint64_t seen = 0;
    while (true) {
      const std::function<void(int)>* job;
      int count;
      {
        std::unique_lock<std::mutex> lock(mu_);
        start_cv_.wait(lock, [&] { return quit_ || batch_ != seen; });
        if (quit_) return;
        seen = batch_;
        job = job_;
        count = count_;
      }
      drain(*job, count);
      {
        std::lock_guard<std::mutex> lock(mu_);
        if (--busy_ == 0) done_cv_.notify_one();
      }
    }
  }
  std::vector<std::thread> workers_;
  std::mutex mu_;
  std::condition_variable start_cv_, done_cv_;
  const std::function<void(int)>* job_ = nullptr;
  int count_ = 0;
  std::atomic<int> next_{0};
  int busy_ = 0;
  uint64_t batch_ = 0;
  bool quit_ = false;
};

/// Strategy parameters of the tutorial's Table 1 for dimension n and population lambda.
struct Strategy {
  int n = 0, lambda = 0, mu = 0;
  Eigen::VectorXd w;  // lambda weights, sorted best first (negative tail when active)
  double mu_eff = 0, c_sigma = 0, d_sigma = 0, c_c = 0, c1 = 0, c_mu = 0, c_m = 1, chi_n = 0;
  double sum_w = 0;

  Strategy(int n_, int lambda_, bool active) : n(n_), lambda(lambda_), mu(lambda_ / 2) {
    Eigen::VectorXd wp(lambda);
    for (int i = 0; i < lambda; ++i) wp[i] = std::log((lambda + 1) / 2.0) - std::log(i + 1.0);
    const double sp = wp.head(mu).sum();
    mu_eff = sp * sp / wp.head(mu).squaredNorm();
    const double sn = wp.tail(lambda - mu).sum();
    const double mu_eff_neg =
        lambda - mu > 0 ? sn * sn / std::max(wp.tail(lambda - mu).squaredNorm(), 1e-300) : 0.0;
    const double dn = n;
    const double alpha_cov = 2.0;
    c1 = alpha_cov / ((dn + 1.3) * (dn + 1.3) + mu_eff);
    c_mu = std::min(1.0 - c1, alpha_cov * (mu_eff - 2.0 + 1.0 / mu_eff) /
                                  ((dn + 2.0) * (dn + 2.0) + alpha_cov * mu_eff / 2.0));
    c_sigma = (mu_eff + 2.0) / (dn + mu_eff + 5.0);
    d_sigma = 1.0 + 2.0 * std::max(0.0, std::sqrt((mu_eff - 1.0) / (dn + 1.0)) - 1.0) + c_sigma;
    c_c = (4.0 + mu_eff / dn) / (dn + 4.0 + 2.0 * mu_eff / dn);
    chi_n = std::sqrt(dn) * (1.0 - 1.0 / (4.0 * dn) + 1.0 / (21.0 * dn * dn));
    w.resize(lambda);
    double pos_sum = 0, neg_sum = 0;
    for (int i = 0; i < lambda; ++i) (wp[i] >= 0 ? pos_sum : neg_sum) += std::fabs(wp[i]);
    double alpha_neg = 0.0;
    if (active && neg_sum > 0) {
      const double a_mu = 1.0 + c1 / std::max(c_mu, 1e-300);
      const double a_mueff = 1.0 + 2.0 * mu_eff_neg / (mu_eff + 2.0);
      const double a_posdef = (1.0 - c1 - c_mu) / (dn * std::max(c_mu, 1e-300));
      alpha_neg = std::min({a_mu, a_mueff, a_posdef}) / neg_sum;
    }
    for (int i = 0; i < lambda; ++i) w[i] = wp[i] >= 0 ? wp[i] / pos_sum : alpha_neg * wp[i];
    sum_w = w.sum();
  }
};

}  // namespace

bool CmaesProblem::isValid(std::string* why) const {
  if (!objective) return common::invalid(why, "objective is empty");
  const Eigen::Index n = x0.size();
  if (n < 1) return common::invalid(why, "x0 is empty (dimension must be >= 1)");
  if (!x0.allFinite()) return common::invalid(why, "x0 has a non-finite entry");
  if (!(sigma0 > 0.0) || !std::isfinite(sigma0))
    return common::invalid(why, "sigma0 must be finite and > 0");
  if (lower.size() == 0 && upper.size() == 0) return true;
  if (lower.size() != n || upper.size() != n)
    return common::invalid(
        why, "lower and upper must both be empty or both have size " + std::to_string(n));
  for (Eigen::Index i = 0; i < n; ++i) {
    if (std::isnan(lower[i]) || std::isnan(upper[i]))
      return common::invalid(why, "bound " + std::to_string(i) + " is NaN");
    if (lower[i] > upper[i])
      return common::invalid(why, "inverted bounds at index " + std::to_string(i) + ": lower " +
                                      std::to_string(lower[i]) + " > upper " +
                                      std::to_string(upper[i]));
  }
  return true;
}

const char* toString(CmaesStatus status) {
  switch (status) {
    case CmaesStatus::kTargetReached:
      return "target_reached";
    case CmaesStatus::kDeadline:
      return "deadline";
    case CmaesStatus::kEvaluationLimit:
      return "evaluation_limit";
    case CmaesStatus::kConverged:
      return "converged";
    case CmaesStatus::kObjectiveNotFinite:
      return "objective_not_finite";
    case CmaesStatus::kInvalidProblem:
      return "invalid_problem";
    case CmaesStatus::kInvalidConfig:
      return "invalid_config";
  }
  return "unknown";
}

bool Cmaes::Config::isValid(std::string* why) const {
  if (population_size < 0 || population_size == 1)
    return common::invalid(why, "population_size must be 0 (automatic) or >= 2");
  if (max_evaluations < 0)
    return common::invalid(why, "max_evaluations must be >= 0 (0: no limit)");
  if (std::isnan(target_value)) return common::invalid(why, "target_value must not be NaN");
  if (max_restarts < 0) return common::invalid(why, "max_restarts must be >= 0");
  if (!(restart_population_factor >= 1.0) || !std::isfinite(restart_population_factor))
    return common::invalid(why, "restart_population_factor must be finite and >= 1");
  if (!(tol_fun >= 0.0)) return common::invalid(why, "tol_fun must be >= 0");
  if (!(tol_x >= 0.0)) return common::invalid(why, "tol_x must be >= 0");
  if (!(tol_condition > 1.0)) return common::invalid(why, "tol_condition must be > 1");
  if (!(tol_x_up > 0.0)) return common::invalid(why, "tol_x_up must be > 0");
  if (!(bound_penalty_weight >= 0.0) || !std::isfinite(bound_penalty_weight))
    return common::invalid(why, "bound_penalty_weight must be finite and >= 0");
  if (eigen_interval < 0) return common::invalid(why, "eigen_interval must be >= 0 (0: automatic)");
  if (num_threads < 1 || num_threads > 256)
    return common::invalid(why, "num_threads must be in [1, 256]");
  return true;
}

CmaesResult Cmaes::solveFor(const CmaesProblem& problem, double budget_s, uint64_t seed) const {
  const auto budget =
      std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(budget_s));
  return solve(problem, Clock::now() + budget, seed);
}

CmaesResult Cmaes::solve(const CmaesProblem& problem, Clock::time_point deadline,
                         uint64_t seed) const {
  const auto t0 = Clock::now();
  CmaesResult res;
  std::string why;
  if (!config_.isValid(&why)) {
    res.status = CmaesStatus::kInvalidConfig;
    res.message = why;
    return res;
  }
  if (config_.max_evaluations == 0 && deadline == Clock::time_point::max()) {
    res.status = CmaesStatus::kInvalidConfig;
    res.message = "no stopping rule: set a finite deadline or max_evaluations";
    return res;
  }
  if (!problem.isValid(&why)) {
    res.status = CmaesStatus::kInvalidProblem;
    res.message = why;
    return res;
  }
  const int n = static_cast<int>(problem.x0.size());
  const bool bounded = problem.lower.size() == n;
  const bool box_finite = bounded && problem.lower.allFinite() && problem.upper.allFinite();
  auto clip = [&](const Eigen::VectorXd& x, Eigen::VectorXd* out) {
    if (bounded) {
      *out = x.cwiseMax(problem.lower).cwiseMin(problem.upper);
    } else {
      *out = x;
    }
  };
  Eigen::VectorXd x_start;
  clip(problem.x0, &x_start);

  Rng rng(seed);
  std::unique_ptr<EvalPool> pool;
  if (config_.num_threads > 1) pool.reset(new EvalPool(config_.num_threads));
  const int lambda0 =
      config_.population_size > 0
          ? config_.population_size
          : 4 + static_cast<int>(std::floor(3.0 * std::log(static_cast<double>(n))));
  const double sigma0 = problem.sigma0;
  res.x_best = x_start;
  CmaesStatus status = CmaesStatus::kConverged;
  bool done = false;
  int nonfinite_generations = 0;

  for (int restart = 0; restart <= config_.max_restarts && !done; ++restart) {
    const int lambda = static_cast<int>(
        std::lround(lambda0 * std::pow(config_.restart_population_factor, restart)));
    const Strategy st(n, std::max(lambda, 2), config_.active);
    const int lam = st.lambda;
    res.restarts = restart;
    res.final_population_size = lam;
    // State of this run.
    Eigen::VectorXd mean = x_start;
    if (restart > 0 && box_finite) {
      for (int i = 0; i < n; ++i)
        mean[i] = problem.lower[i] + rng.uniform() * (problem.upper[i] - problem.lower[i]);
    }
    double sigma = sigma0;
    Eigen::MatrixXd C = Eigen::MatrixXd::Identity(n, n), B = C;
    Eigen::VectorXd Dv = Eigen::VectorXd::Ones(n);
    Eigen::VectorXd ps = Eigen::VectorXd::Zero(n), pc = Eigen::VectorXd::Zero(n);
    Eigen::MatrixXd Z(n, lam), Y(n, lam), Yw(n, lam);
    std::vector<Eigen::VectorXd> X(lam, Eigen::VectorXd(n)), Xf(lam, Eigen::VectorXd(n));
    std::vector<double> f(lam), fit(lam);
    std::vector<char> evaluated(lam);
    std::vector<int> idx(lam);
    std::vector<double> sorted_f;
    sorted_f.reserve(lam);
    Eigen::VectorXd y_w(n), z_w(n), tmp(n), w_o(lam);
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(n);
    const int hist_len = 10 + static_cast<int>(std::ceil(30.0 * n / lam));
    std::vector<double> hist_best, hist_worst;
    hist_best.reserve(hist_len);
    hist_worst.reserve(hist_len);
    int hist_pos = 0;
    int eig_interval = config_.eigen_interval;
    if (eig_interval == 0) {
      // The tutorial's lazy update (B.2): O(n^2) per sample instead of O(n^3) per generation.
      eig_interval = std::max(1, static_cast<int>(lam / ((st.c1 + st.c_mu) * n * 10.0)));
    }
    int64_t g = 0;
    int64_t last_eigen = 0;

    while (!done) {
      if (g - last_eigen >= eig_interval) {
        // Enforce exact symmetry (the updates are symmetric up to rounding).
        for (int j = 0; j < n; ++j)
          for (int i = j + 1; i < n; ++i) C(j, i) = C(i, j);
        eig.compute(C);
        B = eig.eigenvectors();
        Dv = eig.eigenvalues().cwiseMax(1e-300).cwiseSqrt();
        last_eigen = g;
      }
      // Sample (A.1): z ~ N(0, I), y = B D z, x = m + sigma y; repaired copy for evaluation.
      for (int k = 0; k < lam; ++k) {
        for (int i = 0; i < n; ++i) Z(i, k) = rng.normal();
        tmp = Dv.cwiseProduct(Z.col(k));
        Y.col(k).noalias() = B * tmp;
        X[k] = mean + sigma * Y.col(k);
        clip(X[k], &Xf[k]);
      }
      // Evaluate.
      int to_eval = lam;
      if (config_.max_evaluations > 0)
        to_eval =
            static_cast<int>(std::min<int64_t>(lam, config_.max_evaluations - res.evaluations));
      std::fill(evaluated.begin(), evaluated.end(), 0);
      int hit = -1;  // first index below the target
      if (!pool) {
        for (int k = 0; k < to_eval; ++k) {
          if (Clock::now() >= deadline) break;
          f[k] = problem.objective(Xf[k]);
          evaluated[k] = 1;
          if (f[k] < config_.target_value) {
            hit = k;
            break;
          }
        }
      } else {
        const std::function<void(int)> job = [&](int k) {
          if (Clock::now() >= deadline) return;
          f[k] = problem.objective(Xf[k]);
          evaluated[k] = 1;
        };
        pool->run(to_eval, job);
        for (int k = 0; k < to_eval; ++k)
          if (evaluated[k] && f[k] < config_.target_value) {
            hit = k;
            break;
          }
      }
      int count = 0;
      for (int k = 0; k < lam; ++k) {
        if (!evaluated[k]) continue;
        ++count;
        if (!std::isfinite(f[k])) {
          ++res.nonfinite_evaluations;
        } else if (f[k] < res.f_best) {
          res.f_best = f[k];
          res.x_best = Xf[k];
        }
      }
      if (hit >= 0 && res.evaluations_to_target < 0) {
        int before = 0;
        for (int k = 0; k < hit; ++k) before += evaluated[k];
        res.evaluations_to_target = res.evaluations + before + 1;
      }
      res.evaluations += count;
      if (hit >= 0) {
        status = CmaesStatus::kTargetReached;
        done = true;
        break;
      }
      if (count < lam) {
        status = (config_.max_evaluations > 0 && res.evaluations >= config_.max_evaluations)
                     ? CmaesStatus::kEvaluationLimit
                     : CmaesStatus::kDeadline;
        done = true;
        break;
      }
      ++g;
      ++res.generations;
      // Non-finite values rank last; a generation without any finite value is skipped.
      int finite = 0;
      for (int k = 0; k < lam; ++k) {
        fit[k] = std::isfinite(f[k]) ? f[k] : kInf;
        finite += std::isfinite(f[k]) ? 1 : 0;
      }
      if (finite == 0) {
        if (++nonfinite_generations >= 10) {
          status = CmaesStatus::kObjectiveNotFinite;
          res.message = "10 generations in a row evaluated to NaN / inf only";
          done = true;
        }
        continue;
      }
      nonfinite_generations = 0;
      // Bound penalty: distance to the box in units of the sampling spread, scaled by the
      // interquartile range of this generation's finite values.
      if (bounded && config_.bound_penalty_weight > 0.0) {
        std::vector<double>& sorted = sorted_f;
        sorted.clear();
        for (int k = 0; k < lam; ++k)
          if (std::isfinite(f[k])) sorted.push_back(f[k]);
        std::sort(sorted.begin(), sorted.end());
        const double q1 = sorted[sorted.size() / 4], q3 = sorted[(3 * sorted.size()) / 4];
        const double med = sorted[sorted.size() / 2];
        const double iqr = std::max(q3 - q1, 1e-12 * std::max(1.0, std::fabs(med)));
        const double spread2 = sigma * sigma * C.diagonal().mean();
        const double gamma = config_.bound_penalty_weight * iqr / std::max(spread2, 1e-300);
        for (int k = 0; k < lam; ++k) {
          const double d2 = (X[k] - Xf[k]).squaredNorm();
          if (d2 > 0.0 && fit[k] < kInf) fit[k] += gamma * d2;
        }
      }
      std::iota(idx.begin(), idx.end(), 0);
      std::stable_sort(idx.begin(), idx.end(), [&](int a, int b) { return fit[a] < fit[b]; });
      // Recombination (A.3-A.4).
      y_w.setZero();
      z_w.setZero();
      for (int i = 0; i < st.mu; ++i) {
        y_w.noalias() += st.w[i] * Y.col(idx[i]);
        z_w.noalias() += st.w[i] * Z.col(idx[i]);
      }
      mean.noalias() += st.c_m * sigma * y_w;
      // Step-size control (A.5-A.6); C^-1/2 y_w = B z_w.
      tmp.noalias() = B * z_w;
      ps = (1.0 - st.c_sigma) * ps + std::sqrt(st.c_sigma * (2.0 - st.c_sigma) * st.mu_eff) * tmp;
      const double ps_norm = ps.norm();
      const double h_left = ps_norm / std::sqrt(1.0 - std::pow(1.0 - st.c_sigma, 2.0 * (g + 1)));
      const double h_sigma = h_left < (1.4 + 2.0 / (n + 1.0)) * st.chi_n ? 1.0 : 0.0;
      sigma *= std::exp((st.c_sigma / st.d_sigma) * (ps_norm / st.chi_n - 1.0));
      sigma = std::min(sigma, 1e32);
      // Covariance (A.7-A.9).
      pc = (1.0 - st.c_c) * pc + h_sigma * std::sqrt(st.c_c * (2.0 - st.c_c) * st.mu_eff) * y_w;
      for (int i = 0; i < lam; ++i) {
        const int k = idx[i];
        double wi = st.w[i];
        if (wi < 0.0) wi *= n / std::max(Z.col(k).squaredNorm(), 1e-300);
        w_o[i] = wi;
        Yw.col(i) = wi * Y.col(k);
      }
      const double delta_h = (1.0 - h_sigma) * st.c_c * (2.0 - st.c_c);
      const double keep = 1.0 + st.c1 * delta_h - st.c1 - st.c_mu * st.sum_w;
      C *= keep;
      C.noalias() += st.c1 * pc * pc.transpose();
      // Sum over the sorted population of w_o[i] y_i y_i^T.
      for (int i = 0; i < lam; ++i) Z.col(i) = Y.col(idx[i]);  // Z reused as sorted Y
      C.noalias() += st.c_mu * Yw * Z.transpose();

      // Stopping tolerances of this run.
      const double f_gen_best = fit[idx[0]], f_gen_worst = f[idx[lam - 1]];
      if (static_cast<int>(hist_best.size()) < hist_len) {
        hist_best.push_back(f_gen_best);
        hist_worst.push_back(std::isfinite(f_gen_worst) ? f_gen_worst : kInf);
      } else {
        hist_best[hist_pos] = f_gen_best;
        hist_worst[hist_pos] = std::isfinite(f_gen_worst) ? f_gen_worst : kInf;
        hist_pos = (hist_pos + 1) % hist_len;
      }
      bool tol = false;
      if (static_cast<int>(hist_best.size()) == hist_len) {
        const double hi = std::max(*std::max_element(hist_best.begin(), hist_best.end()),
                                   *std::max_element(hist_worst.begin(), hist_worst.end()));
        const double lo = *std::min_element(hist_best.begin(), hist_best.end());
        if (hi - lo < config_.tol_fun) tol = true;
      }
      const double tolx = config_.tol_x * sigma0;
      if (sigma * C.diagonal().cwiseSqrt().maxCoeff() < tolx &&
          sigma * pc.cwiseAbs().maxCoeff() < tolx)
        tol = true;
      if (sigma * Dv.maxCoeff() > config_.tol_x_up * sigma0) tol = true;
      const double dmin = Dv.minCoeff(), dmax = Dv.maxCoeff();
      if (dmax * dmax > config_.tol_condition * dmin * dmin) tol = true;
      for (int i = 0; i < n && !tol; ++i)
        if (mean[i] == mean[i] + 0.2 * sigma * std::sqrt(C(i, i))) tol = true;
      if (!mean.allFinite() || !std::isfinite(sigma) || !C.allFinite()) tol = true;
      if (tol) break;  // next restart, or converged
    }
    res.final_sigma = sigma;
  }
  res.status = status;
  if (status == CmaesStatus::kConverged && !std::isfinite(res.f_best)) {
    res.status = CmaesStatus::kObjectiveNotFinite;
    res.message = "no finite objective value was seen";
  }
  res.time_s = std::chrono::duration<double>(Clock::now() - t0).count();
  return res;
}

}  // namespace planning
}  // namespace active_mvs
