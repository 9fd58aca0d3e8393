// Benchmark of the online MVS depth pipeline (issue 4): per-update filter time, TV +
// post-processing time, and depth quality against ground truth on simulator renders
// (church, capitol) with ground-truth poses and the 10 best sources by f_src (Eq. 5).
//
// Usage: bench_depth [--scene church|capitol|synthetic] [--refs N] [--repeat N] [--image-dir DIR]
//                    [--flight lateral|forward [--step-m S]] [--radius-m R] [--ranked-order]
// The last line is `depth: update_ms=... tv_post_ms=... converged_pct=... filled_pct=...
// within_2pct_pct=... median_rel_err_pct=...` for the first scene given (church default).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "active_mvs/common/image.h"
#include "active_mvs/common/mvs_heuristics.h"
#include "active_mvs/depth/depth_estimator.h"
#include "active_mvs/depth/synthetic_views.h"
#ifdef AMVS_HAVE_SIM_RENDERER
#include "active_mvs/sim/renderer.h"
#include "active_mvs/sim/scene.h"
#endif

namespace c = active_mvs::common;
namespace d = active_mvs::depth;

namespace {

struct View {
  cv::Mat gray;
  cv::Mat depth_m;
};
using RenderFn = std::function<View(const c::Transform&)>;

struct World {
  RenderFn render;
  Eigen::Vector3d center_W;
  double radius_m = 30.0;   // reference circle around the centre
  double height_m = 8.0;    // camera height
  double ground_z_m = 0.0;  // pixels whose point is above ground + 0.3 m see the structure
  double min_depth_m = 1.0, max_depth_m = 80.0;
};

double median(std::vector<double> v) {
  if (v.empty()) return std::nan("");
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

/// Figures of one post-processing variant, pooled over references.
struct Quality {
  long structure = 0, converged = 0, filled = 0, within = 0;
  std::vector<double> rel_err;
  void add(const cv::Mat& truth, const cv::Mat& structure_mask, const cv::Mat& conv_mask,
           const cv::Mat& depth) {
    for (int y = 0; y < truth.rows; ++y) {
      for (int x = 0; x < truth.cols; ++x) {
        if (!structure_mask.at<uchar>(y, x)) continue;
        ++structure;
        if (!conv_mask.empty() && conv_mask.at<uchar>(y, x)) ++converged;
        const float dd = depth.at<float>(y, x);
        if (!std::isfinite(dd)) continue;
        ++filled;
        const double e = std::abs(dd - truth.at<float>(y, x)) / truth.at<float>(y, x);
        within += e < 0.02;
        if (rel_err.size() < 5000000) rel_err.push_back(e);
      }
    }
  }
  double pct(long n) const { return structure > 0 ? 100.0 * n / structure : 0.0; }
  double withinPct() const { return filled > 0 ? 100.0 * within / filled : 0.0; }
  double medianErrPct() const { return 100.0 * median(rel_err); }
};

#ifdef AMVS_HAVE_SIM_RENDERER
bool makeSimWorld(const std::string& name, const c::PinholeCamera& cam, World* w,
                  std::unique_ptr<active_mvs::sim::Renderer>* renderer) {
  namespace s = active_mvs::sim;
  auto scene = std::make_shared<s::Scene>();
  std::string why;
  if (!s::makeProceduralScene(name, {}, scene.get(), &why)) {
    std::fprintf(stderr, "scene %s: %s\n", name.c_str(), why.c_str());
    return false;
  }
  s::Renderer::Config rc;
  *renderer = s::Renderer::create(cam, *scene, rc, &why);
  if (!*renderer) {
    std::fprintf(stderr, "renderer: %s\n", why.c_str());
    return false;
  }
  s::Renderer* r = renderer->get();
  w->render = [r](const c::Transform& T) {
    const s::RenderedView v = r->render(T, true);
    View out;
    out.gray = v.image.channels() == 1 ? v.image : c::toGray8(v.image, true);
    out.depth_m = v.depth_m;
    return out;
  };
  const Eigen::Vector3d size = scene->target_box_W.size();
  w->center_W = scene->target_box_W.center();
  w->ground_z_m = scene->ground.height_m;
  // Stand back so that the structure fills most of the 90 degree view.
  w->radius_m = 0.5 * std::max(size.x(), size.y()) + 0.45 * std::max(size.x(), size.y());
  w->height_m = scene->ground.height_m + 0.3 * size.z();
  w->center_W.z() = scene->ground.height_m + 0.4 * size.z();
  w->min_depth_m = 1.0;
  w->max_depth_m = 3.0 * w->radius_m;
  return true;
}
#endif

World makeSyntheticWorld(const c::PinholeCamera& cam) {
  // A 16 x 12 x 10 m textured block on a textured ground.
  const double texel_m = 0.04;
  const std::vector<d::TexturedRect> rects = {
      d::texturedRect({-8, -6, 0}, {16, 0, 0}, {0, 0, 10}, texel_m, 1),
      d::texturedRect({8, -6, 0}, {0, 12, 0}, {0, 0, 10}, texel_m, 2),
      d::texturedRect({8, 6, 0}, {-16, 0, 0}, {0, 0, 10}, texel_m, 3),
      d::texturedRect({-8, 6, 0}, {0, -12, 0}, {0, 0, 10}, texel_m, 4),
      d::texturedRect({-60, -60, 0}, {120, 0, 0}, {0, 120, 0}, texel_m, 5)};
  World w;
  w.render = [cam, rects](const c::Transform& T) {
    const d::SyntheticView v = d::renderRects(cam, T, rects);
    return View{v.image, v.depth_m};
  };
  w.center_W = Eigen::Vector3d(0, 0, 4);
  w.radius_m = 22.0;
  w.height_m = 4.0;
  return w;
}

struct SceneFigures {
  std::string name;
  std::vector<double> update_ms, tv_post_ms, tv_ms, post_ms, update_cpu_ms, tv_post_cpu_ms;
  std::vector<double> ref_cpu_ms;  // per reference: its updates' and TV + post CPU time
  Quality planar, none, full;      // paper's planar interpolation, converged only, full WLS
};

d::DepthEstimator::Config g_config;
// Each reference is processed this many times (same input, same result): more timing
// samples on a shared machine, where one run's times depend on the others' load.
int g_repeat = 1;
// --flight lateral|forward: the sources are not the f_src-best of candidates around the
// reference but the keyframes of a straight flight through it (the reference's orientation,
// every g_step_m along its x axis, sideways, or its optical axis, forward), k = +-1 .. +-5
// steps, nearest first: what depth_node gets from the covisible keyframes of a mission.
std::string g_flight = "none";
double g_step_m = 0.5;
double g_radius_m = 0.0;  // > 0: the references' distance to the centre (else the scene's)

SceneFigures runScene(const std::string& name, World world, const c::PinholeCamera& cam, int n_refs,
                      const std::string& image_dir) {
  SceneFigures fig;
  fig.name = name;
  d::DepthEstimator::Config ecfg = g_config;
  ecfg.min_depth_m = world.min_depth_m;
  ecfg.max_depth_m = world.max_depth_m;
  if (g_flight != "none") {  // a mission's depth prior (config/depth.yaml)
    ecfg.min_depth_m = 0.5;
    ecfg.max_depth_m = 80.0;
  }
  ecfg.wait_keyframes = 0;
  c::MvsHeuristics heur(ecfg.heuristics);
  if (g_radius_m > 0.0) world.radius_m = g_radius_m;
  for (int r = 0; r < n_refs; ++r) {
    const double th = 2.0 * M_PI * r / n_refs + 0.3;
    const Eigen::Vector3d c_ref =
        world.center_W + Eigen::Vector3d(world.radius_m * std::cos(th),
                                         world.radius_m * std::sin(th),
                                         world.height_m - world.center_W.z());
    const c::Transform T_W_ref = d::lookAt(c_ref, world.center_W);
    const View ref = world.render(T_W_ref);
    // The target: where the optical axis meets the structure.
    const float zc = ref.depth_m.at<float>(cam.height() / 2, cam.width() / 2);
    const Eigen::Vector3d target =
        T_W_ref * cam.unproject(Eigen::Vector2d(cam.cx(), cam.cy()),
                                std::isfinite(zc) ? zc : world.radius_m * 0.5);
    // Candidate source views around the reference (a planner's path segment would pass
    // through such poses); keep the 10 best by f_src.
    std::vector<std::pair<double, c::Transform>> cand;
    for (int k = -14; k <= 14; ++k) {
      for (int h = -1; h <= 1; ++h) {
        for (int rr = -1; rr <= 1; ++rr) {
          if (k == 0 && h == 0 && rr == 0) continue;
          const double t = th + k * 2.0 * M_PI / 180.0;
          const double rad = world.radius_m * (1.0 + 0.1 * rr);
          const Eigen::Vector3d cs =
              world.center_W + Eigen::Vector3d(rad * std::cos(t), rad * std::sin(t),
                                               world.height_m + 2.0 * h - world.center_W.z());
          const c::Transform T = d::lookAt(cs, target);
          cand.emplace_back(heur.sourceScore(T, T_W_ref, cam, target), T);
        }
      }
    }
    std::sort(cand.begin(), cand.end(),
              [](const auto& a, const auto& b) { return a.first > b.first; });
    if (g_flight != "none") {
      const Eigen::Vector3d axis =
          T_W_ref.linear().col(g_flight == "forward" ? 2 : 0);  // optical frame: x right, z ahead
      cand.clear();
      for (int k = 1; k <= 5; ++k) {
        for (int sgn : {-1, 1}) {
          c::Transform T = T_W_ref;
          T.translation() += sgn * k * g_step_m * axis;
          cand.emplace_back(1.0 / k, T);
        }
      }
    }
    d::DepthEstimator est(ecfg);
    d::KeyframeData kref;
    kref.id = 0;
    kref.T_W_C = T_W_ref;
    kref.camera = cam;
    kref.gray = ref.gray;
    std::string why;
    if (!est.addKeyframe(kref, &why)) std::fprintf(stderr, "%s\n", why.c_str());
    for (int i = 0; i < ecfg.num_sources && i < static_cast<int>(cand.size()); ++i) {
      d::KeyframeData k;
      k.id = i + 1;
      k.T_W_C = cand[i].second;
      k.camera = cam;
      k.gray = world.render(k.T_W_C).gray;
      if (!est.addKeyframe(k, &why)) std::fprintf(stderr, "%s\n", why.c_str());
    }
    d::ViewTargetData vt;
    vt.T_W_ref = T_W_ref;
    vt.target_W = target;
    if (g_flight == "none") est.setViewTargets({vt});
    bool used_target = false;
    std::vector<std::uint32_t> sources;
    if (g_flight == "none") {
      sources = est.selectSources(0, &used_target);
    } else {
      for (int i = 0; i < ecfg.num_sources && i < static_cast<int>(cand.size()); ++i)
        sources.push_back(i + 1);
    }
    d::DepthResult res;
    for (int rep = 0; rep < g_repeat; ++rep) {
      res = est.processReference(0, sources);
      fig.update_ms.insert(fig.update_ms.end(), res.update_ms.begin(), res.update_ms.end());
      fig.tv_post_ms.push_back(res.tv_ms + res.post_ms);
      fig.update_cpu_ms.insert(fig.update_cpu_ms.end(), res.update_cpu_ms.begin(),
                               res.update_cpu_ms.end());
      fig.tv_post_cpu_ms.push_back(res.tv_post_cpu_ms);
      fig.tv_ms.push_back(res.tv_ms);
      fig.post_ms.push_back(res.post_ms);
      double ref_cpu = res.tv_post_cpu_ms;
      for (const double u : res.update_cpu_ms) ref_cpu += u;
      fig.ref_cpu_ms.push_back(ref_cpu);
    }

    // Structure mask: ground truth depth whose world point is above the ground.
    cv::Mat structure(ref.depth_m.size(), CV_8U, cv::Scalar(0));
    for (int y = 0; y < cam.height(); ++y) {
      for (int x = 0; x < cam.width(); ++x) {
        const float z = ref.depth_m.at<float>(y, x);
        if (!std::isfinite(z)) continue;
        const Eigen::Vector3d p = T_W_ref * cam.unproject(Eigen::Vector2d(x, y), z);
        structure.at<uchar>(y, x) = p.z() > world.ground_z_m + 0.3;
      }
    }
    cv::Mat conv = (res.depth.flags & d::kFlagConverged) > 0;
    cv::Mat conv_filter = res.filter_state == d::kConverged;
    fig.planar.add(ref.depth_m, structure, conv_filter, res.depth.depth_m);
    // Variants of the post-processing on the same filter output: converged depths only,
    // and the WLS interpolation everywhere (no planar check).
    cv::Mat conv_depth(ref.depth_m.size(), CV_32F, cv::Scalar(NAN));
    res.depth.depth_m.copyTo(conv_depth, conv);
    fig.none.add(ref.depth_m, structure, conv, conv_depth);
    if (!res.depth.interpolated_m.empty()) {
      cv::Mat full = conv_depth.clone();
      for (int y = 0; y < cam.height(); ++y) {
        for (int x = 0; x < cam.width(); ++x) {
          if (!std::isfinite(full.at<float>(y, x)))
            full.at<float>(y, x) = res.depth.interpolated_m.at<float>(y, x);
        }
      }
      fig.full.add(ref.depth_m, structure, conv, full);
    }
    std::printf(
        "%s ref %d: sources %zu (target %d) filter_converged %d removed %d interp %d "
        "update_med %.1f ms tv %.1f post %.1f\n",
        name.c_str(), r, res.source_ids.size(), used_target ? 1 : 0, res.filter_converged,
        res.depth.removed_outliers, res.depth.interpolated, median(res.update_ms), res.tv_ms,
        res.post_ms);
    if (!image_dir.empty() && r == 0) {
      cv::Mat err(ref.depth_m.size(), CV_32F, cv::Scalar(NAN));
      for (int y = 0; y < cam.height(); ++y)
        for (int x = 0; x < cam.width(); ++x) {
          const float dd = res.depth.depth_m.at<float>(y, x), t = ref.depth_m.at<float>(y, x);
          if (std::isfinite(dd) && std::isfinite(t)) err.at<float>(y, x) = 100.f * (dd - t) / t;
        }
      double lo = world.min_depth_m, hi = world.max_depth_m;
      cv::minMaxIdx(ref.depth_m, &lo, &hi, nullptr, nullptr, ref.depth_m == ref.depth_m);
      cv::Mat gray3, row1, row2, all;
      cv::cvtColor(ref.gray, gray3, cv::COLOR_GRAY2BGR);
      cv::hconcat(gray3, c::colorize(ref.depth_m, lo, hi), row1);
      cv::hconcat(c::colorize(res.depth.depth_m, lo, hi), c::colorize(err, -2.f, 2.f), row2);
      cv::vconcat(row1, row2, all);
      cv::putText(all, "reference", {10, 25}, cv::FONT_HERSHEY_SIMPLEX, 0.8, {0, 255, 255}, 2);
      cv::putText(all, "true depth", {cam.width() + 10, 25}, cv::FONT_HERSHEY_SIMPLEX, 0.8,
                  {255, 255, 255}, 2);
      cv::putText(all, "estimated depth (post-processed)", {10, cam.height() + 25},
                  cv::FONT_HERSHEY_SIMPLEX, 0.8, {255, 255, 255}, 2);
      cv::putText(all, "relative error, -2% blue .. +2% red", {cam.width() + 10, cam.height() + 25},
                  cv::FONT_HERSHEY_SIMPLEX, 0.8, {255, 255, 255}, 2);
      cv::imwrite(image_dir + "/depth_error_" + name + ".png", all);
      // Filter state: converged green, still active grey, diverged red, no texture blue.
      cv::Mat st(ref.gray.size(), CV_8UC3, cv::Scalar(0, 0, 0));
      for (int y = 0; y < cam.height(); ++y) {
        for (int x = 0; x < cam.width(); ++x) {
          const uchar s = res.filter_state.at<uchar>(y, x);
          st.at<cv::Vec3b>(y, x) = s == d::kConverged  ? cv::Vec3b(0, 200, 0)
                                   : s == d::kActive   ? cv::Vec3b(128, 128, 128)
                                   : s == d::kDiverged ? cv::Vec3b(0, 0, 255)
                                                       : cv::Vec3b(255, 0, 0);
        }
      }
      cv::imwrite(image_dir + "/depth_state_" + name + ".png", st);
      // The support-point triangulation (as the paper's Fig. 3d): planar green, non-planar
      // red, long 3D edge yellow.
      cv::Mat tri_img;
      cv::cvtColor(ref.gray, tri_img, cv::COLOR_GRAY2BGR);
      for (const auto& t : res.depth.triangles) {
        const cv::Scalar col = t.planar      ? cv::Scalar(0, 200, 0)
                               : t.long_edge ? cv::Scalar(0, 220, 255)
                                             : cv::Scalar(0, 0, 255);
        for (int k = 0; k < 3; ++k) {
          const auto& a = t.uv[k];
          const auto& b = t.uv[(k + 1) % 3];
          cv::line(tri_img, {int(a.x()), int(a.y())}, {int(b.x()), int(b.y())}, col, 1);
        }
      }
      cv::imwrite(image_dir + "/depth_triangles_" + name + ".png", tri_img);
    }
  }
  return fig;
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> scenes;
  int n_refs = 4;
  std::string image_dir;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--scene" && i + 1 < argc)
      scenes.push_back(argv[++i]);
    else if (a == "--refs" && i + 1 < argc)
      n_refs = std::atoi(argv[++i]);
    else if (a == "--image-dir" && i + 1 < argc)
      image_dir = argv[++i];
    else if (a == "--repeat" && i + 1 < argc)
      g_repeat = std::max(1, std::atoi(argv[++i]));
    // Post-processing and TV settings, for exploring the planar check.
    else if (a == "--cell" && i + 1 < argc)
      g_config.post.grid_cell_px = std::atoi(argv[++i]);
    else if (a == "--plane-thr-rel" && i + 1 < argc)
      g_config.post.plane_thr_rel = std::atof(argv[++i]);
    else if (a == "--max-edge" && i + 1 < argc)
      g_config.post.max_edge_m = std::atof(argv[++i]);
    else if (a == "--min-planarity" && i + 1 < argc)
      g_config.post.min_planarity = std::atof(argv[++i]);
    else if (a == "--min-zncc" && i + 1 < argc)
      g_config.filter.min_zncc = std::atof(argv[++i]);
    else if (a == "--theta-inlier" && i + 1 < argc)
      g_config.filter.theta_inlier = std::atof(argv[++i]);
    else if (a == "--flight" && i + 1 < argc)
      g_flight = argv[++i];
    else if (a == "--step-m" && i + 1 < argc)
      g_step_m = std::atof(argv[++i]);
    else if (a == "--radius-m" && i + 1 < argc)
      g_radius_m = std::atof(argv[++i]);
    else if (a == "--ranked-order")
      g_config.sources_near_first = false;
    else if (a == "--tv-iterations" && i + 1 < argc)
      g_config.tv.iterations = std::atoi(argv[++i]);
  }
#ifdef AMVS_HAVE_SIM_RENDERER
  if (scenes.empty()) scenes = {"church", "capitol"};
#else
  if (scenes.empty()) scenes = {"synthetic"};
#endif
  cv::setNumThreads(2);
  const c::PinholeCamera cam = c::PinholeCamera::fromHorizontalFov(752, 480, M_PI / 2);
  std::vector<SceneFigures> figs;
  for (const auto& name : scenes) {
    World world;
#ifdef AMVS_HAVE_SIM_RENDERER
    std::unique_ptr<active_mvs::sim::Renderer> renderer;
#endif
    if (name == "synthetic") {
      world = makeSyntheticWorld(cam);
    } else {
#ifdef AMVS_HAVE_SIM_RENDERER
      if (!makeSimWorld(name, cam, &world, &renderer)) return 1;
#else
      std::fprintf(stderr, "scene %s needs the sim renderer (not built)\n", name.c_str());
      return 1;
#endif
    }
    figs.push_back(runScene(name, world, cam, n_refs, image_dir));
    const SceneFigures& f = figs.back();
    std::printf("%s: update_ms median %.1f (n=%zu, max %.1f), tv_ms %.1f, post_ms %.1f\n",
                name.c_str(), median(f.update_ms), f.update_ms.size(),
                *std::max_element(f.update_ms.begin(), f.update_ms.end()), median(f.tv_ms),
                median(f.post_ms));
    std::printf(
        "%s: CPU time (all threads): update %.1f ms, tv+post %.1f ms, per reference %.1f ms "
        "(%zu updates and TV + post)\n",
        name.c_str(), median(f.update_cpu_ms), median(f.tv_post_cpu_ms), median(f.ref_cpu_ms),
        f.update_cpu_ms.size() / std::max<std::size_t>(1, f.ref_cpu_ms.size()));
    auto line = [&](const char* what, const Quality& q) {
      std::printf("%s %-26s filled %.1f %%  within 2%% %.1f %%  median rel err %.3f %%\n",
                  name.c_str(), what, q.pct(q.filled), q.withinPct(), q.medianErrPct());
    };
    std::printf("%s converged %.1f %% of %ld structure pixels (%.1f %% after outlier removal)\n",
                name.c_str(), f.planar.pct(f.planar.converged), f.planar.structure,
                f.none.pct(f.none.converged));
    line("converged only:", f.none);
    line("planar interpolation:", f.planar);
    line("full WLS interpolation:", f.full);
  }
  const SceneFigures& f = figs.front();
  double load = 0.0;
  if (FILE* fl = std::fopen("/proc/loadavg", "r")) {
    if (std::fscanf(fl, "%lf", &load) != 1) load = 0.0;
    std::fclose(fl);
  }
  std::printf(
      "depth: update_ms=%.1f update_cpu_ms=%.1f tv_post_ms=%.1f tv_post_cpu_ms=%.1f "
      "ref_cpu_ms=%.1f load_avg=%.1f converged_pct=%.1f filled_pct=%.1f within_2pct_pct=%.1f "
      "median_rel_err_pct=%.3f\n",
      median(f.update_ms), median(f.update_cpu_ms), median(f.tv_post_ms), median(f.tv_post_cpu_ms),
      median(f.ref_cpu_ms), load, f.planar.pct(f.planar.converged), f.planar.pct(f.planar.filled),
      f.planar.withinPct(), f.planar.medianErrPct());
  return 0;
}
