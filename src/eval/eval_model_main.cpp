// eval_model: the paper's metrics of a reconstructed model against a scene's ground truth.
//   eval_model MODEL.ply GT_DIR [--json OUT.json] [--spacing M] [--max-distance M]
// GT_DIR holds target_mesh.ply and target_points.ply (scene_tool export-gt). The last line
// printed is `eval: accuracy_mean_m=... completeness_5cm_pct=... ...`.
#include <fstream>
#include <iostream>
#include <string>

#include "active_mvs/common/parse.h"
#include "active_mvs/common/ply.h"
#include "active_mvs/eval/metrics.h"

namespace {
int usage() {
  std::cerr << "usage: eval_model MODEL.ply GT_DIR [--json OUT.json] [--spacing M] "
               "[--max-distance M]\n"
               "  GT_DIR: target_mesh.ply and target_points.ply from scene_tool export-gt\n";
  return 2;
}
}  // namespace

int main(int argc, char** argv) {
  namespace am = active_mvs;
  if (argc < 3) return usage();
  const std::string model_path = argv[1], gt_dir = argv[2];
  std::string json_path;
  am::eval::EvalConfig config;
  for (int i = 3; i < argc; ++i) {
    const std::string a = argv[i];
    if (i + 1 >= argc) return usage();
    if (a == "--json") {
      json_path = argv[++i];
    } else if (a == "--spacing" || a == "--max-distance") {
      double v = 0.0;
      if (!am::common::parseDouble(argv[++i], &v)) {
        std::cerr << "eval_model: " << a << " needs a number, got '" << argv[i] << "'\n";
        return 2;
      }
      (a == "--spacing" ? config.model_sample_spacing_m : config.max_distance_m) = v;
    } else {
      return usage();
    }
  }
  std::string why;
  am::common::PlyData model, gt_mesh, gt_points;
  if (!am::common::readPly(model_path, &model, &why) ||
      !am::common::readPly(gt_dir + "/target_mesh.ply", &gt_mesh, &why) ||
      !am::common::readPly(gt_dir + "/target_points.ply", &gt_points, &why)) {
    std::cerr << "eval_model: " << why << "\n";
    return 1;
  }
  am::eval::ModelMetrics m;
  if (!am::eval::evaluateModel(model, gt_mesh, gt_points, config, &m, &why)) {
    std::cerr << "eval_model: " << why << "\n";
    return 1;
  }
  const std::string json = am::eval::toJson(m);
  if (!json_path.empty()) {
    std::ofstream out(json_path);
    if (!(out << json)) {
      std::cerr << "eval_model: cannot write '" << json_path << "'\n";
      return 1;
    }
  } else {
    std::cout << json;
  }
  std::cout << "eval: " << am::eval::toKeyValues(m) << "\n";
  return 0;
}
