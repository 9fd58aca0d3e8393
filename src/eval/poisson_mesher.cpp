#include "active_mvs/eval/poisson_mesher.h"

#include <cmath>
#include <sstream>

#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/search/kdtree.h>
#include <pcl/surface/poisson.h>

#include "active_mvs/common/validation.h"
#include "active_mvs/eval/surface_distance.h"

namespace active_mvs {
namespace eval {

bool PoissonMesher::Config::isValid(std::string* why) const {
  std::ostringstream err;
  if (depth < 4 || depth > 14)
    err << "depth must be in [4, 14]";
  else if (!(point_weight >= 0.0f && std::isfinite(point_weight)))
    err << "point_weight must be >= 0";
  else if (!(samples_per_node >= 1.0f && samples_per_node <= 100.0f))
    err << "samples_per_node must be in [1, 100]";
  else if (!(scale >= 1.0f && scale <= 4.0f))
    err << "scale must be in [1, 4]";
  else if (!std::isfinite(trim_distance_m))
    err << "trim_distance_m must be finite";
  if (err.tellp() == 0) return true;
  return common::invalid(why, err.str());
}

bool PoissonMesher::mesh(const std::vector<Eigen::Vector3f>& points_W,
                         const std::vector<Eigen::Vector3f>& normals_W, common::PlyData* out,
                         std::string* why) const {
  auto fail = [&](const std::string& msg) {
    if (why != nullptr) *why = "poisson: " + msg;
    return false;
  };
  std::string reason;
  if (!config_.isValid(&reason)) return fail(reason);
  if (points_W.size() != normals_W.size()) return fail("one normal per point is needed");
  pcl::PointCloud<pcl::PointNormal>::Ptr cloud(new pcl::PointCloud<pcl::PointNormal>);
  std::vector<Eigen::Vector3f> kept;
  for (std::size_t i = 0; i < points_W.size(); ++i) {
    const Eigen::Vector3f& p = points_W[i];
    Eigen::Vector3f n = normals_W[i];
    if (!p.allFinite() || !n.allFinite() || !(n.norm() > 1e-6f)) continue;
    if (!config_.crop.isEmpty() && !config_.crop.contains(p)) continue;
    n.normalize();
    pcl::PointNormal q;
    q.x = p.x();
    q.y = p.y();
    q.z = p.z();
    q.normal_x = n.x();
    q.normal_y = n.y();
    q.normal_z = n.z();
    cloud->push_back(q);
    kept.push_back(p);
  }
  if (cloud->size() < 10) return fail("fewer than 10 valid oriented points");

  pcl::Poisson<pcl::PointNormal> poisson;
  poisson.setDepth(config_.depth);
  poisson.setPointWeight(config_.point_weight);
  poisson.setSamplesPerNode(config_.samples_per_node);
  poisson.setScale(config_.scale);
  poisson.setManifold(true);
  poisson.setOutputPolygons(false);  // triangles
  pcl::search::KdTree<pcl::PointNormal>::Ptr tree(new pcl::search::KdTree<pcl::PointNormal>);
  poisson.setSearchMethod(tree);
  poisson.setInputCloud(cloud);
  pcl::PointCloud<pcl::PointNormal> vertices;
  std::vector<pcl::Vertices> polygons;
  poisson.reconstruct(vertices, polygons);
  if (vertices.empty() || polygons.empty()) return fail("the reconstruction produced no surface");

  // Trim: keep the vertices near the data, and the triangles whose vertices are all kept.
  std::vector<int> remap(vertices.size(), -1);
  common::PlyData mesh;
  const SurfaceDistance data =
      SurfaceDistance::fromPoints(kept, std::max(0.05, config_.trim_distance_m));
  for (std::size_t i = 0; i < vertices.size(); ++i) {
    const Eigen::Vector3f v(vertices[i].x, vertices[i].y, vertices[i].z);
    if (!v.allFinite()) continue;
    if (config_.trim_distance_m > 0.0 &&
        !(data.distance(v.cast<double>(), config_.trim_distance_m) <= config_.trim_distance_m))
      continue;
    remap[i] = static_cast<int>(mesh.positions.size());
    mesh.positions.push_back(v);
  }
  for (const pcl::Vertices& poly : polygons) {
    if (poly.vertices.size() < 3) continue;
    bool ok = true;
    for (std::uint32_t v : poly.vertices) ok = ok && v < remap.size() && remap[v] >= 0;
    if (!ok) continue;
    for (std::size_t k = 1; k + 1 < poly.vertices.size(); ++k) {
      mesh.triangles.push_back({static_cast<std::uint32_t>(remap[poly.vertices[0]]),
                                static_cast<std::uint32_t>(remap[poly.vertices[k]]),
                                static_cast<std::uint32_t>(remap[poly.vertices[k + 1]])});
    }
  }
  if (mesh.triangles.empty()) return fail("no triangle left after trimming");
  // Drop the vertices that no kept triangle uses.
  std::vector<int> used(mesh.positions.size(), -1);
  common::PlyData compact;
  for (auto& t : mesh.triangles) {
    for (std::uint32_t& v : t) {
      if (used[v] < 0) {
        used[v] = static_cast<int>(compact.positions.size());
        compact.positions.push_back(mesh.positions[v]);
      }
      v = static_cast<std::uint32_t>(used[v]);
    }
  }
  compact.triangles = std::move(mesh.triangles);
  std::ostringstream c;
  c << "active_mvs screened Poisson mesh: depth " << config_.depth << ", point weight "
    << config_.point_weight << ", trimmed at " << config_.trim_distance_m << " m from "
    << kept.size() << " points";
  compact.comments.push_back(c.str());
  *out = std::move(compact);
  return true;
}

}  // namespace eval
}  // namespace active_mvs
