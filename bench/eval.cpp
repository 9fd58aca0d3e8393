// bench_eval: the cost of the reconstruction metrics (eval::evaluateModel, what eval_model
// runs) on ground truths and models built here, deterministically.
//   bench_eval [--cases church,capitol,dome,box,outliers] [--dir DIR] [--repeats N]
//              [--threads N] [--write-only] [--profile]
// Cases (truth; model):
//   church, capitol  the scene's ground truth (scene_tool export-gt at 5 cm, cached in DIR/gt);
//                    a model mesh made from the truth's triangles (see makeModel)
//   dome             a hemisphere of radius 10 m in 100 350 triangles, its surface sampled at
//                    5 cm; a model made from it
//   box              a 30 x 20 x 12 m box of 12 triangles, sampled at 5 cm; a model made from it
//   outliers         the church's truth; a model with a fifth of its triangles floating 0.3-8 m
//                    off the surface and 5 % of them 20-60 m away
// A model (makeModel) is the truth's triangles bisected to edges <= 0.25 m, every vertex moved
// by Gaussian noise (sigma 2 cm), holes cut (discs of 0.5-2.5 m radius), floating and far
// outlier triangles: both directions of the metrics (model -> truth for the accuracy, truth
// samples -> model triangles for the completeness) are exercised as a Poisson mesh of a mission
// would. Each case writes DIR/gt/CASE/{target_mesh,target_points}.ply and DIR/models/CASE.ply so
// that `eval_model DIR/models/CASE.ply DIR/gt/CASE` evaluates the same thing.
// --profile: instead of the metrics, the time of each part: building the truth's search
// structure, the accuracy queries (every model vertex to the truth), building the model's,
// the completeness queries (every truth sample to the model's triangles).
// Writes DIR/CASE_metrics.json (as eval_model --json). Prints each case's time (median of the
// repeats) and metrics; last line:
//   eval: capitol_s=... dome_s=... church_s=... box_s=... outliers_s=... threads=N
#include <sys/stat.h>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "active_mvs/common/ply.h"
#include "active_mvs/eval/metrics.h"
#include "active_mvs/eval/surface_distance.h"
#ifdef AMVS_HAVE_SIM_RENDERER
#include "active_mvs/sim/scene.h"
#endif

namespace {

namespace am = active_mvs;
using Triangles = std::vector<std::array<std::uint32_t, 3>>;

double nowS() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : v[v.size() / 2];
}

bool isFile(const std::string& path) {
  struct stat st;
  return stat(path.c_str(), &st) == 0 && S_ISREG(st.st_mode);
}

bool makeDir(const std::string& dir) {
  std::string partial;
  for (std::size_t i = 0; i <= dir.size(); ++i) {
    if ((i == dir.size() || dir[i] == '/') && !partial.empty()) {
      struct stat st;
      if (stat(partial.c_str(), &st) != 0 && mkdir(partial.c_str(), 0755) != 0) return false;
    }
    if (i < dir.size()) partial += dir[i];
  }
  return true;
}

/// A hemisphere (z >= 0) of radius r around the origin: a fan at the pole and quads in rings.
am::common::PlyData dome(double r, int rings, int sectors) {
  am::common::PlyData m;
  m.positions.emplace_back(0.f, 0.f, static_cast<float>(r));
  for (int i = 1; i <= rings; ++i) {
    const double theta = 0.5 * M_PI * i / rings;
    for (int j = 0; j < sectors; ++j) {
      const double phi = 2.0 * M_PI * j / sectors;
      m.positions.emplace_back(static_cast<float>(r * std::sin(theta) * std::cos(phi)),
                               static_cast<float>(r * std::sin(theta) * std::sin(phi)),
                               static_cast<float>(r * std::cos(theta)));
    }
  }
  auto at = [&](int ring, int j) {
    return static_cast<std::uint32_t>(1 + (ring - 1) * sectors + (j % sectors));
  };
  for (int j = 0; j < sectors; ++j) m.triangles.push_back({0u, at(1, j), at(1, j + 1)});
  for (int i = 1; i < rings; ++i) {
    for (int j = 0; j < sectors; ++j) {
      m.triangles.push_back({at(i, j), at(i + 1, j), at(i + 1, j + 1)});
      m.triangles.push_back({at(i, j), at(i + 1, j + 1), at(i, j + 1)});
    }
  }
  return m;
}

