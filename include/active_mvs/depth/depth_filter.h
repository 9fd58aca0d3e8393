/// \file
/// The REMODE per-pixel depth filter (Pizzoli, Forster & Scaramuzza, ICRA 2014; the
/// parametric Gaussian x Beta model of Vogiatzis & Hernandez, IVC 2011): for every pixel
/// of one reference image, an epipolar ZNCC search in each source image over
/// mu +- k sigma, sub-pixel refinement, a measurement uncertainty from one pixel of
/// disparity, and the recursive Bayesian update. PAPER.md section IV.A.
///
/// Depth is metres along the reference optical axis (z), in the filter and in the output.
#pragma once

#include <cstdint>
#include <string>

#include <opencv2/core.hpp>

#include "active_mvs/common/pinhole_camera.h"
#include "active_mvs/common/se3.h"

namespace active_mvs {
namespace depth {

/// Per-pixel filter state codes (DepthFilter::state()).
enum PixelState : std::uint8_t {
  kActive = 0,     ///< still being estimated
  kConverged = 1,  ///< rho > theta_inlier and sigma^2 < theta_var: no more updates
  kDiverged = 2,   ///< rho < theta_outlier: dropped
  kNoTexture = 3,  ///< too little texture (or the image border): never searched
};

/// The parametric inlier/outlier posterior of one pixel: depth ~ N(mu, sigma2) for the
/// inliers, inlier ratio ~ Beta(a, b).
struct PixelEstimate {
  double mu = 0.0;      ///< metres
  double sigma2 = 0.0;  ///< m^2
  double a = 10.0;
  double b = 10.0;
};

/// One recursive update of the Gaussian x Beta posterior with a depth measurement x
/// (metres) of variance tau2 (m^2), outliers uniform over a depth range of range_m
/// (moment matching, Vogiatzis & Hernandez 2011, Eqs. 19-26; docs in
/// /work/shared/notes/depth_filter.md). Returns false (state untouched) when the
/// result is not finite.
bool bayesianUpdate(double x, double tau2, double range_m, PixelEstimate* est);

/// The depth filter of one reference image. Not thread safe; update() runs on
/// config.num_threads threads internally.
class DepthFilter {
 public:
  struct Config {
    int patch_half_px = 2;           ///< ZNCC patch (2 * half + 1)^2, 5x5 by default
    double k_sigma = 2.5;            ///< search mu +- k_sigma * sigma
    double min_zncc = 0.8;           ///< reject the best match below this score
    double min_zncc_coarse = 0.65;   ///< same, on the half-resolution level
    double ambiguity_margin = 0.02;  ///< reject if a second peak scores > best - margin
    double min_patch_stddev = 4.0;   ///< grey levels; flatter reference patches are not searched
    int coarse_threshold_px = 20;    ///< longer epipolar segments are searched at half size first
    int fine_radius_px = 3;          ///< full-resolution search radius around a coarse match
    /// Beta prior. 5/5 rather than REMODE's 10/10: with the paper's N = 10 sources a pixel
    /// converges after about 4 inlier matches instead of 7.
    double a0 = 5.0;
    double b0 = 5.0;
    double theta_inlier = 0.6;        ///< converged when rho > theta_inlier ...
    double theta_var_m2 = 0.04;       ///< ... and sigma^2 < theta_var (m^2): sigma < 0.2 m
    double theta_outlier = 0.3;       ///< diverged when rho < theta_outlier
    double min_source_depth_m = 0.1;  ///< a point must lie this far in front of the source
    /// A pixel's first measurement x replaces the prior: mu = x, sigma = scale * tau.
    double first_sigma_scale = 2.0;
    /// Sub-pixel refinement by bilinear ZNCC at the exact line positions (slower) instead of
    /// a parabola through the integer-position scores.
    bool bilinear_refinement = false;
    int num_threads = 2;
    bool isValid(std::string* why = nullptr) const;
  };

  /// Counts of one update() call.
  struct UpdateStats {
    int searched = 0;         ///< pixels whose epipolar segment was searched
    int coarse_searched = 0;  ///< half-resolution searches (one per 2x2 block)
    int matched = 0;          ///< pixels that got a measurement
    int newly_converged = 0;
    int newly_diverged = 0;
    double elapsed_ms = 0.0;  ///< wall-clock time
    double cpu_ms = 0.0;      ///< CPU time of the process over the call (all threads)
  };

  /// A filter for reference image `gray` (CV_8UC1, camera size) seen by `camera`, with the
  /// depth prior z in [min_depth_m, max_depth_m] (mean in the middle, sigma = range / 6).
  /// Asserts valid arguments (check them before).
  DepthFilter(const Config& config, const common::PinholeCamera& camera, const cv::Mat& gray,
              double min_depth_m, double max_depth_m);

  /// Same, with a per-pixel prior mean (CV_32F, metres; non-finite = use the middle) and
  /// standard deviation sigma0_m (<= 0: range / 6), e.g. from map points.
  DepthFilter(const Config& config, const common::PinholeCamera& camera, const cv::Mat& gray,
              double min_depth_m, double max_depth_m, const cv::Mat& prior_mu, double sigma0_m);

  /// One measurement from source image `source_gray` (CV_8UC1, camera size) whose pose
  /// relative to the reference is T_S_R (maps reference coordinates into the source
  /// camera). Updates only active pixels.
  UpdateStats update(const cv::Mat& source_gray, const common::Transform& T_S_R);

  const Config& config() const { return config_; }
  const common::PinholeCamera& camera() const { return camera_; }
  const cv::Mat& image() const { return gray_[0]; }
  /// CV_32F mean depth, variance, Beta parameters; CV_8U PixelState.
  const cv::Mat& mu() const { return mu_; }
  const cv::Mat& sigma2() const { return sigma2_; }
  const cv::Mat& a() const { return a_; }
  const cv::Mat& b() const { return b_; }
  const cv::Mat& state() const { return state_; }
  /// CV_8U: number of measurements each pixel received.
  const cv::Mat& measurementCount() const { return count_; }
  double minDepth() const { return min_depth_m_; }
  double maxDepth() const { return max_depth_m_; }
  int numUpdates() const { return num_updates_; }
  /// Pixels in state s.
  int countState(PixelState s) const;

 private:
  void init(const cv::Mat& gray, const cv::Mat& prior_mu, double sigma0_m);

  Config config_;
  common::PinholeCamera camera_;
  double min_depth_m_;
  double max_depth_m_;
  cv::Mat gray_[2];  ///< reference, full and half resolution
  cv::Mat mu_, sigma2_, a_, b_, state_, count_;
  int num_updates_ = 0;
};

}  // namespace depth
}  // namespace active_mvs
