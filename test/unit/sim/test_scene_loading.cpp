// Scene tests: the scene YAML files, assimp models (assimp-testmodels), errors that name
// the file and the field, ground-truth export.
#include <cstdio>
#include <fstream>
#include <iterator>
#include <sstream>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include "active_mvs/sim/renderer.h"
#include "active_mvs/sim/scene.h"
#include "scene_internal.h"

namespace active_mvs {
namespace sim {
namespace {

const std::string kScenes = AMVS_SCENES_DIR;
const std::string kData = AMVS_TEST_DATA_DIR;
const std::string kModels = AMVS_ASSIMP_MODELS_DIR;

/// Parses yaml text (base dir: the test data) and returns the error ("" on success).
std::string parseError(const std::string& yaml, Scene* out = nullptr) {
  Scene scene;
  std::string why;
  const bool ok = parseScene(yaml, kData, "test.yaml", &scene, &why);
  if (out != nullptr) *out = scene;
  return ok ? std::string() : why;
}

const std::string kMinimal =
    "bounding_box: {min: [-5, -5, 0], max: [5, 5, 5]}\n"
    "start_pose: {position: [0, -3, 1], yaw_deg: 90}\n";

TEST(SceneYaml, SmallSceneLoads) {
  Scene scene;
  std::string why;
  ASSERT_TRUE(loadScene(kScenes + "/small.yaml", &scene, &why)) << why;
  EXPECT_EQ(scene.name, "small");
  EXPECT_TRUE(scene.isValid(&why)) << why;
  EXPECT_TRUE(scene.target_box_W.min_W.isApprox(Eigen::Vector3d(-3, -2, 0)));
  EXPECT_TRUE(scene.target_box_W.max_W.isApprox(Eigen::Vector3d(3, 2, 5)));
  EXPECT_NEAR(scene.T_W_B_start.translation().y(), -6.0, 1e-12);
  int ground = 0;
  for (const Mesh& m : scene.meshes) {
    if (m.role == MeshRole::kGround) {
      ++ground;
      EXPECT_GE(m.texture, 0);
    }
  }
  EXPECT_EQ(ground, 1);
  EXPECT_GT(scene.targetTriangleCount(), 10u);
  // The collision soup without the ground has only the target triangles.
  const TriangleSoup soup = mergeMeshes(scene, {MeshRole::kTarget, MeshRole::kOther});
  EXPECT_EQ(soup.indices.size() / 3, scene.targetTriangleCount());
}

TEST(SceneYaml, GeneratorsAreDeterministic) {
  Scene a, b;
  std::string why;
  ASSERT_TRUE(makeProceduralScene("small", {{"seed", 3}}, &a, &why)) << why;
  ASSERT_TRUE(makeProceduralScene("small", {{"seed", 3}}, &b, &why)) << why;
  ASSERT_EQ(a.textures.size(), b.textures.size());
  for (std::size_t i = 0; i < a.textures.size(); ++i) {
    EXPECT_EQ(cv::norm(a.textures[i].rgb, b.textures[i].rgb, cv::NORM_INF), 0.0);
  }
  Scene c;
  ASSERT_TRUE(makeProceduralScene("small", {{"seed", 4}}, &c, &why)) << why;
  EXPECT_GT(cv::norm(a.textures[1].rgb, c.textures[1].rgb, cv::NORM_L1), 0.0);
}

TEST(SceneMeshes, LoadsObjPlyAndColladaModels) {
  {
    Scene scene;
    std::string why;
    MeshPlacement placement;
    placement.scale = Eigen::Vector3d::Constant(2.0);
    placement.T_W_M.translation() << 10, 0, 1;
    ASSERT_TRUE(appendMeshFile(kModels + "/OBJ/box.obj", placement, &scene, &why)) << why;
    ASSERT_EQ(scene.meshes.size(), 1u);
    EXPECT_EQ(scene.meshes[0].triangleCount(), 12u);
    scene.updateTargetBox();
    // box.obj is the unit cube around the origin: scaled by 2, moved to (10, 0, 1).
    EXPECT_TRUE(scene.target_box_W.min_W.isApprox(Eigen::Vector3d(9, -1, 0), 1e-6));
    EXPECT_TRUE(scene.target_box_W.max_W.isApprox(Eigen::Vector3d(11, 1, 2), 1e-6));
  }
  {
    // y_up: the model's y axis (scaled by 2) becomes world z; its z becomes world -y.
    Scene scene;
    std::string why;
    MeshPlacement placement;
    placement.scale << 1.0, 2.0, 3.0;
    placement.up_axis = UpAxis::kYUp;
    ASSERT_TRUE(appendMeshFile(kModels + "/OBJ/box.obj", placement, &scene, &why)) << why;
    scene.updateTargetBox();
    EXPECT_TRUE(scene.target_box_W.size().isApprox(Eigen::Vector3d(1, 3, 2), 1e-6))
        << scene.target_box_W.size().transpose();
  }
  {
    Scene scene;
    std::string why;
    ASSERT_TRUE(appendMeshFile(kModels + "/PLY/cube.ply", MeshPlacement(), &scene, &why)) << why;
    EXPECT_EQ(scene.triangleCount(), 12u);
  }
  {
    // Textured OBJ (five JPEG textures, Windows paths in the .mtl).
    Scene scene;
    std::string why;
    ASSERT_TRUE(appendMeshFile(kModels + "/OBJ/spider.obj", MeshPlacement(), &scene, &why)) << why;
    EXPECT_GT(scene.triangleCount(), 100u);
    EXPECT_GE(scene.textures.size(), 3u);
    int textured = 0;
    for (const Mesh& m : scene.meshes) textured += m.texture >= 0 ? 1 : 0;
    EXPECT_GT(textured, 0);
  }
  {
    // COLLADA with a JPEG texture.
    Scene scene;
    std::string why;
    MeshPlacement placement;
    placement.up_axis = UpAxis::kYUp;
    ASSERT_TRUE(appendMeshFile(kModels + "/Collada/sphere.dae", placement, &scene, &why)) << why;
    EXPECT_GT(scene.triangleCount(), 100u);
    EXPECT_TRUE(scene.isValid(&why) || why.find("bounding_box") != std::string::npos) << why;
  }
  {
    // COLLADA with a TGA texture (OpenCV cannot read TGA; the importer decodes it).
    Scene scene;
    std::string why;
    ASSERT_TRUE(appendMeshFile(kModels + "/Collada/duck.dae", MeshPlacement(), &scene, &why))
        << why;
    ASSERT_EQ(scene.textures.size(), 1u);
    EXPECT_EQ(scene.textures[0].rgb.type(), CV_8UC3);
    EXPECT_GT(scene.textures[0].rgb.cols, 64);
    EXPECT_GT(cv::norm(scene.textures[0].rgb, cv::NORM_L1), 0.0);
    bool textured = false;
    for (const Mesh& m : scene.meshes) textured = textured || (m.texture == 0 && !m.uvs.empty());
    EXPECT_TRUE(textured);
  }
}

TEST(SceneMeshes, DecodesRleTgaAndRejectsTruncatedOnes) {
  // 4x2, RLE true colour, top-down: a run of 4 red pixels, then 4 raw pixels (B, G, R).
  std::vector<unsigned char> tga = {0, 0, 10, 0, 0, 0, 0, 0, 0, 0, 0, 0, 4, 0, 2, 0, 24, 0x20};
  for (unsigned char c : {0x83, 0, 0, 255, 0x03, 255, 0, 0, 0, 255, 0, 10, 20, 30, 40, 50, 60}) {
    tga.push_back(c);
  }
  const cv::Mat bgr = internal::decodeTga(tga);
  ASSERT_EQ(bgr.type(), CV_8UC3);
  ASSERT_EQ(bgr.size(), cv::Size(4, 2));
  EXPECT_EQ(bgr.at<cv::Vec3b>(0, 0), cv::Vec3b(0, 0, 255));
  EXPECT_EQ(bgr.at<cv::Vec3b>(0, 3), cv::Vec3b(0, 0, 255));
  EXPECT_EQ(bgr.at<cv::Vec3b>(1, 0), cv::Vec3b(255, 0, 0));
  EXPECT_EQ(bgr.at<cv::Vec3b>(1, 3), cv::Vec3b(40, 50, 60));
  tga.pop_back();
  EXPECT_TRUE(internal::decodeTga(tga).empty());
}

TEST(SceneYaml, ModelSceneLoadsWithTexturedDuckAndSpider) {
  Scene scene;
  std::string why;
  ASSERT_TRUE(loadScene(kData + "/models.yaml", &scene, &why)) << why;
  EXPECT_GT(scene.targetTriangleCount(), 5000u);
  // Both models stand on the ground (y-up converted): nothing far below z = 0.
  EXPECT_GT(scene.target_box_W.min_W.z(), -0.2);
  EXPECT_GT(scene.target_box_W.max_W.z(), 1.0);
  EXPECT_GE(scene.textures.size(), 5u);
}

TEST(SceneMeshes, MissingTextureAndBrokenFilesAreErrorsNamingTheFile) {
  Scene scene;
  std::string why;
  EXPECT_FALSE(appendMeshFile(kData + "/missing_texture.obj", MeshPlacement(), &scene, &why));
  EXPECT_NE(why.find("no_such_texture.png"), std::string::npos) << why;
  EXPECT_FALSE(appendMeshFile(kData + "/no_such_model.obj", MeshPlacement(), &scene, &why));
  EXPECT_NE(why.find("no_such_model.obj"), std::string::npos) << why;
  EXPECT_FALSE(appendMeshFile(kData + "/broken.obj", MeshPlacement(), &scene, &why));
  EXPECT_NE(why.find("broken.obj"), std::string::npos) << why;
  const std::string garbage = "ply\nformat ascii 1.0\nelement vertex 99999999999\nend_header\n1 2";
  EXPECT_FALSE(
      appendMeshMemory(garbage.data(), garbage.size(), "ply", "", MeshPlacement(), &scene, &why));
  // A malformed property line once made assimp loop forever (found by the fuzz target).
  const std::string hang =
      "ply\nformat ascii 1.0\nelement vertex 8\nproperty float32 x\nprope\xff\xff"
      "rty floa\xfe\nend_header\n0 0 0\n";
  EXPECT_FALSE(
      appendMeshMemory(hang.data(), hang.size(), "ply", "", MeshPlacement(), &scene, &why));
  EXPECT_NE(why.find("PLY header line 5"), std::string::npos) << why;
  const std::string unterminated = "ply\nformat ascii 1.0\n  texel_m: end_header";
  EXPECT_FALSE(appendMeshMemory(unterminated.data(), unterminated.size(), "ply", "",
                                MeshPlacement(), &scene, &why));
  EXPECT_NE(why.find("end_header"), std::string::npos) << why;
  const std::string magic = std::string("ply\a\0\0\0\nformat ascii 1.0\n", 25) + "end_header\n";
  EXPECT_FALSE(
      appendMeshMemory(magic.data(), magic.size(), "ply", "", MeshPlacement(), &scene, &why));
  EXPECT_NE(why.find("first line must be 'ply'"), std::string::npos) << why;
  // Faces without indices pass assimp's validation but abort the process in its
  // triangulation step (found by the fuzz target): rejected before that step.
  EXPECT_FALSE(appendMeshFile(kData + "/zero_index_faces.ply", MeshPlacement(), &scene, &why));
  EXPECT_NE(why.find("has no vertices"), std::string::npos) << why;
  // ... while an old Blender header with a bare comment line still loads.
  Scene wuson;
  EXPECT_TRUE(appendMeshFile(kModels + "/PLY/Wuson.ply", MeshPlacement(), &wuson, &why)) << why;
}

/// The whole file as a string.
std::string readFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

/// Replaces the one occurrence of `from` in `text` (the test fails if there is none).
std::string replaced(std::string text, const std::string& from, const std::string& to) {
  const std::size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) text.replace(at, from.size(), to);
  return text;
}

TEST(SceneMeshes, ColladaMemoryBombsAreErrorsNamingTheFileAndTheField) {
  // A stray ']' in a <p> index list: assimp 5.2 read it as a 0 without moving past it and
  // grew an index array to 2.4 GB (found by the fuzz target; the seed
  // test/fuzz/scene_corpus/regression_collada_p_stray_char_oom).
  const std::string name = "regression_collada_p_stray_char.dae";
  const std::string file = kData + "/" + name;
  Scene scene;
  std::string why;
  EXPECT_FALSE(appendMeshFile(file, MeshPlacement(), &scene, &why));
  EXPECT_NE(why.find(file + ": COLLADA line 158: <p> (in <triangles>): ']'"), std::string::npos)
      << why;
  // The fuzz target's path: the same bytes from memory.
  const std::string bytes = readFile(file);
  ASSERT_GT(bytes.size(), 9000u);
  EXPECT_FALSE(
      appendMeshMemory(bytes.data(), bytes.size(), "dae", "", MeshPlacement(), &scene, &why));
  EXPECT_NE(why.find("<memory.dae>: COLLADA line 158: <p>"), std::string::npos) << why;
  // Through the scene loader.
  const std::string err = parseError(kMinimal + "meshes:\n  - {file: " + name + "}\n");
  EXPECT_NE(err.find(name), std::string::npos) << err;
  EXPECT_NE(err.find("<p> (in <triangles>)"), std::string::npos) << err;
  EXPECT_TRUE(scene.meshes.empty());

  // Without the stray character it is a valid cube.
  const std::string cube = replaced(bytes, "5 5]6 0", "5 5 6 0");
  ASSERT_TRUE(appendMeshMemory(cube.data(), cube.size(), "dae", "", MeshPlacement(), &scene, &why))
      << why;
  EXPECT_EQ(scene.triangleCount(), 12u);
  // Declared counts that the document's bytes could not hold (assimp reserves memory for
  // them before reading the values).
  const std::vector<std::pair<std::string, std::string>> bombs = {
      {replaced(cube, "count=\"24\"", "count=\"1000000000\""),
       "<float_array count=\"1000000000\"> declares 1000000000 values"},
      {replaced(cube, "<accessor count=\"8\"", "<accessor count=\"80000\""),
       "<accessor count=\"80000\" offset=\"0\" stride=\"3\">"},
      {replaced(cube, "<triangles count=\"12\"", "<triangles count=\"400000000\""),
       "<triangles count=\"400000000\">"},
      // 12 triangles with 301 indices per vertex: 10836 indices in 9711 bytes.
      {replaced(cube, "<input offset=\"1\"", "<input offset=\"300\""),
       "line 155: <triangles count=\"12\"> (its <p> indices, 301 per vertex) declares 10836"},
      {replaced(cube, "<input offset=\"1\"", "<input offset=\"0x7fffffff\""),
       "<input offset=\"0x7fffffff\">: not a decimal number"},
      {replaced(cube, "<p>0 0 2", "<vcount>99999 3</vcount><p>0 0 2"),
       "<vcount> (its sum) declares 100002 values"},
      {replaced(cube, "<p>0 0 2", "<p>0 &#93; 2"), "<p> (in <triangles>): '&'"},
      {replaced(cube, "<p>0 0 2", "<p>0 <!-- --> 2"), "<p> holds something other than numbers"},
  };
  for (const auto& [doc, field] : bombs) {
    Scene bomb;
    EXPECT_FALSE(appendMeshMemory(doc.data(), doc.size(), "dae", "", MeshPlacement(), &bomb, &why));
    EXPECT_NE(why.find(field), std::string::npos) << why;
  }
}

TEST(SceneMeshes, RealColladaModelsPassTheGuard) {
  // Every COLLADA model of assimp-testmodels that assimp 5.2 reads (not cube_UTF16LE.dae,
  // "malformed XML", nor library_animation_clips.dae, a bad number): a byte order mark, XML
  // entities, tristrips, polygons, instance nodes, two UV sets, vertex colours, cameras,
  // lights, animations, upper-case extensions.
  std::istringstream models(
      "COLLADA.dae COLLADA_triangulate.dae Cinema4D.dae ConcavePolygon.dae "
      "anims_with_full_rotations_between_keys.DAE box_nested_animation.dae cameras.dae "
      "cube_UTF8BOM.dae cube_emptyTags.dae cube_triangulate.dae cube_tristrips.dae "
      "cube_with_2UVs.DAE cube_xmlspecialchars.dae duck.dae duck_triangulate.dae "
      "earthCylindrical.DAE kwxport_test_vcolors.dae lights.dae regr01.dae sphere.dae "
      "sphere_triangulate.dae teapot_instancenodes.DAE teapots.DAE");
  // Two name texture images that the package does not ship: those fail on the texture,
  // never on the guard, from a file or (with no texture directory) from memory.
  int loaded = 0;
  for (std::string model; models >> model;) {
    const std::string path = kModels + "/Collada/" + model;
    Scene scene;
    std::string why;
    if (appendMeshFile(path, MeshPlacement(), &scene, &why)) {
      ++loaded;
      EXPECT_GT(scene.triangleCount(), 0u) << model;
    } else {
      EXPECT_NE(why.find("texture"), std::string::npos) << why;
    }
    EXPECT_EQ(why.find("COLLADA line"), std::string::npos) << why;
    const std::string bytes = readFile(path);
    Scene mem;
    why.clear();
    if (!appendMeshMemory(bytes.data(), bytes.size(), "dae", "", MeshPlacement(), &mem, &why)) {
      EXPECT_NE(why.find("texture"), std::string::npos) << model << ": " << why;
    }
    EXPECT_EQ(why.find("COLLADA line"), std::string::npos) << model << ": " << why;
  }
  EXPECT_EQ(loaded, 21);
  // UTF-16: assimp 5.2 says "malformed XML", the guard sees NUL bytes.
  Scene utf16;
  std::string why;
  EXPECT_FALSE(
      appendMeshFile(kModels + "/Collada/cube_UTF16LE.dae", MeshPlacement(), &utf16, &why));
  EXPECT_NE(why.find("NUL byte"), std::string::npos) << why;
}

TEST(SceneYaml, ErrorsNameTheFileAndTheField) {
  Scene scene;
  std::string why;
  EXPECT_FALSE(loadScene(kData + "/nope.yaml", &scene, &why));
  EXPECT_NE(why.find("nope.yaml"), std::string::npos) << why;

  struct Case {
    std::string yaml;
    std::string expected;
  };
  const std::vector<Case> cases = {
      {"meshes: [ {file: [1, 2}\n", "malformed YAML"},
      {"- 1\n- 2\n", "must be a map"},
      {kMinimal + "meshes:\n  - {file: missing.obj}\n", "meshes[0].file"},
      {kMinimal + "meshes:\n  - {file: missing_texture.obj}\n", "no_such_texture.png"},
      {kMinimal + "meshes:\n  - {scale: 2}\n", "meshes[0].file: missing"},
      {kMinimal + "meshes:\n  - {file: " + kModels + "/OBJ/box.obj, scale: 0}\n",
       "meshes[0].scale"},
      {kMinimal + "meshes:\n  - {file: " + kModels + "/OBJ/box.obj, scale: abc}\n",
       "meshes[0].scale"},
      {kMinimal + "meshes:\n  - {file: " + kModels + "/OBJ/box.obj, role: ground}\n",
       "meshes[0].role"},
      {kMinimal + "meshes:\n  - {file: " + kModels + "/OBJ/box.obj, colour: 1}\n",
       "meshes[0].colour"},
      {kMinimal + "generator: {type: cathedral}\n", "generator.type"},
      {kMinimal + "generator: {type: church, towers: 3}\n", "generator.towers"},
      {kMinimal + "generator: {type: small, texel_m: -1}\n", "generator.texel_m"},
      {"bounding_box: {min: [0, 0, 0], max: [-1, 1, 1]}\ngenerator: {type: small}\n",
       "bounding_box"},
      {"bounding_box: {min: [0, 0], max: [1, 1, 1]}\ngenerator: {type: small}\n",
       "bounding_box.min"},
      {"generator: {type: small}\nstart_pose: {position: [50, 0, 1]}\n", "start_pose.position"},
      {"generator: {type: small}\nstart_pose: {position: [0, 0, 1], yaw: 3}\n", "start_pose.yaw"},
      {"generator: {type: small}\nground: {texture: missing.png}\n", "ground.texture"},
      {"generator: {type: small}\nground: {size_m: -3}\n", "ground.size_m"},
      {"generator: {type: small}\nsky_color: [2, 0, 0]\n", "sky_color"},
      {"generator: {type: small}\nwind: 3\n", "wind"},
      {"bounding_box: {min: [-5, -5, 0], max: [5, 5, 5]}\n", "meshes"},
  };
  for (const Case& c : cases) {
    const std::string err = parseError(c.yaml);
    EXPECT_NE(err.find(c.expected), std::string::npos) << "yaml:\n" << c.yaml << "error: " << err;
    EXPECT_EQ(err.rfind("test.yaml", 0), 0u) << err;
  }
  // And a good one with a model file, a pose and the 'other' role.
  Scene ok;
  const std::string err = parseError(kMinimal + "meshes:\n  - {file: " + kModels +
                                         "/OBJ/box.obj, position: [1, 2, 0.5], yaw_deg: 30, "
                                         "role: other}\n  - {file: " +
                                         kModels + "/PLY/cube.ply, scale: [1, 2, 3]}\n",
                                     &ok);
  EXPECT_EQ(err, "");
  EXPECT_EQ(ok.meshes.size(), 2u);  // no ground: not asked for
  EXPECT_EQ(ok.meshes[0].role, MeshRole::kOther);
}

TEST(GroundTruth, ExportsTargetMeshAndDenseSampleWithoutTheGround) {
  Scene scene;
  std::string why;
  ASSERT_TRUE(makeProceduralScene("small", {}, &scene, &why)) << why;
  const SurfaceSample sample = sampleTargetSurface(scene, 0.05);
  // Area of the house: walls 2 * (6 + 4) * 3 + two gables 4 * 2 / 2 * 2 + roof 2 * 6 * sqrt(8).
  const double area = 60.0 + 8.0 + 12.0 * std::sqrt(8.0);
  EXPECT_NEAR(sample.points_W.size(), area / (0.05 * 0.05), 0.02 * area / (0.05 * 0.05));
  for (const Eigen::Vector3f& p : sample.points_W) {
    ASSERT_GE(p.z(), -1e-4f);
    ASSERT_TRUE(scene.target_box_W.contains(p.cast<double>() * (1.0 - 1e-6)));
  }
  const std::string dir = ::testing::TempDir() + "/amvs_gt_test";
  ASSERT_TRUE(exportGroundTruth(scene, dir, 0.1, &why)) << why;
  for (const char* name : {"/target_mesh.ply", "/target_points.ply"}) {
    std::ifstream in(dir + name, std::ios::binary);
    ASSERT_TRUE(in.good()) << name;
    std::string line;
    std::getline(in, line);
    EXPECT_EQ(line, "ply");
  }
  std::ifstream mesh(dir + "/target_mesh.ply", std::ios::binary);
  std::string text((std::istreambuf_iterator<char>(mesh)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("element face " + std::to_string(scene.targetTriangleCount())),
            std::string::npos);
  EXPECT_FALSE(exportGroundTruth(scene, "/proc/no_such_dir/x", 0.1, &why));
  EXPECT_NE(why.find("/proc/no_such_dir/x"), std::string::npos) << why;
}

TEST(GroundTruth, VisibilityFilterDropsSurfacesHiddenInsideTheStructure) {
  Scene scene;
  std::string why;
  ASSERT_TRUE(makeProceduralScene("small", {}, &scene, &why)) << why;
  // A floor inside the closed house: part of the target mesh, but nobody can see it.
  Mesh floor;
  floor.name = "hidden_floor";
  floor.positions_W = {{-2, -1.5f, 1}, {2, -1.5f, 1}, {2, 1.5f, 1}, {-2, 1.5f, 1}};
  floor.normals_W.assign(4, Eigen::Vector3f::UnitZ());
  floor.indices = {0, 1, 2, 0, 2, 3};
  scene.meshes.push_back(floor);
  scene.updateTargetBox();
  SurfaceSample sample = sampleTargetSurface(scene, 0.1);
  std::size_t hidden_before = 0;
  for (const auto& p : sample.points_W) hidden_before += std::fabs(p.z() - 1.f) < 1e-4f ? 1 : 0;
  const std::size_t before = sample.points_W.size();
  ASSERT_GT(hidden_before, 1000u);
  ASSERT_TRUE(filterVisibleSamples(scene, &sample, &why)) << why;
  std::size_t hidden_after = 0;
  for (const auto& p : sample.points_W) hidden_after += std::fabs(p.z() - 1.f) < 1e-4f ? 1 : 0;
  EXPECT_EQ(hidden_after, 0u);
  // Every sample on the outside of the house stays.
  EXPECT_GE(sample.points_W.size(), (before - hidden_before) * 99 / 100);
}

TEST(GroundTruth, VisibilityFilterDropsASurfaceJustUnderAnother) {
  // Where two roofs meet, each runs on a little under the other: hidden, but within the
  // rendered depth's tolerance. Here a plate 5 cm under the small house's south roof slope
  // (45 degrees, from y -2 at 3 m to the ridge at y 0, 5 m), facing the same way.
  Scene scene;
  std::string why;
  ASSERT_TRUE(makeProceduralScene("small", {}, &scene, &why)) << why;
  const Eigen::Vector3f n = Eigen::Vector3f(0.f, -1.f, 1.f).normalized();
  const Eigen::Vector3f under = -0.05f * n;
  Mesh plate;
  plate.name = "plate_under_the_roof";
  plate.positions_W = {Eigen::Vector3f(-2.5f, -1.7f, 3.3f) + under,
                       Eigen::Vector3f(2.5f, -1.7f, 3.3f) + under,
                       Eigen::Vector3f(2.5f, -0.3f, 4.7f) + under,
                       Eigen::Vector3f(-2.5f, -0.3f, 4.7f) + under};
  plate.normals_W.assign(4, n);
  plate.indices = {0, 1, 2, 0, 2, 3};
  scene.meshes.push_back(plate);
  scene.updateTargetBox();
  SurfaceSample sample = sampleTargetSurface(scene, 0.1);
  auto on_plate = [&](const Eigen::Vector3f& p) {
    return std::fabs((p - plate.positions_W[0]).dot(n)) < 1e-3f && std::fabs(p.x()) <= 2.5f &&
           p.y() > -1.8f && p.y() < -0.2f;
  };
  auto on_roof = [&](const Eigen::Vector3f& p) {
    return std::fabs((p - Eigen::Vector3f(0.f, -2.f, 3.f)).dot(n)) < 1e-3f && p.y() < 0.f;
  };
  std::size_t plate_before = 0, roof_before = 0;
  for (const auto& p : sample.points_W) {
    plate_before += on_plate(p) ? 1 : 0;
    roof_before += on_roof(p) ? 1 : 0;
  }
  ASSERT_GT(plate_before, 500u);
  ASSERT_GT(roof_before, 1000u);
  ASSERT_TRUE(filterVisibleSamples(scene, &sample, &why)) << why;
  std::size_t plate_after = 0, roof_after = 0;
  for (const auto& p : sample.points_W) {
    plate_after += on_plate(p) ? 1 : 0;
    roof_after += on_roof(p) ? 1 : 0;
  }
  EXPECT_EQ(plate_after, 0u);
  EXPECT_GE(roof_after, roof_before * 99 / 100);
}

}  // namespace
}  // namespace sim
}  // namespace active_mvs
