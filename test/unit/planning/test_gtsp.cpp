// Tests of planning::GtspSolver: brute-force agreement, open-path constraints, determinism,
// bad input.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <numeric>
#include <tuple>

#include "active_mvs/planning/gtsp.h"
#include "active_mvs/planning/gtsp_io.h"
#include "active_mvs/planning/rng.h"

namespace active_mvs {
namespace planning {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

/// Random instance: m clusters of 1..max_size nodes, integer costs in [lo, hi] (asymmetric
/// unless symmetric), plus `extra` nodes in no cluster (for start / end).
GtspProblem randomProblem(int m, int max_size, int extra, bool symmetric, double lo, double hi,
                          uint64_t seed) {
  Rng rng(seed);
  GtspProblem p;
  int next = 0;
  for (int c = 0; c < m; ++c) {
    const int k = 1 + static_cast<int>(rng.below(max_size));
    std::vector<int> cl;
    for (int i = 0; i < k; ++i) cl.push_back(next++);
    p.clusters.push_back(cl);
  }
  p.num_nodes = next + extra;
  const int n = p.num_nodes;
  p.cost_matrix.assign(static_cast<size_t>(n) * n, 0.0);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      if (symmetric && j < i) continue;
      const double c = std::floor(lo + (hi - lo + 1) * rng.uniform());
      p.cost_matrix[i * n + j] = c;
      if (symmetric) p.cost_matrix[j * n + i] = c;
    }
  return p;
}

/// Exhaustive optimum: every order of the clusters not covered by the start / end node and
/// every node choice.
double bruteForce(const GtspProblem& p) {
  const bool open = p.start_node >= 0;
  std::vector<int> todo;
  for (int c = 0; c < static_cast<int>(p.clusters.size()); ++c) {
    const auto& cl = p.clusters[c];
    const bool covered =
        open && (std::count(cl.begin(), cl.end(), p.start_node) > 0 ||
                 (p.end_node >= 0 && std::count(cl.begin(), cl.end(), p.end_node) > 0));
    if (!covered) todo.push_back(c);
  }
  double best = kInf;
  std::vector<int> perm = todo;
  std::sort(perm.begin(), perm.end());
  do {
    if (!open && !perm.empty() && perm[0] != todo[0]) continue;  // fix the first cluster
    // Every node choice, as a mixed-radix counter.
    std::vector<size_t> pick(perm.size(), 0);
    while (true) {
      std::vector<int> tour;
      if (open) tour.push_back(p.start_node);
      for (size_t i = 0; i < perm.size(); ++i) tour.push_back(p.clusters[perm[i]][pick[i]]);
      if (open && p.end_node >= 0 && p.end_node != p.start_node) tour.push_back(p.end_node);
      best = std::min(best, tourCost(p, tour));
      size_t i = 0;
      while (i < perm.size() && ++pick[i] == p.clusters[perm[i]].size()) pick[i++] = 0;
      if (i == perm.size()) break;
    }
  } while (std::next_permutation(perm.begin(), perm.end()));
  return best;
}

/// LNS only (no exact enumeration of small instances), k iterations.
GtspSolver::Config iterations(int64_t k) {
  GtspSolver::Config c;
  c.max_iterations = k;
  c.exact_max_clusters = 0;
  return c;
}

const auto kFar = std::chrono::steady_clock::now() + std::chrono::hours(1);

// Costs written out by hand, so that the solver's answers are checked against numbers that
// do not come from tourCost.
GtspProblem handProblem(int num_nodes, const std::vector<std::vector<int>>& clusters,
                        const std::vector<std::tuple<int, int, double>>& edges) {
  GtspProblem p;
  p.num_nodes = num_nodes;
  p.clusters = clusters;
  p.cost_matrix.assign(static_cast<size_t>(num_nodes) * num_nodes, 10.0);  // every other edge
  for (int i = 0; i < num_nodes; ++i) p.cost_matrix[i * num_nodes + i] = 0.0;
  for (const auto& [from, to, c] : edges) p.cost_matrix[from * num_nodes + to] = c;
  return p;
}

/// The default solver (small instances enumerated exactly), with an iteration limit in case
/// it searches.
GtspSolver::Config exactOrLns() {
  GtspSolver::Config c;
  c.max_iterations = 300;
  return c;
}

TEST(Gtsp, ClosedTourHasTheHandComputedCost) {
  // Clusters {0, 1}, {2}, {3, 4}. The cycle 1 -> 2 -> 4 -> 1 costs 1 + 2 + 3 = 6; the decoy
  // 0 -> 2 -> 3 -> 0 costs 1 + 1 + 5 = 7; every other edge 10, so every other tour >= 12.
  const GtspProblem p = handProblem(
      5, {{0, 1}, {2}, {3, 4}}, {{1, 2, 1}, {2, 4, 2}, {4, 1, 3}, {0, 2, 1}, {2, 3, 1}, {3, 0, 5}});
  EXPECT_EQ(tourCost(p, {1, 2, 4}), 6.0);
  EXPECT_EQ(tourCost(p, {0, 2, 3}), 7.0);
  EXPECT_EQ(tourCost(p, {1, 4, 2}), 30.0);  // the other direction: all 10s
  for (const GtspSolver::Config& cfg : {exactOrLns(), iterations(300)}) {
    const GtspResult r = GtspSolver(cfg).solve(p, kFar, 5);
    ASSERT_TRUE(r.ok()) << r.message;
    EXPECT_EQ(r.tour, std::vector<int>({1, 2, 4})) << toString(r.status);
    EXPECT_EQ(r.cost, 6.0) << toString(r.status);
  }
}

TEST(Gtsp, OpenPathHasTheHandComputedCost) {
  // Start 5 and end 6 in no cluster; clusters {0, 1}, {2}, {3, 4}.
  // 5 -> 0 -> 3 -> 2 -> 6 costs 1 + 1 + 1 + 1 = 4; 5 -> 1 -> 2 -> 4 -> 6 costs
  // 0.5 + 0.5 + 0.5 + 5 = 6.5; every other path uses a 10.
  GtspProblem p = handProblem(7, {{0, 1}, {2}, {3, 4}},
                              {{5, 0, 1},
                               {0, 3, 1},
                               {3, 2, 1},
                               {2, 6, 1},
                               {5, 1, 0.5},
                               {1, 2, 0.5},
                               {2, 4, 0.5},
                               {4, 6, 5}});
  p.start_node = 5;
  p.end_node = 6;
  EXPECT_EQ(tourCost(p, {5, 0, 3, 2, 6}), 4.0);
  EXPECT_EQ(tourCost(p, {5, 1, 2, 4, 6}), 6.5);
  for (const GtspSolver::Config& cfg : {exactOrLns(), iterations(300)}) {
    const GtspResult r = GtspSolver(cfg).solve(p, kFar, 5);
    ASSERT_TRUE(r.ok()) << r.message;
    EXPECT_EQ(r.tour, std::vector<int>({5, 0, 3, 2, 6})) << toString(r.status);
    EXPECT_EQ(r.cost, 4.0) << toString(r.status);
  }
  // Without a fixed end the path stops at its last cluster (no edge back to the start):
  // 5 -> 1 -> 2 -> 4 costs 0.5 + 0.5 + 0.5 = 1.5.
  p.end_node = -1;
  EXPECT_EQ(tourCost(p, {5, 1, 2, 4}), 1.5);
  EXPECT_EQ(tourCost(p, {5, 0, 3, 2}), 3.0);
  for (const GtspSolver::Config& cfg : {exactOrLns(), iterations(300)}) {
    const GtspResult r = GtspSolver(cfg).solve(p, kFar, 5);
    ASSERT_TRUE(r.ok()) << r.message;
    EXPECT_EQ(r.tour, std::vector<int>({5, 1, 2, 4})) << toString(r.status);
    EXPECT_EQ(r.cost, 1.5) << toString(r.status);
  }
}

TEST(Gtsp, ClosedTourMatchesBruteForce) {
  for (int trial = 0; trial < 12; ++trial) {
    const int m = 3 + trial % 5;  // 3..7 clusters
    const GtspProblem p = randomProblem(m, 3, 0, trial % 2 == 0, 1, 100, 100 + trial);
    const GtspResult r = GtspSolver(iterations(1000)).solve(p, kFar, trial);
    ASSERT_TRUE(r.ok()) << r.message;
    std::string why;
    EXPECT_TRUE(isValidTour(p, r.tour, &why)) << why;
    EXPECT_DOUBLE_EQ(r.cost, tourCost(p, r.tour));
    EXPECT_DOUBLE_EQ(r.cost, bruteForce(p)) << "trial " << trial << " m " << m;
  }
}

TEST(Gtsp, OpenPathMatchesBruteForceAndKeepsEndpoints) {
  for (int trial = 0; trial < 12; ++trial) {
    const int m = 2 + trial % 6;  // 2..7 clusters
    GtspProblem p = randomProblem(m, 3, 2, false, 1, 100, 200 + trial);
    p.start_node = p.num_nodes - 2;
    p.end_node = trial % 3 == 0 ? -1 : p.num_nodes - 1;
    const GtspResult r = GtspSolver(iterations(1000)).solve(p, kFar, trial);
    ASSERT_TRUE(r.ok()) << r.message;
    std::string why;
    ASSERT_TRUE(isValidTour(p, r.tour, &why)) << why;
    EXPECT_EQ(r.tour.front(), p.start_node);
    if (p.end_node >= 0) {
      EXPECT_EQ(r.tour.back(), p.end_node);
    }
    EXPECT_EQ(r.tour.size(), static_cast<size_t>(m + (p.end_node >= 0 ? 2 : 1)));
    EXPECT_DOUBLE_EQ(r.cost, bruteForce(p)) << "trial " << trial;
  }
}

TEST(Gtsp, StartAndEndInsideClustersCoverThem) {
  GtspProblem p = randomProblem(6, 3, 0, false, 1, 50, 7);
  p.start_node = p.clusters[2][0];
  p.end_node = p.clusters[4].back();
  const GtspResult r = GtspSolver(iterations(200)).solve(p, kFar, 1);
  ASSERT_TRUE(r.ok()) << r.message;
  std::string why;
  EXPECT_TRUE(isValidTour(p, r.tour, &why)) << why;
  EXPECT_EQ(r.tour.size(), 6u);  // start + 4 clusters + end
  EXPECT_DOUBLE_EQ(r.cost, bruteForce(p));
}

TEST(Gtsp, StartAndEndInTheSameCluster) {
  GtspProblem p = randomProblem(5, 3, 0, false, 1, 50, 17);
  p.clusters[1] = {p.clusters[1][0], p.num_nodes};  // two nodes of cluster 1: start and end
  p.num_nodes += 1;
  const int n = p.num_nodes;
  std::vector<double> m(static_cast<size_t>(n) * n, 7.0);
  for (int i = 0; i + 1 < n; ++i)
    for (int j = 0; j + 1 < n; ++j) m[i * n + j] = p.cost_matrix[i * (n - 1) + j];
  p.cost_matrix = m;
  p.start_node = p.clusters[1][0];
  p.end_node = p.clusters[1][1];
  const GtspResult r = GtspSolver(iterations(100)).solve(p, kFar, 1);
  ASSERT_TRUE(r.ok()) << r.message;
  std::string why;
  EXPECT_TRUE(isValidTour(p, r.tour, &why)) << why;
  EXPECT_EQ(r.tour.size(), 6u);  // start + 4 clusters + end
  EXPECT_DOUBLE_EQ(r.cost, bruteForce(p));
}

TEST(Gtsp, ClosedTourThroughStartNode) {
  GtspProblem p = randomProblem(6, 2, 1, false, 1, 50, 8);
  p.start_node = p.end_node = p.num_nodes - 1;
  const GtspResult r = GtspSolver(iterations(200)).solve(p, kFar, 1);
  ASSERT_TRUE(r.ok()) << r.message;
  EXPECT_EQ(r.tour.front(), p.start_node);
  EXPECT_EQ(r.tour.size(), 7u);
  EXPECT_DOUBLE_EQ(r.cost, bruteForce(p));
}

TEST(Gtsp, NegativeCostsStillOptimal) {
  const GtspProblem p = randomProblem(6, 3, 0, false, -50, 50, 9);
  const GtspResult r = GtspSolver(iterations(300)).solve(p, kFar, 3);
  ASSERT_TRUE(r.ok()) << r.message;
  EXPECT_DOUBLE_EQ(r.cost, bruteForce(p));
}

TEST(Gtsp, DeterministicPerSeed) {
  const GtspProblem p = randomProblem(40, 6, 1, false, 1, 1000, 11);
  GtspProblem q = p;
  q.start_node = q.num_nodes - 1;
  for (const GtspProblem* prob : std::vector<const GtspProblem*>{&p, &q}) {
    const GtspResult a = GtspSolver(iterations(150)).solve(*prob, kFar, 42);
    const GtspResult b = GtspSolver(iterations(150)).solve(*prob, kFar, 42);
    ASSERT_TRUE(a.ok());
    EXPECT_EQ(a.tour, b.tour);
    EXPECT_EQ(a.cost, b.cost);
    EXPECT_EQ(a.iterations, 150);
    // A cost callback gives the same search as the matrix.
    GtspProblem cb = *prob;
    const std::vector<double> m = cb.cost_matrix;
    const int n = cb.num_nodes;
    cb.cost_matrix.clear();
    cb.cost_function = [m, n](int i, int j) { return m[static_cast<size_t>(i) * n + j]; };
    const GtspResult c = GtspSolver(iterations(150)).solve(cb, kFar, 42);
    EXPECT_EQ(a.tour, c.tour);
  }
}

TEST(Gtsp, StopsAtDeadlineAndTarget) {
  const GtspProblem p = randomProblem(60, 10, 0, true, 1, 1000, 12);
  const auto t0 = std::chrono::steady_clock::now();
  const GtspResult r = GtspSolver().solveFor(p, 0.05, 1);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(r.status, GtspStatus::kDeadline);
  EXPECT_LT(wall, 1.0);  // generous: the machine may be loaded
  GtspSolver::Config cfg;
  cfg.target_cost = 1e9;  // any tour reaches it
  const GtspResult t = GtspSolver(cfg).solveFor(p, 10.0, 1);
  EXPECT_EQ(t.status, GtspStatus::kTargetReached);
  EXPECT_LT(t.time_s, 1.0);
}

TEST(Gtsp, ThreadKeepsOnlyBoundedScratchMemory) {
  // A small solve keeps its buffers for the next one; a large one (two clusters of 2100
  // nodes: a 4200^2 float matrix, about 70 MB) releases them when it returns.
  const GtspProblem small = randomProblem(12, 3, 0, false, 1, 100, 21);
  ASSERT_TRUE(GtspSolver(iterations(20)).solve(small, kFar, 1).ok());
  const std::size_t kept = GtspSolver::retainedScratchBytes();
  EXPECT_GT(kept, 0u);
  EXPECT_LE(kept, GtspSolver::kMaxRetainedScratchBytes);
  GtspProblem large;
  const int half = 2100;
  large.num_nodes = 2 * half;
  large.clusters.resize(2);
  for (int i = 0; i < large.num_nodes; ++i) large.clusters[i / half].push_back(i);
  large.cost_function = [](int a, int b) { return 1.0 + std::abs(a - b) % 97; };
  const GtspResult r = GtspSolver().solve(large, kFar, 1);
  ASSERT_TRUE(r.ok()) << r.message;
  EXPECT_EQ(r.status, GtspStatus::kExact);
  EXPECT_LE(GtspSolver::retainedScratchBytes(), GtspSolver::kMaxRetainedScratchBytes);
  // The buffers are still reused after a release.
  ASSERT_TRUE(GtspSolver(iterations(20)).solve(small, kFar, 1).ok());
  EXPECT_GT(GtspSolver::retainedScratchBytes(), 0u);
}

TEST(Gtsp, ForbiddenEdgesAvoidedOrReported) {
  GtspProblem p = randomProblem(6, 2, 0, false, 1, 10, 13);
  const int n = p.num_nodes;
  // Forbid every edge from cluster 0 to cluster 1 and back: a finite tour still exists.
  for (int a : p.clusters[0])
    for (int b : p.clusters[1]) p.cost_matrix[a * n + b] = p.cost_matrix[b * n + a] = kInf;
  GtspResult r = GtspSolver(iterations(200)).solve(p, kFar, 1);
  ASSERT_TRUE(r.ok()) << r.message;
  EXPECT_TRUE(std::isfinite(r.cost));
  EXPECT_DOUBLE_EQ(r.cost, bruteForce(p));
  // Everything forbidden: a defined answer, flagged infeasible.
  for (double& c : p.cost_matrix) c = kInf;
  r = GtspSolver(iterations(50)).solve(p, kFar, 1);
  EXPECT_EQ(r.status, GtspStatus::kInfeasible);
  EXPECT_FALSE(r.tour.empty());
}

TEST(Gtsp, BadInputGivesClearErrors) {
  const GtspSolver solver(iterations(10));
  GtspProblem p = randomProblem(5, 2, 0, false, 1, 10, 14);
  GtspProblem e = p;
  e.clusters[3].clear();
  GtspResult r = solver.solve(e, kFar, 1);
  EXPECT_EQ(r.status, GtspStatus::kInvalidProblem);
  EXPECT_NE(r.message.find("cluster 3 is empty"), std::string::npos) << r.message;

  GtspProblem nan = p;
  nan.cost_matrix[p.clusters[0][0] * p.num_nodes + p.clusters[1][0]] = std::nan("");
  r = solver.solve(nan, kFar, 1);
  EXPECT_EQ(r.status, GtspStatus::kInvalidProblem);
  EXPECT_NE(r.message.find("nan"), std::string::npos) << r.message;

  GtspProblem overlap = p;
  overlap.clusters[1].push_back(overlap.clusters[0][0]);
  EXPECT_EQ(solver.solve(overlap, kFar, 1).status, GtspStatus::kInvalidProblem);

  GtspProblem size = p;
  size.cost_matrix.pop_back();
  EXPECT_EQ(solver.solve(size, kFar, 1).status, GtspStatus::kInvalidProblem);

  GtspProblem none;
  EXPECT_EQ(solver.solve(none, kFar, 1).status, GtspStatus::kInvalidProblem);

  // No stopping rule at all.
  EXPECT_EQ(GtspSolver().solve(p, std::chrono::steady_clock::time_point::max(), 1).status,
            GtspStatus::kInvalidConfig);
  GtspSolver::Config bad;
  bad.max_removal_fraction = 0.0;
  std::string why;
  EXPECT_FALSE(bad.isValid(&why));
  EXPECT_NE(why.find("max_removal_fraction"), std::string::npos);
}

TEST(Gtsp, SmallInstancesSolvedExactly) {
  GtspSolver::Config cfg;
  cfg.max_iterations = 1;
  for (int trial = 0; trial < 6; ++trial) {
    GtspProblem p = randomProblem(6, 3, 1, false, 1, 100, 300 + trial);
    if (trial % 2) p.start_node = p.num_nodes - 1;  // 6 clusters + depot = 7
    const GtspResult r = GtspSolver(cfg).solve(p, kFar, 1);
    EXPECT_EQ(r.status, GtspStatus::kExact);
    EXPECT_DOUBLE_EQ(r.cost, bruteForce(p));
  }
}

TEST(Gtsp, TinyInstancesHaveDefinedResults) {
  GtspSolver::Config cfg;
  cfg.max_iterations = 10;
  const GtspSolver solver(cfg);
  // One cluster: one node, cost 0.
  GtspProblem one = randomProblem(1, 3, 0, false, 1, 10, 15);
  GtspResult r = solver.solve(one, kFar, 1);
  EXPECT_EQ(r.status, GtspStatus::kExact);
  ASSERT_EQ(r.tour.size(), 1u);
  EXPECT_EQ(r.cost, 0.0);
  // Open path without clusters: start -> end.
  GtspProblem path;
  path.num_nodes = 2;
  path.cost_matrix = {0, 3, 4, 0};
  path.start_node = 0;
  path.end_node = 1;
  r = solver.solve(path, kFar, 1);
  EXPECT_EQ(r.status, GtspStatus::kExact);
  EXPECT_EQ(r.tour, (std::vector<int>{0, 1}));
  EXPECT_EQ(r.cost, 3.0);
  // Two clusters: exact.
  GtspProblem two = randomProblem(2, 3, 0, false, 1, 10, 16);
  r = solver.solve(two, kFar, 1);
  EXPECT_EQ(r.status, GtspStatus::kExact);
  EXPECT_DOUBLE_EQ(r.cost, bruteForce(two));
}

TEST(Gtsp, Solves39rat195ToOptimality) {
  // A copy of the GTSPLIB instance is kept under test/, so that every clone runs this.
  const std::string path = std::string(AMVS_SOURCE_DIR) + "/test/unit/planning/data/39rat195.gtsp";
  ASSERT_TRUE(std::ifstream(path).good()) << "no " << path;
  GtspInstance inst;
  std::string error;
  ASSERT_TRUE(readGtsplib(path, &inst, &error)) << error;
  GtspSolver::Config cfg;
  cfg.target_cost = 854;
  const GtspResult r = GtspSolver(cfg).solveFor(inst.problem, 2.0, 1);
  EXPECT_EQ(r.status, GtspStatus::kTargetReached);
  EXPECT_EQ(r.cost, 854.0);
  std::string why;
  EXPECT_TRUE(isValidTour(inst.problem, r.tour, &why)) << why;
}

}  // namespace
}  // namespace planning
}  // namespace active_mvs
