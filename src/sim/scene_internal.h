// Internal helpers of the sim scene code (not installed, not a public API).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "active_mvs/sim/scene.h"

namespace active_mvs {
namespace sim {
namespace internal {

/// The ground plane as a mesh (role kGround): a square of ground.size_m at ground.height_m,
/// texture repeated every ground.texture_tile_m.
Mesh makeGroundMesh(const GroundPlane& ground);

/// Builds flat-shaded meshes face by face. Each face has its own material.
class MeshBuilder {
 public:
  /// Starts a new mesh; subsequent add* calls go into it.
  Mesh& begin(const std::string& name, int texture, const Eigen::Vector3f& color_rgb,
              MeshRole role = MeshRole::kTarget);
  /// A planar polygon (convex, counter-clockwise seen from outside) with texture
  /// coordinates given by a linear map: uv = ((p - origin) . u_axis / u_len, (p - origin)
  /// . v_axis / v_len), v_axis pointing down the texture (row direction).
  void addPolygon(const std::vector<Eigen::Vector3f>& corners, const Eigen::Vector3f& origin,
                  const Eigen::Vector3f& u_axis, float u_len, const Eigen::Vector3f& v_axis,
                  float v_len);
  /// A triangle with explicit per-vertex normals and uvs (smooth surfaces).
  void addVertex(const Eigen::Vector3f& p, const Eigen::Vector3f& n, const Eigen::Vector2f& uv);
  void addTriangle(std::uint32_t a, std::uint32_t b, std::uint32_t c);
  std::uint32_t vertexCount() const;
  /// The finished meshes.
  std::vector<Mesh>& meshes() { return meshes_; }

 private:
  std::vector<Mesh> meshes_;
};

/// A window or door opening painted into a facade texture, in texture metres
/// (x right, y down from the texture's top-left corner).
struct Opening {
  double x_m = 0.0, y_m = 0.0, w_m = 1.0, h_m = 2.0;
  bool arched = true;  ///< semicircular top
  bool glass = true;   ///< leaded glass (false: dark wooden door / louvres)
};

/// Texture styles painted procedurally (all deterministic for a seed).
struct FacadeStyle {
  Eigen::Vector3f stone_rgb{0.80f, 0.70f, 0.54f};
  double course_min_m = 0.22, course_max_m = 0.42;  ///< stone row heights
  double block_min_m = 0.35, block_max_m = 1.1;     ///< stone lengths
  double mortar_m = 0.018;
  double block_contrast = 0.16;  ///< spread of per-block brightness
  double fine_contrast = 0.10;   ///< texel-scale noise (what ZNCC matches)
  double stain_contrast = 0.12;  ///< large-scale weathering
};

/// Rich sandstone masonry with openings, w_m x h_m metres at texel_m per texel.
cv::Mat paintMasonry(double w_m, double h_m, double texel_m, const FacadeStyle& style,
                     const std::vector<Opening>& openings, std::uint64_t seed);
/// Roof tiles (rows of overlapping tiles with individual shades).
cv::Mat paintRoofTiles(double w_m, double h_m, double texel_m, const Eigen::Vector3f& rgb,
                       std::uint64_t seed);
/// Nearly uniform stucco (weak texture): brightness noise of `contrast` (e.g. 0.01) with
/// rectangular dark openings.
cv::Mat paintStucco(double w_m, double h_m, double texel_m, const Eigen::Vector3f& rgb,
                    double contrast, const std::vector<Opening>& openings, std::uint64_t seed);
/// Grass and gravel ground tile of side tile_m (tiles seamlessly).
cv::Mat paintGround(double tile_m, double texel_m, double contrast, std::uint64_t seed);

/// A mesh file placed by a general affine map (what a Gazebo model's poses and scales
/// compose to): p_W = A_W_Z * U * (scale_F .* p_F), U the rotation from the file's up
/// axis to z up (MeshPlacement::up_axis). appendMeshFile is this with A_W_Z = T_W_M.
struct MeshFileImport {
  Eigen::Affine3d A_W_Z = Eigen::Affine3d::Identity();  ///< invertible
  Eigen::Vector3d scale_F = Eigen::Vector3d::Ones();    ///< in the file's own axes
  MeshRole role = MeshRole::kTarget;
  UpAxis up_axis = UpAxis::kFromFile;
  /// Searched, in order, for a texture that is not found next to the model file (by its
  /// path as the material gives it, then by its file name).
  std::vector<std::string> texture_dirs;
};

/// appendMeshFile with a general placement and extra texture directories.
bool importMeshFile(const std::string& path, const MeshFileImport& import, Scene* scene,
                    std::string* why);

/// appendGazeboModel on the text of its SDF file: sdf_path names it in messages and
/// resolves relative URIs, `folder` is the model folder (model://). For the fuzz target.
bool appendGazeboSdf(const std::string& sdf_text, const std::string& sdf_path,
                     const std::string& folder, const MeshPlacement& placement, Scene* scene,
                     std::string* why);

/// Decodes a TGA image (types 2, 3, 10, 11; 8, 24 or 32 bits per pixel) to BGR (CV_8UC3);
/// an empty Mat for other types or a truncated buffer. OpenCV cannot read TGA.
cv::Mat decodeTga(const std::vector<unsigned char>& bytes);

/// Texture side lengths are clamped to this many texels (GL limits, memory).
constexpr int kMaxTextureSide = 4096;

}  // namespace internal
}  // namespace sim
}  // namespace active_mvs
