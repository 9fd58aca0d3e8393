// Benchmark of the stereo visual SLAM (issue 14): renders the Circular planner's flight
// around a scene (scenes/NAME.yaml, church by default) at 10 Hz and 0.5 m/s with the
// simulator's OSMesa renderer, tracks it with slam::StereoSlam (local BA and loop closure on
// the back-end thread), and compares with the true poses.
//
// Usage: bench_slam [--scene NAME] [--step-m S] [--max-frames N] [--rings K] [--sync]
//                   [--no-loop] [--csv PATH]
//   --step-m    distance flown per frame (0.05 = 0.5 m/s at 10 Hz; larger subsamples)
//   --rings     how many of the Circular path's rings to fly (default all: 2)
//   --sync      back end in the tracking thread (reproducible; tracking times then include BA)
// The body pose is the reference path's (yaw only, no roll or pitch of the real flight).
// Last line: `slam: ate_rmse_m=... keyframe_ate_rmse_m=... drift_pct=... loop_end_error_m=...
//             track_hz=... lost_frames=... ...`
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <map>
#include <numeric>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "active_mvs/planning/circular_planner.h"
#include "active_mvs/planning/view_pose.h"
#include "active_mvs/sim/renderer.h"
#include "active_mvs/sim/scene.h"
#include "active_mvs/slam/stereo_slam.h"

namespace c = active_mvs::common;
namespace s = active_mvs::slam;
namespace p = active_mvs::planning;
namespace sim = active_mvs::sim;

namespace {

double threadCpuMs() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return 1e3 * ts.tv_sec + 1e-6 * ts.tv_nsec;
}

double wallMs() {
  return std::chrono::duration<double, std::milli>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(q * v.size()))];
}

