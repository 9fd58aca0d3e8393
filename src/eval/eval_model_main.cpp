// eval_model: the paper's metrics of a reconstructed model against a scene's ground truth.
//   eval_model MODEL.ply GT_DIR [--json OUT.json] [--spacing M] [--max-distance M]
//              [--progress S]
// GT_DIR holds target_mesh.ply and target_points.ply (scene_tool export-gt). The last line
// printed (stdout) is `eval: accuracy_mean_m=... completeness_5cm_pct=... ...`. While the
// distances are searched a progress line goes to stderr every S seconds (default 5, 0: none):
// `eval_model: accuracy 1.2 M of 2.3 M points (52 %), 14 s, about 13 s left`.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <string>

#include "active_mvs/common/parse.h"
#include "active_mvs/common/ply.h"
#include "active_mvs/eval/metrics.h"

namespace {
int usage() {
  std::cerr << "usage: eval_model MODEL.ply GT_DIR [--json OUT.json] [--spacing M] "
               "[--max-distance M] [--progress S]\n"
               "  GT_DIR: target_mesh.ply and target_points.ply from scene_tool export-gt\n";
  return 2;
}

std::string millions(std::size_t n) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), n >= 100000 ? "%.2f M" : "%.0f",
                n >= 100000 ? n * 1e-6 : 1.0 * n);
  return buf;
}
}  // namespace

int main(int argc, char** argv) {
  namespace am = active_mvs;
  if (argc < 3) return usage();
  const std::string model_path = argv[1], gt_dir = argv[2];
  std::string json_path;
  am::eval::EvalConfig config;
  double progress_s = 5.0;
  for (int i = 3; i < argc; ++i) {
    const std::string a = argv[i];
    if (i + 1 >= argc) return usage();
    if (a == "--json") {
      json_path = argv[++i];
    } else if (a == "--spacing" || a == "--max-distance" || a == "--progress") {
      double v = 0.0;
      if (!am::common::parseDouble(argv[++i], &v) || (a == "--progress" && !(v >= 0.0))) {
        std::cerr << "eval_model: " << a << " needs a number, got '" << argv[i] << "'\n";
        return 2;
      }
      if (a == "--progress")
        progress_s = v;
      else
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
  if (progress_s > 0.0) {
    using Clock = std::chrono::steady_clock;
    config.progress_interval_s = progress_s;
    config.progress = [start = Clock::now(), part_start = Clock::now(), last_part = std::string()](
                          const std::string& part, std::size_t done, std::size_t total) mutable {
      const Clock::time_point now = Clock::now();
      if (part != last_part) {
        last_part = part;
        part_start = now;
      }
      if (done == 0 && total > 0) return;  // the start of a part
      const double part_s = std::chrono::duration<double>(now - part_start).count();
      const double all_s = std::chrono::duration<double>(now - start).count();
      char line[200];
      if (done >= total) {
        std::snprintf(line, sizeof(line), "eval_model: %s done, %s points, %.0f s", part.c_str(),
                      millions(total).c_str(), all_s);
      } else {
        const double left = done > 0 ? part_s * (total - done) / done : 0.0;
        std::snprintf(line, sizeof(line),
                      "eval_model: %s %s of %s points (%.0f %%), %.0f s, about %.0f s left",
                      part.c_str(), millions(done).c_str(), millions(total).c_str(),
                      100.0 * done / std::max<std::size_t>(1, total), all_s, left);
      }
      std::cerr << line << std::endl;
    };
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
