// GTSP large-neighbourhood search. See include/active_mvs/planning/gtsp.h and docs/solvers.md.
//
// Internally every instance becomes a closed tour over "internal clusters": an open path
// s -> ... -> t is a cycle through a depot cluster {D} with cost(D, j) = c(s, j) and
// cost(i, D) = c(i, t) (0 for a free end). Internal nodes are numbered cluster by cluster
// so that a cluster's nodes are contiguous in every row of the dense cost matrix D and of
// its transpose DT, which the insertion and shortest-path loops scan.
#include "active_mvs/planning/gtsp.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <sstream>

#include "active_mvs/common/validation.h"
#include "active_mvs/planning/rng.h"

namespace active_mvs {
namespace planning {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

using Clock = std::chrono::steady_clock;

/// Storage type of the internal cost matrices: float halves their memory (and the page
/// faults of a fresh solve); sums are taken in double, and the reported tour cost is
/// recomputed from the problem's own costs.
using Cost = float;

double secondsBetween(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

/// The instance in the solver's own numbering.
struct Internal {
  int n = 0;                    // internal nodes
  int m = 0;                    // internal clusters
  bool has_depot = false;       // internal cluster 0 is the depot {node 0}
  bool symmetric = true;        // D == D^T
  std::vector<int> orig;        // internal node -> problem node (-1 for the depot)
  std::vector<int> cluster_of;  // internal node -> internal cluster
  std::vector<int> cstart;      // internal cluster -> first internal node (size m + 1)
  std::vector<Cost> D, DT;      // n x n, row-major; forbidden edges hold `penalty`
  std::vector<Cost> min_out;    // n x m: min over u in cluster c of D[x][u]
  std::vector<Cost> min_in;     // n x m: min over u in cluster c of D[u][y]
  double penalty = 0.0;         // cost of a forbidden edge (any tour using one is worse)
  double scale = 1.0;           // mean |finite edge cost|, for tolerances / temperature
  double eps = 1e-9;            // improvement tolerance
};

// The bytes the buffers of `in` hold (capacities, not sizes).
std::size_t scratchBytes(const Internal& in) {
  const auto bytes = [](const auto& v) { return v.capacity() * sizeof(v[0]); };
  return bytes(in.orig) + bytes(in.cluster_of) + bytes(in.cstart) + bytes(in.D) + bytes(in.DT) +
         bytes(in.min_out) + bytes(in.min_in);
}

// This thread's instance buffers, reused from one solve to the next.
Internal& threadScratch() {
  thread_local Internal in;
  return in;
}

// Frees the buffers of `in` on scope exit when they exceed the retained bound, so that a
// thread does not keep the matrices of its largest instance for its whole life.
struct ScratchBound {
  Internal* in;
  ~ScratchBound() {
    if (scratchBytes(*in) > GtspSolver::kMaxRetainedScratchBytes) *in = Internal();
  }
};

/// Builds the internal instance; false and *why on a NaN / -inf cost or a too large instance.
bool buildInternal(const GtspProblem& p, int max_nodes, Internal* in, std::string* why) {
  const bool open = p.start_node >= 0;
  const int s = p.start_node;
  const int t = p.end_node;
  std::vector<int> keep;  // problem clusters still to visit
  for (int c = 0; c < static_cast<int>(p.clusters.size()); ++c) {
    const auto& cl = p.clusters[c];
    const bool covered = open && (std::find(cl.begin(), cl.end(), s) != cl.end() ||
                                  (t >= 0 && std::find(cl.begin(), cl.end(), t) != cl.end()));
    if (!covered) keep.push_back(c);
  }
  in->has_depot = open;
  in->orig.clear();
  in->cluster_of.clear();
  in->cstart.clear();
  if (open) {
    in->cstart.push_back(0);
    in->orig.push_back(-1);
    in->cluster_of.push_back(0);
  }
  for (int c : keep) {
    const int ic = static_cast<int>(in->cstart.size());
    in->cstart.push_back(static_cast<int>(in->orig.size()));
    for (int v : p.clusters[c]) {
      in->orig.push_back(v);
      in->cluster_of.push_back(ic);
    }
  }
  in->m = static_cast<int>(in->cstart.size());
  in->n = static_cast<int>(in->orig.size());
  in->cstart.push_back(in->n);
  if (in->n > max_nodes) {
    if (why)
      *why = "instance has " + std::to_string(in->n) +
             " nodes to route, more than max_nodes = " + std::to_string(max_nodes);
    return false;
  }
  const int n = in->n;
  in->D.resize(static_cast<size_t>(n) * n);
  double max_c = 0.0, min_c = 0.0, sum_abs = 0.0;
  size_t finite_count = 0;
  bool any_forbidden = false;
  const bool dense = !p.cost_function;
  for (int i = 0; i < n; ++i) {
    const int a = in->orig[i];
    const int from = a < 0 ? s : a;
    const double* src =
        dense ? p.cost_matrix.data() + static_cast<size_t>(from) * p.num_nodes : nullptr;
    Cost* dst = in->D.data() + static_cast<size_t>(i) * n;
    const int ci = in->cluster_of[i];
    for (int j = 0; j < n; ++j) {
      if (in->cluster_of[j] == ci) {
        // Within a cluster (and the diagonal): never used by a tour of >= 2 clusters; 0
        // keeps the formulas uniform.
        dst[j] = 0.0f;
        continue;
      }
      const int b = in->orig[j];
      double c;
      if (b < 0) {
        c = t >= 0 ? (dense ? src[t] : p.cost_function(from, t)) : 0.0;
      } else {
        c = dense ? src[b] : p.cost_function(from, b);
      }
      if (c == kInf) {
        any_forbidden = true;
      } else if (std::isnan(c) || !(std::fabs(c) <= 1e30)) {
        if (why) {
          std::ostringstream os;
          os << "cost(" << from << ", " << (b < 0 ? t : b) << ") is " << c
             << "; costs must be finite (|c| <= 1e30) or +inf (forbidden)";
          *why = os.str();
        }
        return false;
      } else {
        max_c = std::max(max_c, c);
        min_c = std::min(min_c, c);
        sum_abs += std::fabs(c);
        ++finite_count;
      }
      dst[j] = static_cast<Cost>(c);
    }
  }
  in->scale = finite_count > 0 ? sum_abs / finite_count : 1.0;
  if (!(in->scale > 0.0)) in->scale = 1.0;
  in->eps = 1e-6 * in->scale;  // float storage: ~1e-7 relative per edge
  // Any tour has m edges; a forbidden edge must cost more than the spread of all tours.
  in->penalty = (in->m + 1.0) * (max_c - min_c + in->scale) * 10.0;
  if (any_forbidden) {
    for (Cost& c : in->D)
      if (std::isinf(c)) c = static_cast<Cost>(in->penalty);
  }
  // Blocked transpose, then a linear comparison for the symmetry flag.
  in->DT.resize(in->D.size());
  constexpr int kTile = 32;
  for (int i0 = 0; i0 < n; i0 += kTile)
    for (int j0 = 0; j0 < n; j0 += kTile) {
      const int i1 = std::min(n, i0 + kTile), j1 = std::min(n, j0 + kTile);
      for (int i = i0; i < i1; ++i)
        for (int j = j0; j < j1; ++j)
          in->DT[static_cast<size_t>(j) * n + i] = in->D[static_cast<size_t>(i) * n + j];
    }
  in->symmetric = std::equal(in->D.begin(), in->D.end(), in->DT.begin());
  const int m = in->m;
  in->min_out.resize(static_cast<size_t>(n) * m);
  in->min_in.resize(static_cast<size_t>(n) * m);
  for (int x = 0; x < n; ++x) {
    const Cost* row = in->D.data() + static_cast<size_t>(x) * n;
    const Cost* col = in->DT.data() + static_cast<size_t>(x) * n;
    for (int c = 0; c < m; ++c) {
      Cost lo = row[in->cstart[c]], li = col[in->cstart[c]];
      for (int u = in->cstart[c] + 1; u < in->cstart[c + 1]; ++u) {
        lo = std::min(lo, row[u]);
        li = std::min(li, col[u]);
      }
      in->min_out[static_cast<size_t>(x) * m + c] = lo;
      in->min_in[static_cast<size_t>(x) * m + c] = li;
    }
  }
  return true;
}

/// Destroy operators: 0 random, 1 segment, 2 worst, 3 related removal, 4 double-bridge kick.
constexpr int kDoubleBridge = 4;
constexpr int kNumDestroyOperators = 5;

/// The search itself: one object per solve() call, all buffers allocated up front.
class Search {
 public:
  Search(const Internal& in, const GtspSolver::Config& cfg, uint64_t seed)
      : in_(in), cfg_(cfg), n_(in.n), m_(in.m), D_(in.D.data()), DT_(in.DT.data()), rng_(seed) {
    const size_t m = static_cast<size_t>(m_);
    removed_.reserve(m);
    flags_.assign(m, 0);
    keys_.reserve(m);
    order_.reserve(m);
    fw_.assign(m + 1, 0.0);
    bw_.assign(m + 1, 0.0);
    dp_prev_.assign(n_, 0.0);
    dp_cur_.assign(n_, 0.0);
    dp_pred_.assign(n_, 0);
    dp_tour_.assign(m, 0);
    dp_best_.assign(m, 0);
  }

  double edge(int a, int b) const { return D_[static_cast<size_t>(a) * n_ + b]; }

  /// Cost of a cyclic tour of internal nodes (a 1-node tour costs 0).
  double cycleCost(const std::vector<int>& t) const {
    const int k = static_cast<int>(t.size());
    if (k < 2) return 0.0;
    double c = 0.0;
    for (int i = 0; i + 1 < k; ++i) c += edge(t[i], t[i + 1]);
    return c + edge(t[k - 1], t[0]);
  }

  /// Random construction: clusters in random order, each inserted at its cheapest place.
  void construct(std::vector<int>* t) {
    order_.resize(m_);
    std::iota(order_.begin(), order_.end(), 0);
    shuffle(&order_);
    t->clear();
    const int c0 = order_[0];
    t->push_back(in_.cstart[c0] + static_cast<int>(rng_.below(clusterSize(c0))));
    for (int k = 1; k < m_; ++k) insertCheapest(t, order_[k]);
  }

  /// Local search to a local optimum of re-insertion, 2-opt and node re-selection.
  double localSearch(std::vector<int>* t) {
    bool nodes_optimal = false;  // nodes already re-selected for the current order
    for (int round = 0; round < 100; ++round) {
      bool improved = twoOpt(t);
      improved |= reinsertPass(t);
      if (!improved) improved = orOpt(t);  // the dearest move last
      if (improved) {
        nodes_optimal = false;
      } else {
        if (nodes_optimal || !clusterOptimize(t)) break;
        nodes_optimal = true;
      }
    }
    return cycleCost(*t);
  }

  /// One LNS perturbation: remove q clusters with heuristic h, re-insert them cheapest-first.
  /// noise > 0: each edge's insertion cost gets a random offset in [0, noise) (GLNS's
  /// randomised insertion), which diversifies the rebuilt tours.
  void destroyRepair(std::vector<int>* t, int q, int h, double noise) {
    if (h == kDoubleBridge) {
      doubleBridge(t);
      return;
    }
    removeClusters(t, q, h);
    shuffle(&removed_);
    for (int c : removed_) {
      if (noise > 0.0) {
        noise_.resize(t->size());
        for (double& e : noise_) e = noise * rng_.uniform();
      }
      noise_on_ = noise > 0.0;
      insertCheapest(t, c);
      noise_on_ = false;
    }
  }

  /// Double-bridge kick (Martin, Otto & Felten): cuts the cycle into A B C D and reconnects
  /// A C B D, a segment exchange no sequence of 2-opt / insertion moves reaches easily.
  /// With probability 1/2 one of the moved segments is also reversed.
  void doubleBridge(std::vector<int>* tp) {
    std::vector<int>& t = *tp;
    const int k = static_cast<int>(t.size());
    if (k < 8) return;
    int cut[3];
    for (int& c : cut) c = 1 + static_cast<int>(rng_.below(k - 1));
    std::sort(cut, cut + 3);
    if (cut[0] == cut[1] || cut[1] == cut[2]) return;
    // A = [0, c0), B = [c0, c1), C = [c1, c2), D = [c2, k): A C B D.
    std::rotate(t.begin() + cut[0], t.begin() + cut[1], t.begin() + cut[2]);
    if (rng_.below(2)) {
      const int len_c = cut[2] - cut[1];
      std::reverse(t.begin() + cut[0], t.begin() + cut[0] + len_c);
    }
  }

  /// Exact node choice for the cluster order of t (shortest path through the layers, every
  /// start node of the smallest cluster). True if the cost went down.
  bool clusterOptimize(std::vector<int>* t) {
    const int k = static_cast<int>(t->size());
    if (k < 2) return false;
    const double before = cycleCost(*t);
    // Rotate so the layer sequence starts at the smallest cluster.
    int r = 0;
    for (int i = 1; i < k; ++i)
      if (clusterSize(in_.cluster_of[(*t)[i]]) < clusterSize(in_.cluster_of[(*t)[r]])) r = i;
    for (int i = 0; i < k; ++i) dp_tour_[i] = in_.cluster_of[(*t)[(r + i) % k]];
    double best_total = kInf;
    const int c0 = dp_tour_[0];
    // dp_pred_ holds, for each internal node of layer i >= 1, its best predecessor node.
    for (int s = in_.cstart[c0]; s < in_.cstart[c0 + 1]; ++s) {
      // Layer 1 from the single start node s.
      {
        const int c1 = dp_tour_[1];
        const Cost* row = D_ + static_cast<size_t>(s) * n_;
        for (int v = in_.cstart[c1]; v < in_.cstart[c1 + 1]; ++v) {
          dp_cur_[v] = row[v];
          dp_pred_[v] = s;
        }
      }
      for (int i = 2; i < k; ++i) {
        const int cp = dp_tour_[i - 1];
        const int cc = dp_tour_[i];
        const int p0 = in_.cstart[cp], p1 = in_.cstart[cp + 1];
        const int v0 = in_.cstart[cc], v1 = in_.cstart[cc + 1];
        for (int v = v0; v < v1; ++v) dp_prev_[v] = kInf;
        // u outer, v inner: contiguous rows of D, a branch-free inner loop.
        for (int u = p0; u < p1; ++u) {
          const double cu = dp_cur_[u];
          const Cost* row = D_ + static_cast<size_t>(u) * n_;
          for (int v = v0; v < v1; ++v) {
            const double val = cu + row[v];
            const bool better = val < dp_prev_[v];
            dp_prev_[v] = better ? val : dp_prev_[v];
            dp_pred_[v] = better ? u : dp_pred_[v];
          }
        }
        // dp_prev_ now holds layer i; copy into dp_cur_ for the next layer.
        for (int v = in_.cstart[cc]; v < in_.cstart[cc + 1]; ++v) dp_cur_[v] = dp_prev_[v];
      }
      // Close the cycle back to s.
      const int cl = dp_tour_[k - 1];
      const Cost* col = DT_ + static_cast<size_t>(s) * n_;
      double best = kInf;
      int arg = in_.cstart[cl];
      for (int u = in_.cstart[cl]; u < in_.cstart[cl + 1]; ++u) {
        const double val = dp_cur_[u] + col[u];
        if (val < best) {
          best = val;
          arg = u;
        }
      }
      if (best < best_total) {
        best_total = best;
        int v = arg;
        for (int i = k - 1; i >= 1; --i) {
          dp_best_[i] = v;
          v = dp_pred_[v];
        }
        dp_best_[0] = s;
      }
    }
    if (best_total < before - in_.eps) {
      for (int i = 0; i < k; ++i) (*t)[i] = dp_best_[i];
      return true;
    }
    return false;
  }

  Rng& rng() { return rng_; }

 private:
  int clusterSize(int c) const { return in_.cstart[c + 1] - in_.cstart[c]; }

  template <typename T>
  void shuffle(std::vector<T>* v) {
    for (int i = static_cast<int>(v->size()) - 1; i > 0; --i)
      std::swap((*v)[i], (*v)[rng_.below(static_cast<uint32_t>(i + 1))]);
  }

  /// Best (node of cluster c, edge of t) insertion with added cost < `best` (the bound to
  /// beat): returns the added cost (or `best` if none is lower), sets *node and *pos
  /// (insert before index pos, i.e. after t[pos - 1]) when it finds one. Skips edges
  /// touching `skip`. Edges whose lower bound min_u D[x][u] + min_u D[u][y] - D[x][y]
  /// cannot beat the best so far are not scanned.
  double bestInsertion(const std::vector<int>& t, int c, int skip, double best, int* node,
                       int* pos) const {
    const int k = static_cast<int>(t.size());
    const int c0 = in_.cstart[c], c1 = in_.cstart[c + 1];
    if (k == 1) {
      const int x = t[0];
      const Cost* row = D_ + static_cast<size_t>(x) * n_;
      const Cost* col = DT_ + static_cast<size_t>(x) * n_;
      for (int u = c0; u < c1; ++u) {
        const double val = static_cast<double>(row[u]) + col[u];
        if (val < best) {
          best = val;
          *node = u;
          *pos = 1;
        }
      }
      return best;
    }
    const Cost* min_out = in_.min_out.data() + c;
    const Cost* min_in = in_.min_in.data() + c;
    for (int i = 0; i < k; ++i) {
      const int x = t[i];
      const int y = t[i + 1 == k ? 0 : i + 1];
      if (x == skip || y == skip) continue;
      const double base = noise_on_ ? noise_[i] - edge(x, y) : -edge(x, y);
      if (static_cast<double>(min_out[static_cast<size_t>(x) * m_]) +
              min_in[static_cast<size_t>(y) * m_] + base >=
          best)
        continue;
      const Cost* row = D_ + static_cast<size_t>(x) * n_;
      const Cost* col = DT_ + static_cast<size_t>(y) * n_;
      for (int u = c0; u < c1; ++u) {
        const double val = static_cast<double>(row[u]) + col[u] + base;
        if (val < best) {
          best = val;
          *node = u;
          *pos = i + 1;
        }
      }
    }
    return best;
  }

  void insertCheapest(std::vector<int>* t, int c) {
    int node = in_.cstart[c], pos = static_cast<int>(t->size());
    bestInsertion(*t, c, -1, kInf, &node, &pos);
    t->insert(t->begin() + pos, node);
  }

  /// Removes q clusters from t (heuristic h: 0 random, 1 segment, 2 worst, 3 related) and
  /// leaves their cluster ids in removed_.
  void removeClusters(std::vector<int>* t, int q, int h) {
    const int k = static_cast<int>(t->size());
    removed_.clear();
    std::fill(flags_.begin(), flags_.begin() + k, 0);
    if (q >= k) q = k - 1;
    if (q <= 0) return;
    if (h == 1) {  // segment
      const int start = static_cast<int>(rng_.below(k));
      for (int i = 0; i < q; ++i) flags_[(start + i) % k] = 1;
    } else if (h == 0) {  // random
      order_.resize(k);
      std::iota(order_.begin(), order_.end(), 0);
      for (int i = 0; i < q; ++i) {
        const int j = i + static_cast<int>(rng_.below(k - i));
        std::swap(order_[i], order_[j]);
        flags_[order_[i]] = 1;
      }
    } else {
      // Scored removal: worst (largest removal saving) or related (close to a seed node).
      keys_.resize(k);
      if (h == 2) {
        for (int i = 0; i < k; ++i) {
          const int a = (*t)[(i + k - 1) % k], v = (*t)[i], b = (*t)[(i + 1) % k];
          keys_[i] = {-(edge(a, v) + edge(v, b) - edge(a, b)), i};
        }
      } else {
        const int seed_pos = static_cast<int>(rng_.below(k));
        const int sv = (*t)[seed_pos];
        for (int i = 0; i < k; ++i) {
          const int v = (*t)[i];
          keys_[i] = {std::min(edge(sv, v), edge(v, sv)), i};
        }
        keys_[seed_pos].first = -kInf;
      }
      std::sort(keys_.begin(), keys_.end());
      // Randomised pick biased to the front (Ropke & Pisinger: index = floor(u^3 * size)).
      order_.resize(k);
      for (int i = 0; i < k; ++i) order_[i] = keys_[i].second;
      int size = k;
      for (int i = 0; i < q; ++i) {
        const double u = rng_.uniform();
        const int j = static_cast<int>(u * u * u * size);
        flags_[order_[j]] = 1;
        order_.erase(order_.begin() + j);
        --size;
      }
    }
    int w = 0;
    for (int i = 0; i < k; ++i) {
      if (flags_[i]) {
        removed_.push_back(in_.cluster_of[(*t)[i]]);
      } else {
        (*t)[w++] = (*t)[i];
      }
    }
    t->resize(w);
  }

  /// Moves each cluster (with any of its nodes) to its best place; first improvement.
  bool reinsertPass(std::vector<int>* t) {
    const int k = static_cast<int>(t->size());
    if (k < 3) return false;
    bool improved = false;
    for (int pass_pos = 0; pass_pos < k; ++pass_pos) {
      const int p = pass_pos;
      const int v = (*t)[p];
      const int a = (*t)[(p + k - 1) % k], b = (*t)[(p + 1) % k];
      const double gain = edge(a, v) + edge(v, b) - edge(a, b);
      const int c = in_.cluster_of[v];
      // Start with the slot v leaves (between a and b), then look for a better edge.
      int node = v, pos = -1;
      double ins = kInf;
      {
        const double base = -edge(a, b);
        const Cost* row = D_ + static_cast<size_t>(a) * n_;
        const Cost* col = DT_ + static_cast<size_t>(b) * n_;
        for (int u = in_.cstart[c]; u < in_.cstart[c + 1]; ++u) {
          const double val = static_cast<double>(row[u]) + col[u] + base;
          if (val < ins) {
            ins = val;
            node = u;
          }
        }
      }
      ins = bestInsertion(*t, c, v, ins, &node, &pos);
      if (ins < gain - in_.eps) {
        if (pos < 0) {
          (*t)[p] = node;
        } else {
          // Insert before index pos of the current vector, then erase the old entry.
          if (pos <= p) {
            t->insert(t->begin() + pos, node);
            t->erase(t->begin() + p + 1);
          } else {
            t->insert(t->begin() + pos, node);
            t->erase(t->begin() + p);
          }
        }
        improved = true;
      }
    }
    return improved;
  }

  /// Or-opt: moves a segment of 2 or 3 consecutive clusters (nodes and direction kept, so it
  /// suits asymmetric costs) between two other neighbours. First improvement.
  bool orOpt(std::vector<int>* tp) {
    std::vector<int>& t = *tp;
    const int k = static_cast<int>(t.size());
    bool improved = false;
    for (int len = 2; len <= 3; ++len) {
      if (k < len + 3) break;
      for (int i = 0; i + len <= k; ++i) {
        const int s0 = t[i], s1 = t[i + len - 1];
        const int p = t[(i + k - 1) % k], nx = t[(i + len) % k];
        const double gain = edge(p, s0) + edge(s1, nx) - edge(p, nx);
        const Cost* row_s1 = D_ + static_cast<size_t>(s1) * n_;
        const Cost* col_s0 = DT_ + static_cast<size_t>(s0) * n_;
        int best_j = -1;
        double best = gain - in_.eps;
        // Target edges (t[j-1], t[j]) outside the segment and not (p, s0) / (s1, nx).
        for (int j = 0; j < k; ++j) {
          if (j >= i && j <= i + len) continue;
          if (i == 0 && j == 0) continue;        // (t[k-1], t[0]) = (p, s0)
          if (i + len == k && j == 0) continue;  // (t[k-1], t[0]) = (s1, nx)
          const int x = t[(j + k - 1) % k], y = t[j];
          const double add = static_cast<double>(col_s0[x]) + row_s1[y] - edge(x, y);
          if (add < best) {
            best = add;
            best_j = j == 0 ? k : j;
          }
        }
        if (best_j >= 0) {
          if (best_j > i + len) {
            std::rotate(t.begin() + i, t.begin() + i + len, t.begin() + best_j);
          } else {
            std::rotate(t.begin() + best_j, t.begin() + i, t.begin() + i + len);
          }
          improved = true;
        }
      }
    }
    return improved;
  }

  /// 2-opt on the cluster order with the current nodes (segment reversal; asymmetric costs
  /// handled with prefix sums of the forward and backward edge costs). First improvement.
  bool twoOpt(std::vector<int>* tp) {
    std::vector<int>& t = *tp;
    const int k = static_cast<int>(t.size());
    if (k < 4) return false;
    bool improved = false;
    bool again = true;
    int guard = 0;
    while (again && guard++ < 1000) {
      again = false;
      if (!in_.symmetric) {
        fw_[0] = bw_[0] = 0.0;
        for (int i = 0; i + 1 < k; ++i) {
          fw_[i + 1] = fw_[i] + edge(t[i], t[i + 1]);
          bw_[i + 1] = bw_[i] + edge(t[i + 1], t[i]);
        }
      }
      for (int i = 0; i + 2 < k && !again; ++i) {
        const int ti = t[i], ti1 = t[i + 1];
        const double d_i = edge(ti, ti1);
        const Cost* row_i = D_ + static_cast<size_t>(ti) * n_;
        for (int j = i + 2; j < k; ++j) {
          if (i == 0 && j == k - 1) break;
          const int tj = t[j], tj1 = t[j + 1 == k ? 0 : j + 1];
          double delta = row_i[tj] + edge(ti1, tj1) - d_i - edge(tj, tj1);
          if (!in_.symmetric) delta += (bw_[j] - bw_[i + 1]) - (fw_[j] - fw_[i + 1]);
          if (delta < -in_.eps) {
            std::reverse(t.begin() + i + 1, t.begin() + j + 1);
            improved = again = true;
            break;
          }
        }
      }
    }
    return improved;
  }

  const Internal& in_;
  const GtspSolver::Config& cfg_;
  const int n_, m_;
  const Cost* D_;
  const Cost* DT_;
  Rng rng_;
  std::vector<int> removed_, order_;
  std::vector<char> flags_;
  std::vector<std::pair<double, int>> keys_;
  std::vector<double> fw_, bw_, dp_prev_, dp_cur_, noise_;
  bool noise_on_ = false;
  std::vector<int> dp_pred_, dp_tour_, dp_best_;
};

/// Converts an internal cycle to the problem's tour (rotation, depot -> start/end nodes).
std::vector<int> toProblemTour(const GtspProblem& p, const Internal& in,
                               const std::vector<int>& cyc) {
  std::vector<int> out;
  const int k = static_cast<int>(cyc.size());
  int r = 0;
  for (int i = 0; i < k; ++i)
    if (in.cluster_of[cyc[i]] == 0) r = i;
  if (in.has_depot) out.push_back(p.start_node);
  for (int i = 0; i < k; ++i) {
    const int v = cyc[(r + i) % k];
    if (in.orig[v] >= 0) out.push_back(in.orig[v]);
  }
  if (in.has_depot && p.end_node >= 0 && p.end_node != p.start_node) out.push_back(p.end_node);
  return out;
}

}  // namespace

double GtspProblem::cost(int from, int to) const {
  if (cost_function) return cost_function(from, to);
  return cost_matrix[static_cast<size_t>(from) * num_nodes + to];
}

bool GtspProblem::isValid(std::string* why) const {
  if (num_nodes < 0) return common::invalid(why, "num_nodes must be >= 0");
  if (!cost_function &&
      cost_matrix.size() != static_cast<size_t>(num_nodes) * static_cast<size_t>(num_nodes))
    return common::invalid(why, "cost_matrix has " + std::to_string(cost_matrix.size()) +
                                    " entries; expected num_nodes^2 = " +
                                    std::to_string(static_cast<size_t>(num_nodes) * num_nodes) +
                                    " (or set cost_function)");
  if (start_node >= num_nodes) return common::invalid(why, "start_node out of range");
  if (end_node >= num_nodes) return common::invalid(why, "end_node out of range");
  if (end_node >= 0 && start_node < 0) return common::invalid(why, "end_node needs a start_node");
  if (start_node < 0 && clusters.empty())
    return common::invalid(why, "a closed tour needs at least one cluster");
  std::vector<int> owner(num_nodes, -1);
  for (size_t c = 0; c < clusters.size(); ++c) {
    if (clusters[c].empty())
      return common::invalid(why, "cluster " + std::to_string(c) + " is empty");
    for (int v : clusters[c]) {
      if (v < 0 || v >= num_nodes)
        return common::invalid(why, "cluster " + std::to_string(c) + " has node " +
                                        std::to_string(v) + " outside [0, num_nodes)");
      if (owner[v] >= 0)
        return common::invalid(why, "node " + std::to_string(v) + " is in clusters " +
                                        std::to_string(owner[v]) + " and " + std::to_string(c) +
                                        "; clusters must be disjoint");
      owner[v] = static_cast<int>(c);
    }
  }
  return true;
}

const char* toString(GtspStatus status) {
  switch (status) {
    case GtspStatus::kTargetReached:
      return "target_reached";
    case GtspStatus::kDeadline:
      return "deadline";
    case GtspStatus::kIterationLimit:
      return "iteration_limit";
    case GtspStatus::kExact:
      return "exact";
    case GtspStatus::kInfeasible:
      return "infeasible";
    case GtspStatus::kInvalidProblem:
      return "invalid_problem";
    case GtspStatus::kInvalidConfig:
      return "invalid_config";
  }
  return "unknown";
}

bool GtspSolver::Config::isValid(std::string* why) const {
  if (max_iterations < 0) return common::invalid(why, "max_iterations must be >= 0 (0: no limit)");
  if (std::isnan(target_cost)) return common::invalid(why, "target_cost must not be NaN");
  if (!(max_removal_fraction > 0.0 && max_removal_fraction <= 1.0))
    return common::invalid(why, "max_removal_fraction must be in (0, 1]");
  if (max_removal < 1) return common::invalid(why, "max_removal must be >= 1");
  if (!(initial_temperature_fraction >= 0.0 && std::isfinite(initial_temperature_fraction)))
    return common::invalid(why, "initial_temperature_fraction must be finite and >= 0");
  if (!(final_temperature_ratio > 0.0 && final_temperature_ratio <= 1.0))
    return common::invalid(why, "final_temperature_ratio must be in (0, 1]");
  if (trial_iterations_per_cluster < 1)
    return common::invalid(why, "trial_iterations_per_cluster must be >= 1");
  if (!(insertion_noise >= 0.0) || !std::isfinite(insertion_noise))
    return common::invalid(why, "insertion_noise must be finite and >= 0");
  if (min_trial_iterations < 1) return common::invalid(why, "min_trial_iterations must be >= 1");
  if (cold_restart_period < 0)
    return common::invalid(why, "cold_restart_period must be >= 0 (0: never)");
  if (max_nodes < 1) return common::invalid(why, "max_nodes must be >= 1");
  if (exact_max_clusters < 0 || exact_max_clusters > 9)
    return common::invalid(why, "exact_max_clusters must be in [0, 9]");
  return true;
}

std::size_t GtspSolver::retainedScratchBytes() { return scratchBytes(threadScratch()); }

GtspResult GtspSolver::solveFor(const GtspProblem& problem, double budget_s, uint64_t seed) const {
  const auto now = Clock::now();
  const auto budget =
      std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(budget_s));
  return solve(problem, now + budget, seed);
}

GtspResult GtspSolver::solve(const GtspProblem& problem, Clock::time_point deadline,
                             uint64_t seed) const {
  const auto t0 = Clock::now();
  GtspResult res;
  std::string why;
  if (!config_.isValid(&why)) {
    res.status = GtspStatus::kInvalidConfig;
    res.message = why;
    return res;
  }
  if (config_.max_iterations == 0 && deadline == Clock::time_point::max() &&
      config_.target_cost == -kInf) {
    res.status = GtspStatus::kInvalidConfig;
    res.message = "no stopping rule: set a finite deadline, max_iterations or target_cost";
    return res;
  }
  if (!problem.isValid(&why)) {
    res.status = GtspStatus::kInvalidProblem;
    res.message = why;
    return res;
  }
  // Reused per thread so repeated solves do not fault in fresh pages for the matrices; a
  // solve that needs more than kMaxRetainedScratchBytes releases them when it returns.
  Internal& in = threadScratch();
  const ScratchBound bound{&in};
  if (!buildInternal(problem, config_.max_nodes, &in, &why)) {
    res.status = GtspStatus::kInvalidProblem;
    res.message = why;
    return res;
  }
  auto finish = [&](const std::vector<int>& cyc, GtspStatus status, Clock::time_point t_best) {
    res.tour = toProblemTour(problem, in, cyc);
    res.cost = tourCost(problem, res.tour);
    res.status = status;
    if (!std::isfinite(res.cost)) {
      res.status = GtspStatus::kInfeasible;
      res.message = "no tour without a forbidden (+inf) edge was found";
    }
    const auto t1 = Clock::now();
    res.time_s = secondsBetween(t0, t1);
    res.time_to_best_s = secondsBetween(t0, t_best);
    return res;
  };

  Search search(in, config_, seed);
  const int m = in.m;
  if (m <= 2) {
    // One cluster: any node (cost 0); two: the best pair, found by the shortest-path step.
    std::vector<int> cyc;
    for (int c = 0; c < m; ++c) cyc.push_back(in.cstart[c]);
    search.clusterOptimize(&cyc);
    return finish(cyc, GtspStatus::kExact, Clock::now());
  }
  if (m <= config_.exact_max_clusters) {
    // Enumerate every order of clusters 1..m-1 with the exact node choice for each.
    std::vector<int> perm(m - 1);
    std::iota(perm.begin(), perm.end(), 1);
    std::vector<int> best_cyc, cyc(m);
    double best = kInf;
    do {
      cyc[0] = in.cstart[0];
      for (int i = 1; i < m; ++i) cyc[i] = in.cstart[perm[i - 1]];
      search.clusterOptimize(&cyc);
      const double c = search.cycleCost(cyc);
      if (c < best) {
        best = c;
        best_cyc = cyc;
      }
    } while (std::next_permutation(perm.begin(), perm.end()));
    return finish(best_cyc, GtspStatus::kExact, Clock::now());
  }

  // Large-neighbourhood search with simulated-annealing acceptance and warm/cold trials.
  const int q_max =
      std::max(2, std::min({config_.max_removal, m - 1,
                            static_cast<int>(std::lround(config_.max_removal_fraction * m))}));
  const int64_t trial_len = std::max<int64_t>(
      config_.min_trial_iterations, static_cast<int64_t>(config_.trial_iterations_per_cluster) * m);
  Rng& rng = search.rng();
  std::vector<int> cur, cand, best;
  search.construct(&cur);
  double cur_cost = search.localSearch(&cur);
  best = cur;
  double best_cost = cur_cost;
  Clock::time_point t_best = Clock::now();
  int64_t it = 0;
  res.improvements.push_back({secondsBetween(t0, t_best), it, best_cost});
  GtspStatus status = GtspStatus::kDeadline;
  auto stop = [&]() -> bool {
    if (best_cost <= config_.target_cost) {
      status = GtspStatus::kTargetReached;
      return true;
    }
    if (config_.max_iterations > 0 && it >= config_.max_iterations) {
      status = GtspStatus::kIterationLimit;
      return true;
    }
    if (Clock::now() >= deadline) {
      status = GtspStatus::kDeadline;
      return true;
    }
    return false;
  };
  const double log_ratio = std::log(config_.final_temperature_ratio);
  for (int64_t trial = 0; !stop(); ++trial) {
    if (trial > 0) {
      const bool cold = config_.cold_restart_period > 0 && trial % config_.cold_restart_period == 0;
      if (cold) {
        search.construct(&cur);
        cur_cost = search.localSearch(&cur);
      } else {
        cur = best;
        cur_cost = best_cost;
      }
    }
    double mean_edge = 0.0;
    for (int i = 0; i < m; ++i) mean_edge += std::fabs(search.edge(best[i], best[(i + 1) % m]));
    mean_edge = std::max(mean_edge / m, in.eps);
    const double t_start = config_.initial_temperature_fraction * mean_edge;
    for (int64_t k = 0; k < trial_len; ++k) {
      if (stop()) break;
      ++it;
      cand = cur;
      const int q = 1 + static_cast<int>(rng.below(q_max));
      const int h = static_cast<int>(rng.below(kNumDestroyOperators));
      const double noise = rng.below(2) ? config_.insertion_noise * mean_edge * rng.uniform() : 0.0;
      search.destroyRepair(&cand, q, h, noise);
      const double cand_cost = search.localSearch(&cand);
      const double temp = t_start * std::exp(log_ratio * static_cast<double>(k) / trial_len);
      const double u = rng.uniform();
      const bool accept = cand_cost < cur_cost - in.eps ||
                          (temp > 0.0 && u < std::exp(-(cand_cost - cur_cost) / temp));
      if (accept) {
        cur.swap(cand);
        cur_cost = cand_cost;
        if (cur_cost < best_cost - in.eps) {
          best = cur;
          best_cost = cur_cost;
          t_best = Clock::now();
          res.improvements.push_back({secondsBetween(t0, t_best), it, best_cost});
        }
      }
    }
  }
  res.iterations = it;
  return finish(best, status, t_best);
}

double tourCost(const GtspProblem& p, const std::vector<int>& tour) {
  const int k = static_cast<int>(tour.size());
  if (k < 2) return 0.0;
  double c = 0.0;
  for (int i = 0; i + 1 < k; ++i) c += p.cost(tour[i], tour[i + 1]);
  const bool closed = p.start_node < 0 || p.start_node == p.end_node;
  if (closed) c += p.cost(tour[k - 1], tour[0]);
  return c;
}

bool isValidTour(const GtspProblem& p, const std::vector<int>& tour, std::string* why) {
  auto fail = [&](const std::string& msg) {
    if (why) *why = msg;
    return false;
  };
  std::vector<int> owner(p.num_nodes, -1);
  for (size_t c = 0; c < p.clusters.size(); ++c)
    for (int v : p.clusters[c]) owner[v] = static_cast<int>(c);
  std::vector<int> visits(p.clusters.size(), 0);
  const bool open = p.start_node >= 0;
  const bool fixed_end = open && p.end_node >= 0 && p.end_node != p.start_node;
  if (open) {
    if (tour.empty() || tour.front() != p.start_node)
      return fail("tour does not start at start_node");
    if (fixed_end && (tour.size() < 2 || tour.back() != p.end_node))
      return fail("tour does not end at end_node");
  }
  // A cluster is covered either by the start / end node (both may lie in the same one) or
  // by exactly one other tour node.
  std::vector<char> by_endpoint(p.clusters.size(), 0);
  for (size_t i = 0; i < tour.size(); ++i) {
    const int v = tour[i];
    if (v < 0 || v >= p.num_nodes) return fail("node index out of range");
    const bool endpoint = open && ((i == 0) || (fixed_end && i + 1 == tour.size()));
    if (owner[v] < 0) {
      if (!endpoint) return fail("node " + std::to_string(v) + " is in no cluster");
      continue;
    }
    if (endpoint) {
      by_endpoint[owner[v]] = 1;
    } else {
      ++visits[owner[v]];
    }
  }
  for (size_t c = 0; c < visits.size(); ++c) {
    const int total = visits[c] + (by_endpoint[c] ? 1 : 0);
    if (total != 1)
      return fail("cluster " + std::to_string(c) + " visited " + std::to_string(total) + " times");
  }
  return true;
}

}  // namespace planning
}  // namespace active_mvs
