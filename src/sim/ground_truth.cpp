// Ground truth of the target structure: a dense surface sample and PLY export.
#include <sys/stat.h>
#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <sstream>

#include "active_mvs/common/ply.h"
#include "active_mvs/sim/renderer.h"
#include "active_mvs/sim/scene.h"
#include "segment_occlusion.h"

namespace active_mvs {
namespace sim {
namespace {

bool makeDirs(const std::string& dir) {
  std::string partial;
  for (std::size_t i = 0; i <= dir.size(); ++i) {
    if (i == dir.size() || dir[i] == '/') {
      if (!partial.empty()) {
        struct stat st;
        if (stat(partial.c_str(), &st) != 0 && mkdir(partial.c_str(), 0755) != 0) return false;
      }
    }
    if (i < dir.size()) partial += dir[i];
  }
  struct stat st;
  return stat(dir.c_str(), &st) == 0 && S_ISDIR(st.st_mode);
}

}  // namespace

bool filterVisibleSamples(const Scene& scene, SurfaceSample* sample, std::string* why) {
  if (sample->points_W.empty()) return true;
  const common::PinholeCamera camera =
      common::PinholeCamera::fromHorizontalFov(320, 240, 90.0 * M_PI / 180.0);
  std::string reason;
  Renderer::Config config;
  auto renderer = Renderer::create(camera, scene, config, &reason);
  if (!renderer) {
    if (why != nullptr) *why = "visibility: " + reason;
    return false;
  }
  // The rendered depth only proposes (its tolerance covers pixel quantisation at grazing
  // angles, and so also keeps a surface a few centimetres to decimetres under another, as in
  // the valleys where two roofs meet); a segment from the eye to the point, lifted off its
  // own surface, that crosses no triangle confirms.
  const internal::SegmentOcclusion occluders(scene, {MeshRole::kTarget, MeshRole::kOther});
  const double lift_m = 0.01;
  const AlignedBox& box = scene.target_box_W;
  const Eigen::Vector3d c = box.center();
  const double half_diag = 0.5 * box.size().head<2>().norm();
  const double top = box.max_W.z();
  std::vector<char> seen(sample->points_W.size(), 0);
  const int azimuths = 32;
  for (double radius : {half_diag + 6.0, 1.6 * half_diag + 10.0}) {
    for (double h : {box.min_W.z() + 1.5, box.min_W.z() + 0.5 * (top - box.min_W.z()), top + 6.0}) {
      for (double look_frac : {0.25, 0.75}) {
        for (int k = 0; k < azimuths; ++k) {
          const double a = 2.0 * M_PI * (k + 0.5 * look_frac) / azimuths;
          const Eigen::Vector3d eye(c.x() + radius * std::cos(a), c.y() + radius * std::sin(a), h);
          const Eigen::Vector3d target(c.x(), c.y(),
                                       box.min_W.z() + look_frac * (top - box.min_W.z()));
          // Optical frame looking at the target: z forward, x right, y down.
          const Eigen::Vector3d z = (target - eye).normalized();
          const Eigen::Vector3d x = z.cross(Eigen::Vector3d::UnitZ()).normalized();
          const Eigen::Vector3d y = z.cross(x);
          common::Transform T_W_C = common::Transform::Identity();
          T_W_C.linear().col(0) = x;
          T_W_C.linear().col(1) = y;
          T_W_C.linear().col(2) = z;
          T_W_C.translation() = eye;
          const RenderedView view = renderer->render(T_W_C, true);
          const common::Transform T_C_W = T_W_C.inverse();
          for (std::size_t i = 0; i < sample->points_W.size(); ++i) {
            if (seen[i]) continue;
            const Eigen::Vector3d p_W = sample->points_W[i].cast<double>();
            if (sample->normals_W[i].cast<double>().dot(eye - p_W) <= 0.0) continue;
            const Eigen::Vector3d p_C = T_C_W * p_W;
            Eigen::Vector2d uv;
            if (!camera.projectToImage(p_C, &uv, 0.0, 0.1)) continue;
            const int u = static_cast<int>(std::lround(uv.x()));
            const int v = static_cast<int>(std::lround(uv.y()));
            if (u < 0 || v < 0 || u >= camera.width() || v >= camera.height()) continue;
            // Nearest depth within the pixel's 3x3 neighbourhood (grazing views, edges).
            float best = std::numeric_limits<float>::infinity();
            for (int dv = -1; dv <= 1; ++dv) {
              for (int du = -1; du <= 1; ++du) {
                const int uu = std::clamp(u + du, 0, camera.width() - 1);
                const int vv = std::clamp(v + dv, 0, camera.height() - 1);
                const float d = view.depth_m.at<float>(vv, uu);
                if (std::isfinite(d))
                  best = std::min(best, std::fabs(d - static_cast<float>(p_C.z())));
              }
            }
            if (!(best < 0.05 + 0.01 * p_C.z())) continue;
            const Eigen::Vector3d lifted = p_W + lift_m * sample->normals_W[i].cast<double>();
            if (occluders.clear(eye, lifted)) seen[i] = 1;
          }
        }
      }
    }
  }
  SurfaceSample kept;
  for (std::size_t i = 0; i < seen.size(); ++i) {
    if (!seen[i]) continue;
    kept.points_W.push_back(sample->points_W[i]);
    kept.normals_W.push_back(sample->normals_W[i]);
  }
  *sample = std::move(kept);
  return true;
}

SurfaceSample sampleTargetSurface(const Scene& scene, double spacing_m, std::uint32_t seed) {
  SurfaceSample sample;
  if (!(spacing_m > 0.0)) return sample;
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  const double density = 1.0 / (spacing_m * spacing_m);
  for (const Mesh& m : scene.meshes) {
    if (m.role != MeshRole::kTarget) continue;
    for (std::size_t t = 0; t + 2 < m.indices.size(); t += 3) {
      const Eigen::Vector3d a = m.positions_W[m.indices[t]].cast<double>();
      const Eigen::Vector3d b = m.positions_W[m.indices[t + 1]].cast<double>();
      const Eigen::Vector3d c = m.positions_W[m.indices[t + 2]].cast<double>();
      const Eigen::Vector3d cr = (b - a).cross(c - a);
      const double area = 0.5 * cr.norm();
      if (!(area > 0.0)) continue;
      const Eigen::Vector3f n = cr.normalized().cast<float>();
      const double expected = area * density;
      std::size_t count = static_cast<std::size_t>(expected);
      if (uni(rng) < expected - count) ++count;
      for (std::size_t k = 0; k < count; ++k) {
        const double r1 = std::sqrt(uni(rng));
        const double r2 = uni(rng);
        const Eigen::Vector3d p = (1.0 - r1) * a + r1 * (1.0 - r2) * b + r1 * r2 * c;
        sample.points_W.push_back(p.cast<float>());
        sample.normals_W.push_back(n);
      }
    }
  }
  return sample;
}

bool exportGroundTruth(const Scene& scene, const std::string& out_dir, double spacing_m,
                       std::string* why) {
  auto fail = [&](const std::string& msg) {
    if (why != nullptr) *why = msg;
    return false;
  };
  if (!(spacing_m > 0.0)) return fail("export: spacing_m must be > 0");
  if (!makeDirs(out_dir)) return fail("export: cannot create directory '" + out_dir + "'");
  const TriangleSoup soup = mergeMeshes(scene, {MeshRole::kTarget});
  if (soup.indices.empty()) return fail("export: the scene has no target triangles");
  {
    common::PlyData mesh;
    mesh.comments.push_back("active_mvs ground truth: " + scene.name +
                            " target structure, world frame, metres");
    mesh.positions = soup.positions_W;
    for (std::size_t t = 0; t + 2 < soup.indices.size(); t += 3)
      mesh.triangles.push_back({soup.indices[t], soup.indices[t + 1], soup.indices[t + 2]});
    std::string reason;
    if (!common::writePly(out_dir + "/target_mesh.ply", mesh, &reason))
      return fail("export: " + reason);
  }
  {
    SurfaceSample sample = sampleTargetSurface(scene, spacing_m);
    const std::size_t all = sample.points_W.size();
    std::string reason;
    if (!filterVisibleSamples(scene, &sample, &reason)) return fail("export: " + reason);
    common::PlyData points;
    std::ostringstream comment;
    comment << "active_mvs ground truth: " << scene.name << " target surface sample, spacing "
            << spacing_m << " m, " << sample.points_W.size() << " of " << all
            << " samples visible from outside";
    points.comments.push_back(comment.str());
    points.positions = std::move(sample.points_W);
    points.normals = std::move(sample.normals_W);
    if (!common::writePly(out_dir + "/target_points.ply", points, &reason))
      return fail("export: " + reason);
  }
  return true;
}

}  // namespace sim
}  // namespace active_mvs
