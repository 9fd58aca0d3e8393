/// \file
/// The reconstruction metrics of the paper (DESIGN.md, Metrics): accuracy, the mean
/// distance from the reconstructed model to the ground-truth surface, and completeness, the
/// share of ground-truth surface points within a threshold of the reconstruction; plus the
/// precision / recall / F-score per threshold of Tanks and Temples (Knapitsch et al. 2017).
#pragma once

#include <cstddef>
#include <functional>
#include <string>
#include <vector>

#include "active_mvs/common/ply.h"

namespace active_mvs {
namespace eval {

struct EvalConfig {
  std::vector<double> thresholds_m{0.05, 0.10, 0.15};  ///< completeness thresholds (paper)
  /// Not used any more (the distance queries search a bounding-volume hierarchy, which needs
  /// no cell size); kept so that callers that set it compile.
  double cell_m = 0.2;
  double max_distance_m = 10.0;  ///< distances are searched up to this; farther = this value
  /// > 0: a model mesh is sampled by area at this spacing for the accuracy (its vertices
  /// are used as they are when 0 or when the model has no triangles).
  double model_sample_spacing_m = 0.0;
  int num_threads = 2;
  /// The model is cropped to the target before the accuracy (as benchmarks crop to a
  /// bounding volume): points farther than crop_margin_m outside the ground truth's box are
  /// dropped, and so are points of the ground (below its height + ground_band_m and farther
  /// than ground_band_m from the truth; the ground height is the truth's lowest point).
  /// crop_margin_m < 0: no cropping.
  double crop_margin_m = 2.0;
  double ground_band_m = 0.15;
  /// If set, called from the calling thread about every progress_interval_s while the
  /// distances are searched, and at the end of each part: the part ("accuracy": model points
  /// to the truth, "completeness": truth samples to the model), points done, of total.
  std::function<void(const std::string& part, std::size_t done, std::size_t total)> progress;
  double progress_interval_s = 5.0;
  bool isValid(std::string* why = nullptr) const;
};

struct ModelMetrics {
  std::size_t model_points = 0;    ///< points of the model the accuracy is computed over
  std::size_t cropped_points = 0;  ///< model points dropped as outside the target or ground
  std::size_t gt_points = 0;
  double accuracy_mean_m = 0.0;  ///< mean model -> ground truth distance (the paper's accuracy)
  double accuracy_median_m = 0.0;
  double accuracy_rms_m = 0.0;
  std::vector<double> thresholds_m;
  std::vector<double> completeness_pct;  ///< ground truth within threshold of the model (recall)
  std::vector<double> precision_pct;     ///< model within threshold of the ground truth
  std::vector<double> fscore_pct;
};

/// Samples a mesh uniformly by area, about one point per spacing^2 (deterministic), plus
/// its vertices.
std::vector<Eigen::Vector3f> sampleMesh(const common::PlyData& mesh, double spacing_m);

/// Metrics of `model` (points, or a mesh: distances then go to its triangles) against the
/// ground truth: the target surface mesh `gt_mesh` (accuracy is measured to its triangles;
/// to gt_points if it has none) and the dense sample `gt_points` (completeness). False (and
/// why) for an empty model or ground truth or a bad config.
bool evaluateModel(const common::PlyData& model, const common::PlyData& gt_mesh,
                   const common::PlyData& gt_points, const EvalConfig& config,
                   ModelMetrics* metrics, std::string* why);

/// The metrics as one JSON object (completeness keyed by threshold in cm: "completeness_10cm_pct").
std::string toJson(const ModelMetrics& m);

/// The metrics as `key=value` pairs for a bench line.
std::string toKeyValues(const ModelMetrics& m);

}  // namespace eval
}  // namespace active_mvs
