// Scenes from Gazebo model folders (test/data/gazebo_models/barn: model.config, model.sdf,
// a y-up COLLADA file in units of 0.5 m, its texture in materials/textures/), the COLLADA
// file's own up axis and unit, and the bounding box / start pose defaulted from the target.
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "active_mvs/sim/scene.h"

namespace active_mvs {
namespace sim {
namespace {

namespace fs = std::filesystem;

const std::string kGazebo = AMVS_GAZEBO_MODELS_DIR;
const std::string kBarn = kGazebo + "/barn";

std::string readText(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

void writeText(const std::string& path, const std::string& text) {
  fs::create_directories(fs::path(path).parent_path());
  std::ofstream(path, std::ios::binary) << text;
}

std::string replacedIn(std::string text, const std::string& from, const std::string& to) {
  const std::size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) text.replace(at, from.size(), to);
  return text;
}

/// A fresh temporary folder, removed with the fixture.
class TempDir {
 public:
  TempDir() {
    std::string pattern = (fs::temp_directory_path() / "amvs_gazebo_XXXXXX").string();
    path_ = ::mkdtemp(pattern.data()) != nullptr ? pattern : "";
    EXPECT_FALSE(path_.empty());
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

/// A copy of the barn model as dir/barn, its model.sdf replaced by `sdf` if given.
std::string copyBarn(const std::string& dir, const std::string& sdf = "") {
  const std::string to = dir + "/barn";
  fs::create_directories(dir);
  fs::copy(kBarn, to, fs::copy_options::recursive);
  if (!sdf.empty()) writeText(to + "/model.sdf", sdf);
  return to;
}

/// model.sdf of the barn with its one <uri> (and optionally its link <pose>) replaced.
std::string barnSdf(const std::string& uri, const std::string& link_pose = "10 0 0 0 0 0") {
  std::string sdf = readText(kBarn + "/model.sdf");
  sdf = replacedIn(sdf, "model://barn/meshes/barn.dae", uri);
  return replacedIn(sdf, "<pose>10 0 0 0 0 0</pose>", "<pose>" + link_pose + "</pose>");
}

void expectBox(const Scene& scene, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
  EXPECT_TRUE(scene.target_box_W.min_W.isApprox(lo, 1e-5))
      << scene.target_box_W.min_W.transpose() << " expected " << lo.transpose();
  EXPECT_TRUE(scene.target_box_W.max_W.isApprox(hi, 1e-5))
      << scene.target_box_W.max_W.transpose() << " expected " << hi.transpose();
}

TEST(GazeboModel, TrianglesLandWhereTheSdfPosesAndScalesPutThem) {
  // The COLLADA box: x [-4, 4], y (up) [0, 5], z [-3, 3] in units of 0.5 m, i.e. 4 x 3 x
  // 2.5 m once z-up; the visual scales it by (1, 1, 2) and yaws it by 90 degrees, the link
  // moves it 10 m east: x [8.5, 11.5], y [-2, 2], z [0, 5].
  Scene scene;
  std::string why;
  ASSERT_TRUE(appendGazeboModel(kBarn, MeshPlacement(), &scene, &why)) << why;
  ASSERT_EQ(scene.meshes.size(), 1u);
  EXPECT_EQ(scene.meshes[0].triangleCount(), 10u);
  EXPECT_EQ(scene.meshes[0].role, MeshRole::kTarget);
  scene.updateTargetBox();
  expectBox(scene, {8.5, -2, 0}, {11.5, 2, 5});
  EXPECT_TRUE(scene.notes.empty());
  // The triangles face outwards (counter-clockwise seen from outside): the east wall's
  // towards +x, the roof's up.
  const Mesh& m = scene.meshes[0];
  int east = 0, roof = 0;
  for (std::size_t i = 0; i < m.indices.size(); i += 3) {
    const Eigen::Vector3f& a = m.positions_W[m.indices[i]];
    const Eigen::Vector3f& b = m.positions_W[m.indices[i + 1]];
    const Eigen::Vector3f& c = m.positions_W[m.indices[i + 2]];
    const Eigen::Vector3f n = (b - a).cross(c - a).normalized();
    const Eigen::Vector3f centre = (a + b + c) / 3.0f;
    if (std::abs(centre.x() - 11.5f) < 1e-4f) {
      ++east;
      EXPECT_GT(n.x(), 0.99f) << n.transpose();
    }
    if (std::abs(centre.z() - 5.0f) < 1e-4f) {
      ++roof;
      EXPECT_GT(n.z(), 0.99f) << n.transpose();
    }
  }
  EXPECT_EQ(east, 2);
  EXPECT_EQ(roof, 2);

  // The scene entry's pose and uniform scale compose outside the model's: scale 2, yaw 180
  // degrees, moved to (1, 2, 0).
  MeshPlacement placement;
  placement.scale.setConstant(2.0);
  placement.T_W_M.linear() = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  placement.T_W_M.translation() << 1, 2, 0;
  Scene moved;
  ASSERT_TRUE(appendGazeboModel(kBarn + "/", placement, &moved, &why)) << why;
  moved.updateTargetBox();
  expectBox(moved, {-22, -2, 0}, {-16, 6, 10});

  // A non-uniform entry scale applies in the model frame (after the visual's yaw).
  MeshPlacement stretched;
  stretched.scale << 1, 2, 1;
  Scene wide;
  ASSERT_TRUE(appendGazeboModel(kBarn, stretched, &wide, &why)) << why;
  wide.updateTargetBox();
  expectBox(wide, {8.5, -4, 0}, {11.5, 4, 5});
}

TEST(GazeboModel, TextureIsFoundInMaterialsTextures) {
  Scene scene;
  std::string why;
  ASSERT_TRUE(appendGazeboModel(kBarn, MeshPlacement(), &scene, &why)) << why;
  ASSERT_EQ(scene.textures.size(), 1u);
  EXPECT_EQ(scene.textures[0].name, kBarn + "/materials/textures/barn_wall.png");
  ASSERT_EQ(scene.meshes[0].texture, 0);
  EXPECT_EQ(scene.meshes[0].uvs.size(), scene.meshes[0].positions_W.size());
  const cv::Mat& rgb = scene.textures[0].rgb;
  ASSERT_EQ(rgb.size(), cv::Size(32, 32));
  EXPECT_EQ(rgb.at<cv::Vec3b>(0, 0), cv::Vec3b(255, 255, 255));  // the corner mark
  EXPECT_EQ(rgb.at<cv::Vec3b>(4, 16), cv::Vec3b(170, 60, 40));   // barn red, RGB order
}

TEST(GazeboModel, UrisResolveInTheModelBesideItOrOnGazeboModelPath) {
  TempDir tmp;
  Scene scene;
  std::string why;
  // Relative to the SDF file, with and without file://.
  for (const std::string uri : {"meshes/barn.dae", "file://meshes/barn.dae"}) {
    const std::string m = copyBarn(tmp.path() + "/rel" + std::to_string(uri.size()), barnSdf(uri));
    Scene s;
    EXPECT_TRUE(appendGazeboModel(m, MeshPlacement(), &s, &why)) << uri << ": " << why;
  }
  // A model beside it: shed/ uses barn's mesh (and barn's texture).
  copyBarn(tmp.path());
  writeText(tmp.path() + "/shed/model.sdf", barnSdf("model://barn/meshes/barn.dae", "0 0 0 0 0 0"));
  ASSERT_TRUE(appendGazeboModel(tmp.path() + "/shed", MeshPlacement(), &scene, &why)) << why;
  EXPECT_EQ(scene.textures.at(0).name, tmp.path() + "/barn/materials/textures/barn_wall.png");
  // A model in GAZEBO_MODEL_PATH (the test data), not beside it.
  const std::string lone = tmp.path() + "/lone/hut";
  writeText(lone + "/model.sdf", barnSdf("model://barn/meshes/barn.dae"));
  const char* old = std::getenv("GAZEBO_MODEL_PATH");
  const std::string saved = old == nullptr ? "" : old;
  ::setenv("GAZEBO_MODEL_PATH", ("/nonexistent:" + kGazebo).c_str(), 1);
  Scene on_path;
  const bool ok = appendGazeboModel(lone, MeshPlacement(), &on_path, &why);
  ::unsetenv("GAZEBO_MODEL_PATH");
  Scene off_path;
  const bool ok_without = appendGazeboModel(lone, MeshPlacement(), &off_path, &why);
  if (old != nullptr) ::setenv("GAZEBO_MODEL_PATH", saved.c_str(), 1);
  EXPECT_TRUE(ok);
  EXPECT_FALSE(ok_without);
  EXPECT_EQ(why, lone +
                     "/model.sdf: link 'base' visual 'walls': mesh uri "
                     "'model://barn/meshes/barn.dae': no model 'barn' beside 'hut' or in "
                     "GAZEBO_MODEL_PATH");
}

TEST(GazeboModel, ErrorsNameTheFileAndTheElement) {
  TempDir tmp;
  const std::string t = tmp.path();
  struct Case {
    std::string folder;
    std::string expected;
  };
  std::vector<Case> cases;
  // No model.sdf (and no model.config).
  fs::create_directories(t + "/empty/meshes");
  cases.push_back({t + "/empty", t + "/empty: no model.sdf and no model.config"});
  // model.config names an SDF file that is not there.
  const std::string named = copyBarn(t + "/named");
  writeText(named + "/model.config",
            replacedIn(readText(kBarn + "/model.config"), ">model.sdf<", ">barn-1.7.sdf<"));
  cases.push_back({named, named + "/model.config: <sdf> names 'barn-1.7.sdf'"});
  // A uri naming a model that is nowhere.
  const std::string other = copyBarn(t + "/other", barnSdf("model://other/meshes/x.dae"));
  cases.push_back({other, other + "/model.sdf: link 'base' visual 'walls': mesh uri "
                                  "'model://other/meshes/x.dae': no model 'other' beside "
                                  "'barn' or in GAZEBO_MODEL_PATH"});
  // A mesh file that is not there.
  const std::string gone = copyBarn(t + "/gone", barnSdf("model://barn/meshes/gone.dae"));
  cases.push_back({gone, gone +
                             "/model.sdf: link 'base' visual 'walls': mesh uri "
                             "'model://barn/meshes/gone.dae': " +
                             gone + "/meshes/gone.dae: cannot open the model file"});
  // A scheme we do not resolve.
  const std::string pkg = copyBarn(t + "/pkg", barnSdf("package://barn/meshes/barn.dae"));
  cases.push_back({pkg, "mesh uri 'package://barn/meshes/barn.dae': unsupported scheme"});
  // The texture neither beside the mesh nor in materials/textures/.
  const std::string bare = copyBarn(t + "/bare");
  fs::remove_all(bare + "/materials");
  cases.push_back({bare, bare +
                             "/model.sdf: link 'base' visual 'walls': mesh uri "
                             "'model://barn/meshes/barn.dae': " +
                             bare + "/meshes/barn.dae: material '"});
  cases.push_back(
      {bare, "texture (map_Kd / diffuse): cannot read image '" + bare + "/meshes/barn_wall.png'"});
  // Malformed XML: the SDF cut off in the middle.
  const std::string cut = copyBarn(t + "/cut");
  writeText(cut + "/model.sdf", readText(kBarn + "/model.sdf").substr(0, 300));
  cases.push_back({cut, cut + "/model.sdf: malformed XML: line"});
  const std::string bad_config = copyBarn(t + "/bad_config");
  writeText(bad_config + "/model.config", "<model><sdf>model.sdf</model>");
  cases.push_back({bad_config, bad_config + "/model.config: malformed XML: line 1"});
  // A pose with five numbers, a zero scale, a pose relative to another frame.
  const std::string pose =
      copyBarn(t + "/pose", barnSdf("model://barn/meshes/barn.dae", "1 2 3 4 5"));
  cases.push_back({pose, pose + "/model.sdf: link 'base': <pose> must be 6 numbers"});
  const std::string scale = copyBarn(
      t + "/scale", replacedIn(readText(kBarn + "/model.sdf"), "<scale>1 1 2", "<scale>1 0 2"));
  cases.push_back({scale, scale + "/model.sdf: link 'base' visual 'walls': <scale> must be 3 "
                                  "non-zero numbers"});
  const std::string frame = copyBarn(
      t + "/frame",
      replacedIn(readText(kBarn + "/model.sdf"), "<pose>10", "<pose relative_to=\"x\">10"));
  cases.push_back(
      {frame, "link 'base': <pose relative_to=\"x\">: only poses relative to the parent"});
  // No mesh visual at all (a box is skipped with a note).
  const std::string boxes = copyBarn(
      t + "/boxes",
      replacedIn(readText(kBarn + "/model.sdf"),
                 "<mesh>\n            <uri>model://barn/meshes/barn.dae</uri>\n            "
                 "<scale>1 1 2</scale>\n          </mesh>",
                 "<box><size>1 1 1</size></box>"));
  cases.push_back({boxes, boxes + "/model.sdf: model 'barn' has no <visual> with a <mesh>"});
  cases.push_back({t + "/nowhere", t + "/nowhere: not a folder"});
  for (const Case& c : cases) {
    Scene scene;
    std::string why;
    EXPECT_FALSE(appendGazeboModel(c.folder, MeshPlacement(), &scene, &why)) << c.folder;
    EXPECT_NE(why.find(c.expected), std::string::npos)
        << "expected: " << c.expected << "\ngot: " << why;
  }
  // The skipped box visual is said, not silent.
  Scene with_box;
  std::string why;
  const std::string mixed = copyBarn(
      t + "/mixed",
      replacedIn(readText(kBarn + "/model.sdf"), "    </link>",
                 "      <visual name='sign'><geometry><box><size>1 1 1</size></box></geometry>"
                 "</visual>\n    </link>"));
  ASSERT_TRUE(appendGazeboModel(mixed, MeshPlacement(), &with_box, &why)) << why;
  ASSERT_EQ(with_box.notes.size(), 1u);
  EXPECT_NE(with_box.notes[0].find("visual 'sign': <box> geometry skipped"), std::string::npos)
      << with_box.notes[0];
}

/// A folder holding barn.dae with `edit` applied and its texture beside it.
std::string colladaCopy(const TempDir& tmp, const std::string& name, const std::string& from,
                        const std::string& to) {
  const std::string dir = tmp.path() + "/" + name;
  std::string doc = readText(kBarn + "/meshes/barn.dae");
  if (!from.empty()) doc = replacedIn(doc, from, to);
  writeText(dir + "/barn.dae", doc);
  fs::copy_file(kBarn + "/materials/textures/barn_wall.png", dir + "/barn_wall.png");
  return dir + "/barn.dae";
}

TEST(ColladaImport, UpAxisAndUnitOfTheFileAreHonoured) {
  TempDir tmp;
  struct Case {
    std::string name, from, to;
    UpAxis up_axis;
    Eigen::Vector3d lo, hi;
  };
  // File coordinates x [-4, 4], y [0, 5], z [-3, 3], in units of 0.5 m.
  const std::vector<Case> cases = {
      // Y_UP: its y is world z, its z world -y.
      {"y_up", "", "", UpAxis::kFromFile, {-2, -1.5, 0}, {2, 1.5, 2.5}},
      // Z_UP: the file's axes are the world's.
      {"z_up", "Y_UP", "Z_UP", UpAxis::kFromFile, {-2, 0, -1.5}, {2, 2.5, 1.5}},
      // X_UP: its x is world z.
      {"x_up", "Y_UP", "X_UP", UpAxis::kFromFile, {-2.5, -1.5, -2}, {0, 1.5, 2}},
      // <unit meter="1">: twice the size.
      {"metre", "meter=\"0.5\"", "meter=\"1\"", UpAxis::kFromFile, {-4, -3, 0}, {4, 3, 5}},
      // y_up: true / false override the file: the importer's (y-up) output rotated or not.
      // (assimp converts every COLLADA document to Y_UP, so y_up: true is the default's
      // result and y_up: false leaves that conversion in place).
      {"yes", "", "", UpAxis::kYUp, {-2, -1.5, 0}, {2, 1.5, 2.5}},
      {"no", "", "", UpAxis::kZUp, {-2, 0, -1.5}, {2, 2.5, 1.5}},
      {"no_z_up", "Y_UP", "Z_UP", UpAxis::kZUp, {-2, -1.5, -2.5}, {2, 1.5, 0}},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    Scene scene;
    std::string why;
    MeshPlacement placement;
    placement.up_axis = c.up_axis;
    ASSERT_TRUE(appendMeshFile(colladaCopy(tmp, c.name, c.from, c.to), placement, &scene, &why))
        << why;
    scene.updateTargetBox();
    expectBox(scene, c.lo, c.hi);
  }
  // The same through the scene YAML: no y_up honours the file, y_up: false overrides it.
  const std::string dae = colladaCopy(tmp, "yaml", "", "");
  const std::string head =
      "bounding_box: {min: [-9, -9, -9], max: [9, 9, 9]}\nstart_pose: {position: [0, -8, 1]}\n";
  Scene from_file, overridden;
  std::string why;
  ASSERT_TRUE(parseScene(head + "meshes: [{file: " + dae + "}]\n", "", "t.yaml", &from_file, &why))
      << why;
  ASSERT_TRUE(parseScene(head + "meshes: [{file: " + dae + ", y_up: false}]\n", "", "t.yaml",
                         &overridden, &why))
      << why;
  expectBox(from_file, {-2, -1.5, 0}, {2, 1.5, 2.5});
  expectBox(overridden, {-2, 0, -1.5}, {2, 2.5, 1.5});
}

TEST(SceneDefaults, BoxAndStartDefaultFromTheTargetExtent) {
  // test/data/barn_scene.yaml: the barn (3 x 4 x 5 m at the origin) and no box or start.
  Scene scene;
  std::string why;
  ASSERT_TRUE(loadScene(std::string(AMVS_GAZEBO_MODELS_DIR) + "/../barn_scene.yaml", &scene, &why))
      << why;
  expectBox(scene, {-1.5, -2, 0}, {1.5, 2, 5});
  // Margin: half the largest extent (2.5 m), at least 5 m; ceiling 20 % of 5 m, at least 2 m.
  EXPECT_TRUE(scene.bounding_box_W.min_W.isApprox(Eigen::Vector3d(-6.5, -7, 0), 1e-5))
      << scene.bounding_box_W.min_W.transpose();
  EXPECT_TRUE(scene.bounding_box_W.max_W.isApprox(Eigen::Vector3d(6.5, 7, 7), 1e-5))
      << scene.bounding_box_W.max_W.transpose();
  // Start 2 m inside the south edge, 2 m up, facing north (the target).
  EXPECT_TRUE(scene.T_W_B_start.translation().isApprox(Eigen::Vector3d(0, -5, 2), 1e-9))
      << scene.T_W_B_start.translation().transpose();
  EXPECT_TRUE(scene.T_W_B_start.linear().col(0).isApprox(Eigen::Vector3d::UnitY(), 1e-9));
  ASSERT_EQ(scene.notes.size(), 2u);
  EXPECT_NE(scene.notes[0].find("bounding_box (default"), std::string::npos) << scene.notes[0];
  EXPECT_NE(scene.notes[0].find("max [6.5, 7, 7]"), std::string::npos) << scene.notes[0];
  EXPECT_NE(scene.notes[1].find("start_pose (default"), std::string::npos) << scene.notes[1];
  EXPECT_NE(scene.notes[1].find("yaw_deg 90"), std::string::npos) << scene.notes[1];

  // A large target: the margin stops at 14 m, the ceiling at 6 m.
  const std::string big = "meshes: [{model: " + kBarn + ", scale: 10}]\n";
  Scene large;
  ASSERT_TRUE(parseScene(big, "", "t.yaml", &large, &why)) << why;
  EXPECT_NEAR(large.bounding_box_W.min_W.x(), large.target_box_W.min_W.x() - 14.0, 1e-6);
  EXPECT_NEAR(large.bounding_box_W.max_W.z(), large.target_box_W.max_W.z() + 6.0, 1e-6);
  EXPECT_NEAR(large.bounding_box_W.min_W.z(), 0.0, 1e-6);  // no ground: the target's foot

  // An explicit box keeps its value; the start defaults inside it.
  Scene boxed;
  ASSERT_TRUE(
      parseScene("bounding_box: {min: [0, -10, 0], max: [20, 10, 9]}\n"
                 "meshes: [{model: " +
                     kBarn + "}]\n",
                 "", "t.yaml", &boxed, &why))
      << why;
  EXPECT_TRUE(boxed.bounding_box_W.max_W.isApprox(Eigen::Vector3d(20, 10, 9)));
  EXPECT_TRUE(boxed.T_W_B_start.translation().isApprox(Eigen::Vector3d(10, -8, 2), 1e-9));
  EXPECT_EQ(boxed.notes.size(), 1u);

  // Existing scenes keep their explicit values and say nothing.
  Scene small;
  ASSERT_TRUE(loadScene(std::string(AMVS_SCENES_DIR) + "/small.yaml", &small, &why)) << why;
  EXPECT_TRUE(small.notes.empty());
  EXPECT_TRUE(small.bounding_box_W.max_W.isApprox(Eigen::Vector3d(8, 8, 7)));

  // Errors: no target to default from; an explicit start outside the default box.
  EXPECT_FALSE(
      parseScene("meshes: [{model: " + kBarn + ", role: other}]\n", "", "t.yaml", &scene, &why));
  EXPECT_EQ(why, "t.yaml: bounding_box: missing, and no target meshes to default it from");
  EXPECT_FALSE(parseScene("start_pose: {position: [50, 0, 1]}\nmeshes: [{model: " + kBarn + "}]\n",
                          "", "t.yaml", &scene, &why));
  EXPECT_NE(why.find("t.yaml: start_pose.position: is outside the default bounding_box"),
            std::string::npos)
      << why;
  // A box too tight for the default start.
  EXPECT_FALSE(
      parseScene("bounding_box: {min: [8, -2.5, 0], max: [12, 3, 6]}\n"
                 "meshes: [{model: " +
                     kBarn + "}]\n",
                 "", "t.yaml", &scene, &why));
  EXPECT_NE(why.find("t.yaml: start_pose: missing, and the default start"), std::string::npos)
      << why;
}

TEST(SceneYamlModel, ModelEntriesAndTheirErrors) {
  Scene scene;
  std::string why;
  const std::string head =
      "bounding_box: {min: [-30, -30, 0], max: [30, 30, 20]}\nstart_pose: {position: [0, -20, "
      "1]}\n";
  ASSERT_TRUE(parseScene(head + "meshes: [{model: barn, position: [0, 5, 0], role: other}]\n",
                         kGazebo, "t.yaml", &scene, &why))
      << why;
  ASSERT_EQ(scene.meshes.size(), 1u);
  EXPECT_EQ(scene.meshes[0].role, MeshRole::kOther);
  EXPECT_FALSE(parseScene(head + "meshes: [{model: nope}]\n", kGazebo, "t.yaml", &scene, &why));
  EXPECT_EQ(why, "t.yaml: meshes[0].model: " + kGazebo +
                     "/nope: not a folder (a Gazebo model folder holds model.sdf)");
  EXPECT_FALSE(parseScene(head + "meshes: [{model: barn, file: barn/meshes/barn.dae}]\n", kGazebo,
                          "t.yaml", &scene, &why));
  EXPECT_EQ(why, "t.yaml: meshes[0]: give file or model, not both");
}

}  // namespace
}  // namespace sim
}  // namespace active_mvs
