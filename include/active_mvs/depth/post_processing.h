/// \file
/// The depth post-processing of PAPER.md section IV.B: outlier removal by neighbour
/// support (Engel et al. 2013), image-guided WLS interpolation (Min et al. 2014, OpenCV
/// ximgproc fastGlobalSmootherFilter) and the piecewise-planar check (grid support
/// points, 2D Delaunay, 3D edge test, planarity f_pl of Eq. 1) that keeps the
/// interpolation only inside planar triangles. Also the surfel weights of section IV.C.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "active_mvs/common/pinhole_camera.h"

namespace active_mvs {
namespace depth {

/// Output flag bits (as DepthMap.msg FLAG_CONVERGED / FLAG_INTERPOLATED).
constexpr std::uint8_t kFlagConverged = 1;
constexpr std::uint8_t kFlagInterpolated = 2;

/// One triangle of the support-point triangulation (pixel coordinates and depths of the
/// three support points) and the verdict of the planar check.
struct SupportTriangle {
  Eigen::Vector2f uv[3];
  float depth_m[3];
  bool long_edge = false;  ///< a 3D edge is longer than max_edge_m: dropped
  double planarity = 0.0;  ///< f_pl (Eq. 1)
  bool planar = false;     ///< planarity >= min_planarity and no long edge
};

/// The result of post-processing one reference depth map.
struct ProcessedDepth {
  cv::Mat depth_m;         ///< CV_32F, NaN = no depth
  cv::Mat variance_m2;     ///< CV_32F, sigma^2 (converged) or theta_var (interpolated), NaN = none
  cv::Mat flags;           ///< CV_8U, kFlagConverged | kFlagInterpolated
  cv::Mat interpolated_m;  ///< CV_32F, the full WLS interpolation D' (for inspection)
  std::vector<SupportTriangle> triangles;
  int removed_outliers = 0;
  int converged = 0;
  int interpolated = 0;
};

/// Section IV.B post-processing. Stateless apart from its Config; thread safe.
class PostProcessor {
 public:
  struct Config {
    // Outlier removal by neighbour support.
    int support_radius_px = 2;        ///< neighbourhood (2r+1)^2
    int min_support = 6;              ///< neighbours that must agree
    double support_rel_depth = 0.02;  ///< agree: |d - d_n| < rel * d
    // WLS interpolation (fastGlobalSmootherFilter).
    double wls_lambda = 64.0;
    double wls_sigma_color = 8.0;
    bool interpolate = true;          ///< false: converged depths only
    bool wls_half_resolution = true;  ///< run the WLS at half size (4x faster)
    // Piecewise-planar check.
    bool planar_check = true;         ///< false: keep the whole WLS interpolation
    int grid_cell_px = 8;             ///< support point grid
    double min_cell_fraction = 0.05;  ///< a cell needs this fraction of valid pixels
    double max_edge_m = 6.0;          ///< drop triangles with a longer 3D edge
    double plane_thr_m = 0.05;        ///< d_thr of Eq. 1 = plane_thr_m + plane_thr_rel * d
    double plane_thr_rel = 0.03;
    double min_planarity = 0.95;  ///< f_pl threshold (paper: 0.95)
    // Weights (section IV.C).
    double sigma_max_m = 1.0;
    double theta_var_m2 = 0.04;  ///< variance of interpolated pixels (= the filter's theta_var)
    bool isValid(std::string* why = nullptr) const;
  };

  PostProcessor() = default;
  explicit PostProcessor(const Config& config) : config_(config) {}
  const Config& config() const { return config_; }

  /// Runs the whole chain on a depth map: depth_m/variance_m2 (CV_32F) with NaN where the
  /// filter has no converged estimate, guided by the reference image gray (CV_8UC1).
  ProcessedDepth process(const cv::Mat& depth_m, const cv::Mat& variance_m2, const cv::Mat& gray,
                         const common::PinholeCamera& camera) const;

  /// Outlier removal in place (NaN out unsupported depths); returns how many it removed.
  int removeOutliers(cv::Mat* depth_m) const;

  /// WLS interpolation of the finite depths over the whole image (normalised: the
  /// smoothed depth divided by the smoothed mask). NaN where no depth reaches.
  cv::Mat interpolateWls(const cv::Mat& depth_m, const cv::Mat& gray) const;

  /// Support points: the median-depth pixel of each grid cell (with enough valid pixels).
  std::vector<std::pair<Eigen::Vector2f, float>> supportPoints(const cv::Mat& depth_m) const;

  /// Delaunay triangles of the support points with the 3D edge test and f_pl against the
  /// interpolated depth D'.
  std::vector<SupportTriangle> planarTriangles(
      const std::vector<std::pair<Eigen::Vector2f, float>>& support, const cv::Mat& interpolated_m,
      const common::PinholeCamera& camera) const;

  /// f_pl (Eq. 1): the fraction of the pixels inside the triangle whose depth in d_prime
  /// lies within d_thr of the triangle's plane. The plane is fitted in inverse depth
  /// (1/d = t1 u + t2 v + t3), which is exact for a 3D plane seen by a pinhole camera;
  /// the paper's affine-in-depth form is its small-triangle approximation.
  double planarity(const SupportTriangle& tri, const cv::Mat& d_prime) const;

  /// Surfel weight (section IV.C): sigma_max - sigma for a converged pixel,
  /// w_const = sigma_max - sqrt(theta_var) for an interpolated one, 0 otherwise.
  double surfelWeight(double variance_m2, std::uint8_t flags) const;

 private:
  Config config_;
};

}  // namespace depth
}  // namespace active_mvs
