// scripts/bench surfel [--stride N] [--threads N] [--target_surfels N] [--timed N]
//                      [--sigma_rel S] | --figure PATH.png | --remode
// Surfel fusion speed and accuracy: synthetic 752x480 depth maps (90 degree FOV) of a long
// wall, 10 m away, the camera moving 4 m sideways per frame (yaw alternating +-8 degrees),
// 1 % depth noise, 30 % of 16x16 blocks flagged interpolated. The map is filled until it
// holds target_surfels, then `timed` more frames are fused and timed (median). Last line:
// `surfel: fuse_ms=<median> surfels=<n> rms_to_plane_m=<...> ...`.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "active_mvs/depth/depth_estimator.h"
#include "active_mvs/depth/synthetic_views.h"
#include "active_mvs/surfel/surfel_map.h"
#include "active_mvs/surfel/synthetic_frames.h"

namespace c = active_mvs::common;
namespace s = active_mvs::surfel;
namespace d = active_mvs::depth;

namespace {

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(q * v.size()))];
}

// --figure PATH: a box (two walls on the ground) fused from 8 noisy views around it, the
// surfels splatted (z-buffered discs) from an oblique view; left: shaded by the normal, right:
// weight (dark = 1 view, bright = max). Writes a PNG; returns false on failure.
bool writeFigure(const std::string& path) {
  std::vector<s::SyntheticRect> rects(3);
  rects[0].origin_W = {-3, 0, 0};
  rects[0].axis_u_W = {6, 0, 0};
  rects[0].axis_v_W = {0, 0, 4};
  rects[1].origin_W = {3, 0, 0};
  rects[1].axis_u_W = {0, 4, 0};
  rects[1].axis_v_W = {0, 0, 4};
  rects[2].origin_W = {-8, -8, 0};
  rects[2].axis_u_W = {16, 0, 0};
  rects[2].axis_v_W = {0, 16, 0};
  s::SurfelMap::Config cfg;
  s::SurfelMap map(cfg);
  const c::PinholeCamera cam = c::PinholeCamera::fromHorizontalFov(376, 240, M_PI / 2);
  s::SyntheticNoise noise;
  noise.sigma_rel = 0.005;
  noise.interpolated_fraction = 0.3;
  const Eigen::Vector3d centre(1, 1, 1.5);
  std::string why;
  for (int i = 0; i < 8; ++i) {
    const double th = -M_PI / 2 - 0.2 + 0.12 * i;
    const Eigen::Vector3d c_W = centre + Eigen::Vector3d(9 * std::cos(th), 9 * std::sin(th), 2);
    if (!map.fuse(s::renderSyntheticFrame(cam, s::lookAt(c_W, centre), rects, noise, i, i), &why)
             .accepted) {
      std::fprintf(stderr, "figure: %s\n", why.c_str());
      return false;
    }
  }
  const int W = 640, H = 400;
  const c::PinholeCamera view = c::PinholeCamera::fromHorizontalFov(W, H, 70 * M_PI / 180);
  const c::Transform T_W_V = s::lookAt(Eigen::Vector3d(7, -10, 6), centre);
  const c::Transform T_V_W = T_W_V.inverse();
  cv::Mat zbuf(H, W, CV_32F, cv::Scalar(1e9f));
  cv::Mat img(H, 2 * W, CV_8UC3, cv::Scalar(255, 255, 255));
  const Eigen::Vector3f light = Eigen::Vector3f(0.5f, -0.6f, 0.6f).normalized();
  const float wmax = static_cast<float>(cfg.max_weight);
  map.forEach([&](const s::Surfel& sf) {
    const Eigen::Vector3d p = T_V_W * sf.p_W.cast<double>();
    if (p.z() < 0.5) return;
    const Eigen::Vector2d uv = view.project(p);
    const int r = std::max(1, static_cast<int>(std::ceil(sf.radius_m * view.fx() / p.z())));
    const float shade = 0.25f + 0.75f * std::max(0.f, sf.n_W.dot(light));
    const float wn = std::min(1.f, std::log1p(sf.weight) / std::log1p(wmax));
    const cv::Vec3b grey(static_cast<uchar>(255 * shade), static_cast<uchar>(255 * shade),
                         static_cast<uchar>(255 * shade));
    const cv::Vec3b heat(static_cast<uchar>(255 * (1 - wn)), static_cast<uchar>(200 * wn),
                         static_cast<uchar>(255 * wn));  // BGR: blue (light) .. yellow (heavy)
    for (int dy = -r; dy <= r; ++dy) {
      for (int dx = -r; dx <= r; ++dx) {
        if (dx * dx + dy * dy > r * r) continue;
        const int x = static_cast<int>(std::lround(uv.x())) + dx;
        const int y = static_cast<int>(std::lround(uv.y())) + dy;
        if (x < 0 || y < 0 || x >= W || y >= H) continue;
        float& z = zbuf.at<float>(y, x);
        if (p.z() >= z) continue;
        z = static_cast<float>(p.z());
        img.at<cv::Vec3b>(y, x) = grey;
        img.at<cv::Vec3b>(y, x + W) = heat;
      }
    }
  });
  std::printf("figure: %zu surfels from 8 views of the box -> %s\n", map.size(), path.c_str());
  return cv::imwrite(path, img);
}