/// An axis-aligned box standing on z = 0: 8 corners, 12 triangles.
am::common::PlyData box(double sx, double sy, double sz) {
  am::common::PlyData m;
  for (int k = 0; k < 8; ++k)
    m.positions.emplace_back(static_cast<float>((k & 1) ? sx : 0.0),
                             static_cast<float>((k & 2) ? sy : 0.0),
                             static_cast<float>((k & 4) ? sz : 0.0));
  const int faces[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4},
                           {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& f : faces) {
    m.triangles.push_back({std::uint32_t(f[0]), std::uint32_t(f[1]), std::uint32_t(f[2])});
    m.triangles.push_back({std::uint32_t(f[0]), std::uint32_t(f[2]), std::uint32_t(f[3])});
  }
  return m;
}

struct ModelParams {
  double edge_m = 0.25;         ///< triangles are bisected until no edge is longer
  double noise_m = 0.02;        ///< Gaussian noise on every vertex
  int holes = 12;               ///< discs (balls) around surface points whose triangles go
  double floating_frac = 0.02;  ///< triangles moved 0.3-8 m off the surface
  double far_frac = 0.002;      ///< triangles moved 20-60 m away
  std::uint32_t seed = 1;
};

/// The model mesh of a truth (a triangle soup, three vertices per triangle): see the header.
am::common::PlyData makeModel(const am::common::PlyData& truth, const ModelParams& p) {
  std::mt19937 rng(p.seed);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  std::normal_distribution<double> noise(0.0, p.noise_m);
  using V = Eigen::Vector3d;
  // Hole centres: points on triangles picked by area.
  std::vector<double> cumulative;
  double total = 0.0;
  for (const auto& t : truth.triangles) {
    const V a = truth.positions[t[0]].cast<double>(), b = truth.positions[t[1]].cast<double>(),
            c = truth.positions[t[2]].cast<double>();
    total += 0.5 * (b - a).cross(c - a).norm();
    cumulative.push_back(total);
  }
  std::vector<std::pair<V, double>> holes;
  for (int h = 0; h < p.holes && total > 0.0; ++h) {
    const std::size_t i = std::min<std::size_t>(
        std::lower_bound(cumulative.begin(), cumulative.end(), u01(rng) * total) -
            cumulative.begin(),
        truth.triangles.size() - 1);
    const auto& t = truth.triangles[i];
    double s = u01(rng), r = u01(rng);
    if (s + r > 1.0) s = 1.0 - s, r = 1.0 - r;
    const V a = truth.positions[t[0]].cast<double>(), b = truth.positions[t[1]].cast<double>(),
            c = truth.positions[t[2]].cast<double>();
    holes.emplace_back(a + s * (b - a) + r * (c - a), 0.5 + 2.0 * u01(rng));
  }
  am::common::PlyData model;
  std::vector<std::array<V, 3>> stack;
  for (const auto& t : truth.triangles) {
    stack.push_back({truth.positions[t[0]].cast<double>(), truth.positions[t[1]].cast<double>(),
                     truth.positions[t[2]].cast<double>()});
    while (!stack.empty()) {
      const std::array<V, 3> tri = stack.back();
      stack.pop_back();
      int longest = 0;
      double len2 = 0.0;
      for (int e = 0; e < 3; ++e) {
        const double l2 = (tri[(e + 1) % 3] - tri[e]).squaredNorm();
        if (l2 > len2) len2 = l2, longest = e;
      }
      if (len2 > p.edge_m * p.edge_m) {
        const V mid = 0.5 * (tri[longest] + tri[(longest + 1) % 3]);
        const V& opposite = tri[(longest + 2) % 3];
        stack.push_back({tri[longest], mid, opposite});
        stack.push_back({mid, tri[(longest + 1) % 3], opposite});
        continue;
      }
      const V centroid = (tri[0] + tri[1] + tri[2]) / 3.0;
      bool in_hole = false;
      for (const auto& h : holes) in_hole = in_hole || (centroid - h.first).norm() < h.second;
      if (in_hole) continue;
      V shift = V::Zero();
      const double pick = u01(rng);
      if (pick < p.floating_frac + p.far_frac) {
        const V dir = V(noise(rng), noise(rng), noise(rng)).normalized();
        const double dist = pick < p.far_frac ? 20.0 + 40.0 * u01(rng) : 0.3 + 7.7 * u01(rng);
        if (dir.allFinite()) shift = dist * dir;
      }
      const auto first = static_cast<std::uint32_t>(model.positions.size());
      for (const V& v : tri)
        model.positions.push_back(
            (v + shift + V(noise(rng), noise(rng), noise(rng))).cast<float>());
      model.triangles.push_back({first, first + 1, first + 2});
    }
  }
  return model;
}

