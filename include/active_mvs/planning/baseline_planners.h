/// \file
/// The paper's explore-then-exploit baselines (PAPER.md section VI, Table I), run after an
/// initial circular scan has built a coarse model:
///  - NBV (Huang, Zou, Vaughan & Tan, "Active image-based modeling with a toy drone", ICRA
///    2018, the paper's [5]): one next best view at a time, online, from the partial model.
///    A view's score is the poorly reconstructed surface it sees (surface points of the
///    tentative Poisson surface whose surfel confidence is below a threshold, points with no
///    surfel near counting 0), each weighted by the cosine of its viewing angle and by a
///    distance band; a view must also overlap what past views saw, so that MVS has sources.
///  - Sub-Cov (Roberts, Shah, Dellaert, Hilliges & Hanrahan, "Submodular trajectory
///    optimization for aerial 3D scanning", ICCV 2017, [9]): one coverage tour on the coarse
///    model, offline. Every surface sample has a hemisphere of viewing directions cut into
///    bins; a view covers, of each sample it sees, the bins within a disc around its
///    direction to the sample; coverage is the (submodular) union. The orienteering problem
///    under a travel budget is solved with the additive approximation (marginal gains in
///    greedy order as fixed rewards) and a budgeted tour by cost-benefit insertion, its order
///    improved by the GTSP solver (singleton sets: a TSP), with a second round whose greedy
///    order starts with the first round's tour (Roberts et al. iterate the same way).
/// Both draw their candidate views from one set on horizontal planes around and above the
/// coarse model, in known free space (the Clearance of the paper's planner), and reuse its
/// camera model, visibility test and collision-free paths. No ROS.
#pragma once

#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "active_mvs/planning/target_surface.h"
#include "active_mvs/planning/view_pose.h"
#include "active_mvs/planning/view_sampling.h"
#include "active_mvs/volumetric/volumetric_map.h"

namespace active_mvs {
namespace planning {

/// A point of the coarse model's tentative surface: position, outward unit normal and the
/// confidence (mean surfel weight near it; 0 where no surfel is near).
struct ModelSample {
  Eigen::Vector3d p_W = Eigen::Vector3d::Zero();
  Eigen::Vector3d n_W = Eigen::Vector3d::UnitZ();
  double confidence = 0.0;
};

/// The surface points of `surface` (TargetSurfaceExtractor::Result::points_W and friends),
/// thinned to the first point of each cubic cell of spacing_m (deterministic); non-finite
/// points are skipped. The ground is not the structure: points below ground_top_z whose
/// normal is within 45 degrees of up are dropped (the box floor plus `ours`'s ground band;
/// the default keeps every point).
std::vector<ModelSample> modelSamples(
    const TargetSurfaceExtractor::Result& surface, double spacing_m,
    double ground_top_z = -std::numeric_limits<double>::infinity());

/// Which samples a view sees: the candidate views of a coarse model and, per view, the
/// samples seen (in the frustum, within the distance limits, at most max_incidence from the
/// normal, and no occupied or unknown voxel between: VolumetricMap::isSegmentFree to the point
/// lifted along its normal by the map's resolution, so that its own surface voxel does not
/// hide it).
class ViewCandidates {
 public:
  struct Config {
    ViewCamera camera;
    Clearance clearance;
    /// m; candidate positions on horizontal grids of this spacing ...
    double grid_spacing_m = 3.0;
    /// m; ... on planes this far apart, from the clearance's floor up to above_model_m over
    /// the highest sample (Huang et al.'s "horizontal planes above and around the model").
    double plane_spacing_m = 3.0;
    double above_model_m = 6.0;
    /// m; a sample is seen from min_distance_m to max_distance_m away (MVS depth at 0.11 m
    /// of stereo baseline and a keyframe baseline of metres: nearer than 3 m the view covers
    /// a strip, farther than 14 m the depth error grows past the 0.1 m the evaluation asks).
    /// Candidates farther than max_distance_m from every sample are not generated.
    double min_distance_m = 3.0;
    double max_distance_m = 14.0;
    /// rad; seen only at most this far from the surface normal (a grazing view gives MVS
    /// nothing; as the inspection planner's max_incidence).
    double max_incidence_rad = 70.0 * M_PI / 180.0;
    int yaw_steps = 8;         ///< headings per position (45 degrees apart)
    int min_seen_samples = 3;  ///< views seeing fewer samples are dropped
    bool isValid(std::string* why = nullptr) const;
  };

