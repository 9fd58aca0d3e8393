#include "active_mvs/eval/metrics.h"

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <random>
#include <sstream>

#include <Eigen/Geometry>

#include "active_mvs/common/validation.h"
#include "active_mvs/eval/surface_distance.h"

namespace active_mvs {
namespace eval {

bool EvalConfig::isValid(std::string* why) const {
  std::ostringstream err;
  if (thresholds_m.empty())
    err << "thresholds_m must not be empty";
  else if (!std::all_of(thresholds_m.begin(), thresholds_m.end(),
                        [](double t) { return t > 0.0 && std::isfinite(t); }))
    err << "thresholds_m must be finite and > 0";
  else if (!(cell_m > 0.0 && std::isfinite(cell_m)))
    err << "cell_m must be > 0";
  else if (!(max_distance_m > 0.0 && std::isfinite(max_distance_m)))
    err << "max_distance_m must be > 0";
  else if (!(model_sample_spacing_m >= 0.0 && std::isfinite(model_sample_spacing_m)))
    err << "model_sample_spacing_m must be >= 0";
  else if (!std::isfinite(crop_margin_m) || !(ground_band_m >= 0.0 && std::isfinite(ground_band_m)))
    err << "crop_margin_m must be finite and ground_band_m >= 0";
  else if (num_threads < 1 || num_threads > 64)
    err << "num_threads must be in [1, 64]";
  else if (!(progress_interval_s > 0.0 && std::isfinite(progress_interval_s)))
    err << "progress_interval_s must be > 0";
  if (err.tellp() == 0) return true;
  return common::invalid(why, err.str());
}

std::vector<Eigen::Vector3f> sampleMesh(const common::PlyData& mesh, double spacing_m) {
  std::vector<Eigen::Vector3f> out = mesh.positions;
  if (!(spacing_m > 0.0)) return out;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  const double per_m2 = 1.0 / (spacing_m * spacing_m);
  for (const auto& t : mesh.triangles) {
    const Eigen::Vector3d a = mesh.positions[t[0]].cast<double>();
    const Eigen::Vector3d b = mesh.positions[t[1]].cast<double>();
    const Eigen::Vector3d c = mesh.positions[t[2]].cast<double>();
    const double area = 0.5 * (b - a).cross(c - a).norm();
    // The expected count area / spacing^2, its fraction drawn at random.
    const double expected = area * per_m2;
    int n = static_cast<int>(expected);
    if (u01(rng) < expected - n) ++n;
    for (int i = 0; i < n; ++i) {
      double s = u01(rng), r = u01(rng);
      if (s + r > 1.0) {
        s = 1.0 - s;
        r = 1.0 - r;
      }
      out.push_back((a + s * (b - a) + r * (c - a)).cast<float>());
    }
  }
  return out;
}

bool evaluateModel(const common::PlyData& model, const common::PlyData& gt_mesh,
                   const common::PlyData& gt_points, const EvalConfig& config,
                   ModelMetrics* metrics, std::string* why) {
  auto fail = [&](const std::string& msg) {
    if (why != nullptr) *why = msg;
    return false;
  };
  std::string reason;
  if (!config.isValid(&reason)) return fail("eval config: " + reason);
  if (model.positions.empty()) return fail("the model is empty (no vertices)");
  if (gt_points.positions.empty()) return fail("the ground-truth sample is empty");
  if (gt_mesh.positions.empty() && gt_mesh.triangles.empty() && gt_points.positions.empty())
    return fail("no ground-truth surface");

  const bool model_is_mesh = !model.triangles.empty();
  const std::vector<Eigen::Vector3f> model_points =
      model_is_mesh ? sampleMesh(model, config.model_sample_spacing_m) : model.positions;
  const SurfaceDistance to_model =
      model_is_mesh ? SurfaceDistance::fromMesh(model.positions, model.triangles, config.cell_m)
                    : SurfaceDistance::fromPoints(model.positions, config.cell_m);
  const SurfaceDistance to_truth =
      !gt_mesh.triangles.empty()
          ? SurfaceDistance::fromMesh(gt_mesh.positions, gt_mesh.triangles, config.cell_m)
          : SurfaceDistance::fromPoints(gt_points.positions, config.cell_m);
  if (to_model.empty()) return fail("the model has no finite point");
  if (to_truth.empty()) return fail("the ground truth has no finite point");

  auto capped = [&](std::vector<double> d) {
    for (double& x : d) x = std::min(x, config.max_distance_m);
    return d;
  };
  auto reporter = [&](const std::string& part) {
    SurfaceDistance::Progress report;
    if (config.progress)
      report = [&config, part](std::size_t done, std::size_t total) {
        config.progress(part, done, total);
      };
    return report;
  };
  std::vector<double> acc =
      capped(to_truth.distances(model_points, config.max_distance_m, config.num_threads,
                                reporter("accuracy"), config.progress_interval_s));
  std::size_t cropped = 0;
  if (config.crop_margin_m >= 0.0) {
    Eigen::AlignedBox3f box;
    for (const Eigen::Vector3f& p :
         gt_mesh.triangles.empty() ? gt_points.positions : gt_mesh.positions)
      if (p.allFinite()) box.extend(p);
    const float ground_z = box.min().z();
    box.min().array() -= static_cast<float>(config.crop_margin_m);
    box.max().array() += static_cast<float>(config.crop_margin_m);
    std::vector<double> kept;
    kept.reserve(acc.size());
    for (std::size_t i = 0; i < acc.size(); ++i) {
      const Eigen::Vector3f& p = model_points[i];
      const bool outside = !box.contains(p);
      const bool ground = p.z() < ground_z + config.ground_band_m && acc[i] > config.ground_band_m;
      if (outside || ground) {
        ++cropped;
        continue;
      }
      kept.push_back(acc[i]);
    }
    acc.swap(kept);
  }
  if (acc.empty())
    return fail("no model point is on the target (all cropped as outside or ground)");
  const std::vector<double> comp =
      capped(to_model.distances(gt_points.positions, config.max_distance_m, config.num_threads,
                                reporter("completeness"), config.progress_interval_s));

  ModelMetrics m;
  m.model_points = acc.size();
  m.cropped_points = cropped;
  m.gt_points = comp.size();
  double sum = 0.0, sum2 = 0.0;
  for (double d : acc) {
    sum += d;
    sum2 += d * d;
  }
  m.accuracy_mean_m = sum / static_cast<double>(acc.size());
  m.accuracy_rms_m = std::sqrt(sum2 / static_cast<double>(acc.size()));
  std::vector<double> sorted = acc;
  std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
  m.accuracy_median_m = sorted[sorted.size() / 2];
  m.thresholds_m = config.thresholds_m;
  for (double t : config.thresholds_m) {
    const double recall = 100.0 *
                          std::count_if(comp.begin(), comp.end(), [t](double d) { return d < t; }) /
                          static_cast<double>(comp.size());
    const double precision =
        100.0 * std::count_if(acc.begin(), acc.end(), [t](double d) { return d < t; }) /
        static_cast<double>(acc.size());
    m.completeness_pct.push_back(recall);
    m.precision_pct.push_back(precision);
    m.fscore_pct.push_back(
        recall + precision > 0.0 ? 2.0 * recall * precision / (recall + precision) : 0.0);
  }
  *metrics = m;
  return true;
}

namespace {
std::string cm(double t_m) {
  std::ostringstream s;
  s << std::round(t_m * 1000.0) / 10.0;
  return s.str();
}
}  // namespace

std::string toJson(const ModelMetrics& m) {
  std::ostringstream s;
  s << std::setprecision(6);
  s << "{\n  \"model_points\": " << m.model_points
    << ",\n  \"cropped_points\": " << m.cropped_points << ",\n  \"gt_points\": " << m.gt_points
    << ",\n  \"accuracy_mean_m\": " << m.accuracy_mean_m
    << ",\n  \"accuracy_median_m\": " << m.accuracy_median_m
    << ",\n  \"accuracy_rms_m\": " << m.accuracy_rms_m;
  for (std::size_t i = 0; i < m.thresholds_m.size(); ++i) {
    const std::string t = cm(m.thresholds_m[i]);
    s << ",\n  \"completeness_" << t << "cm_pct\": " << m.completeness_pct[i] << ",\n  \"precision_"
      << t << "cm_pct\": " << m.precision_pct[i] << ",\n  \"fscore_" << t
      << "cm_pct\": " << m.fscore_pct[i];
  }
  s << "\n}\n";
  return s.str();
}

std::string toKeyValues(const ModelMetrics& m) {
  std::ostringstream s;
  s << std::setprecision(4) << "accuracy_mean_m=" << m.accuracy_mean_m
    << " accuracy_median_m=" << m.accuracy_median_m;
  for (std::size_t i = 0; i < m.thresholds_m.size(); ++i)
    s << " completeness_" << cm(m.thresholds_m[i]) << "cm_pct=" << m.completeness_pct[i];
  s << " model_points=" << m.model_points << " cropped_points=" << m.cropped_points
    << " gt_points=" << m.gt_points;
  return s.str();
}

}  // namespace eval
}  // namespace active_mvs
