// scene_tool: look at and export scenes.
//   scene_tool info SCENE.yaml
//   scene_tool export-gt SCENE.yaml OUT_DIR [spacing_m=0.05]
//   scene_tool render SCENE.yaml x y z yaw_deg OUT.png [pitch_down_deg=5] [rgb|mono]
// `render` puts the 752x480, 90 degree camera at (x, y, z) looking along yaw (0 = east,
// 90 = north), pitched down, and writes OUT.png and OUT_depth.png (colourised depth).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "active_mvs/common/image.h"
#include "active_mvs/common/parse.h"
#include "active_mvs/sim/renderer.h"
#include "active_mvs/sim/scene.h"

namespace {

constexpr double kDegToRad = 3.14159265358979323846 / 180.0;

int usage() {
  std::fprintf(stderr,
               "usage: scene_tool info SCENE.yaml\n"
               "       scene_tool export-gt SCENE.yaml OUT_DIR [spacing_m=0.05]\n"
               "       scene_tool render SCENE.yaml x y z yaw_deg OUT.png [pitch_down_deg=5] "
               "[rgb|mono]\n");
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace active_mvs;
  if (argc < 3) return usage();
  const std::string cmd = argv[1];
  sim::Scene scene;
  std::string why;
  if (!sim::loadScene(argv[2], &scene, &why)) {
    std::fprintf(stderr, "scene_tool: %s\n", why.c_str());
    return 1;
  }
  if (cmd == "info") {
    std::printf("scene %s: %zu meshes, %zu triangles (%zu target), %zu textures\n",
                scene.name.c_str(), scene.meshes.size(), scene.triangleCount(),
                scene.targetTriangleCount(), scene.textures.size());
    const auto& b = scene.bounding_box_W;
    const auto& t = scene.target_box_W;
    std::printf("bounding_box min [%.2f %.2f %.2f] max [%.2f %.2f %.2f]\n", b.min_W.x(),
                b.min_W.y(), b.min_W.z(), b.max_W.x(), b.max_W.y(), b.max_W.z());
    std::printf("target_box   min [%.2f %.2f %.2f] max [%.2f %.2f %.2f]\n", t.min_W.x(),
                t.min_W.y(), t.min_W.z(), t.max_W.x(), t.max_W.y(), t.max_W.z());
    const Eigen::Vector3d s = scene.T_W_B_start.translation();
    std::printf("start        [%.2f %.2f %.2f]\n", s.x(), s.y(), s.z());
    for (const std::string& note : scene.notes) std::printf("note: %s\n", note.c_str());
    return 0;
  }
  if (cmd == "export-gt") {
    if (argc < 4 || argc > 5) return usage();
    double spacing = 0.05;
    if (argc == 5 && (!active_mvs::common::parseDouble(argv[4], &spacing) || !(spacing > 0.0)))
      return usage();
    if (!sim::exportGroundTruth(scene, argv[3], spacing, &why)) {
      std::fprintf(stderr, "scene_tool: %s\n", why.c_str());
      return 1;
    }
    std::printf("wrote %s/target_mesh.ply and %s/target_points.ply\n", argv[3], argv[3]);
    return 0;
  }
  if (cmd == "render") {
    if (argc < 8 || argc > 10) return usage();
    double v[4];
    for (int i = 0; i < 4; ++i) {
      if (!active_mvs::common::parseDouble(argv[3 + i], &v[i])) return usage();
    }
    const std::string out = argv[7];
    double pitch_deg = 5.0;
    if (argc >= 9 && !active_mvs::common::parseDouble(argv[8], &pitch_deg)) return usage();
    sim::Renderer::Config config;
    config.rgb = argc >= 10 ? std::string(argv[9]) == "rgb" : true;
    const auto camera = common::PinholeCamera::fromHorizontalFov(752, 480, 90.0 * kDegToRad);
    auto renderer = sim::Renderer::create(camera, scene, config, &why);
    if (!renderer) {
      std::fprintf(stderr, "scene_tool: %s\n", why.c_str());
      return 1;
    }
    common::Transform T_W_B = common::Transform::Identity();
    T_W_B.translation() << v[0], v[1], v[2];
    T_W_B.linear() =
        Eigen::AngleAxisd(v[3] * kDegToRad, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    common::Transform T_B_C = common::Transform::Identity();
    T_B_C.linear() = common::R_body_optical(pitch_deg * kDegToRad);
    const sim::RenderedView view = renderer->render(T_W_B * T_B_C);
    cv::Mat bgr = view.image;
    if (bgr.channels() == 3) cv::cvtColor(view.image, bgr, cv::COLOR_RGB2BGR);
    // Colour range: nearest depth to the 90th percentile (the far ground would wash out
    // the structure otherwise).
    std::vector<float> finite_depths;
    for (int i = 0; i < static_cast<int>(view.depth_m.total()); ++i) {
      const float d = view.depth_m.at<float>(i);
      if (std::isfinite(d)) finite_depths.push_back(d);
    }
    double lo = 0.0, hi = 1.0;
    if (!finite_depths.empty()) {
      std::sort(finite_depths.begin(), finite_depths.end());
      lo = finite_depths.front();
      hi = std::max(lo + 0.1, static_cast<double>(finite_depths[finite_depths.size() * 9 / 10]));
    }
    const std::string stem = out.size() > 4 ? out.substr(0, out.size() - 4) : out;
    if (!cv::imwrite(out, bgr) ||
        !cv::imwrite(stem + "_depth.png", common::colorize(view.depth_m, static_cast<float>(lo),
                                                           static_cast<float>(hi)))) {
      std::fprintf(stderr, "scene_tool: cannot write %s\n", out.c_str());
      return 1;
    }
    std::printf("wrote %s and %s_depth.png (depth colours %.2f..%.2f m, %zu triangles)\n",
                out.c_str(), stem.c_str(), lo, hi, renderer->triangleCount());
    return 0;
  }
  return usage();
}
