/// \file
/// Target surface extraction, PAPER.md section V.B (Algorithm 1, line 7,
/// GetTargetSurfPoints): the tentative surface F-bar of the surfel model F by screened
/// Poisson reconstruction (eval::PoissonMesher), sampled to surface points X with normals,
/// grouped into patches X_i by Euclidean clustering, each scored by the mean weight of the
/// surfels around its points; the patches below theta_thr-conf are the targets X-bar_target
/// that the local inspection planner (V.C) looks at.
///
/// Made fast (<= 3 s for the 2.6 M surfels of the final church model on one core; figures in
/// docs/planner.md, "Target surfaces (part 2, V.B)"):
///  - the surfels are averaged on a voxel grid (Config::downsample_voxel_m, 0.3 m; one
///    average per voxel and facing direction, so the two sides of a thin wall stay apart)
///    before Poisson: ~2.6 M surfels become ~0.2 M oriented points;
///  - the Poisson octree depth follows the extent of the data: the smallest depth whose finest
///    cell is <= Config::poisson_cell_m (0.5 m), capped at Config::max_poisson_depth (8)
///    instead of the evaluation's fixed 9. A 160 m wide church scene gets depth 8 (0.69 m
///    cells), a 20 m wall depth 6 (0.34 m). The planner needs patches of 1-2 m, which a
///    0.5-0.7 m cell still resolves; a hole of 1 m spans two cells and is closed;
///  - the mesh is sampled on a grid of Config::sample_spacing_m (0.25 m) rather than per
///    triangle, and all neighbour queries go through hash grids (no k-d tree).
///
/// Where this differs from the paper (which gives no detail): a patch is grown from a seed
/// point over neighbours at most 1.5 sample spacings apart, and only over points (a) within
/// Config::cluster_radius_m of the seed, (b) whose normal is within
/// Config::cluster_normal_deg of the seed's, and (c) on the same side of the threshold (a
/// point's own confidence below theta_thr-conf or not). Without (a) a whole connected
/// building is one cluster, without (b) one patch wraps round a corner and its mean normal
/// points nowhere, and without (c) a 1 m hole in a well-seen 2 m patch is averaged away
/// (a quarter of zeros among weights of 30). Afterwards the points farther than
/// cluster_radius_m from the patch mean are returned to the pool, so
/// TargetSurface::radius_m <= cluster_radius_m always.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "active_mvs/surfel/surfel.h"

namespace active_mvs {
namespace planning {

/// One cluster X_i of the tentative surface (PAPER.md V.B). World frame, metres.
struct TargetSurface {
  Eigen::Vector3d mean_W = Eigen::Vector3d::Zero();  ///< x-bar_i, mean of the cluster's points
  /// Unit mean normal, pointing out of the surface (toward free space, the side the surfels
  /// were seen from).
  Eigen::Vector3d normal_W = Eigen::Vector3d::UnitZ();
  /// Mean over the cluster's points of the mean weight of the surfels within
  /// Config::neighbour_radius_m of the point (a point with no surfel near counts 0).
  double confidence = 0.0;
  std::size_t points = 0;  ///< |X_i|
  double radius_m = 0.0;   ///< max distance of a cluster point from mean_W
};

/// Extracts the target surfaces of a surfel model (PAPER.md V.B). Stateless after
/// construction; extract() is const, but two extract() calls must not run at once: PCL's
/// Poisson, inside, is not thread-safe.
class TargetSurfaceExtractor {
 public:
  static constexpr double kUnbounded = 1e30;  ///< m; a box face this far out is no face

