// Ground truth of the target structure: a dense surface sample and PLY export.
#include <sys/stat.h>
#include <cmath>
#include <fstream>
#include <random>

#include "active_mvs/sim/scene.h"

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

template <typename T>
void put(std::ofstream& out, T v) {
  out.write(reinterpret_cast<const char*>(&v), sizeof(T));  // little-endian host (x86-64)
}

}  // namespace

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
    const std::string path = out_dir + "/target_mesh.ply";
    std::ofstream out(path, std::ios::binary);
    if (!out) return fail("export: cannot write '" + path + "'");
    out << "ply\nformat binary_little_endian 1.0\ncomment active_mvs ground truth: " << scene.name
        << " target structure, world frame, metres\nelement vertex " << soup.positions_W.size()
        << "\nproperty float x\nproperty float y\nproperty float z\nelement face "
        << soup.indices.size() / 3 << "\nproperty list uchar int vertex_indices\nend_header\n";
    for (const Eigen::Vector3f& p : soup.positions_W) {
      put(out, p.x());
      put(out, p.y());
      put(out, p.z());
    }
    for (std::size_t t = 0; t < soup.indices.size(); t += 3) {
      put(out, static_cast<std::uint8_t>(3));
      for (int k = 0; k < 3; ++k) put(out, static_cast<std::int32_t>(soup.indices[t + k]));
    }
    if (!out) return fail("export: error writing '" + path + "'");
  }
  {
    const SurfaceSample sample = sampleTargetSurface(scene, spacing_m);
    const std::string path = out_dir + "/target_points.ply";
    std::ofstream out(path, std::ios::binary);
    if (!out) return fail("export: cannot write '" + path + "'");
    out << "ply\nformat binary_little_endian 1.0\ncomment active_mvs ground truth: " << scene.name
        << " target surface sample, spacing " << spacing_m << " m\nelement vertex "
        << sample.points_W.size()
        << "\nproperty float x\nproperty float y\nproperty float z\nproperty float nx\nproperty "
           "float ny\nproperty float nz\nend_header\n";
    for (std::size_t i = 0; i < sample.points_W.size(); ++i) {
      for (int k = 0; k < 3; ++k) put(out, sample.points_W[i][k]);
      for (int k = 0; k < 3; ++k) put(out, sample.normals_W[i][k]);
    }
    if (!out) return fail("export: error writing '" + path + "'");
  }
  return true;
}

}  // namespace sim
}  // namespace active_mvs
