// Scene YAML (format in docs/simulator.md). Every error names the file and the field.
#include <algorithm>
#include <cmath>
#include <fstream>
#include <set>
#include <sstream>

#include <sys/stat.h>

#include <yaml-cpp/yaml.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "active_mvs/sim/scene.h"
#include "scene_internal.h"

namespace active_mvs {
namespace sim {
namespace {

constexpr double kDegToRad = 3.14159265358979323846 / 180.0;

/// A field error: "field: message".
struct FieldError {
  std::string field;
  std::string message;
};

void checkKeys(const YAML::Node& node, const std::string& field,
               const std::set<std::string>& allowed) {
  if (!node.IsMap()) throw FieldError{field, "must be a map"};
  for (const auto& kv : node) {
    std::string key;
    try {
      key = kv.first.as<std::string>();
    } catch (const YAML::Exception&) {
      throw FieldError{field, "keys must be strings"};
    }
    if (allowed.count(key) == 0) {
      std::string list;
      for (const std::string& a : allowed) list += " " + a;
      throw FieldError{field.empty() ? key : field + "." + key,
                       "unknown field (known:" + list + ")"};
    }
  }
}

double getDouble(const YAML::Node& node, const std::string& field) {
  if (!node.IsScalar()) throw FieldError{field, "must be a number"};
  double v = 0.0;
  try {
    v = node.as<double>();
  } catch (const YAML::Exception&) {
    throw FieldError{field, "must be a number, got '" + node.Scalar() + "'"};
  }
  if (!std::isfinite(v)) throw FieldError{field, "must be finite"};
  return v;
}

double getDouble(const YAML::Node& parent, const std::string& key, const std::string& field,
                 double def) {
  const YAML::Node n = parent[key];
  if (!n) return def;
  return getDouble(n, field);
}

bool getBool(const YAML::Node& parent, const std::string& key, const std::string& field, bool def) {
  const YAML::Node n = parent[key];
  if (!n) return def;
  try {
    return n.as<bool>();
  } catch (const YAML::Exception&) {
    throw FieldError{field, "must be true or false"};
  }
}

std::string getString(const YAML::Node& node, const std::string& field) {
  if (!node.IsScalar()) throw FieldError{field, "must be a string"};
  return node.Scalar();
}

Eigen::Vector3d getVector3(const YAML::Node& node, const std::string& field) {
  if (!node.IsSequence() || node.size() != 3)
    throw FieldError{field, "must be a list of 3 numbers"};
  Eigen::Vector3d v;
  for (int i = 0; i < 3; ++i) v[i] = getDouble(node[i], field + "[" + std::to_string(i) + "]");
  return v;
}

Eigen::Vector3f getColor(const YAML::Node& node, const std::string& field) {
  const Eigen::Vector3d c = getVector3(node, field);
  if ((c.array() < 0.0).any() || (c.array() > 1.0).any()) {
    throw FieldError{field, "colour components must be in [0, 1]"};
  }
  return c.cast<float>();
}

std::string resolve(const std::string& base_dir, const std::string& path) {
  if (path.empty() || path[0] == '/' || base_dir.empty()) return path;
  return base_dir + "/" + path;
}

/// A pose: position [x, y, z] and either rpy_deg [r, p, y] or yaw_deg.
common::Transform getPose(const YAML::Node& node, const std::string& field) {
  checkKeys(node, field, {"position", "rpy_deg", "yaw_deg"});
  common::Transform T = common::Transform::Identity();
  if (node["position"]) T.translation() = getVector3(node["position"], field + ".position");
  if (node["rpy_deg"] && node["yaw_deg"])
    throw FieldError{field, "give rpy_deg or yaw_deg, not both"};
  Eigen::Vector3d rpy = Eigen::Vector3d::Zero();
  if (node["rpy_deg"]) rpy = getVector3(node["rpy_deg"], field + ".rpy_deg") * kDegToRad;
  if (node["yaw_deg"]) rpy.z() = getDouble(node["yaw_deg"], field + ".yaw_deg") * kDegToRad;
  T.linear() = (Eigen::AngleAxisd(rpy.z(), Eigen::Vector3d::UnitZ()) *
                Eigen::AngleAxisd(rpy.y(), Eigen::Vector3d::UnitY()) *
                Eigen::AngleAxisd(rpy.x(), Eigen::Vector3d::UnitX()))
                   .toRotationMatrix();
  return T;
}

AlignedBox getBox(const YAML::Node& node, const std::string& field) {
  checkKeys(node, field, {"min", "max"});
  if (!node["min"] || !node["max"]) throw FieldError{field, "needs min and max"};
  AlignedBox box;
  box.min_W = getVector3(node["min"], field + ".min");
  box.max_W = getVector3(node["max"], field + ".max");
  if (!box.isValid(true)) throw FieldError{field, "min must be < max on every axis"};
  return box;
}

void parseGround(const YAML::Node& node, const std::string& base_dir, Scene* scene) {
  const std::string f = "ground";
  checkKeys(node, f,
            {"enabled", "height_m", "size_m", "tile_m", "texture", "texel_m", "contrast", "seed",
             "color"});
  GroundPlane& g = scene->ground;
  g.enabled = getBool(node, "enabled", f + ".enabled", true);
  g.height_m = getDouble(node, "height_m", f + ".height_m", 0.0);
  g.size_m = getDouble(node, "size_m", f + ".size_m", 160.0);
  if (!(g.size_m > 0.0 && g.size_m <= 100000.0))
    throw FieldError{f + ".size_m", "must be in (0, 1e5]"};
  g.texture_tile_m = getDouble(node, "tile_m", f + ".tile_m", 16.0);
  if (!(g.texture_tile_m > 0.0)) throw FieldError{f + ".tile_m", "must be > 0"};
  if (node["color"]) g.color_rgb = getColor(node["color"], f + ".color");
  g.texture = -1;
  if (node["texture"]) {
    const std::string tex = getString(node["texture"], f + ".texture");
    if (tex == "procedural") {
      const double texel = getDouble(node, "texel_m", f + ".texel_m", 0.02);
      const double contrast = getDouble(node, "contrast", f + ".contrast", 0.25);
      const double seed = getDouble(node, "seed", f + ".seed", 7);
      if (!(texel > 0.0) || g.texture_tile_m / texel > internal::kMaxTextureSide + 64) {
        throw FieldError{f + ".texel_m", "must be > 0 and give at most 4096 texels per tile"};
      }
      if (!(contrast >= 0.0 && contrast <= 1.0))
        throw FieldError{f + ".contrast", "must be in [0, 1]"};
      if (!(seed >= 0.0 && seed <= 1e9)) throw FieldError{f + ".seed", "must be in [0, 1e9]"};
      scene->textures.push_back(
          Texture{"ground", internal::paintGround(g.texture_tile_m, texel, contrast,
                                                  static_cast<std::uint64_t>(seed))});
    } else {
      const std::string path = resolve(base_dir, tex);
      cv::Mat bgr;
      struct stat st;
      if (stat(path.c_str(), &st) == 0 && S_ISREG(st.st_mode))
        bgr = cv::imread(path, cv::IMREAD_COLOR);
      if (bgr.empty()) throw FieldError{f + ".texture", "cannot read image '" + path + "'"};
      Texture t;
      t.name = path;
      cv::cvtColor(bgr, t.rgb, cv::COLOR_BGR2RGB);
      scene->textures.push_back(t);
    }
    g.texture = static_cast<int>(scene->textures.size()) - 1;
  }
}

void parseMesh(const YAML::Node& node, const std::string& field, const std::string& base_dir,
               Scene* scene) {
  checkKeys(node, field,
            {"file", "model", "position", "rpy_deg", "yaw_deg", "scale", "y_up", "role"});
  if (!node["file"] && !node["model"]) {
    throw FieldError{field + ".file",
                     "missing (give a mesh file, or `model:` a Gazebo model folder)"};
  }
  if (node["file"] && node["model"]) throw FieldError{field, "give file or model, not both"};
  const std::string key = node["file"] ? "file" : "model";
  const std::string path = resolve(base_dir, getString(node[key], field + "." + key));
  MeshPlacement placement;
  YAML::Node pose;
  for (const char* k : {"position", "rpy_deg", "yaw_deg"}) {
    if (node[k]) pose[k] = node[k];
  }
  if (pose.size() > 0) placement.T_W_M = getPose(pose, field);
  if (node["scale"]) {
    const YAML::Node s = node["scale"];
    placement.scale = s.IsSequence() ? getVector3(s, field + ".scale")
                                     : Eigen::Vector3d::Constant(getDouble(s, field + ".scale"));
    if ((placement.scale.array().abs() < 1e-9).any())
      throw FieldError{field + ".scale", "must be non-zero"};
  }
  // Without y_up a COLLADA file's own <up_axis> decides; y_up overrides it.
  if (node["y_up"]) {
    placement.up_axis = getBool(node, "y_up", field + ".y_up", false) ? UpAxis::kYUp : UpAxis::kZUp;
  }
  if (node["role"]) {
    const std::string role = getString(node["role"], field + ".role");
    if (role == "target") {
      placement.role = MeshRole::kTarget;
    } else if (role == "other") {
      placement.role = MeshRole::kOther;
    } else {
      throw FieldError{field + ".role", "must be 'target' or 'other', got '" + role + "'"};
    }
  }
  std::string why;
  const bool ok = key == "model" ? appendGazeboModel(path, placement, scene, &why)
                                 : appendMeshFile(path, placement, scene, &why);
  if (!ok) throw FieldError{field + "." + key, why};
}

std::string vectorText(const Eigen::Vector3d& v) {
  std::ostringstream s;
  s.precision(6);
  s << "[" << v.x() << ", " << v.y() << ", " << v.z() << "]";
  return s.str();
}

/// A bounding box and start pose from the target's extent where the YAML gives none
/// (a generator has already given its own); each choice goes into scene->notes.
void applyDefaults(bool default_start, Scene* scene) {
  const SceneDefaultsConfig config;
  std::string why;
  if (!scene->bounding_box_W.isValid(true)) {
    if (!defaultBoundingBox(*scene, config, &scene->bounding_box_W, &why)) {
      throw FieldError{"bounding_box", "missing, and " + why};
    }
    scene->notes.push_back("bounding_box (default: the target's extent + margins): min " +
                           vectorText(scene->bounding_box_W.min_W) + " max " +
                           vectorText(scene->bounding_box_W.max_W));
  }
  if (default_start) {
    if (!defaultStartPose(*scene, scene->bounding_box_W, config, &scene->T_W_B_start, &why)) {
      throw FieldError{"start_pose", "missing, and " + why};
    }
    const Eigen::Matrix3d R = scene->T_W_B_start.linear();
    std::ostringstream yaw;
    yaw.precision(6);
    yaw << std::atan2(R(1, 0), R(0, 0)) / kDegToRad;
    scene->notes.push_back("start_pose (default: at the box's south edge, facing the target): " +
                           vectorText(scene->T_W_B_start.translation()) + ", yaw_deg " + yaw.str());
  }
}

void parseRoot(const YAML::Node& root, const std::string& base_dir, Scene* scene) {
  checkKeys(root, "",
            {"name", "generator", "ground", "bounding_box", "target_box", "start_pose", "meshes",
             "sky_color", "sun_direction"});
  if (root["name"]) scene->name = getString(root["name"], "name");
  // Boxes and start pose first, so that a generator only fills in what is missing.
  bool have_bbox = false, have_start = false;
  if (root["bounding_box"]) {
    scene->bounding_box_W = getBox(root["bounding_box"], "bounding_box");
    have_bbox = true;
  }
  if (root["start_pose"]) {
    scene->T_W_B_start = getPose(root["start_pose"], "start_pose");
    have_start = true;
  }
  if (root["sky_color"]) scene->sky_rgb = getColor(root["sky_color"], "sky_color");
  if (root["sun_direction"]) {
    scene->sun_direction_W = getVector3(root["sun_direction"], "sun_direction");
    if (scene->sun_direction_W.norm() < 1e-9) throw FieldError{"sun_direction", "must be non-zero"};
  }
  if (root["ground"]) {
    parseGround(root["ground"], base_dir, scene);
  } else {
    scene->ground.enabled = false;
  }
  if (root["generator"]) {
    const YAML::Node g = root["generator"];
    if (!g.IsMap()) throw FieldError{"generator", "must be a map with a 'type'"};
    if (!g["type"]) throw FieldError{"generator.type", "missing"};
    const std::string type = getString(g["type"], "generator.type");
    GeneratorParams params;
    for (const auto& kv : g) {
      const std::string key = kv.first.as<std::string>();
      if (key == "type") continue;
      params[key] = getDouble(kv.second, "generator." + key);
    }
    const AlignedBox bbox = scene->bounding_box_W;
    const common::Transform start = scene->T_W_B_start;
    if (!have_bbox) scene->bounding_box_W = AlignedBox();
    std::string why;
    if (!generateStructure(type, params, scene, &why)) {
      throw FieldError{why.rfind("generator", 0) == 0 ? std::string() : "generator", why};
    }
    if (have_bbox) scene->bounding_box_W = bbox;
    if (have_start) scene->T_W_B_start = start;
    if (scene->name.empty()) scene->name = type;
  }
  if (root["meshes"]) {
    const YAML::Node meshes = root["meshes"];
    if (!meshes.IsSequence()) throw FieldError{"meshes", "must be a list"};
    for (std::size_t i = 0; i < meshes.size(); ++i) {
      parseMesh(meshes[i], "meshes[" + std::to_string(i) + "]", base_dir, scene);
    }
  }
  if (!root["generator"] && !root["meshes"])
    throw FieldError{"meshes", "a scene needs meshes or a generator"};
  scene->updateTargetBox();
  if (root["target_box"]) scene->target_box_W = getBox(root["target_box"], "target_box");
  const bool default_box = !scene->bounding_box_W.isValid(true);
  applyDefaults(!root["generator"] && !have_start, scene);
  if (scene->ground.enabled) scene->meshes.push_back(internal::makeGroundMesh(scene->ground));
  if (!scene->bounding_box_W.contains(scene->T_W_B_start.translation())) {
    throw FieldError{"start_pose.position",
                     default_box ? "is outside the default bounding_box (the target's extent + "
                                   "margins): give a bounding_box"
                                 : "is outside the bounding_box"};
  }
  std::string why;
  if (!scene->isValid(&why)) throw FieldError{"", why};
}

/// yaml-cpp parses flow collections recursively: "[[[[..." thousands deep overflows the
/// stack. Returns the deepest [ / { nesting outside quotes and comments.
int flowDepth(const std::string& text) {
  int depth = 0, max_depth = 0;
  char quote = 0;
  bool comment = false;
  for (char c : text) {
    if (comment) {
      comment = c != '\n';
    } else if (quote != 0) {
      if (c == quote) quote = 0;
    } else if (c == '"' || c == '\'') {
      quote = c;
    } else if (c == '#') {
      comment = true;
    } else if (c == '[' || c == '{') {
      max_depth = std::max(max_depth, ++depth);
    } else if (c == ']' || c == '}') {
      depth = std::max(0, depth - 1);
    }
  }
  return max_depth;
}

constexpr int kMaxFlowDepth = 64;

}  // namespace

bool parseScene(const std::string& yaml_text, const std::string& base_dir,
                const std::string& source_name, Scene* scene, std::string* why) {
  *scene = Scene();
  scene->source_path = source_name;
  std::string reason;
  try {
    if (flowDepth(yaml_text) > kMaxFlowDepth) {
      throw FieldError{"", "[ ] / { } nested deeper than 64 levels"};
    }
    const YAML::Node root = YAML::Load(yaml_text);
    if (!root.IsMap()) throw FieldError{"", "the document must be a map"};
    parseRoot(root, base_dir, scene);
    return true;
  } catch (const FieldError& e) {
    reason = source_name + ": " + (e.field.empty() ? "" : e.field + ": ") + e.message;
  } catch (const YAML::Exception& e) {
    reason = source_name + ": malformed YAML: " + e.what();
  } catch (const cv::Exception& e) {
    reason = source_name + ": image error: " + e.what();
  } catch (const std::exception& e) {
    reason = source_name + ": " + e.what();
  }
  if (why != nullptr) *why = reason;
  *scene = Scene();
  return false;
}

bool loadScene(const std::string& yaml_path, Scene* scene, std::string* why) {
  std::ifstream in(yaml_path);
  struct stat st;
  if (stat(yaml_path.c_str(), &st) != 0 || !S_ISREG(st.st_mode) || !in) {
    if (why != nullptr) *why = yaml_path + ": cannot open the scene file";
    return false;
  }
  std::stringstream text;
  text << in.rdbuf();
  const std::size_t slash = yaml_path.find_last_of('/');
  const std::string dir = slash == std::string::npos ? "." : yaml_path.substr(0, slash);
  return parseScene(text.str(), dir, yaml_path, scene, why);
}

}  // namespace sim
}  // namespace active_mvs