/// Body poses every step_m of the 4-D metric (x, y, z, k yaw) along the waypoints, as the
/// simulator's reference generator moves (planning/view_pose.h).
std::vector<c::Transform> samplePath(const std::vector<p::ViewPose>& path, double step_m) {
  const double k = p::MotionLimits().yawScale();
  std::vector<c::Transform> out;
  double carry = 0.0;  // distance into the current segment where the next sample lies
  for (std::size_t i = 0; i + 1 < path.size(); ++i) {
    const Eigen::Vector3d a = path[i].p_W, b = path[i + 1].p_W;
    const double dyaw = p::angleDifference(path[i + 1].yaw_rad, path[i].yaw_rad);
    const double len = std::sqrt((b - a).squaredNorm() + k * k * dyaw * dyaw);
    for (double d = carry; d < len; d += step_m) {
      const double t = len > 0.0 ? d / len : 0.0;
      c::Transform T = c::Transform::Identity();
      T.translation() = a + t * (b - a);
      T.linear() = Eigen::AngleAxisd(path[i].yaw_rad + t * dyaw, Eigen::Vector3d::UnitZ())
                       .toRotationMatrix();
      out.push_back(T);
      carry = d + step_m - len;
    }
    if (len <= 0.0) carry = 0.0;
  }
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  std::string scene_name = "church", csv;
  double step_m = 0.05;
  int max_frames = 0, rings = 0, depth_check = 0, pnp_check = 0;
  bool sync = false, loop = true, ba = true;
  std::vector<std::string> sets;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "bench_slam: %s needs a value\n", a.c_str());
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--scene")
      scene_name = next();
    else if (a == "--step-m")
      step_m = std::atof(next().c_str());
    else if (a == "--max-frames")
      max_frames = std::atoi(next().c_str());
    else if (a == "--rings")
      rings = std::atoi(next().c_str());
    else if (a == "--sync")
      sync = true;
    else if (a == "--no-loop")
      loop = false;
    else if (a == "--no-ba")
      ba = false;
    else if (a == "--set")
      sets.push_back(next());
    else if (a == "--csv")
      csv = next();
    else if (a == "--depth-check")
      depth_check = std::atoi(next().c_str());
    else if (a == "--pnp-check")
      pnp_check = std::atoi(next().c_str());
    else {
      std::fprintf(stderr, "bench_slam: unknown argument %s\n", a.c_str());
      return 2;
    }
  }
  cv::setNumThreads(1);  // tracking on one core
  const std::string path = scene_name.find(".yaml") != std::string::npos
                               ? scene_name
                               : std::string(AMVS_SCENES_DIR) + "/" + scene_name + ".yaml";
  sim::Scene scene;
  std::string why;
  if (!sim::loadScene(path, &scene, &why)) {
    std::fprintf(stderr, "bench_slam: %s\n", why.c_str());
    return 1;
  }
  const auto camera = c::PinholeCamera::fromHorizontalFov(752, 480, 90.0 * M_PI / 180.0);
  const auto rig = sim::StereoRigConfig::forwardStereo(camera, 0.11, 5.0 * M_PI / 180.0);
  auto stereo = sim::StereoRenderer::create(rig, scene, sim::Renderer::Config(), &why);
  if (!stereo) {
    std::fprintf(stderr, "bench_slam: %s\n", why.c_str());
    return 1;
  }
  // The Circular planner's path (config/planner.yaml defaults) from the scene's start.
  p::CircularPlanner::Config pc;
  if (rings > 0 && rings < static_cast<int>(pc.height_fractions.size()))
    pc.height_fractions.resize(rings);
  std::vector<p::ViewPose> waypoints;
  const Eigen::AlignedBox3d box_W(scene.bounding_box_W.min_W, scene.bounding_box_W.max_W);
  if (!p::CircularPlanner(pc).plan(box_W, scene.T_W_B_start.translation(), &waypoints, &why)) {
    std::fprintf(stderr, "bench_slam: %s\n", why.c_str());
    return 1;
  }
  waypoints.front().yaw_rad =
      std::atan2(scene.T_W_B_start.linear()(1, 0), scene.T_W_B_start.linear()(0, 0));
  std::vector<c::Transform> body = samplePath(waypoints, step_m);
  if (max_frames > 0 && static_cast<int>(body.size()) > max_frames) body.resize(max_frames);
  std::printf("scene %s: path %.1f m (%zu waypoints), %zu frames every %.3f m\n",
              scene.name.c_str(), p::pathLength(waypoints), waypoints.size(), body.size(), step_m);

  if (pnp_check > 0) {  // frame 0's features (true or stereo depth) located in frame pnp_check
    s::StereoFeatureExtractor ex(s::StereoFeatureExtractor::Config(), rig.camera, rig.baseline());
    const sim::StereoFrame f0 = stereo->render(body[0], true);
    const sim::StereoFrame f1 = stereo->render(body[pnp_check], true);
    s::StereoFeatures a, b;
    ex.extract(f0.left, f0.right, &a, &why);
    ex.extract(f1.left, f1.right, &b, &why);
    for (int use_true = 0; use_true < 2; ++use_true) {
      std::vector<s::PointObservation> obs;
      for (std::size_t i = 0; i < a.size(); ++i) {
        if (a.depth_m[i] <= 0) continue;
        const float zt =
            f0.depth_left_m.at<float>(std::lround(a.uv[i].y()), std::lround(a.uv[i].x()));
        if (!std::isfinite(zt)) continue;
        const double z = use_true ? zt : a.depth_m[i];
        int best = 999, second = 999, bj = -1;
        for (std::size_t j = 0; j < b.size(); ++j) {
          const int h = s::hammingDistance(a.descriptors.ptr<unsigned char>(i),
                                           b.descriptors.ptr<unsigned char>(j));
          if (h < best) {
            second = best;
            best = h;
            bj = j;
          } else if (h < second)
            second = h;
        }
        if (bj < 0 || best > 50 || best > 0.8 * second) continue;
        s::PointObservation o;
        o.p_W = f0.T_W_CL * rig.camera.unproject(a.uv[i].cast<double>(), z);
        o.uv = b.uv[bj].cast<double>();
        o.sigma_px = std::pow(1.2, b.octave[bj]);
        obs.push_back(o);
      }
      s::PoseEstimationConfig pc;
      const s::PoseEstimate e = s::solvePnpRansac(obs, rig.camera, nullptr, pc, 0);
      const s::PoseEstimate r =
          s::refinePose(obs, rig.camera, rig.baseline(), e.T_C_W, e.inlier, pc);
      const Eigen::Vector3d err = r.T_C_W.inverse().translation() - f1.T_W_CL.translation();
      std::printf(
          "pnp check (%s depth): %zu matches, %d inliers, error %.4f %.4f %.4f m over %.3f m, rot "
          "%.5f rad\n",
          use_true ? "true" : "stereo", obs.size(), r.inliers, err.x(), err.y(), err.z(),
          (f1.T_W_CL.translation() - f0.T_W_CL.translation()).norm(),
          c::rotationAngle(r.T_C_W.inverse().linear(), f1.T_W_CL.linear()));
    }
    return 0;
  }
  if (depth_check > 0) {  // stereo depth at the features against the rendered depth
    s::StereoFeatureExtractor ex(s::StereoFeatureExtractor::Config(), rig.camera, rig.baseline());
    std::vector<double> rel;
    std::vector<double> by_depth[5], by_octave[8];
    for (std::size_t k = 0; k < body.size(); k += body.size() / depth_check) {
      const sim::StereoFrame f = stereo->render(body[k], true);
      s::StereoFeatures sf;
      ex.extract(f.left, f.right, &sf, &why);
      for (std::size_t i = 0; i < sf.size(); ++i) {
        if (sf.depth_m[i] <= 0) continue;
        const float z =
            f.depth_left_m.at<float>(std::lround(sf.uv[i].y()), std::lround(sf.uv[i].x()));
        if (std::isfinite(z) && z > 0) {
          rel.push_back((sf.depth_m[i] - z) / z);
          const int bin = z < 5 ? 0 : z < 10 ? 1 : z < 20 ? 2 : z < 40 ? 3 : 4;
          by_depth[bin].push_back(rel.back());
          by_octave[std::min(sf.octave[i], 7)].push_back(rel.back());
        }
      }
    }
    for (int b = 0; b < 5; ++b)
      std::printf("depth bin %d: %zu, median %.4f, mean %.4f\n", b, by_depth[b].size(),
                  percentile(by_depth[b], 0.5),
                  std::accumulate(by_depth[b].begin(), by_depth[b].end(), 0.0) /
                      std::max<std::size_t>(1, by_depth[b].size()));
    for (int b = 0; b < 8; ++b)
      std::printf("octave %d: %zu, median %.4f\n", b, by_octave[b].size(),
                  percentile(by_octave[b], 0.5));
    std::vector<double> a(rel.size());
    for (std::size_t i = 0; i < rel.size(); ++i) a[i] = std::abs(rel[i]);
    std::printf(
        "depth check: %zu stereo features, relative error median %.4f (signed), p10 %.4f, p90 "
        "%.4f, |median| %.4f\n",
        rel.size(), percentile(rel, 0.5), percentile(rel, 0.1), percentile(rel, 0.9),
        percentile(a, 0.5));
    return 0;
  }
  s::StereoSlam::Config cfg;
  cfg.backend_thread = !sync;
  cfg.loop_closure = loop;
  cfg.local_bundle = ba;
  for (const std::string& kv : sets) {  // --set name=value: a few tuning knobs
    const std::size_t eq = kv.find('=');
    const std::string k = kv.substr(0, eq);
    const double v = std::atof(kv.substr(eq + 1).c_str());
    if (k == "max_features")
      cfg.features.max_features = int(v);
    else if (k == "ba_window")
      cfg.ba_window = int(v);
    else if (k == "ba_max_fixed")
      cfg.ba_max_fixed = int(v);
    else if (k == "max_new_point_depth_m")
      cfg.max_new_point_depth_m = v;
    else if (k == "max_depth_m")
      cfg.features.max_depth_m = v;
    else if (k == "keyframe_interval")
      cfg.keyframe_interval = int(v);
    else if (k == "local_keyframes")
      cfg.local_keyframes = int(v);
    else if (k == "refine_radius_px")
      cfg.refine_radius_px = v;
    else if (k == "ba_iterations")
      cfg.bundle.max_iterations = int(v);
    else {
      std::fprintf(stderr, "bench_slam: unknown --set %s\n", k.c_str());
      return 2;
    }
  }
  s::StereoSlam slam(cfg, rig.camera, rig.baseline());

  std::vector<c::Transform> truth(body.size()), est(body.size());
  std::vector<bool> ok(body.size(), false);
  std::vector<double> cpu_ms, wall_ms, dist(body.size(), 0.0);
  std::map<std::uint32_t, int> keyframe_frame;  // keyframe id -> frame
  int lost = 0, first_loop_frame = -1, relocalised = 0;
  s::StereoSlam::PoseUpdate first_loop;
  double render_ms = 0.0;
  FILE* out = csv.empty() ? nullptr : std::fopen(csv.c_str(), "w");
  if (out != nullptr) std::fprintf(out, "frame,ok,tx,ty,tz,ex,ey,ez,inliers,keyframe\n");
  for (std::size_t k = 0; k < body.size(); ++k) {
    const double r0 = wallMs();
    const sim::StereoFrame f = stereo->render(body[k], false);
    render_ms += wallMs() - r0;
    truth[k] = f.T_W_CL;
    if (k > 0) dist[k] = dist[k - 1] + (truth[k].translation() - truth[k - 1].translation()).norm();
    if (k == 0) slam.setInitialPose(f.T_W_CL);
    s::StereoSlam::FrameResult r;
    const double w0 = wallMs(), c0 = threadCpuMs();
    if (!slam.track(f.left, f.right, 0.1 * k, &r, &why)) {
      std::fprintf(stderr, "bench_slam: frame %zu rejected: %s\n", k, why.c_str());
      return 1;
    }
    cpu_ms.push_back(threadCpuMs() - c0);
    wall_ms.push_back(wallMs() - w0);
    ok[k] = r.ok;
    est[k] = r.T_W_C;
    lost += !r.ok;
    relocalised += r.relocalised;
    if (r.is_keyframe) keyframe_frame[r.keyframe_id] = static_cast<int>(k);
    s::StereoSlam::PoseUpdate u;
    while (slam.takePoseUpdate(&u)) {
      if (u.loop_closure && first_loop_frame < 0) {
        first_loop_frame = static_cast<int>(k);
        first_loop = u;
      }
    }
    if (out != nullptr) {
      const Eigen::Vector3d t = truth[k].translation(), e = est[k].translation();
      std::fprintf(out, "%zu,%d,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%d,%d\n", k, int(r.ok), t.x(), t.y(),
                   t.z(), e.x(), e.y(), e.z(), r.inliers, r.is_keyframe ? int(r.keyframe_id) : -1);
    }
    if (k % 500 == 0) {
      const s::StereoSlam::Stats st = slam.stats();
      std::fprintf(stderr,
                   "frame %zu/%zu: %s inliers %d, error %.3f m at %.1f m, keyframes %lu, "
                   "loops %lu\n",
                   k, body.size(), s::kTrackStateNames[int(r.state)], r.inliers,
                   (est[k].translation() - truth[k].translation()).norm(), dist[k],
                   static_cast<unsigned long>(st.keyframes),
                   static_cast<unsigned long>(st.loop_closures));
    }
  }
  if (out != nullptr) std::fclose(out);
  slam.waitIdle();
  s::StereoSlam::PoseUpdate u;
  while (slam.takePoseUpdate(&u))
    if (u.loop_closure && first_loop_frame < 0) {
      first_loop_frame = static_cast<int>(body.size()) - 1;
      first_loop = u;
    }

  // Online error (the pose slam/pose would publish at each frame).
  double sum_sq = 0.0;
  int n_ok = 0;
  double drift_pct = 0.0;  // before the first loop closure: largest error / distance
  const int drift_end = first_loop_frame >= 0 ? first_loop_frame : static_cast<int>(body.size());
  for (std::size_t k = 0; k < body.size(); ++k) {
    if (!ok[k]) continue;
    const double e = (est[k].translation() - truth[k].translation()).norm();
    sum_sq += e * e;
    ++n_ok;
    if (static_cast<int>(k) < drift_end && dist[k] > 20.0)
      drift_pct = std::max(drift_pct, 100.0 * e / dist[k]);
  }
  const double ate = n_ok > 0 ? std::sqrt(sum_sq / n_ok) : std::nan("");
  // Final keyframe poses (after BA and loop closure) against the truth.
  const std::vector<c::Transform> kf = slam.keyframePoses();
  double kf_sq = 0.0, kf_max = 0.0;
  for (std::size_t i = 0; i < kf.size(); ++i) {
    const double e = (kf[i].translation() - truth[keyframe_frame[i]].translation()).norm();
    kf_sq += e * e;
    kf_max = std::max(kf_max, e);
  }
  const double kf_ate = kf.empty() ? std::nan("") : std::sqrt(kf_sq / kf.size());
  // End-to-start: the relative pose of the first loop's two keyframes, after the closure.
  double loop_err = std::nan("");
  if (first_loop_frame >= 0) {
    const int a = keyframe_frame[first_loop.loop_match],
              b = keyframe_frame[first_loop.loop_keyframe];
    const c::Transform rel_est = kf[first_loop.loop_match].inverse() * kf[first_loop.loop_keyframe];
    const c::Transform rel_true = truth[a].inverse() * truth[b];
    loop_err = (rel_est.translation() - rel_true.translation()).norm();
    std::printf(
        "first loop closure at frame %d (%.1f m): keyframe %u (frame %d) to %u (frame %d)\n",
        first_loop_frame, dist[first_loop_frame], first_loop.loop_keyframe, b,
        first_loop.loop_match, a);
  }
  double cpu_total = 0.0;
  for (double x : cpu_ms) cpu_total += x;
  const double cpu_mean = cpu_total / std::max<std::size_t>(1, cpu_ms.size());
  const s::StereoSlam::Stats st = slam.stats();
  std::printf(
      "tracking: %zu frames, lost %d, relocalised %d; CPU per frame mean %.1f ms (p50 %.1f, p99 "
      "%.1f); wall per frame p50 %.1f ms, p99 %.1f ms, max %.1f ms; rendering %.1f ms per pair\n",
      body.size(), lost, relocalised, cpu_mean, percentile(cpu_ms, 0.5), percentile(cpu_ms, 0.99),
      percentile(wall_ms, 0.5), percentile(wall_ms, 0.99), percentile(wall_ms, 1.0),
      render_ms / std::max<std::size_t>(1, body.size()));
  std::printf(
      "map: %lu keyframes, %lu map points, %lu local BAs (%.0f ms mean), %lu loop closures, "
      "%lu loop checks rejected (%.0f ms of loop work in all)\n",
      static_cast<unsigned long>(st.keyframes), static_cast<unsigned long>(st.map_points),
      static_cast<unsigned long>(st.bundle_runs),
      st.bundle_runs > 0 ? st.bundle_ms_total / st.bundle_runs : 0.0,
      static_cast<unsigned long>(st.loop_closures),
      static_cast<unsigned long>(st.loop_candidates_rejected), st.loop_ms_total);
  std::printf(
      "error: online ATE %.3f m RMSE, keyframes after BA/loop %.3f m RMSE (max %.3f), "
      "drift before the loop %.3f %% of distance, end-to-start %.3f m\n",
      ate, kf_ate, kf_max, drift_pct, loop_err);
  std::printf(
      "slam: ate_rmse_m=%.3f keyframe_ate_rmse_m=%.3f drift_pct=%.3f loop_end_error_m=%.3f "
      "track_hz=%.1f track_wall_p99_ms=%.1f lost_frames=%d loop_closures=%lu frames=%zu "
      "distance_m=%.1f\n",
      ate, kf_ate, drift_pct, loop_err, 1e3 / cpu_mean, percentile(wall_ms, 0.99), lost,
      static_cast<unsigned long>(st.loop_closures), body.size(), dist.back());
  return 0;
}
