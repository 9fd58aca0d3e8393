#include "active_mvs/sim/scene.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "scene_internal.h"

#include "active_mvs/common/validation.h"

namespace active_mvs {
namespace sim {

bool Mesh::isValid(std::string* why) const {
  std::ostringstream err;
  if (normals_W.size() != positions_W.size()) {
    err << "mesh '" << name << "': " << normals_W.size() << " normals for " << positions_W.size()
        << " vertices";
  } else if (!uvs.empty() && uvs.size() != positions_W.size()) {
    err << "mesh '" << name << "': " << uvs.size() << " uvs for " << positions_W.size()
        << " vertices";
  } else if (indices.size() % 3 != 0) {
    err << "mesh '" << name << "': index count " << indices.size() << " is not a multiple of 3";
  } else if (!color_rgb.allFinite()) {
    err << "mesh '" << name << "': colour is not finite";
  } else {
    for (std::uint32_t i : indices) {
      if (i >= positions_W.size()) {
        err << "mesh '" << name << "': index " << i << " out of range (" << positions_W.size()
            << " vertices)";
        break;
      }
    }
    if (err.tellp() == 0) {
      for (std::size_t v = 0; v < positions_W.size(); ++v) {
        if (!positions_W[v].allFinite() || !normals_W[v].allFinite() ||
            (!uvs.empty() && !uvs[v].allFinite())) {
          err << "mesh '" << name << "': vertex " << v << " is not finite";
          break;
        }
      }
    }
    if (err.tellp() == 0) return true;
  }
  return common::invalid(why, err.str());
}

bool AlignedBox::isValid(bool require_volume) const {
  if (!min_W.allFinite() || !max_W.allFinite()) return false;
  return require_volume ? (min_W.array() < max_W.array()).all()
                        : (min_W.array() <= max_W.array()).all();
}

std::size_t Scene::triangleCount() const {
  std::size_t n = 0;
  for (const Mesh& m : meshes) n += m.triangleCount();
  return n;
}

std::size_t Scene::targetTriangleCount() const {
  std::size_t n = 0;
  for (const Mesh& m : meshes) {
    if (m.role == MeshRole::kTarget) n += m.triangleCount();
  }
  return n;
}

void Scene::updateTargetBox() {
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d hi = -lo;
  bool any = false;
  for (const Mesh& m : meshes) {
    if (m.role != MeshRole::kTarget) continue;
    for (std::uint32_t i : m.indices) {
      const Eigen::Vector3d p = m.positions_W[i].cast<double>();
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
      any = true;
    }
  }
  target_box_W.min_W = any ? lo : Eigen::Vector3d::Zero();
  target_box_W.max_W = any ? hi : Eigen::Vector3d::Zero();
}

bool Scene::isValid(std::string* why) const {
  std::ostringstream err;
  for (std::size_t i = 0; i < textures.size(); ++i) {
    const cv::Mat& t = textures[i].rgb;
    if (t.empty() || t.type() != CV_8UC3) {
      err << "texture " << i << " ('" << textures[i].name << "') must be a non-empty CV_8UC3 image";
      break;
    }
  }
  if (err.tellp() == 0) {
    for (const Mesh& m : meshes) {
      std::string reason;
      if (!m.isValid(&reason)) {
        err << reason;
        break;
      }
      if (m.texture >= static_cast<int>(textures.size())) {
        err << "mesh '" << m.name << "': texture index " << m.texture << " out of range";
        break;
      }
    }
  }
  if (err.tellp() == 0) {
    if (!bounding_box_W.isValid(true)) {
      err << "bounding_box: min must be < max on every axis and finite";
    } else if (!common::isValidTransform(T_W_B_start, 1e-6)) {
      err << "start_pose: not a finite rigid transform";
    } else if (!sky_rgb.allFinite() || !sun_direction_W.allFinite()) {
      err << "sky / sun values must be finite";
    } else {
      return true;
    }
  }
  return common::invalid(why, err.str());
}

TriangleSoup mergeMeshes(const Scene& scene, const std::vector<MeshRole>& roles) {
  TriangleSoup soup;
  for (const Mesh& m : scene.meshes) {
    if (std::find(roles.begin(), roles.end(), m.role) == roles.end()) continue;
    const std::uint32_t offset = static_cast<std::uint32_t>(soup.positions_W.size());
    soup.positions_W.insert(soup.positions_W.end(), m.positions_W.begin(), m.positions_W.end());
    for (std::uint32_t i : m.indices) soup.indices.push_back(offset + i);
  }
  return soup;
}

bool SceneDefaultsConfig::isValid(std::string* why) const {
  using common::invalid;
  if (!(margin_fraction >= 0.0)) return invalid(why, "margin_fraction must be >= 0");
  if (!(min_margin_m > 0.0 && min_margin_m <= max_margin_m))
    return invalid(why, "min_margin_m must be in (0, max_margin_m]");
  if (!(ceiling_fraction >= 0.0)) return invalid(why, "ceiling_fraction must be >= 0");
  if (!(min_ceiling_m > 0.0 && min_ceiling_m <= max_ceiling_m))
    return invalid(why, "min_ceiling_m must be in (0, max_ceiling_m]");
  if (!(start_inset_m > 0.0 && start_inset_m < min_margin_m))
    return invalid(why, "start_inset_m must be in (0, min_margin_m)");
  if (!(start_height_m > 0.0 && std::isfinite(start_height_m)))
    return invalid(why, "start_height_m must be > 0");
  return true;
}

bool defaultBoundingBox(const Scene& scene, const SceneDefaultsConfig& config, AlignedBox* box,
                        std::string* why) {
  if (!config.isValid(why)) return false;
  const AlignedBox& target = scene.target_box_W;
  if (scene.targetTriangleCount() == 0 || !target.isValid(false)) {
    return common::invalid(why, "no target meshes to default it from");
  }
  const Eigen::Vector3d size = target.size();
  const double margin_m = std::clamp(config.margin_fraction * size.maxCoeff(), config.min_margin_m,
                                     config.max_margin_m);
  const double ceiling_m =
      std::clamp(config.ceiling_fraction * size.z(), config.min_ceiling_m, config.max_ceiling_m);
  box->min_W = target.min_W - Eigen::Vector3d(margin_m, margin_m, 0.0);
  box->max_W = target.max_W + Eigen::Vector3d(margin_m, margin_m, ceiling_m);
  if (scene.ground.enabled) box->min_W.z() = std::min(target.min_W.z(), scene.ground.height_m);
  return true;
}

bool defaultStartPose(const Scene& scene, const AlignedBox& box, const SceneDefaultsConfig& config,
                      common::Transform* T_W_B, std::string* why) {
  if (!config.isValid(why)) return false;
  const Eigen::Vector3d c = scene.target_box_W.center();
  const Eigen::Vector3d p(c.x(), box.min_W.y() + config.start_inset_m,
                          box.min_W.z() + config.start_height_m);
  if (!box.contains(p) || scene.target_box_W.contains(p)) {
    return common::invalid(why, "the default start (" + std::to_string(config.start_inset_m) +
                                    " m inside the bounding_box's south edge) is not between "
                                    "the box's edge and the target");
  }
  *T_W_B = common::Transform::Identity();
  T_W_B->linear() =
      Eigen::AngleAxisd(std::atan2(c.y() - p.y(), c.x() - p.x()), Eigen::Vector3d::UnitZ())
          .toRotationMatrix();
  T_W_B->translation() = p;
  return true;
}

namespace internal {

Mesh makeGroundMesh(const GroundPlane& ground) {
  Mesh m;
  m.name = "ground";
  m.role = MeshRole::kGround;
  m.texture = ground.texture;
  m.color_rgb = ground.texture >= 0 ? Eigen::Vector3f::Ones() : ground.color_rgb;
  // A grid of quads rather than two huge triangles keeps the interpolation of the texture
  // coordinates well conditioned in float.
  const int n = std::max(1, static_cast<int>(std::ceil(ground.size_m / 20.0)));
  const float h = static_cast<float>(ground.height_m);
  const float half = static_cast<float>(0.5 * ground.size_m);
  const float step = static_cast<float>(ground.size_m / n);
  const float tile = static_cast<float>(ground.texture_tile_m);
  for (int j = 0; j <= n; ++j) {
    for (int i = 0; i <= n; ++i) {
      const float x = -half + i * step;
      const float y = -half + j * step;
      m.positions_W.emplace_back(x, y, h);
      m.normals_W.emplace_back(0.f, 0.f, 1.f);
      m.uvs.emplace_back(x / tile, -y / tile);
    }
  }
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < n; ++i) {
      const std::uint32_t a = j * (n + 1) + i;
      const std::uint32_t b = a + 1;
      const std::uint32_t c = a + (n + 1);
      const std::uint32_t d = c + 1;
      m.indices.insert(m.indices.end(), {a, b, d, a, d, c});
    }
  }
  return m;
}

Mesh& MeshBuilder::begin(const std::string& name, int texture, const Eigen::Vector3f& color_rgb,
                         MeshRole role) {
  meshes_.emplace_back();
  Mesh& m = meshes_.back();
  m.name = name;
  m.texture = texture;
  m.color_rgb = color_rgb;
  m.role = role;
  return m;
}

void MeshBuilder::addPolygon(const std::vector<Eigen::Vector3f>& corners,
                             const Eigen::Vector3f& origin, const Eigen::Vector3f& u_axis,
                             float u_len, const Eigen::Vector3f& v_axis, float v_len) {
  Mesh& m = meshes_.back();
  if (corners.size() < 3) return;
  const Eigen::Vector3f n = (corners[1] - corners[0]).cross(corners[2] - corners[0]).normalized();
  const std::uint32_t base = static_cast<std::uint32_t>(m.positions_W.size());
  for (const Eigen::Vector3f& p : corners) {
    m.positions_W.push_back(p);
    m.normals_W.push_back(n);
    m.uvs.emplace_back((p - origin).dot(u_axis) / u_len, (p - origin).dot(v_axis) / v_len);
  }
  for (std::uint32_t k = 1; k + 1 < corners.size(); ++k) {
    m.indices.insert(m.indices.end(), {base, base + k, base + k + 1});
  }
}

void MeshBuilder::addVertex(const Eigen::Vector3f& p, const Eigen::Vector3f& n,
                            const Eigen::Vector2f& uv) {
  Mesh& m = meshes_.back();
  m.positions_W.push_back(p);
  m.normals_W.push_back(n);
  m.uvs.push_back(uv);
}

void MeshBuilder::addTriangle(std::uint32_t a, std::uint32_t b, std::uint32_t c) {
  meshes_.back().indices.insert(meshes_.back().indices.end(), {a, b, c});
}

std::uint32_t MeshBuilder::vertexCount() const {
  return static_cast<std::uint32_t>(meshes_.back().positions_W.size());
}

}  // namespace internal
}  // namespace sim
}  // namespace active_mvs