  struct Config {
    // --- Region ---
    /// World frame, m: the exploration box. Only surfels within it (and 1 m beyond, so the
    /// surface at its faces is shaped by the data there) are used, and only surface points
    /// inside it are kept: the planner cannot inspect what lies outside, and the church's
    /// ground reaches 80 m out, 6 times the box's area, which Poisson would pay for. The
    /// default (infinite) uses everything.
    Eigen::Vector3d box_min_W = Eigen::Vector3d::Constant(-kUnbounded);
    Eigen::Vector3d box_max_W = Eigen::Vector3d::Constant(kUnbounded);
    // --- Tentative surface (screened Poisson) ---
    /// m; surfels are averaged per voxel of this edge (and facing direction) before Poisson.
    /// 0.3 m: over half a Poisson cell, so each cell still gets several points, while the
    /// church's 2.6 M surfels become ~0.2 M points, which is what makes Poisson fast.
    double downsample_voxel_m = 0.3;
    /// m; the Poisson octree depth is the smallest whose finest cell (extent * 1.1 / 2^depth)
    /// is <= this. 0.5 m: a 1-2 m patch spans 2-4 cells and a 1 m hole is closed.
    double poisson_cell_m = 0.5;
    /// Octree depth cap (5-12); bounds the time on large scenes. 7: the church's box gets
    /// 0.5 m cells, and Poisson's time (PCL's, ~4 us per octree node) stays ~2 s.
    int max_poisson_depth = 7;
    /// The data are meshed in this many slabs along the longest horizontal axis (each with
    /// an overlap of trim_distance_m + 2 cells, its triangles used only in its own slab),
    /// one after another: PCL's Poisson is not thread-safe (two at once crash in its solver's
    /// static allocator). 1: one mesh; more bounds the memory of a huge model, at the cost of
    /// a seam of averaged triangles.
    int poisson_tiles = 1;
    /// Screening weight of the input points (as eval's 4: follow the data, not a smooth blob).
    double poisson_point_weight = 4.0;
    /// Minimum points per octree node (>= 1); 1.5, as eval's: robust to noise of one surfel.
    double poisson_samples_per_node = 1.5;
    /// m; mesh farther than this from every averaged surfel is removed (Poisson also closes
    /// the surface round the whole scene). 0.75 m: a hole up to 1.5 m across stays closed
    /// (and is a target, as the paper wants); a larger one keeps a 0.75 m rim of closed
    /// surface, which is a target too. Must be > 0.
    double trim_distance_m = 0.75;
    // --- Surface points X ---
    /// m; the mesh vertices are averaged on a grid of this edge into the surface points.
    /// 0.25 m: 16 points per m^2, enough for 1-2 m patches; finer only costs time.
    double sample_spacing_m = 0.25;
    /// m; the surfels within this distance of a surface point give its confidence (mean
    /// weight) and its outward normal (their mean normal). 0.25 m, the sample spacing: each
    /// point sees the surfels of its own sample cell, the hole's points see none.
    double neighbour_radius_m = 0.25;
    // --- Clusters X_i ---
    /// m; a cluster is at most this far from its mean (so at most 2x across). 1 m: the
    /// planner inspects patches of about 2 m, the footprint of one view at working distance.
    double cluster_radius_m = 1.0;
    /// deg; a point joins a cluster only if its normal is within this of the seed's, so a
    /// patch is one facing side (a box's faces at 90 deg are separate patches).
    double cluster_normal_deg = 45.0;
    /// Clusters with fewer points are dropped (slivers of the trimmed border). 4: a
    /// 0.5 m x 0.5 m patch at 0.25 m spacing.
    int min_cluster_points = 4;
    /// theta_thr-conf; a cluster whose confidence is below this is a target. 3.0: the weight
    /// of about three fused depth maps (each adds sigma_max - sigma, ~0.8-1.0; config/
    /// surfel.yaml), the fewest from which MVS depth is trusted; the surfel cap is 30.
    double confidence_threshold = 3.0;
    /// Fewer valid (finite, weight >= 0) surfels in the box than this: no surface (ok false).
    /// 50: below that Poisson has nothing to close and the clusters are noise.
    int min_surfels = 50;

    /// True if every field is in range; otherwise false with the field's name in *why
    /// (why may be null).
    bool isValid(std::string* why = nullptr) const;
  };

  struct Result {
    /// False: no surface, and why in message (fewer than min_surfels valid surfels, a
    /// Poisson failure, nothing left after trimming, ...). True: clusters may still be empty.
    bool ok = false;
    std::string message;
    std::vector<TargetSurface> clusters;  ///< all clusters, in a deterministic order
    /// Indices into clusters with confidence < Config::confidence_threshold, lowest
    /// confidence first (ties: lower index first).
    std::vector<int> targets;
    std::size_t surfels_in = 0;      ///< input size
    std::size_t surfels_valid = 0;   ///< finite surfels with weight >= 0 (the rest skipped)
    std::size_t surfels_used = 0;    ///< averaged oriented points given to Poisson
    std::size_t mesh_vertices = 0;   ///< vertices of the trimmed Poisson mesh
    std::size_t surface_points = 0;  ///< |X|
    int poisson_depth = 0;           ///< the octree depth used
    /// The surface points X (world frame, outward unit normals) and each point's own
    /// confidence and cluster index (-1: in no kept cluster); for inspection and tests.
    std::vector<Eigen::Vector3d> points_W;
    std::vector<Eigen::Vector3d> normals_W;
    std::vector<double> point_confidence;
    std::vector<int> point_cluster;
    struct Timing {  ///< wall seconds per stage
      double downsample_s = 0, poisson_s = 0, sampling_s = 0, clustering_s = 0, confidence_s = 0,
             total_s = 0;
    } timing;
  };

  /// Throws std::invalid_argument naming the bad field if !config.isValid().
  explicit TargetSurfaceExtractor(const Config& config);

  /// Runs V.B on the surfels (world frame). Never throws on bad input: non-finite surfels
  /// and negative weights are skipped, too few surfels or a failed reconstruction give
  /// ok = false with a message. Single-threaded; deterministic for the same input.
  Result extract(const std::vector<surfel::Surfel>& surfels) const;

  const Config& config() const { return config_; }

 private:
  Config config_;
};

}  // namespace planning
}  // namespace active_mvs