struct Case {
  std::string name;
  am::common::PlyData gt_mesh, gt_points, model;
};

/// Writes the case's truth (unless it is a scene's, read from there) and model.
bool writeCase(const Case& c, bool scene_truth, const std::string& dir, std::string* why) {
  const std::string gt = dir + "/gt/" + c.name;
  if (!makeDir(gt) || !makeDir(dir + "/models")) {
    *why = "cannot create " + gt;
    return false;
  }
  return (scene_truth || (am::common::writePly(gt + "/target_mesh.ply", c.gt_mesh, why) &&
                          am::common::writePly(gt + "/target_points.ply", c.gt_points, why))) &&
         am::common::writePly(dir + "/models/" + c.name + ".ply", c.model, why);
}

/// The truth of a scene: DIR/gt/SCENE if it is there, else exported from scenes/SCENE.yaml.
bool sceneTruth(const std::string& scene_name, const std::string& dir, Case* c, std::string* why) {
  const std::string gt = dir + "/gt/" + scene_name;
  if (!isFile(gt + "/target_mesh.ply") || !isFile(gt + "/target_points.ply")) {
#ifdef AMVS_HAVE_SIM_RENDERER
    am::sim::Scene scene;
    std::printf("exporting the %s ground truth to %s\n", scene_name.c_str(), gt.c_str());
    std::fflush(stdout);
    if (!am::sim::loadScene(std::string(AMVS_SCENES_DIR) + "/" + scene_name + ".yaml", &scene,
                            why) ||
        !am::sim::exportGroundTruth(scene, gt, 0.05, why))
      return false;
#else
    *why = "no renderer in the sim module to export the " + scene_name + " truth";
    return false;
#endif
  }
  return am::common::readPly(gt + "/target_mesh.ply", &c->gt_mesh, why) &&
         am::common::readPly(gt + "/target_points.ply", &c->gt_points, why);
}

