// Benchmark: pinhole projection and unprojection throughput of common::PinholeCamera.
// Last line: `camera_projection: project_mpts_per_s=... unproject_mpts_per_s=... ns_per_point=...`
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include "active_mvs/common/pinhole_camera.h"

namespace {

double secondsSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

int main() {
  using active_mvs::common::PinholeCamera;
  const PinholeCamera cam = PinholeCamera::fromHorizontalFov(752, 480, M_PI / 2.0);
  const int n = 1 << 20;
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> xy(-5.0, 5.0), z(0.5, 40.0);
  std::vector<Eigen::Vector3d> points(n);
  for (auto& p : points) p = Eigen::Vector3d(xy(rng), xy(rng), z(rng));
  std::vector<Eigen::Vector2d> pixels(n);

  const int repeats = 7;
  std::vector<double> project_s, unproject_s;
  double checksum = 0.0;
  for (int r = 0; r < repeats; ++r) {
    auto t0 = std::chrono::steady_clock::now();
    int inside = 0;
    for (int i = 0; i < n; ++i) inside += cam.projectToImage(points[i], &pixels[i]) ? 1 : 0;
    project_s.push_back(secondsSince(t0));
    t0 = std::chrono::steady_clock::now();
    double acc = 0.0;
    for (int i = 0; i < n; ++i) acc += cam.unproject(pixels[i], points[i].z()).x();
    unproject_s.push_back(secondsSince(t0));
    checksum += acc + inside;
  }
  std::sort(project_s.begin(), project_s.end());
  std::sort(unproject_s.begin(), unproject_s.end());
  const double p_med = project_s[repeats / 2];
  const double u_med = unproject_s[repeats / 2];
  std::printf("points=%d repeats=%d checksum=%.3g\n", n, repeats, checksum);
  std::printf("camera_projection: project_mpts_per_s=%.1f unproject_mpts_per_s=%.1f "
              "ns_per_point=%.2f\n",
              n / p_med * 1e-6, n / u_med * 1e-6, p_med / n * 1e9);
  return 0;
}