  struct View {
    ViewPose q;
    std::vector<int> samples;  ///< indices of the samples seen, increasing
  };

  explicit ViewCandidates(const Config& config);
  const Config& config() const { return config_; }

  /// The candidate views of `samples` in `map` (deterministic order: plane, row, column,
  /// heading). Positions must be Clearance::isFree. Empty when there is no sample.
  std::vector<View> generate(const volumetric::VolumetricMap& map,
                             const std::vector<ModelSample>& samples) const;

  /// The samples seen from q (as generate() decides), increasing indices.
  std::vector<int> seenFrom(const volumetric::VolumetricMap& map,
                            const std::vector<ModelSample>& samples, const ViewPose& q) const;

 private:
  /// The samples seen from position p_W (every test but the frustum's), increasing.
  std::vector<int> visibleFrom(const volumetric::VolumetricMap& map,
                               const std::vector<ModelSample>& samples,
                               const Eigen::Vector3d& p_W) const;
  Config config_;
};

/// A view is captured as a short sideways pass at its heading, centred on it: MVS needs a
/// baseline across the view, which a hover or a turn on the spot does not give (as the
/// paper's planner's look-around). The waypoints of the pass.
std::vector<ViewPose> capturePass(const ViewPose& q, double length_m);

// ------------------------------------------------------------------------------------ NBV

class NbvPlanner {
 public:
  struct Config {
    ViewCandidates::Config candidates;
    /// Samples below this confidence are poorly reconstructed (theta_thr-conf of the paper's
    /// planner, 3: about three fused depth maps).
    double confidence_threshold = 3.0;
    /// m; the distance band of full weight; outside it the weight falls linearly to 0 at the
    /// candidates' min/max distance. 5-10 m: at 752 px over 90 degrees a pixel is 7-13 mm
    /// there, and a few metres of sideways baseline give depth to a few centimetres.
    double good_min_distance_m = 5.0;
    double good_max_distance_m = 10.0;
    /// A view needs at least this share of the samples it sees already in view of a past
    /// pose (so that MVS has source images of the same surface).
    double min_overlap = 0.3;
    /// Stop when the best score is below this, m^2 of poorly reconstructed surface seen
    /// face-on in the good band (2 m^2: a patch smaller than one view's worth of work).
    double min_score_m2 = 2.0;
    /// m, rad; a candidate this close to a view already flown (and this little turned) is
    /// not chosen again: its surface did not improve from there.
    double visited_radius_m = 2.0;
    double visited_yaw_rad = 45.0 * M_PI / 180.0;
    /// m; the sample spacing (ModelSample area = spacing^2 in the score).
    double sample_spacing_m = 1.0;
    /// A poorly reconstructed sample that this many flown views saw stops counting: MVS did
    /// not converge there from such views, and more of the same would hold the planner on
    /// one patch (as `ours` gives up a frontier voxel after 3 looks). 0: never.
    int max_looks = 3;
    bool isValid(std::string* why = nullptr) const;
  };

  struct Choice {
    bool ok = false;      ///< a view scored at least min_score_m2
    std::string message;  ///< why not, or what was chosen
    ViewPose q;           ///< the next best view
    double score_m2 = 0.0;
    double overlap = 0.0;
    std::size_t candidates = 0, scored = 0;  ///< views generated, views passing overlap
    std::size_t poor_samples = 0, samples = 0;
    std::size_t exhausted = 0;  ///< poor samples seen by max_looks flown views
    double time_s = 0.0;
  };

  explicit NbvPlanner(const Config& config);
  const Config& config() const { return config_; }

  /// The score of view q: sum over the poorly reconstructed samples it sees of area x cos
  /// (viewing angle) x distance weight; samples with exhausted[i] set do not count.
  double score(const std::vector<ModelSample>& samples, const std::vector<int>& seen,
               const ViewPose& q, const std::vector<char>* exhausted = nullptr) const;

  /// The next best view on the current map and model, given the poses flown so far
  /// (past_views, for the overlap) and the views already chosen (visited).
  Choice next(const volumetric::VolumetricMap& map, const std::vector<ModelSample>& samples,
              const std::vector<ViewPose>& past_views, const std::vector<ViewPose>& visited) const;