bool makeCase(const std::string& name, const std::string& dir, Case* c, std::string* why) {
  c->name = name;
  ModelParams params;
  if (name == "church" || name == "capitol") {
    if (!sceneTruth(name, dir, c, why)) return false;
    params.seed = name == "church" ? 11 : 12;
  } else if (name == "outliers") {
    if (!sceneTruth("church", dir, c, why)) return false;
    // The same truth under this case's name, for eval_model.
    const std::string gt = dir + "/gt/outliers";
    if (!makeDir(gt) || !am::common::writePly(gt + "/target_mesh.ply", c->gt_mesh, why) ||
        !am::common::writePly(gt + "/target_points.ply", c->gt_points, why))
      return false;
    params.floating_frac = 0.2;
    params.far_frac = 0.05;
    params.seed = 13;
  } else if (name == "dome" || name == "box") {
    c->gt_mesh = name == "dome" ? dome(10.0, 112, 450) : box(30.0, 20.0, 12.0);
    c->gt_points.positions = am::eval::sampleMesh(c->gt_mesh, 0.05);
    params.seed = name == "dome" ? 14 : 15;
  } else {
    *why = "unknown case '" + name + "' (church, capitol, dome, box, outliers)";
    return false;
  }
  c->model = makeModel(c->gt_mesh, params);
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> cases{"capitol", "dome", "church", "box", "outliers"};
  std::string dir = "/tmp/amvs_bench_eval";
  int repeats = 1;
  int threads = 2;
  bool write_only = false, profile = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const bool has_value = i + 1 < argc;
    if (a == "--cases" && has_value) {
      cases.clear();
      std::stringstream s(argv[++i]);
      for (std::string item; std::getline(s, item, ',');)
        if (!item.empty()) cases.push_back(item);
    } else if (a == "--dir" && has_value) {
      dir = argv[++i];
    } else if (a == "--repeats" && has_value) {
      repeats = std::max(1, std::atoi(argv[++i]));
    } else if (a == "--threads" && has_value) {
      threads = std::max(1, std::atoi(argv[++i]));
    } else if (a == "--write-only") {
      write_only = true;
    } else if (a == "--profile") {
      profile = true;
    } else {
      std::fprintf(stderr,
                   "usage: bench_eval [--cases church,capitol,dome,box,outliers] [--dir DIR] "
                   "[--repeats N] [--threads N] [--write-only] [--profile]\n");
      return 2;
    }
  }
  std::ostringstream last;
  last << "eval:";
  for (const std::string& name : cases) {
    Case c;
    std::string why;
    const double t_make = nowS();
    if (!makeCase(name, dir, &c, &why) ||
        !writeCase(c, name == "church" || name == "capitol" || name == "outliers", dir, &why)) {
      std::fprintf(stderr, "bench_eval: %s: %s\n", name.c_str(), why.c_str());
      return 1;
    }
    std::printf(
        "%s: truth %zu triangles, %zu sample points; model %zu triangles, %zu vertices (made "
        "in %.1f s; %s/models/%s.ply)\n",
        name.c_str(), c.gt_mesh.triangles.size(), c.gt_points.positions.size(),
        c.model.triangles.size(), c.model.positions.size(), nowS() - t_make, dir.c_str(),
        name.c_str());
    std::fflush(stdout);
    if (write_only) continue;
    am::eval::EvalConfig config;
    config.num_threads = threads;
    if (profile) {
      namespace ev = am::eval;
      const double max_m = config.max_distance_m;
      const double t0 = nowS();
      const ev::SurfaceDistance to_truth =
          ev::SurfaceDistance::fromMesh(c.gt_mesh.positions, c.gt_mesh.triangles, config.cell_m);
      const double t1 = nowS();
      const std::vector<double> acc = to_truth.distances(c.model.positions, max_m, threads);
      const double t2 = nowS();
      const ev::SurfaceDistance to_model =
          ev::SurfaceDistance::fromMesh(c.model.positions, c.model.triangles, config.cell_m);
      const double t3 = nowS();
      const std::vector<double> comp = to_model.distances(c.gt_points.positions, max_m, threads);
      const double t4 = nowS();
      std::size_t acc_far = 0, comp_far = 0;
      for (double d : acc) acc_far += d > 1.0;
      for (double d : comp) comp_far += d > 1.0;
      std::printf(
          "%s profile: truth build %.2f s, accuracy %.2f s (%zu points, %zu farther than 1 m), "
          "model build %.2f s, completeness %.2f s (%zu points, %zu farther than 1 m)\n",
          name.c_str(), t1 - t0, t2 - t1, acc.size(), acc_far, t3 - t2, t4 - t3, comp.size(),
          comp_far);
      std::fflush(stdout);
      continue;
    }
    std::vector<double> times;
    am::eval::ModelMetrics m;
    for (int r = 0; r < repeats; ++r) {
      const double t0 = nowS();
      if (!am::eval::evaluateModel(c.model, c.gt_mesh, c.gt_points, config, &m, &why)) {
        std::fprintf(stderr, "bench_eval: %s: %s\n", name.c_str(), why.c_str());
        return 1;
      }
      times.push_back(nowS() - t0);
    }
    const double t = median(times);
    {
      std::FILE* f = std::fopen((dir + "/" + name + "_metrics.json").c_str(), "w");
      if (f != nullptr) {
        std::fputs(am::eval::toJson(m).c_str(), f);
        std::fclose(f);
      }
    }
    std::printf("%s: %.2f s (median of %d) %s\n", name.c_str(), t, repeats,
                am::eval::toKeyValues(m).c_str());
    std::fflush(stdout);
    char buf[64];
    std::snprintf(buf, sizeof(buf), " %s_s=%.2f", name.c_str(), t);
    last << buf;
  }
  last << " threads=" << threads;
  std::printf("%s\n", last.str().c_str());
  return 0;
}
