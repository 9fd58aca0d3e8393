/// \file
/// The multi-view stereo stereo-pair heuristics of PAPER.md section V.D.1 (Eqs. 2-5):
/// parallax, relative distance, focus and visibility, combined into the source score
/// f_src that ranks a source view for a reference view and a target surface point. Used by
/// depth (source selection, section V.E) and planning (trajectory optimisation).
#pragma once

#include <string>

#include <Eigen/Core>

#include "active_mvs/common/pinhole_camera.h"
#include "active_mvs/common/se3.h"

namespace active_mvs {
namespace common {

/// Scores a stereo pair (reference view, source view) for a target point. Plain value
/// type; thread safe.
class MvsHeuristics {
 public:
  struct Config {
    /// Desired parallax angle alpha_0 (Eq. 2), radians; the paper uses 15 degrees.
    double alpha0_rad = 15.0 * M_PI / 180.0;
    /// sigma_prx of Eq. 2, radians.
    double sigma_prx_rad = 10.0 * M_PI / 180.0;
    /// sigma_foc of Eq. 4, radians.
    double sigma_foc_rad = 20.0 * M_PI / 180.0;
    /// f_vis: the target must project this many pixels inside the source image.
    double border_px = 8.0;
    /// f_vis: nearest visible depth along the source optical axis, metres.
    double min_depth_m = 0.2;
    /// f_vis with a normal: the surface must face the source camera by at least this
    /// cosine (0 = any front-facing angle).
    double min_facing_cos = 0.0;
    bool isValid(std::string* why = nullptr) const;
  };

  MvsHeuristics() = default;
  explicit MvsHeuristics(const Config& config) : config_(config) {}
  const Config& config() const { return config_; }

  /// Eq. 2: f_prx(alpha) = exp(-(alpha - alpha_0)^2 / (2 sigma_prx^2)), alpha in radians.
  double parallaxScore(double alpha_rad) const;
  /// Eq. 3: f_rd = min(dist_src, dist_ref) / max(dist_src, dist_ref); 0 if either is <= 0.
  static double relativeDistanceScore(double dist_src_m, double dist_ref_m);
  /// Eq. 4: f_foc(beta) = exp(-beta^2 / (2 sigma_foc^2)), beta in radians.
  double focusScore(double beta_rad) const;

  /// Parallax angle alpha (radians) at p_W between the rays to the two camera centres.
  static double parallaxAngle(const Eigen::Vector3d& p_W, const Eigen::Vector3d& c_ref_W,
                              const Eigen::Vector3d& c_src_W);
  /// Angle beta (radians) between the optical axis of camera T_W_C and its ray to p_W.
  static double focusAngle(const Transform& T_W_C, const Eigen::Vector3d& p_W);

  /// f_vis (geometric part): p_W in front of T_W_C, inside the image with border_px to
  /// spare and, if normal_W is given, on a surface facing the camera. Occlusion is the
  /// caller's business (it needs a map).
  bool isVisible(const Transform& T_W_C, const PinholeCamera& camera, const Eigen::Vector3d& p_W,
                 const Eigen::Vector3d* normal_W = nullptr) const;

  /// Eq. 5: f_src = f_vis * f_prx * f_rd * f_foc for source view T_W_src, reference
  /// view T_W_ref and target point p_W (optional surface normal normal_W). f_vis checks
  /// both views. In [0, 1].
  double sourceScore(const Transform& T_W_src, const Transform& T_W_ref,
                     const PinholeCamera& camera, const Eigen::Vector3d& p_W,
                     const Eigen::Vector3d* normal_W = nullptr) const;

 private:
  Config config_;
};

}  // namespace common
}  // namespace active_mvs
