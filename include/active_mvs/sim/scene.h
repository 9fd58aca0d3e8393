/// \file
/// The simulated world: triangle meshes in world coordinates with their textures, a
/// textured ground plane, the exploration bounding box, the target structure and the
/// vehicle's start pose. Scenes come from a YAML file (scenes/*.yaml) that lists meshes
/// (OBJ, PLY, COLLADA, ... through assimp) and/or names a procedural generator
/// (`church`, `capitol`, `small`). No OpenGL, assimp or yaml-cpp types appear here.
///
/// Frames: world W is ENU (z up), metres. The ground plane is z = ground.height_m.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "active_mvs/common/se3.h"

namespace active_mvs {
namespace sim {

/// An RGB texture (CV_8UC3, RGB channel order, row 0 = v = 0 at the top of the image).
/// Texture coordinates (s, t) in [0, 1] map s to columns and t to rows; t = 0 is row 0.
/// Coordinates outside [0, 1] repeat.
struct Texture {
  std::string name;  ///< file path or generator name, for messages
  cv::Mat rgb;       ///< CV_8UC3, RGB order
};

/// What a mesh is in the scene: the evaluated structure, the ground, or other objects.
enum class MeshRole : std::uint8_t {
  kTarget = 0,  ///< part of the target structure (exported as ground truth)
  kGround = 1,  ///< the ground plane (never exported as ground truth)
  kOther = 2,   ///< other scenery (rendered and collided with, not evaluated)
};

/// A triangle mesh in world coordinates with one material (one texture or one colour).
/// Vertices are shared by index; normals are per vertex (unit length).
struct Mesh {
  std::string name;                          ///< source file / generator part, for messages
  std::vector<Eigen::Vector3f> positions_W;  ///< vertex positions in world, metres
  std::vector<Eigen::Vector3f> normals_W;    ///< unit vertex normals in world (same size)
  std::vector<Eigen::Vector2f> uvs;          ///< texture coordinates (same size, or empty)
  std::vector<std::uint32_t> indices;  ///< 3 per triangle, counter-clockwise seen from outside
  int texture = -1;                    ///< index into Scene::textures, -1 = untextured
  Eigen::Vector3f color_rgb{0.7f, 0.7f,
                            0.7f};  ///< diffuse colour in [0, 1] (multiplies the texture)
  MeshRole role = MeshRole::kTarget;

  std::size_t triangleCount() const { return indices.size() / 3; }
  /// True if sizes agree, indices are in range and values finite; names the problem in *why.
  bool isValid(std::string* why = nullptr) const;
};

/// An axis-aligned box in world, metres.
struct AlignedBox {
  Eigen::Vector3d min_W = Eigen::Vector3d::Zero();
  Eigen::Vector3d max_W = Eigen::Vector3d::Zero();

  bool contains(const Eigen::Vector3d& p_W) const {
    return (p_W.array() >= min_W.array()).all() && (p_W.array() <= max_W.array()).all();
  }
  Eigen::Vector3d size() const { return max_W - min_W; }
  Eigen::Vector3d center() const { return 0.5 * (min_W + max_W); }
  /// True if finite and min <= max on every axis (strictly less when require_volume).
  bool isValid(bool require_volume = true) const;
};

/// The textured ground plane z = height_m, a square of side size_m around the origin.
struct GroundPlane {
  bool enabled = true;
  double height_m = 0.0;
  double size_m = 200.0;         ///< side length of the square
  double texture_tile_m = 16.0;  ///< one repeat of the texture covers this many metres
  int texture = -1;              ///< index into Scene::textures, -1 = plain colour
  Eigen::Vector3f color_rgb{0.45f, 0.5f, 0.35f};
};

/// The simulated world. Plain value type. Meshes are already in world coordinates
/// (the YAML poses and scales have been applied); the ground plane is also present in
/// `meshes` as a mesh with role kGround, so renderers and collision code can treat all
/// geometry alike.
struct Scene {
  std::string name;
  std::string source_path;  ///< the YAML file it came from ("" if generated in code)
  std::vector<Texture> textures;
  std::vector<Mesh> meshes;  ///< all geometry, ground included (role kGround)
  GroundPlane ground;
  AlignedBox bounding_box_W;  ///< the space the planner may explore (and fly in)
  AlignedBox target_box_W;    ///< bounds of the target structure (meshes with kTarget)
  common::Transform T_W_B_start = common::Transform::Identity();  ///< vehicle start pose
  Eigen::Vector3f sky_rgb{0.72f, 0.80f, 0.90f};                   ///< background colour in [0, 1]
  Eigen::Vector3d sun_direction_W{0.35, -0.55, 0.75};  ///< towards the sun (normalised on use)

