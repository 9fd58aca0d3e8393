/// \file
/// REMODE's regularisation (Pizzoli et al. 2014, section IV): a weighted Huber-TV
/// denoising of the depth map, solved with the first-order primal-dual algorithm of
/// Chambolle & Pock:
///   min_u  sum_p g(p) |grad u(p)|_eps + lambda/2 * sum_p w(p) (u(p) - f(p))^2
/// with f the filter's mean depth, w a per-pixel data weight that grows with convergence
/// (0 where there is no estimate) and g = exp(-alpha |grad I|^beta) the edge weight of the
/// reference image (smoothing stops at intensity edges).
#pragma once

#include <string>

#include <opencv2/core.hpp>

namespace active_mvs {
namespace depth {

/// Weighted Huber-TV denoiser. Stateless apart from its Config; thread safe (regularize()
/// runs on config.num_threads threads internally).
class TvRegularizer {
 public:
  struct Config {
    double lambda = 1.0;      ///< data term weight (1/m^2 units of the depth)
    double huber_eps = 0.05;  ///< Huber threshold on the depth gradient, metres / pixel
    int iterations = 25;      ///< primal-dual iterations
    double edge_alpha = 0.1;  ///< g = exp(-alpha |grad I|^beta), grey levels / pixel
    double edge_beta = 1.0;
    /// Threads, each iterating one band of rows (same result for any number).
    int num_threads = 2;
    bool isValid(std::string* why = nullptr) const;
  };

  TvRegularizer() = default;
  explicit TvRegularizer(const Config& config) : config_(config) {}
  const Config& config() const { return config_; }

  /// Edge weights g (CV_32F) of an 8-bit reference image.
  cv::Mat edgeWeights(const cv::Mat& gray) const;

  /// Denoises f (CV_32F, finite where weight > 0) with data weights w (CV_32F, >= 0) and
  /// edge weights g (CV_32F, or empty for g = 1). Pixels with w = 0 are filled by the
  /// smoothness term only. Returns u (CV_32F).
  cv::Mat regularize(const cv::Mat& f, const cv::Mat& w, const cv::Mat& g) const;

  /// Same, where u is only needed inside `needed` (pixels, clipped to the image): the
  /// iterations run over `needed` grown by iterations + 1 pixels only. One iteration moves
  /// information by at most one pixel, so u inside `needed` is the same, bit for bit, as
  /// regularize(f, w, g); outside it u is undefined. An empty `needed` returns the start.
  cv::Mat regularize(const cv::Mat& f, const cv::Mat& w, const cv::Mat& g,
                     const cv::Rect& needed) const;

  /// The energy above for u (same arguments); for tests and diagnostics.
  double energy(const cv::Mat& u, const cv::Mat& f, const cv::Mat& w, const cv::Mat& g) const;

 private:
  Config config_;
};

}  // namespace depth
}  // namespace active_mvs
