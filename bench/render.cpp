// bench_render [SCENE.yaml] [frames=60]: renders stereo pairs plus the left depth of the
// church (default scenes/church.yaml) at 752x480 along a circle around the structure, as
// the simulator would, and prints per-part timings. Last line:
//   render: stereo_hz=... triangles=... view_ms=... depth_readback_ms=... setup_s=...
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "active_mvs/sim/renderer.h"
#include "active_mvs/sim/scene.h"

namespace {

double nowS() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : v[v.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
  using namespace active_mvs;
  const std::string path = argc > 1 ? argv[1] : std::string(AMVS_SCENES_DIR) + "/church.yaml";
  const int frames = argc > 2 ? std::max(5, std::atoi(argv[2])) : 60;
  const double t0 = nowS();
  sim::Scene scene;
  std::string why;
  if (!sim::loadScene(path, &scene, &why)) {
    std::fprintf(stderr, "bench_render: %s\n", why.c_str());
    return 1;
  }
  const double t_load = nowS() - t0;
  const auto camera = common::PinholeCamera::fromHorizontalFov(752, 480, 90.0 * M_PI / 180.0);
  const auto rig = sim::StereoRigConfig::forwardStereo(camera, 0.11, 5.0 * M_PI / 180.0);
  sim::Renderer::Config config;  // mono8, mipmapped, as the simulator publishes
  auto stereo = sim::StereoRenderer::create(rig, scene, config, &why);
  if (!stereo) {
    std::fprintf(stderr, "bench_render: %s\n", why.c_str());
    return 1;
  }
  const double t_setup = nowS() - t0;
  std::printf("scene %s: %zu triangles, %zu textures, load %.2f s, setup %.2f s\n",
              scene.name.c_str(), stereo->renderer().triangleCount(), scene.textures.size(), t_load,
              t_setup);
  std::printf("context: %s\n", stereo->renderer().glInfo().c_str());

  // Poses on a circle around the target, looking at its centre, at 6 m altitude.
  const Eigen::Vector3d c = scene.target_box_W.center();
  const double radius = 0.5 * scene.target_box_W.size().head<2>().norm() + 8.0;
  auto pose = [&](int i) {
    const double a = 2.0 * M_PI * i / 240.0;
    common::Transform T_W_B = common::Transform::Identity();
    T_W_B.translation() =
        Eigen::Vector3d(c.x() + radius * std::cos(a), c.y() + radius * std::sin(a), 6.0);
    T_W_B.linear() = Eigen::AngleAxisd(a + M_PI, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    return T_W_B;
  };
  for (int i = 0; i < 3; ++i) stereo->render(pose(i));  // warm-up (shader variants, caches)

  std::vector<double> pair_ms, left_ms, right_ms, depth_ms, draw_ms, read_ms, lin_ms;
  double valid_depth = 0.0;
  for (int i = 0; i < frames; ++i) {
    const common::Transform T_W_B = pose(i);
    const double a = nowS();
    sim::StereoFrame f = stereo->render(T_W_B, true);
    const double b = nowS();
    pair_ms.push_back(1e3 * (b - a));
    valid_depth +=
        cv::countNonZero(f.depth_left_m == f.depth_left_m) / double(f.depth_left_m.total());
    // Parts: one view without depth, one with (the difference is the depth read-back).
    const double d0 = nowS();
    stereo->renderer().render(f.T_W_CR, false);
    const double d1 = nowS();
    stereo->renderer().render(f.T_W_CL, true);
    const double d2 = nowS();
    const sim::Renderer::Timing& t = stereo->renderer().lastTiming();
    draw_ms.push_back(t.draw_ms);
    read_ms.push_back(t.image_readback_ms);
    lin_ms.push_back(t.depth_readback_ms);
    right_ms.push_back(1e3 * (d1 - d0));
    left_ms.push_back(1e3 * (d2 - d1));
    depth_ms.push_back(stereo->renderer().lastTiming().depth_readback_ms);
  }
  const double pair = median(pair_ms);
  std::printf(
      "profile of a view with depth (median): draw %.2f ms, image read-back %.2f ms, depth "
      "read-back + linearise %.2f ms\n",
      median(draw_ms), median(read_ms), median(lin_ms));
  std::printf(
      "median: pair %.1f ms, view (image only) %.1f ms, view + depth %.1f ms, depth part %.1f ms; "
      "valid depth %.0f %%\n",
      pair, median(right_ms), median(left_ms), median(depth_ms), 100.0 * valid_depth / frames);
  std::printf(
      "render: stereo_hz=%.1f triangles=%zu view_ms=%.1f depth_readback_ms=%.1f setup_s=%.2f\n",
      1e3 / pair, stereo->renderer().triangleCount(), median(right_ms),
      std::max(0.0, median(depth_ms)), t_setup);
  return 0;
}
