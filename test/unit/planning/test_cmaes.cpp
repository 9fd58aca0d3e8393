// Tests of planning::Cmaes: convergence, bounds, deadline, budget, bad input, determinism.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <thread>

#include "active_mvs/planning/cmaes.h"

namespace active_mvs {
namespace planning {
namespace {

double sphere(const Eigen::VectorXd& x) { return x.squaredNorm(); }

double rosenbrock(const Eigen::VectorXd& x) {
  double f = 0.0;
  for (int i = 0; i + 1 < x.size(); ++i) {
    const double a = x[i + 1] - x[i] * x[i], b = 1.0 - x[i];
    f += 100.0 * a * a + b * b;
  }
  return f;
}

CmaesProblem problem(CmaesProblem::Objective f, int n, double x0, double sigma0) {
  CmaesProblem p;
  p.objective = std::move(f);
  p.x0 = Eigen::VectorXd::Constant(n, x0);
  p.sigma0 = sigma0;
  return p;
}

Cmaes::Config budget(int64_t evals, double target = 1e-8) {
  Cmaes::Config c;
  c.max_evaluations = evals;
  c.target_value = target;
  return c;
}

const auto kFar = std::chrono::steady_clock::now() + std::chrono::hours(1);

TEST(Cmaes, ConvergesOnSphere) {
  // The bench (10-D, x0 = 3, sigma0 = 2) needs about 1500 evaluations.
  const CmaesResult r = Cmaes(budget(3000)).solve(problem(sphere, 10, 3.0, 2.0), kFar, 1);
  EXPECT_EQ(r.status, CmaesStatus::kTargetReached);
  EXPECT_LT(r.f_best, 1e-8);
  EXPECT_GT(r.evaluations_to_target, 0);
  EXPECT_EQ(r.evaluations, r.evaluations_to_target);
  EXPECT_LT(r.x_best.norm(), 1e-3);
}

TEST(Cmaes, ConvergesOnRosenbrock) {
  // About 5000 evaluations in the bench; IPOP restarts cover the rare local optimum.
  Cmaes::Config cfg = budget(40000);
  cfg.max_restarts = 4;
  const CmaesResult r = Cmaes(cfg).solve(problem(rosenbrock, 10, 0.0, 0.5), kFar, 2);
  EXPECT_EQ(r.status, CmaesStatus::kTargetReached) << toString(r.status);
  EXPECT_LT((r.x_best - Eigen::VectorXd::Ones(10)).norm(), 1e-3);
}

TEST(Cmaes, RespectsBounds) {
  // Optimum of the unconstrained function at -2; the box [0, 1]^5 puts it at the lower bound.
  std::atomic<int> outside{0};
  CmaesProblem p = problem(
      [&](const Eigen::VectorXd& x) {
        if ((x.array() < 0.0).any() || (x.array() > 1.0).any()) ++outside;
        return (x.array() + 2.0).square().sum();
      },
      5, 0.5, 0.3);
  p.lower = Eigen::VectorXd::Zero(5);
  p.upper = Eigen::VectorXd::Ones(5);
  Cmaes::Config cfg = budget(4000, -1.0);
  const CmaesResult r = Cmaes(cfg).solve(p, kFar, 3);
  EXPECT_EQ(outside.load(), 0);
  EXPECT_TRUE(r.ok());
  EXPECT_LT(r.x_best.maxCoeff(), 1e-3);
  EXPECT_GE(r.x_best.minCoeff(), 0.0);
  EXPECT_NEAR(r.f_best, 20.0, 1e-2);
  // An interior optimum is still found with the bounds present.
  p.objective = [](const Eigen::VectorXd& x) { return (x.array() - 0.3).square().sum(); };
  const CmaesResult in = Cmaes(budget(4000, 1e-10)).solve(p, kFar, 3);
  EXPECT_EQ(in.status, CmaesStatus::kTargetReached);
}

TEST(Cmaes, StopsAtTheDeadline) {
  CmaesProblem p = problem(
      [](const Eigen::VectorXd& x) {
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
        return x.squaredNorm();
      },
      4, 1.0, 0.5);
  const auto t0 = std::chrono::steady_clock::now();
  const CmaesResult r = Cmaes().solveFor(p, 0.05, 4);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(r.status, CmaesStatus::kDeadline);
  EXPECT_LT(wall, 0.5);
  EXPECT_TRUE(r.ok());
  // The same with parallel evaluation.
  Cmaes::Config cfg;
  cfg.num_threads = 2;
  const CmaesResult rp = Cmaes(cfg).solveFor(p, 0.05, 4);
  EXPECT_EQ(rp.status, CmaesStatus::kDeadline);
}

TEST(Cmaes, EvaluationBudgetAndDeterminism) {
  const CmaesProblem p = problem(rosenbrock, 6, 0.0, 0.5);
  const CmaesResult a = Cmaes(budget(777, -1.0)).solve(p, kFar, 5);
  EXPECT_EQ(a.status, CmaesStatus::kEvaluationLimit);
  EXPECT_EQ(a.evaluations, 777);
  const CmaesResult b = Cmaes(budget(777, -1.0)).solve(p, kFar, 5);
  EXPECT_EQ(a.x_best, b.x_best);
  Cmaes::Config par = budget(777, -1.0);
  par.num_threads = 3;
  const CmaesResult c = Cmaes(par).solve(p, kFar, 5);
  EXPECT_EQ(a.x_best, c.x_best);
  EXPECT_EQ(a.f_best, c.f_best);
}

TEST(Cmaes, NonFiniteObjectiveValues) {
  // NaN on half of the space: treated as worst, the search still converges on the rest.
  CmaesProblem p = problem(
      [](const Eigen::VectorXd& x) {
        return x[0] < 1.0 ? std::nan("") : (x.array() - 2.0).square().sum();
      },
      4, 3.0, 0.5);
  const CmaesResult r = Cmaes(budget(5000, 1e-8)).solve(p, kFar, 6);
  EXPECT_EQ(r.status, CmaesStatus::kTargetReached);
  EXPECT_GT(r.nonfinite_evaluations, 0);
  // NaN everywhere: a defined stop, no hang.
  p.objective = [](const Eigen::VectorXd&) { return std::nan(""); };
  const CmaesResult all = Cmaes(budget(100000)).solve(p, kFar, 6);
  EXPECT_EQ(all.status, CmaesStatus::kObjectiveNotFinite);
  EXPECT_LE(all.evaluations, 200);
  EXPECT_FALSE(all.ok());
}

TEST(Cmaes, BadInputGivesClearErrors) {
  CmaesProblem p = problem(sphere, 3, 0.0, 1.0);
  p.lower = Eigen::Vector3d(0, 0, 1);
  p.upper = Eigen::Vector3d(1, 1, 0);
  CmaesResult r = Cmaes(budget(100)).solve(p, kFar, 1);
  EXPECT_EQ(r.status, CmaesStatus::kInvalidProblem);
  EXPECT_NE(r.message.find("inverted bounds at index 2"), std::string::npos) << r.message;
  p.upper = Eigen::Vector2d(1, 1);
  EXPECT_EQ(Cmaes(budget(100)).solve(p, kFar, 1).status, CmaesStatus::kInvalidProblem);
  CmaesProblem q = problem(sphere, 3, 0.0, -1.0);
  EXPECT_EQ(Cmaes(budget(100)).solve(q, kFar, 1).status, CmaesStatus::kInvalidProblem);
  q = problem(nullptr, 3, 0.0, 1.0);
  EXPECT_EQ(Cmaes(budget(100)).solve(q, kFar, 1).status, CmaesStatus::kInvalidProblem);
  q = problem(sphere, 0, 0.0, 1.0);
  EXPECT_EQ(Cmaes(budget(100)).solve(q, kFar, 1).status, CmaesStatus::kInvalidProblem);
  // No stopping rule.
  EXPECT_EQ(Cmaes()
                .solve(problem(sphere, 3, 0, 1), std::chrono::steady_clock::time_point::max(), 1)
                .status,
            CmaesStatus::kInvalidConfig);
  Cmaes::Config bad;
  bad.population_size = 1;
  std::string why;
  EXPECT_FALSE(bad.isValid(&why));
  EXPECT_NE(why.find("population_size"), std::string::npos);
}

TEST(Cmaes, OneDimensionAndRestarts) {
  const CmaesResult r = Cmaes(budget(2000)).solve(problem(sphere, 1, 5.0, 1.0), kFar, 7);
  EXPECT_EQ(r.status, CmaesStatus::kTargetReached);
  EXPECT_LT(r.f_best, 1e-8);
  EXPECT_EQ(r.restarts, 0);
  EXPECT_EQ(r.final_population_size, 4);  // 4 + floor(3 ln 1)
  // Multimodal Rastrigin 3-D (local minima about 1 apart in f, the global one 0 at the
  // origin). Without restarts this seed ends in a neighbouring basin ...
  auto rastrigin = [](const Eigen::VectorXd& x) {
    return 10.0 * x.size() + (x.array().square() - 10.0 * (2.0 * M_PI * x.array()).cos()).sum();
  };
  CmaesProblem p = problem(rastrigin, 3, 3.0, 2.0);
  p.lower = Eigen::VectorXd::Constant(3, -5.12);
  p.upper = Eigen::VectorXd::Constant(3, 5.12);
  Cmaes::Config cfg = budget(30000, 1e-6);
  const CmaesResult one = Cmaes(cfg).solve(p, kFar, 8);
  EXPECT_EQ(one.status, CmaesStatus::kConverged) << toString(one.status);
  EXPECT_EQ(one.restarts, 0);
  EXPECT_EQ(one.final_population_size, 7);  // 4 + floor(3 ln 3)
  EXPECT_GT(one.f_best, 0.5);
  // ... and IPOP restarts, each doubling the population, find the global one.
  cfg.max_restarts = 6;
  const CmaesResult ip = Cmaes(cfg).solve(p, kFar, 8);
  EXPECT_EQ(ip.status, CmaesStatus::kTargetReached) << toString(ip.status);
  EXPECT_LT(ip.f_best, 1e-6);
  EXPECT_LT(ip.x_best.norm(), 1e-3);
  EXPECT_GE(ip.restarts, 1);
  EXPECT_EQ(ip.final_population_size, 7 << ip.restarts);
}

}  // namespace
}  // namespace planning
}  // namespace active_mvs
