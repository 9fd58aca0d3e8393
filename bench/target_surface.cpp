// bench_target_surface: target surface extraction (PAPER.md V.B) on a surfel model.
//   bench_target_surface MODEL_SURFELS.ply [OUT_POINTS.ply] [--runs N]
//                        [--box XMIN YMIN ZMIN XMAX YMAX ZMAX]
// (the church's exploration box, scenes/church.yaml: --box -32 -28 0 32 28 36)
// Runs TargetSurfaceExtractor with the default Config (and the box) N times (default 1),
// prints the
// stage times of each run and, last, one summary line of the median run. OUT_POINTS.ply
// gets the surface points X with their outward normals, coloured by their own confidence
// (red 0, yellow at theta_thr-conf, green at twice it and above; grey: in no cluster), and
// the scalars `confidence`, `cluster` and `target` (1 for a point of a target cluster).
#include <algorithm>
#include <array>
#include <cstdint>
#include <cstdlib>
#include <ctime>
#include <iomanip>
#include <iostream>
#include <string>
#include <vector>

#include "active_mvs/common/ply.h"
#include "active_mvs/planning/target_surface.h"
#include "active_mvs/surfel/ply_io.h"

namespace {

namespace am = active_mvs;
using Extractor = am::planning::TargetSurfaceExtractor;

std::array<std::uint8_t, 3> confidenceColour(double confidence, double threshold) {
  const double t = std::min(1.0, std::max(0.0, confidence / (2.0 * threshold)));
  if (t < 0.5) return {{255, static_cast<std::uint8_t>(510.0 * t), 0}};
  return {{static_cast<std::uint8_t>(510.0 * (1.0 - t)), 255, 0}};
}

bool writePoints(const std::string& path, const Extractor::Result& r, double threshold,
                 std::string* why) {
  am::common::PlyData ply;
  std::vector<float> confidence, cluster, target;
  std::vector<bool> is_target(r.clusters.size(), false);
  for (int t : r.targets) is_target[t] = true;
  for (std::size_t i = 0; i < r.points_W.size(); ++i) {
    ply.positions.push_back(r.points_W[i].cast<float>());
    ply.normals.push_back(r.normals_W[i].cast<float>());
    const int c = r.point_cluster[i];
    ply.colors_rgb.push_back(c < 0 ? std::array<std::uint8_t, 3>{{128, 128, 128}}
                                   : confidenceColour(r.point_confidence[i], threshold));
    confidence.push_back(static_cast<float>(r.point_confidence[i]));
    cluster.push_back(static_cast<float>(c));
    target.push_back(c >= 0 && is_target[c] ? 1.f : 0.f);
  }
  ply.vertex_scalars = {{"confidence", confidence}, {"cluster", cluster}, {"target", target}};
  ply.comments.push_back("active_mvs target surface points (PAPER.md V.B), world frame, metres");
  return am::common::writePly(path, ply, why);
}

}  // namespace

int main(int argc, char** argv) {
  const char* usage =
      "usage: bench_target_surface MODEL_SURFELS.ply [OUT_POINTS.ply] [--runs N] "
      "[--box XMIN YMIN ZMIN XMAX YMAX ZMAX]\n";
  std::string model, out;
  int runs = 1;
  Extractor::Config config;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--runs" && i + 1 < argc) {
      runs = std::max(1, std::atoi(argv[++i]));
    } else if (a == "--box" && i + 6 < argc) {
      for (int k = 0; k < 3; ++k) config.box_min_W[k] = std::atof(argv[++i]);
      for (int k = 0; k < 3; ++k) config.box_max_W[k] = std::atof(argv[++i]);
    } else if (model.empty()) {
      model = a;
    } else if (out.empty()) {
      out = a;
    } else {
      std::cerr << usage;
      return 2;
    }
  }
  std::string why;
  if (model.empty() || !config.isValid(&why)) {
    std::cerr << why << (why.empty() ? "" : "\n") << usage;
    return 2;
  }
  std::vector<am::surfel::Surfel> surfels;
  if (!am::surfel::readPly(model, &surfels, &why)) {
    std::cerr << "bench_target_surface: " << why << "\n";
    return 1;
  }
  const Extractor extractor(config);
  std::vector<Extractor::Result> results;
  std::cout << std::fixed << std::setprecision(3);
  for (int k = 0; k < runs; ++k) {
    const std::clock_t c0 = std::clock();
    results.push_back(extractor.extract(surfels));
    const double cpu_s = static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC;
    const Extractor::Result& r = results.back();
    if (!r.ok) {
      std::cerr << "bench_target_surface: " << r.message << "\n";
      return 1;
    }
    const auto& t = r.timing;
    std::cout << "run " << k << ": cpu_s=" << cpu_s << " downsample_s=" << t.downsample_s
              << " poisson_s=" << t.poisson_s << " (depth " << r.poisson_depth
              << ") sampling_s=" << t.sampling_s << " confidence_s=" << t.confidence_s
              << " clustering_s=" << t.clustering_s << " total_s=" << t.total_s << "\n";
  }
  std::vector<std::size_t> order(results.size());
  for (std::size_t k = 0; k < order.size(); ++k) order[k] = k;
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    return results[a].timing.total_s < results[b].timing.total_s;
  });
  const Extractor::Result& r = results[order[order.size() / 2]];
  if (!out.empty()) {
    if (!writePoints(out, r, config.confidence_threshold, &why)) {
      std::cerr << "bench_target_surface: " << why << "\n";
      return 1;
    }
    std::cout << "surface points -> " << out << "\n";
  }
  std::cout << "target_surface: surfels=" << r.surfels_in << " used=" << r.surfels_used
            << " mesh_vertices=" << r.mesh_vertices << " points=" << r.surface_points
            << " clusters=" << r.clusters.size() << " targets=" << r.targets.size()
            << " surface_s=" << r.timing.total_s << " poisson_s=" << r.timing.poisson_s
            << " runs=" << runs << "\n";
  return 0;
}