  /// Total number of triangles (all meshes) / of the target structure only.
  std::size_t triangleCount() const;
  std::size_t targetTriangleCount() const;
  /// Recomputes target_box_W from the kTarget meshes (a zero box if there are none).
  void updateTargetBox();
  /// Checks every mesh, texture index, the boxes and the start pose; names the problem.
  bool isValid(std::string* why = nullptr) const;
};

/// One world-space triangle soup: all vertices of the selected meshes and their
/// triangles (3 indices each), e.g. for a Bullet collision shape or for evaluation.
struct TriangleSoup {
  std::vector<Eigen::Vector3f> positions_W;
  std::vector<std::uint32_t> indices;
};

/// Merges the meshes whose role is in `roles` (e.g. {kTarget} for the ground truth,
/// {kTarget, kOther} for collisions without the ground) into one soup.
TriangleSoup mergeMeshes(const Scene& scene, const std::vector<MeshRole>& roles);

/// Loads a scene YAML file (format: docs/simulator.md, examples in scenes/). Relative mesh
/// and texture paths are relative to the YAML file's directory. On failure returns false
/// and writes a message that names the file and the field (e.g.
/// "scenes/x.yaml: meshes[2].file: cannot read 'a.obj': ...") into *why.
bool loadScene(const std::string& yaml_path, Scene* scene, std::string* why);

/// Same as loadScene, from YAML text; base_dir resolves relative paths, source_name is
/// used in messages. For tests and the fuzz target.
bool parseScene(const std::string& yaml_text, const std::string& base_dir,
                const std::string& source_name, Scene* scene, std::string* why);

/// How a mesh file is placed into the world: p_W = T_W_M * (scale .* p_M).
struct MeshPlacement {
  common::Transform T_W_M = common::Transform::Identity();
  Eigen::Vector3d scale = Eigen::Vector3d::Ones();
  MeshRole role = MeshRole::kTarget;
  /// Model files are often y-up (COLLADA, many OBJ); true rotates y-up to z-up first.
  bool y_up = false;
};

/// Loads every mesh of a model file (through assimp; triangulated, normals generated if
/// missing) and appends the meshes and their textures (diffuse texture of each material,
/// read with OpenCV, relative to the model file) to *scene. A missing texture file is an
/// error (named in *why), not a silent grey.
bool appendMeshFile(const std::string& path, const MeshPlacement& placement, Scene* scene,
                    std::string* why);

/// Same as appendMeshFile from a memory buffer; ext_hint ("obj", "ply", "dae", ...) picks
/// the importer. Textures referenced by the model are looked up relative to base_dir
/// (empty: textures are skipped with an error). For tests and the fuzz target.
bool appendMeshMemory(const void* data, std::size_t size, const std::string& ext_hint,
                      const std::string& base_dir, const MeshPlacement& placement, Scene* scene,
                      std::string* why);

/// Parameters of a procedural generator: name -> number, as given in the scene YAML's
/// `generator:` map (everything but `type`). Unknown names are an error.
using GeneratorParams = std::map<std::string, double>;

/// The generators' names: "church", "capitol", "small".
std::vector<std::string> generatorNames();

/// Appends the geometry and textures of procedural generator `type` to *scene (target
/// meshes, role kTarget), and sets default bounding box / start pose if the scene has
/// none yet. Parameters (all optional; docs/simulator.md lists them): e.g. `seed`,
/// `length_m`, `width_m`, `height_m`, `texel_m`. Deterministic for a given seed.
bool generateStructure(const std::string& type, const GeneratorParams& params, Scene* scene,
                       std::string* why);

/// A complete scene in code (ground, boxes, start pose) from one generator with default
/// parameters: the same as the corresponding scenes/<type>.yaml. For tests and tools.
bool makeProceduralScene(const std::string& type, const GeneratorParams& params, Scene* scene,
                         std::string* why);

/// A dense sample of the target structure's surface (ground and kOther excluded).
struct SurfaceSample {
  std::vector<Eigen::Vector3f> points_W;
  std::vector<Eigen::Vector3f> normals_W;
};

/// Samples the target meshes uniformly by area, about one point per spacing_m^2
/// (stratified per triangle, deterministic for a seed).
SurfaceSample sampleTargetSurface(const Scene& scene, double spacing_m, std::uint32_t seed = 1);

/// Writes the ground truth of the target structure into out_dir (created if missing):
/// `target_mesh.ply` (binary little-endian PLY, the kTarget triangles in world) and
/// `target_points.ply` (points with normals, sampleTargetSurface at spacing_m, keeping only
/// the points visible from outside the structure: filterVisibleSamples in renderer.h).
bool exportGroundTruth(const Scene& scene, const std::string& out_dir, double spacing_m,
                       std::string* why);

}  // namespace sim
}  // namespace active_mvs
