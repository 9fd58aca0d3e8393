/// \file
/// Offscreen rendering of a Scene with OSMesa (software OpenGL, no display, no GPU):
/// textured, mipmapped triangles with simple directional lighting, and ground-truth depth
/// from the depth buffer (metres along the optical axis). The projection is built from the
/// PinholeCamera's fx, fy, cx, cy so that a world point lands exactly where
/// PinholeCamera::project puts it (pixel centres at integer coordinates).
/// OSMesa/GL types stay inside renderer.cpp.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "active_mvs/common/pinhole_camera.h"
#include "active_mvs/common/se3.h"
#include "active_mvs/sim/scene.h"

namespace active_mvs {
namespace sim {

/// One rendered view.
struct RenderedView {
  cv::Mat image;  ///< CV_8UC1 (mono) or CV_8UC3 (RGB order), camera size
  cv::Mat
      depth_m;  ///< CV_32FC1 depth along the optical axis in metres, NaN = sky; empty if not asked
};

/// Renders one pinhole camera's views of a scene. Owns an OSMesa context and the scene's
/// geometry and textures in GL memory (uploaded once at creation). Not thread safe: call
/// from one thread at a time (each call makes its context current). Several Renderers
/// may exist at once.
class Renderer {
 public:
  struct Config {
    bool rgb = false;           ///< CV_8UC3 RGB output; false: mono8 (luminance)
    double near_m = 0.05;       ///< near clipping distance (depth is exact beyond it; no far plane)
    bool mipmaps = true;        ///< trilinear mipmapping of textures (false: bilinear)
    double ambient = 0.5;       ///< ambient light in [0, 1]
    double diffuse = 0.6;       ///< sun (Lambert) light in [0, 1]
    double noise_stddev = 0.0;  ///< Gaussian image noise in grey levels (0 = off)
    std::uint32_t noise_seed = 1;  ///< seed of the noise generator (deterministic sequence)
    int motion_blur_samples = 1;   ///< > 1: renderMotion averages this many poses (off by default)
    bool isValid(std::string* why = nullptr) const;
  };

  /// Creates the context and uploads the scene; nullptr (and the reason in *why) if the
  /// camera, the config or the scene is invalid or OSMesa fails.
  static std::unique_ptr<Renderer> create(const common::PinholeCamera& camera, const Scene& scene,
                                          const Config& config, std::string* why);
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  /// Renders the view of a camera at T_W_C (optical frame: z forward, x right, y down).
  /// want_depth = false skips the depth read-back (depth_m stays empty).
  RenderedView render(const common::Transform& T_W_C, bool want_depth = true);

  /// Motion blur over the exposure: averages config.motion_blur_samples images at poses
  /// interpolated between T_W_C_open and T_W_C_close; depth is that of the middle pose.
  RenderedView renderMotion(const common::Transform& T_W_C_open,
                            const common::Transform& T_W_C_close, bool want_depth = true);
  /// The average of the images at the poses T_W_C_samples (non-empty), with the depth of
  /// T_W_C_depth: the exposure along any path (renderMotion is the straight one).
  RenderedView renderAveraged(const std::vector<common::Transform>& T_W_C_samples,
                              const common::Transform& T_W_C_depth, bool want_depth = true);

  /// Where the time of the last render() went, milliseconds (wall clock): drawing
  /// (rasterisation up to glFinish), reading the image back, reading and linearising depth.
  struct Timing {
    double draw_ms = 0.0;
    double image_readback_ms = 0.0;
    double depth_readback_ms = 0.0;
  };
  const Timing& lastTiming() const;

  const common::PinholeCamera& camera() const;
  const Config& config() const;
  /// Triangles drawn per view (the whole scene; no culling on the CPU side).
  std::size_t triangleCount() const;
  /// GL_RENDERER / GL_VERSION of the context, e.g. "llvmpipe (LLVM 15...), 4.5 Mesa 22.3.6".
  std::string glInfo() const;

 private:
  struct Impl;
  explicit Renderer(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

/// The forward stereo camera of the vehicle: two identical pinhole cameras mounted on the
/// body (base_link) at T_B_CL and T_B_CR (optical frames).
struct StereoRigConfig {
  common::PinholeCamera camera =
      common::PinholeCamera::fromHorizontalFov(752, 480, 90.0 * 3.14159265358979323846 / 180.0);
  common::Transform T_B_CL = common::Transform::Identity();  ///< left camera in body
  common::Transform T_B_CR = common::Transform::Identity();  ///< right camera in body

  /// The paper's rig: both cameras pitched down by pitch_down_rad, centred at p_B_center
  /// (the point midway between them), left camera at +baseline/2 along body y.
  static StereoRigConfig forwardStereo(const common::PinholeCamera& camera, double baseline_m,
                                       double pitch_down_rad,
                                       const Eigen::Vector3d& p_B_center = Eigen::Vector3d(0.1, 0.0,
                                                                                           -0.05));
  /// Distance between the two optical centres, metres.
  double baseline() const { return (T_B_CR.translation() - T_B_CL.translation()).norm(); }
  bool isValid(std::string* why = nullptr) const;
};

/// One stereo frame: left and right images, depth of the left camera, and the camera poses.
struct StereoFrame {
  cv::Mat left;  ///< CV_8UC1 or CV_8UC3 (RGB)
  cv::Mat right;
  cv::Mat depth_left_m;  ///< CV_32FC1, metres along the left optical axis, NaN = sky (empty if not
                         ///< asked)
  common::Transform T_W_CL = common::Transform::Identity();
  common::Transform T_W_CR = common::Transform::Identity();
};

/// Renders the stereo pair for a body pose with one shared Renderer (one GL context and
/// one copy of the scene). Not thread safe.
class StereoRenderer {
 public:
  static std::unique_ptr<StereoRenderer> create(const StereoRigConfig& rig, const Scene& scene,
                                                const Renderer::Config& config, std::string* why);
  /// Left, right and (if want_depth) the left depth for the body pose T_W_B.
  StereoFrame render(const common::Transform& T_W_B, bool want_depth = true);
  /// Motion-blurred pair (Renderer::renderMotion, config.motion_blur_samples poses) for a
  /// body moving from T_W_B_open to T_W_B_close over the exposure; the frame's camera poses
  /// and depth are those of the middle of the exposure.
  StereoFrame renderMotion(const common::Transform& T_W_B_open,
                           const common::Transform& T_W_B_close, bool want_depth = true);
  const StereoRigConfig& rig() const { return rig_; }
  Renderer& renderer() { return *renderer_; }

 private:
  StereoRenderer(const StereoRigConfig& rig, std::unique_ptr<Renderer> renderer)
      : rig_(rig), renderer_(std::move(renderer)) {}
  StereoRigConfig rig_;
  std::unique_ptr<Renderer> renderer_;
};

/// Keeps the surface samples that can be seen from outside the structure: a sample stays if
/// its depth matches the depth buffer (and it faces the camera) in at least one of a few
/// hundred views from rings around the target box (three heights, two radii, looking at the
/// structure). Drops faces hidden inside the structure (walls where two volumes meet, the
/// parts of roofs below other roofs) so that completeness can reach 100 %. Returns false
/// (with *why) if the renderer cannot be created.
bool filterVisibleSamples(const Scene& scene, SurfaceSample* sample, std::string* why = nullptr);

}  // namespace sim
}  // namespace active_mvs
