/// \file
/// Generalised travelling salesman (GTSP) solver: visit exactly one node of every cluster,
/// as a closed tour or as an open path with a fixed start (and optionally a fixed end).
/// Used by the planner for the global coverage tour and the local inspection path
/// (PAPER.md section V.A and V.C, Algorithm 1 lines 3 and 9). Method: a large-neighbourhood
/// search in the spirit of GLNS (Smith & Imeson 2017), see docs/solvers.md.
#pragma once

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <limits>
#include <string>
#include <vector>

namespace active_mvs {
namespace planning {

/// A GTSP instance. Nodes are 0..num_nodes-1; clusters are disjoint, non-empty lists of
/// nodes (a node in no cluster is never visited, unless it is the start or end node).
/// Costs: either cost_matrix (row-major, num_nodes x num_nodes, cost_matrix[i * num_nodes +
/// j] = cost of the edge i -> j) or cost_function; asymmetric costs are allowed, negative
/// finite costs too; +infinity marks a forbidden edge. NaN and -infinity are invalid.
struct GtspProblem {
  /// Cost of the edge from -> to (same units as the tour cost). Called num_internal^2 times
  /// once per solve() to build a dense matrix; must be deterministic.
  using CostFunction = std::function<double(int from, int to)>;

  int num_nodes = 0;
  std::vector<std::vector<int>> clusters;
  std::vector<double> cost_matrix;  ///< row-major; used when cost_function is empty
  CostFunction cost_function;       ///< used when set (cost_matrix is then ignored)

  /// start_node < 0: closed tour through all clusters. start_node >= 0: open path that
  /// starts at start_node; end_node >= 0 fixes its last node as well (end_node ==
  /// start_node: a closed tour through start_node). A cluster that contains the start or
  /// the end node counts as visited by it.
  int start_node = -1;
  int end_node = -1;

  /// Edge cost from -> to from whichever representation is set.
  double cost(int from, int to) const;

