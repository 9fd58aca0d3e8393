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
  /// What the loader chose by itself (a bounding box or start pose defaulted from the
  /// target, a Gazebo visual it skipped), one line each: tools and nodes print them.
  std::vector<std::string> notes;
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

/// Which axis of a model file's coordinates (as assimp delivers them) points up.
enum class UpAxis : std::uint8_t {
  /// The file says: a COLLADA document's own <up_axis> (assimp converts every COLLADA
  /// document to Y up, so its output is rotated back to Z up); other formats are taken as z-up.
  kFromFile = 0,
  kYUp = 1,  ///< the importer's coordinates are y-up: rotate y-up to z-up (YAML `y_up: true`)
  kZUp = 2,  ///< the importer's coordinates are z-up: no rotation (YAML `y_up: false`)
};

/// How a mesh file is placed into the world: p_W = T_W_M * U * (scale .* p_M), U the
/// rotation from the file's up axis (up_axis) to z up. A COLLADA document's <unit meter>
/// is always applied (by assimp) before `scale`.
struct MeshPlacement {
  common::Transform T_W_M = common::Transform::Identity();
  Eigen::Vector3d scale = Eigen::Vector3d::Ones();
  MeshRole role = MeshRole::kTarget;
  UpAxis up_axis = UpAxis::kFromFile;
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

/// Loads the <visual> meshes of a Gazebo model folder (model.config naming the SDF file,
/// default model.sdf) and appends them to *scene: every link's visuals with a <mesh>, each
/// placed by the model, link and visual <pose>s and the mesh <scale>, then by `placement`
/// (its scale applies in the model frame; its up_axis overrides the mesh files' own).
/// URIs: model://NAME/... is the folder itself when NAME is its name, else a sibling folder
/// NAME or one in GAZEBO_MODEL_PATH; file:// and relative paths are relative to the SDF file.
/// A texture not found next to its mesh is looked up in the model's materials/textures/.
/// Non-mesh visuals are skipped with a line in scene->notes. Errors name the file and the
/// element (e.g. "barn/model.sdf: link 'base' visual 'walls': mesh uri '...': ...").
bool appendGazeboModel(const std::string& folder, const MeshPlacement& placement, Scene* scene,
                       std::string* why);

/// Defaults of a scene without a `bounding_box` / `start_pose`, from the target's extent.
struct SceneDefaultsConfig {
  /// Horizontal margin around the target: half the target's larger side (or its height),
  /// so that a 90-degree camera sees a whole facade from the box's edge, within
  /// [min_margin_m, max_margin_m]: at least the view sampler's minimum distance plus
  /// clearance and room to turn, at most the distance beyond which the 20 m sensing range
  /// no longer covers the facade (the planner samples views up to 14 m away).
  double margin_fraction = 0.5;
  double min_margin_m = 5.0;
  double max_margin_m = 14.0;
  /// Ceiling above the target's top: ceiling_fraction of its height in [min, max]: room
  /// to fly over the roof with the vehicle's clearance and look down on it.
  double ceiling_fraction = 0.2;
  double min_ceiling_m = 2.0;
  double max_ceiling_m = 6.0;
  /// The start pose: this far inside the box's south (-y) edge, this high above the floor,
  /// facing the target's centre.
  double start_inset_m = 2.0;
  double start_height_m = 2.0;

  bool isValid(std::string* why = nullptr) const;
};

/// The exploration box around scene.target_box_W (floor: the ground plane if enabled, else
/// the target's bottom) with the margins of `config`. False (with *why) if the scene has no
/// target triangles.
bool defaultBoundingBox(const Scene& scene, const SceneDefaultsConfig& config, AlignedBox* box,
                        std::string* why);

/// A start pose inside `box`, config.start_inset_m from its south edge, above the floor, at
/// the target's x centre, yawed to face the target centre. False (with *why) if that point
/// is not outside the target box.
bool defaultStartPose(const Scene& scene, const AlignedBox& box, const SceneDefaultsConfig& config,
                      common::Transform* T_W_B, std::string* why);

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