 private:
  Config config_;
  ViewCandidates candidates_;
};

// -------------------------------------------------------------------------------- Sub-Cov

/// Roberts et al.'s coverage model: per sample, a hemisphere of viewing directions about its
/// normal cut into bins (a Fibonacci spiral, nearly equal areas); a view covers the bins
/// within disc_rad of its direction to the sample. The coverage of a set of views is the sum
/// over samples of the share of their bins covered by any view (times the sample's area).
class HemisphereCoverage {
 public:
  HemisphereCoverage(int bins, double disc_rad);
  int bins() const { return static_cast<int>(dirs_.size()); }
  /// The bits of the bins covered when a sample with normal n_W is seen along dir_W (unit,
  /// from the sample toward the camera). 0 when dir_W is below the surface.
  std::uint64_t mask(const Eigen::Vector3d& n_W, const Eigen::Vector3d& dir_W) const;

 private:
  std::vector<Eigen::Vector3d> dirs_;  ///< bin centres about +z
  double cos_disc_;
};

class SubCovPlanner {
 public:
  struct Config {
    ViewCandidates::Config candidates;
    MotionLimits motion;
    /// s; the travel budget of the coverage tour (captures included): tuned per scene, as
    /// the paper did (docs/mission.md records the tuning).
    double budget_s = 900.0;
    int bins = 32;  ///< viewing-direction bins per sample (at most 64)
    /// rad; a view covers the bins within this of its direction (Roberts et al.'s disc).
    double disc_rad = 25.0 * M_PI / 180.0;
    /// m; length of each view's capture pass (capturePass), flown at max_speed: part of the
    /// budget.
    double capture_length_m = 2.0;
    /// Views with a marginal gain below this share of the best one's are left out of the
    /// orienteering problem (the long tail of the greedy order adds little and costs time).
    double min_gain_share = 0.02;
    int max_views = 400;  ///< at most this many views enter the orienteering problem
    int rounds = 2;       ///< additive-approximation rounds (1: the plain greedy order)
    int gtsp_iterations = 200;
    double sample_spacing_m = 1.0;  ///< ModelSample area = spacing^2
    std::uint64_t seed = 1;
    bool isValid(std::string* why = nullptr) const;
  };

  struct Tour {
    bool ok = false;
    std::string message;
    std::vector<ViewPose> views;     ///< in flying order, from the start
    double cost_s = 0.0;             ///< straight-line travel + captures, <= budget_s
    double coverage_m2 = 0.0;        ///< the coverage function of the chosen views
    double total_coverage_m2 = 0.0;  ///< of all candidate views together (the most there is)
    std::size_t candidates = 0, rewarded = 0;
    double time_s = 0.0;
  };

  explicit SubCovPlanner(const Config& config);
  const Config& config() const { return config_; }

  /// The coverage tour from `start` on the coarse map and model.
  Tour plan(const volumetric::VolumetricMap& map, const std::vector<ModelSample>& samples,
            const ViewPose& start) const;

  // The parts, for tests: ------------------------------------------------------------
  /// Per view, its (sample, bin mask) pairs.
  using Footprint = std::vector<std::pair<int, std::uint64_t>>;
  std::vector<Footprint> footprints(const std::vector<ModelSample>& samples,
                                    const std::vector<ViewCandidates::View>& views) const;
  /// The coverage of the views `chosen` (indices into footprints), m^2.
  double coverage(const std::vector<ModelSample>& samples, const std::vector<Footprint>& fp,
                  const std::vector<int>& chosen) const;
  /// Greedy order over fp starting with `first` (kept in its order), then by largest
  /// marginal gain (lazy evaluation); *gains the marginal gain of each at its turn, m^2.
  std::vector<int> greedyOrder(const std::vector<ModelSample>& samples,
                               const std::vector<Footprint>& fp, const std::vector<int>& first,
                               std::vector<double>* gains) const;
  /// The orienteering problem with additive rewards: a tour from start through a subset of
  /// the views (indices into views) whose straight-line travel time plus a capture each is
  /// <= budget_s, by cost-benefit insertion alternating with GTSP re-ordering.
  std::vector<int> budgetedTour(const ViewPose& start, const std::vector<ViewPose>& views,
                                const std::vector<double>& rewards, double* cost_s) const;
  /// Travel time of start -> views[order...] plus one capture per view, s.
  double tourCost(const ViewPose& start, const std::vector<ViewPose>& views,
                  const std::vector<int>& order) const;

 private:
  Config config_;
  ViewCandidates candidates_;
  HemisphereCoverage hemisphere_;
};

}  // namespace planning
}  // namespace active_mvs