// --remode: REMODE depth maps (depth::DepthEstimator, as in depth_node) of a textured block
// (two walls and the ground, analytic renders) from 16 keyframes on an arc, fused; prints
// the surfels' distances to the true surface.
int runRemode() {
  std::vector<d::TexturedRect> rects(3);
  rects[0].origin_W = {-6, -4, 0};  // front wall (y = -4)
  rects[0].axis_u_W = {12, 0, 0};
  rects[0].axis_v_W = {0, 0, 8};
  rects[1].origin_W = {6, -4, 0};  // right wall (x = 6)
  rects[1].axis_u_W = {0, 8, 0};
  rects[1].axis_v_W = {0, 0, 8};
  rects[2].origin_W = {-40, -40, 0};  // ground
  rects[2].axis_u_W = {80, 0, 0};
  rects[2].axis_v_W = {0, 80, 0};
  for (std::size_t i = 0; i < rects.size(); ++i) {
    rects[i].texel_m = 0.06;
    rects[i].seed = 1 + i;
  }
  std::vector<s::SyntheticRect> truth(rects.size());
  for (std::size_t i = 0; i < rects.size(); ++i) {
    truth[i].origin_W = rects[i].origin_W;
    truth[i].axis_u_W = rects[i].axis_u_W;
    truth[i].axis_v_W = rects[i].axis_v_W;
  }
  d::DepthEstimator::Config dc;
  dc.num_sources = 6;
  dc.min_depth_m = 2.0;
  dc.max_depth_m = 60.0;
  dc.filter.theta_var_m2 = 0.16;
  dc.post.theta_var_m2 = 0.16;
  dc.post.grid_cell_px = 16;
  d::DepthEstimator est(dc);
  s::SurfelMap::Config sc;
  sc.theta_var_m2 = 0.16;
  s::SurfelMap map(sc);
  const c::PinholeCamera cam = c::PinholeCamera::fromHorizontalFov(400, 250, M_PI / 2);
  const Eigen::Vector3d center(1, -4, 3);
  std::string why;
  std::vector<double> fuse_ms;
  std::vector<Eigen::Vector3d> centres;
  std::size_t in_pixels = 0, in_close = 0;
  auto fuseResults = [&](const std::vector<d::DepthResult>& results) {
    for (const d::DepthResult& r : results) {
      s::DepthFrame f;
      f.keyframe_id = r.keyframe_id;
      f.stamp_s = r.stamp_s;
      f.camera = r.camera;
      f.T_W_C = r.T_W_C;
      f.depth_m = r.depth.depth_m;
      f.variance_m2 = r.depth.variance_m2;
      f.flags = r.depth.flags;
      f.image = r.image;
      const cv::Mat t = d::renderRects(r.camera, r.T_W_C, rects).depth_m;
      for (int y = 0; y < t.rows; ++y) {
        for (int x = 0; x < t.cols; ++x) {
          const float dd = r.depth.depth_m.at<float>(y, x), tt = t.at<float>(y, x);
          if (!std::isfinite(dd) || !std::isfinite(tt)) continue;
          ++in_pixels;
          in_close += std::abs(dd - tt) < 0.02f * tt;
        }
      }
      const s::FuseStats st = map.fuse(f, &why);
      if (!st.accepted) std::fprintf(stderr, "rejected: %s\n", why.c_str());
      fuse_ms.push_back(st.total_ms);
      std::printf("keyframe %2u: %zu measurements, %zu fused, %zu new, %zu removed -> %zu\n",
                  r.keyframe_id, st.measurements, st.fused, st.created, st.removed, map.size());
    }
  };
  for (int i = 0; i < 16; ++i) {
    const double th = -M_PI / 2 - 0.6 + 0.08 * i;
    const Eigen::Vector3d c_W = center + Eigen::Vector3d(14 * std::cos(th), 14 * std::sin(th), 0);
    d::KeyframeData kf;
    kf.id = i;
    kf.stamp_s = i;
    kf.camera = cam;
    kf.T_W_C = d::lookAt(c_W, center);
    centres.push_back(c_W);
    kf.gray = d::renderRects(cam, kf.T_W_C, rects).image;
    for (int k = 1; k <= 6 && k <= i; ++k) {
      kf.covisible_ids.push_back(i - k);
      kf.covisible_weights.push_back(100 - k);
    }
    if (!est.addKeyframe(kf, &why)) std::fprintf(stderr, "keyframe: %s\n", why.c_str());
    fuseResults(est.processReady());
  }
  fuseResults(est.flush());
  std::vector<double> dist, dist_heavy, rel;
  map.forEach([&](const s::Surfel& sf) {
    const double e = s::distanceToRects(sf.p_W.cast<double>(), truth);
    dist.push_back(e);
    if (sf.weight >= 2.f) dist_heavy.push_back(e);
    double range = 1e9;
    for (const Eigen::Vector3d& cc : centres) {
      range = std::min(range, (sf.p_W.cast<double>() - cc).norm());
    }
    rel.push_back(e / range);
  });
  auto frac = [](const std::vector<double>& v, double t) {
    return v.empty() ? 0.0
                     : static_cast<double>(
                           std::count_if(v.begin(), v.end(), [t](double x) { return x < t; })) /
                           v.size();
  };
  std::printf(
      "surfel_remode: surfels=%zu median_err_m=%.4f within_5cm=%.3f within_10cm=%.3f "
      "weight2_surfels=%zu weight2_median_err_m=%.4f weight2_within_5cm=%.3f "
      "within_2pct_of_range=%.3f input_pixels_within_2pct=%.3f fuse_ms=%.2f\n",
      dist.size(), median(dist), frac(dist, 0.05), frac(dist, 0.10), dist_heavy.size(),
      median(dist_heavy), frac(dist_heavy, 0.05), frac(rel, 0.02),
      static_cast<double>(in_close) / std::max<std::size_t>(1, in_pixels), median(fuse_ms));
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  s::SurfelMap::Config cfg;
  std::size_t target = 1000000;
  int timed = 15;
  double sigma_rel = 0.01;
  if (argc == 2 && std::strcmp(argv[1], "--remode") == 0) return runRemode();
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i];
    const char* v = argv[i + 1];
    if (a == "--stride")
      cfg.stride_px = std::atoi(v);
    else if (a == "--threads")
      cfg.num_threads = std::atoi(v);
    else if (a == "--target_surfels")
      target = std::strtoull(v, nullptr, 10);
    else if (a == "--timed")
      timed = std::atoi(v);
    else if (a == "--sigma_rel")
      sigma_rel = std::atof(v);
    else if (a == "--figure")
      return writeFigure(v) ? 0 : 1;
    else {
      std::fprintf(stderr, "unknown option %s\n", a.c_str());
      return 2;
    }
  }
  std::string why;
  if (!cfg.isValid(&why)) {
    std::fprintf(stderr, "bad option: %s\n", why.c_str());
    return 2;
  }
  s::SurfelMap map(cfg);
  const c::PinholeCamera cam = c::PinholeCamera::fromHorizontalFov(752, 480, M_PI / 2);
  s::SyntheticRect wall;
  wall.origin_W = Eigen::Vector3d(-50, 0, -20);
  wall.axis_u_W = Eigen::Vector3d(2000, 0, 0);
  wall.axis_v_W = Eigen::Vector3d(0, 0, 50);
  s::SyntheticNoise noise;
  noise.sigma_rel = sigma_rel;
  noise.interpolated_fraction = 0.3;
  noise.seed = 11;
  std::vector<double> fuse_ms;
  std::vector<double> phase_ms[4];
  std::size_t measurements = 0, fused = 0, created = 0;
  int frame = 0;
  int timed_done = 0;
  const int max_frames = 2000;
  while (timed_done < timed && frame < max_frames) {
    const double x = 4.0 * frame;
    const double yaw = (frame % 2 ? 8.0 : -8.0) * M_PI / 180.0;
    const Eigen::Vector3d c_W(x, -10, 5);
    const Eigen::Vector3d target_W = c_W + Eigen::Vector3d(std::sin(yaw), std::cos(yaw), -0.1);
    const s::DepthFrame f =
        s::renderSyntheticFrame(cam, s::lookAt(c_W, target_W), {wall}, noise, frame, frame);
    const bool timing = map.size() >= target;
    const auto t0 = std::chrono::steady_clock::now();
    const s::FuseStats st = map.fuse(f, &why);
    const double ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    if (!st.accepted) {
      std::fprintf(stderr, "frame %d rejected: %s\n", frame, why.c_str());
      return 1;
    }
    if (timing) {
      fuse_ms.push_back(ms);
      measurements += st.measurements;
      fused += st.fused;
      created += st.created;
      ++timed_done;
      std::printf(
          "frame %3d: %7.2f ms (measure %.1f, project %.1f, associate %.1f, update %.1f), "
          "%zu surfels, %zu measurements, %zu fused, %zu created, %zu merged, "
          "%zu removed\n",
          frame, ms, st.measure_ms, st.project_ms, st.associate_ms, st.update_ms, map.size(),
          st.measurements, st.fused, st.created, st.merged, st.removed);
      const double phases[4] = {st.measure_ms, st.project_ms, st.associate_ms, st.update_ms};
      for (int k = 0; k < 4; ++k) phase_ms[k].push_back(phases[k]);
    }
    ++frame;
  }
  double sum2 = 0.0, sum2_multi = 0.0;
  std::size_t n_multi = 0;
  map.forEach([&](const s::Surfel& sf) {
    const double d = sf.p_W.y();
    sum2 += d * d;
    if (sf.fused_count >= 3) {
      sum2_multi += d * d;
      ++n_multi;
    }
  });
  const double rms = std::sqrt(sum2 / std::max<std::size_t>(1, map.size()));
  const double rms_multi = std::sqrt(sum2_multi / std::max<std::size_t>(1, n_multi));
  const double single_view_sigma = sigma_rel * 10.0;
  std::printf(
      "surfel: fuse_ms=%.2f fuse_ms_p90=%.2f surfels=%zu rms_to_plane_m=%.4f "
      "rms_fused3_m=%.4f noise_at_10m_m=%.3f stride_px=%d threads=%d frames=%d "
      "measurements_per_frame=%zu fused_fraction=%.3f measure_ms=%.2f project_ms=%.2f "
      "associate_ms=%.2f update_ms=%.2f\n",
      median(fuse_ms), percentile(fuse_ms, 0.9), map.size(), rms, rms_multi, single_view_sigma,
      cfg.stride_px, cfg.num_threads, frame, measurements / std::max(1, timed_done),
      static_cast<double>(fused) / std::max<std::size_t>(1, measurements), median(phase_ms[0]),
      median(phase_ms[1]), median(phase_ms[2]), median(phase_ms[3]));
  return 0;
}
