// Gazebo model folders (model.config, model.sdf, meshes/, materials/textures/) as scene
// meshes: the <visual> meshes of the model's links, placed by their poses and scales
// (docs/simulator.md, "Gazebo model folders"). XML through tinyxml2.
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <sstream>
#include <string>
#include <vector>

#include <sys/stat.h>

#include <tinyxml2.h>

#include "active_mvs/sim/scene.h"
#include "scene_internal.h"

namespace active_mvs {
namespace sim {
namespace {

using tinyxml2::XMLElement;

/// A complete message (file and element named), thrown inside this file only.
struct ModelError {
  std::string message;
};

bool isDirectory(const std::string& path) {
  struct stat st;
  return stat(path.c_str(), &st) == 0 && S_ISDIR(st.st_mode);
}

bool isRegularFile(const std::string& path) {
  struct stat st;
  return stat(path.c_str(), &st) == 0 && S_ISREG(st.st_mode);
}

std::string dirOf(const std::string& path) {
  const std::size_t slash = path.find_last_of('/');
  if (slash == std::string::npos) return ".";
  return slash == 0 ? "/" : path.substr(0, slash);
}

std::string baseName(const std::string& path) {
  const std::size_t slash = path.find_last_of('/');
  return slash == std::string::npos ? path : path.substr(slash + 1);
}

std::string joinPath(const std::string& dir, const std::string& path) {
  if (path.empty() || path[0] == '/' || dir.empty()) return path;
  return dir + "/" + path;
}

std::string trimmed(const char* text) {
  const std::string s = text == nullptr ? "" : text;
  const std::size_t b = s.find_first_not_of(" \t\r\n");
  if (b == std::string::npos) return "";
  return s.substr(b, s.find_last_not_of(" \t\r\n") - b + 1);
}

/// SDF files are small; a larger file is not a model description.
constexpr long kMaxXmlBytes = 16L << 20;

std::string readXmlFile(const std::string& path) {
  struct stat st;
  std::ifstream in(path, std::ios::binary);
  if (stat(path.c_str(), &st) != 0 || !S_ISREG(st.st_mode) || !in) {
    throw ModelError{path + ": cannot open the file"};
  }
  if (st.st_size > kMaxXmlBytes) throw ModelError{path + ": larger than 16 MiB"};
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

void parseXml(const std::string& text, const std::string& name, tinyxml2::XMLDocument* doc) {
  if (doc->Parse(text.data(), text.size()) != tinyxml2::XML_SUCCESS) {
    throw ModelError{name + ": malformed XML: line " + std::to_string(doc->ErrorLineNum()) + ": " +
                     doc->ErrorName()};
  }
}

/// The SDF file of a model folder: the <sdf> that model.config names (the highest
/// `version` if it names several), else model.sdf.
std::string sdfFileOf(const std::string& folder) {
  const std::string config = folder + "/model.config";
  if (!isRegularFile(config)) {
    const std::string sdf = folder + "/model.sdf";
    if (!isRegularFile(sdf)) throw ModelError{folder + ": no model.sdf and no model.config"};
    return sdf;
  }
  tinyxml2::XMLDocument doc;
  parseXml(readXmlFile(config), config, &doc);
  const XMLElement* model = doc.FirstChildElement("model");
  if (model == nullptr) throw ModelError{config + ": no <model> root element"};
  const XMLElement* best = nullptr;
  double best_version = -1.0;
  for (const XMLElement* e = model->FirstChildElement("sdf"); e != nullptr;
       e = e->NextSiblingElement("sdf")) {
    const double version = e->DoubleAttribute("version", 0.0);
    if (best == nullptr || version > best_version) {
      best = e;
      best_version = version;
    }
  }
  const std::string name = best == nullptr ? "model.sdf" : trimmed(best->GetText());
  if (name.empty()) throw ModelError{config + ": <sdf> is empty"};
  const std::string sdf = joinPath(folder, name);
  if (!isRegularFile(sdf)) {
    throw ModelError{config + ": <sdf> names '" + name + "', but " + sdf + " cannot be read"};
  }
  return sdf;
}

/// Numbers of an element's text: exactly n finite ones, else a ModelError naming `what`.
std::vector<double> numbers(const XMLElement* e, std::size_t n, const std::string& where,
                            const std::string& what) {
  const std::string text = trimmed(e->GetText());
  std::istringstream in(text);
  std::vector<double> v;
  std::string word;
  while (in >> word) {
    char* end = nullptr;
    const double x = std::strtod(word.c_str(), &end);
    if (end == word.c_str() || *end != '\0' || !std::isfinite(x)) {
      v.clear();
      break;
    }
    v.push_back(x);
  }
  if (v.size() != n) {
    throw ModelError{where + ": <" + std::string(e->Name()) + "> must be " + what + ", got '" +
                     text.substr(0, 64) + "'"};
  }
  return v;
}

/// The <pose> child of an element ("x y z roll pitch yaw", relative to the parent frame).
Eigen::Affine3d poseOf(const XMLElement* parent, const std::string& where) {
  const XMLElement* pose = parent->FirstChildElement("pose");
  Eigen::Affine3d T = Eigen::Affine3d::Identity();
  if (pose == nullptr) return T;
  for (const char* attr : {"relative_to", "frame"}) {
    const std::string frame = trimmed(pose->Attribute(attr));
    if (!frame.empty()) {
      throw ModelError{where + ": <pose " + attr + "=\"" + frame +
                       "\">: only poses relative to the parent element are supported"};
    }
  }
  const std::vector<double> p = numbers(pose, 6, where, "6 numbers 'x y z roll pitch yaw'");
  T.translation() << p[0], p[1], p[2];
  T.linear() = (Eigen::AngleAxisd(p[5], Eigen::Vector3d::UnitZ()) *
                Eigen::AngleAxisd(p[4], Eigen::Vector3d::UnitY()) *
                Eigen::AngleAxisd(p[3], Eigen::Vector3d::UnitX()))
                   .toRotationMatrix();
  return T;
}

std::string nameOf(const XMLElement* e) { return trimmed(e->Attribute("name")); }

/// Walks a model's links and nested models and imports their mesh visuals.
class ModelWalker {
 public:
  ModelWalker(const std::string& folder, const std::string& sdf_path,
              const MeshPlacement& placement, Scene* scene)
      : folder_(folder), sdf_path_(sdf_path), placement_(placement), scene_(scene) {}

  /// Imports the visuals of `model` (and of the models nested in it); A_W_model places it.
  void walk(const XMLElement* model, const Eigen::Affine3d& A_W_model, const std::string& prefix) {
    for (const XMLElement* e = model->FirstChildElement(); e != nullptr;
         e = e->NextSiblingElement()) {
      const std::string tag = e->Name();
      if (tag == "include") {
        throw ModelError{sdf_path_ + ": " + prefix + "<include>: included models are not " +
                         "supported (give the included model its own meshes: entry)"};
      }
      if (tag == "model") {
        const std::string where = prefix + "model '" + nameOf(e) + "'";
        walk(e, A_W_model * poseOf(e, sdf_path_ + ": " + where), where + " ");
      } else if (tag == "link") {
        const std::string where = prefix + "link '" + nameOf(e) + "'";
        const Eigen::Affine3d A_W_L = A_W_model * poseOf(e, sdf_path_ + ": " + where);
        for (const XMLElement* v = e->FirstChildElement("visual"); v != nullptr;
             v = v->NextSiblingElement("visual")) {
          addVisual(v, A_W_L, where + " visual '" + nameOf(v) + "'");
        }
      }
    }
  }

  int meshCount() const { return meshes_; }

 private:
  void addVisual(const XMLElement* visual, const Eigen::Affine3d& A_W_L, const std::string& what) {
    const std::string where = sdf_path_ + ": " + what;
    const Eigen::Affine3d A_W_V = A_W_L * poseOf(visual, where);
    const XMLElement* geometry = visual->FirstChildElement("geometry");
    if (geometry == nullptr) throw ModelError{where + ": no <geometry>"};
    const XMLElement* mesh = geometry->FirstChildElement("mesh");
    if (mesh == nullptr) {
      const XMLElement* shape = geometry->FirstChildElement();
      scene_->notes.push_back(where + ": <" + (shape == nullptr ? "" : shape->Name()) +
                              "> geometry skipped (only <mesh> visuals are loaded)");
      return;
    }
    if (mesh->FirstChildElement("submesh") != nullptr) {
      throw ModelError{where + ": <submesh> is not supported (the whole mesh file is loaded)"};
    }
    const XMLElement* uri_element = mesh->FirstChildElement("uri");
    const std::string uri = uri_element == nullptr ? "" : trimmed(uri_element->GetText());
    if (uri.empty()) throw ModelError{where + ": <mesh> has no <uri>"};
    std::string model_dir;
    const std::string path = resolveUri(uri, where + ": mesh uri '" + uri + "'", &model_dir);
    Eigen::Vector3d scale = Eigen::Vector3d::Ones();
    if (const XMLElement* s = mesh->FirstChildElement("scale")) {
      const std::vector<double> v = numbers(s, 3, where, "3 non-zero numbers 'sx sy sz'");
      scale << v[0], v[1], v[2];
      if ((scale.array().abs() < 1e-9).any()) {
        throw ModelError{where + ": <scale> must be 3 non-zero numbers 'sx sy sz'"};
      }
    }
    internal::MeshFileImport import;
    import.A_W_Z = A_W_V * Eigen::Scaling(scale);
    import.role = placement_.role;
    import.up_axis = placement_.up_axis;
    // Where Gazebo finds textures: materials/textures/ of the model that holds the mesh
    // (beside the mesh's folder), then of this model.
    for (const std::string& dir :
         {dirOf(dirOf(path)) + "/materials/textures", model_dir + "/materials/textures",
          folder_ + "/materials/textures"}) {
      bool known = false;
      for (const std::string& d : import.texture_dirs) known = known || d == dir;
      if (!known && isDirectory(dir)) import.texture_dirs.push_back(dir);
    }
    std::string why;
    if (!internal::importMeshFile(path, import, scene_, &why)) {
      throw ModelError{where + ": mesh uri '" + uri + "': " + why};
    }
    ++meshes_;
  }

  /// The file a mesh URI names; *model_dir is the model folder it lies in (model://), or
  /// this model's folder.
  std::string resolveUri(const std::string& uri, const std::string& where,
                         std::string* model_dir) const {
    *model_dir = folder_;
    const std::string kModel = "model://", kFile = "file://";
    if (uri.compare(0, kModel.size(), kModel) == 0) {
      const std::string rest = uri.substr(kModel.size());
      const std::size_t slash = rest.find('/');
      const std::string name = rest.substr(0, slash);
      const std::string inside = slash == std::string::npos ? "" : rest.substr(slash + 1);
      if (name.empty() || inside.empty()) {
        throw ModelError{where + ": expected model://MODEL/path/inside/the/model"};
      }
      *model_dir = findModel(name);
      if (model_dir->empty()) {
        throw ModelError{where + ": no model '" + name + "' beside '" + baseName(folder_) +
                         "' or in GAZEBO_MODEL_PATH"};
      }
      return *model_dir + "/" + inside;
    }
    const std::string sdf_dir = dirOf(sdf_path_);
    if (uri.compare(0, kFile.size(), kFile) == 0)
      return joinPath(sdf_dir, uri.substr(kFile.size()));
    if (uri.find("://") != std::string::npos) {
      throw ModelError{where + ": unsupported scheme (model://, file:// or a path relative to " +
                       "the SDF file)"};
    }
    return joinPath(sdf_dir, uri);
  }

  /// The folder of model `name`: this one, a sibling, or one in GAZEBO_MODEL_PATH ("" if none).
  std::string findModel(const std::string& name) const {
    if (name == baseName(folder_)) return folder_;
    if (name == "." || name == ".." || name.find('/') != std::string::npos) return "";
    const std::string sibling = dirOf(folder_) + "/" + name;
    if (isDirectory(sibling)) return sibling;
    const char* env = std::getenv("GAZEBO_MODEL_PATH");
    std::istringstream paths(env == nullptr ? "" : env);
    std::string entry;
    while (std::getline(paths, entry, ':')) {
      if (!entry.empty() && isDirectory(entry + "/" + name)) return entry + "/" + name;
    }
    return "";
  }

  const std::string folder_;
  const std::string sdf_path_;
  const MeshPlacement& placement_;
  Scene* scene_;
  int meshes_ = 0;
};

/// The visuals of the SDF document `text` (the file `sdf` of model folder `folder`).
void appendSdf(const std::string& text, const std::string& sdf, const std::string& folder,
               const MeshPlacement& placement, Scene* scene) {
  tinyxml2::XMLDocument doc;
  parseXml(text, sdf, &doc);
  const XMLElement* root = doc.FirstChildElement("sdf");
  if (root == nullptr) throw ModelError{sdf + ": no <sdf> root element"};
  const XMLElement* model = root->FirstChildElement("model");
  if (model == nullptr) {
    throw ModelError{sdf + ": <sdf> holds no <model>" +
                     (root->FirstChildElement("world") != nullptr
                          ? std::string(" (a <world> file is not a model)")
                          : std::string())};
  }
  if (!placement.scale.allFinite() || (placement.scale.array().abs() < 1e-9).any() ||
      !common::isValidTransform(placement.T_W_M)) {
    throw ModelError{folder + ": placement: scale must be finite and non-zero, pose rigid"};
  }
  const std::string where = "model '" + nameOf(model) + "'";
  const Eigen::Affine3d A_W_model = Eigen::Affine3d(placement.T_W_M.matrix()) *
                                    Eigen::Scaling(placement.scale) *
                                    poseOf(model, sdf + ": " + where);
  ModelWalker walker(folder, sdf, placement, scene);
  walker.walk(model, A_W_model, "");
  if (walker.meshCount() == 0) {
    throw ModelError{sdf + ": " + where + " has no <visual> with a <mesh>"};
  }
}

}  // namespace

namespace internal {

bool appendGazeboSdf(const std::string& sdf_text, const std::string& sdf_path,
                     const std::string& folder, const MeshPlacement& placement, Scene* scene,
                     std::string* why) {
  try {
    appendSdf(sdf_text, sdf_path, folder, placement, scene);
    return true;
  } catch (const ModelError& e) {
    if (why != nullptr) *why = e.message;
  }
  return false;
}

}  // namespace internal

bool appendGazeboModel(const std::string& folder_path, const MeshPlacement& placement, Scene* scene,
                       std::string* why) {
  std::string folder = folder_path;
  while (folder.size() > 1 && folder.back() == '/') folder.pop_back();
  try {
    if (!isDirectory(folder)) {
      throw ModelError{folder + ": not a folder (a Gazebo model folder holds model.sdf)"};
    }
    const std::string sdf = sdfFileOf(folder);
    appendSdf(readXmlFile(sdf), sdf, folder, placement, scene);
    return true;
  } catch (const ModelError& e) {
    if (why != nullptr) *why = e.message;
  }
  return false;
}

}  // namespace sim
}  // namespace active_mvs