  /// Checks sizes, node indices, disjoint and non-empty clusters, the start/end nodes. Does
  /// not look at cost values (solve() does, once per call). On false, *why names the problem.
  bool isValid(std::string* why) const;
};

/// How a GTSP solve ended.
enum class GtspStatus {
  kTargetReached,   ///< best cost <= Config::target_cost
  kDeadline,        ///< the deadline passed; best tour found so far returned
  kIterationLimit,  ///< Config::max_iterations done
  kExact,           ///< <= Config::exact_max_clusters: every order enumerated, optimal
  kInfeasible,      ///< every tour found uses a forbidden (+inf) edge; tour returned anyway
  kInvalidProblem,  ///< GtspProblem::isValid failed, or a cost is NaN / -inf; message says why
  kInvalidConfig,   ///< Config::isValid failed, or no stopping rule; message says why
};

/// Human-readable name of a status ("target_reached", ...).
const char* toString(GtspStatus status);

/// The outcome of GtspSolver::solve.
struct GtspResult {
  GtspStatus status = GtspStatus::kInvalidProblem;
  /// Nodes in visiting order. Closed tour: one node per cluster, starting with the one chosen
  /// in cluster 0 (the edge back to it is implied). Open path: start_node first, then one
  /// node per cluster not covered by the start/end node, then end_node when it is set and
  /// differs from start_node (end_node == start_node: closed tour through it, listed once).
  std::vector<int> tour;
  double cost = std::numeric_limits<double>::infinity();  ///< sum of the tour's edge costs
  int64_t iterations = 0;                                 ///< LNS iterations done
  double time_s = 0.0;                                    ///< wall time of solve()
  double time_to_best_s = 0.0;                            ///< when the returned tour was found
  std::string message;  ///< why, for the invalid / infeasible statuses
  /// One entry per improvement of the best tour (the last matches `cost` unless infeasible).
  struct Improvement {
    double time_s;      ///< since the start of solve()
    int64_t iteration;  ///< LNS iterations done when it was found
    double cost;
  };
  std::vector<Improvement> improvements;
  /// True for every status that returns a tour with finite cost.
  bool ok() const {
    return status == GtspStatus::kTargetReached || status == GtspStatus::kDeadline ||
           status == GtspStatus::kIterationLimit || status == GtspStatus::kExact;
  }
};

/// Large-neighbourhood search for the GTSP (GLNS-style, docs/solvers.md): removal (random,
/// segment, worst, related) + cheapest insertion or a double-bridge kick, then local search
/// (2-opt, cluster re-insertion, or-opt, exact node re-selection for the fixed cluster order
/// by shortest path), simulated-annealing acceptance, warm and cold restarts; instances with
/// at most Config::exact_max_clusters clusters are enumerated exactly. Deterministic for a
/// given seed: the search trajectory depends only on the problem, the Config and the seed;
/// the deadline only decides where it stops (so a run with max_iterations set and a far
/// deadline is exactly reproducible). Thread safety: solve() is const and may run in several
/// threads at once (its buffers are thread-local); the cost function must not call solve().
class GtspSolver {
 public:
  struct Config {
    /// Stop after this many LNS iterations (0: no limit; then a finite deadline is required).
    int64_t max_iterations = 0;
    /// Stop as soon as a tour with cost <= target_cost is found (e.g. a known optimum).
    double target_cost = -std::numeric_limits<double>::infinity();
    /// Removal size: uniform in [1, max(2, round(max_removal_fraction * clusters))], and at
    /// most max_removal clusters.
    double max_removal_fraction = 1.0;
    int max_removal = 30;
    /// Half of the repairs add a random offset in [0, u * insertion_noise * mean edge cost)
    /// (u uniform per repair) to each edge's insertion cost (0: always cheapest insertion).
    double insertion_noise = 0.0;
    /// Simulated annealing: initial temperature as a fraction of the mean edge cost of the
    /// best tour; it decays geometrically to final_temperature_ratio times that over one
    /// trial of trial_iterations_per_cluster * clusters iterations.
    double initial_temperature_fraction = 1.0;
    double final_temperature_ratio = 1e-3;
    int trial_iterations_per_cluster = 60;
    int min_trial_iterations = 200;
    /// Every cold_restart_period-th trial starts from a fresh random construction instead of
    /// the best tour so far (0: never).
    int cold_restart_period = 3;
    /// Instances with at most this many clusters to order (the depot of an open path counts
    /// as one) are solved exactly by enumerating the (k-1)! orders; 0 always runs the LNS.
    int exact_max_clusters = 7;
    /// Largest number of internal nodes (cluster nodes + depot) for the dense cost matrix.
    int max_nodes = 10000;

    /// False (and *why names the field) when a value is out of range.
    bool isValid(std::string* why) const;
  };

  GtspSolver() = default;
  explicit GtspSolver(const Config& config) : config_(config) {}
  const Config& config() const { return config_; }

  /// Solves the problem until the deadline, the iteration limit or the target cost. Never
  /// throws on bad input: returns kInvalidProblem / kInvalidConfig with a message instead.
  GtspResult solve(const GtspProblem& problem, std::chrono::steady_clock::time_point deadline,
                   uint64_t seed) const;

  /// Convenience: solve with a time budget in seconds from now.
  GtspResult solveFor(const GtspProblem& problem, double budget_s, uint64_t seed) const;

  /// solve() keeps its instance buffers (the dense cost matrices) per thread, so that
  /// repeated solves do not fault in fresh pages; a solve whose buffers exceed this many
  /// bytes releases them when it returns (a 1000-node instance needs about 8 MB).
  static constexpr std::size_t kMaxRetainedScratchBytes = std::size_t{64} << 20;
  /// Bytes of instance buffers the calling thread keeps between solves (at most
  /// kMaxRetainedScratchBytes).
  static std::size_t retainedScratchBytes();

 private:
  Config config_;
};

/// Cost of visiting the nodes in `tour` in order under the problem's costs: the sum of the
/// consecutive edges, plus the closing edge back to tour[0] for a closed tour
/// (start_node < 0 or start_node == end_node). +inf when an edge is forbidden.
double tourCost(const GtspProblem& problem, const std::vector<int>& tour);

/// Checks that `tour` is a valid answer to `problem`: each cluster visited exactly once (by a
/// tour node or by the start/end node), the start node first and the end node last for open
/// paths, no other nodes. On false, *why says what is wrong.
bool isValidTour(const GtspProblem& problem, const std::vector<int>& tour, std::string* why);

}  // namespace planning
}  // namespace active_mvs
