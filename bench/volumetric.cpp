// bench_volumetric (scripts/bench volumetric [--frames N] [--stride S] [--resolution R]
// [--max-range M] [--compare]): integrates a sequence of 752 x 480 analytic depth maps (a
// 20 x 14 x 15 m block on a ground plane, seen from an orbit of radius 16 m at 4 m height,
// camera pitched 5 degrees down, 90 degree horizontal field of view) into a VolumetricMap over
// the church's exploration box (64 x 56 x 36 m) and prints the median timings. --compare also
// times OctoMap's own OcTree::insertPointCloud on the same points (discretised and not).
// Last line: `volumetric: integrate_ms=... frontier_ms=... voxels=... explored_pct=...`.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include <octomap/OcTree.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "active_mvs/common/parse.h"
#include "active_mvs/volumetric/volumetric_map.h"

namespace c = active_mvs::common;
namespace v = active_mvs::volumetric;

namespace {

double median(std::vector<double> x) {
  if (x.empty()) return 0.0;
  std::nth_element(x.begin(), x.begin() + x.size() / 2, x.end());
  return x[x.size() / 2];
}

// Ray parameter of the first hit of o + t d with the box [lo, hi] (t > 0), or inf.
double rayBox(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const Eigen::Vector3d& lo,
              const Eigen::Vector3d& hi) {
  double t0 = 0.0, t1 = std::numeric_limits<double>::infinity();
  for (int i = 0; i < 3; ++i) {
    if (std::abs(d[i]) < 1e-12) {
      if (o[i] < lo[i] || o[i] > hi[i]) return std::numeric_limits<double>::infinity();
      continue;
    }
    double a = (lo[i] - o[i]) / d[i], b = (hi[i] - o[i]) / d[i];
    if (a > b) std::swap(a, b);
    t0 = std::max(t0, a);
    t1 = std::min(t1, b);
  }
  return t0 <= t1 && t0 > 0.0 ? t0 : std::numeric_limits<double>::infinity();
}

// Depth along the optical axis of the block and the ground plane z = 0 (NaN: sky).
cv::Mat renderDepth(const c::PinholeCamera& cam, const c::Transform& T_W_C) {
  const Eigen::Vector3d lo(-10, -7, 0), hi(10, 7, 15);
  cv::Mat depth(cam.height(), cam.width(), CV_32FC1);
  const Eigen::Vector3d o = T_W_C.translation();
  for (int y = 0; y < cam.height(); ++y) {
    for (int x = 0; x < cam.width(); ++x) {
      const Eigen::Vector3d d = T_W_C.linear() * cam.unproject(Eigen::Vector2d(x, y), 1.0);
      double t = rayBox(o, d, lo, hi);
      if (d.z() < 0.0) t = std::min(t, -o.z() / d.z());
      depth.at<float>(y, x) =
          std::isfinite(t) ? static_cast<float>(t) : std::numeric_limits<float>::quiet_NaN();
    }
  }
  return depth;
}

// Camera at c_W looking horizontally toward target_W, pitched down by pitch_rad.
c::Transform orbitPose(const Eigen::Vector3d& c_W, const Eigen::Vector3d& target_W,
                       double pitch_rad) {
  Eigen::Vector3d fwd = target_W - c_W;
  fwd.z() = 0.0;
  fwd.normalize();
  const double yaw = std::atan2(fwd.y(), fwd.x());
  const Eigen::Matrix3d R_W_B = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  c::Transform T = c::Transform::Identity();
  T.linear() = R_W_B * c::R_body_optical(pitch_rad);
  T.translation() = c_W;
  return T;
}

}  // namespace

int main(int argc, char** argv) {
  int frames = 36;
  v::VolumetricMap::Config cfg;
  // The exploration box of scenes/church.yaml: the bench's block stands for a building of
  // the church's size, so the map has the church mission's box voxels to keep.
  cfg.bbox.min_W = Eigen::Vector3d(-32.0, -28.0, 0.0);
  cfg.bbox.max_W = Eigen::Vector3d(32.0, 28.0, 36.0);
  bool compare = false;
  std::string image_path;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> const char* {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "missing value after %s\n", a.c_str());
        std::exit(2);
      }
      return argv[++i];
    };
    double value = 0.0;
    if (a == "--frames" && c::parseDouble(next(), &value)) {
      frames = static_cast<int>(value);
    } else if (a == "--stride" && c::parseDouble(next(), &value)) {
      cfg.pixel_stride = static_cast<int>(value);
    } else if (a == "--resolution" && c::parseDouble(next(), &value)) {
      cfg.resolution_m = value;
    } else if (a == "--max-range" && c::parseDouble(next(), &value)) {
      cfg.max_range_m = value;
    } else if (a == "--fill-deg" && c::parseDouble(next(), &value)) {
      cfg.free_fill_radius_deg = value;
    } else if (a == "--block" && c::parseDouble(next(), &value)) {
      cfg.ray_block_probability = value;
    } else if (a == "--image") {
      image_path = next();
    } else if (a == "--compare") {
      compare = true;
    } else {
      std::fprintf(stderr,
                   "usage: bench_volumetric [--frames N] [--stride S] [--resolution R] "
                   "[--max-range M] [--fill-deg D] [--block P] [--compare] [--image PNG]\n");
      return 2;
    }
  }
  std::string why;
  if (frames < 1 || !cfg.isValid(&why)) {
    std::fprintf(stderr, "invalid settings: %s\n",
                 frames < 1 ? "frames must be >= 1" : why.c_str());
    return 2;
  }
  const c::PinholeCamera cam = c::PinholeCamera::fromHorizontalFov(752, 480, M_PI / 2.0);
  std::vector<c::Transform> poses;
  std::vector<cv::Mat> depths;
  for (int f = 0; f < frames; ++f) {
    const double a = 2.0 * M_PI * f / frames;
    poses.push_back(orbitPose(Eigen::Vector3d(16.0 * std::cos(a), 16.0 * std::sin(a), 4.0),
                              Eigen::Vector3d::Zero(), 5.0 * M_PI / 180.0));
    depths.push_back(renderDepth(cam, poses.back()));
  }

  v::VolumetricMap map(cfg);
  std::vector<double> integrate_ms, raycast_ms, update_ms, frontier_ms, total_ms;
  std::size_t rays = 0;
  std::size_t changed = 0;
  for (int f = 0; f < frames; ++f) {
    v::IntegrationStats st;
    const auto t0 = std::chrono::steady_clock::now();
    if (!map.integrateDepth(depths[f], cam, poses[f], &st, &why)) {
      std::fprintf(stderr, "integration failed: %s\n", why.c_str());
      return 1;
    }
    total_ms.push_back(
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    raycast_ms.push_back(st.raycast_ms);
    update_ms.push_back(st.update_ms);
    integrate_ms.push_back(st.raycast_ms + st.update_ms);
    frontier_ms.push_back(st.frontier_ms);
    rays += st.rays;
    changed += st.changed_in_box;
  }
  std::vector<double> cluster_ms;
  std::size_t clusters = 0;
  for (int r = 0; r < 5; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    clusters = map.frontierClusters().size();
    cluster_ms.push_back(
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  std::vector<double> serialise_ms, load_ms;
  std::string data;
  v::VolumetricMap loaded(cfg);
  for (int r = 0; r < 3; ++r) {
    auto t0 = std::chrono::steady_clock::now();
    data = map.toBinary();
    serialise_ms.push_back(
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    t0 = std::chrono::steady_clock::now();
    if (!loaded.fromBinary(data, cfg.resolution_m, &why)) {
      std::fprintf(stderr, "load failed: %s\n", why.c_str());
      return 1;
    }
    load_ms.push_back(
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  // Re-initialisation (PAPER.md IV.D) from the occupied voxels and all poses.
  const std::vector<Eigen::Vector3d> occupied = map.occupiedVoxels(false);
  v::VolumetricMap reinit(cfg);
  const v::ReinitStats rs = reinit.reinitialize(occupied, poses, cam);
  const v::StateCounts box = map.boxCounts();
  std::printf("%d frames 752x480, stride %d, resolution %.2f m, max range %.1f m; box %zu voxels\n",
              frames, cfg.pixel_stride, cfg.resolution_m, cfg.max_range_m, box.total());
  std::printf("  changed box voxels/frame %.0f\n", static_cast<double>(changed) / frames);
  std::printf(
      "  rays/frame %.0f; median ms: raycast %.1f, octree+grid update %.1f, "
      "integrate %.1f, frontier update %.2f, total %.1f\n",
      static_cast<double>(rays) / frames, median(raycast_ms), median(update_ms),
      median(integrate_ms), median(frontier_ms), median(total_ms));
  std::printf("  frontiers %zu in %zu clusters (clustering %.1f ms); leaves %zu; memory %.1f MB\n",
              map.numFrontiers(), clusters, median(cluster_ms), map.numLeafNodes(),
              map.memoryBytes() / 1e6);
  std::printf("  binary %.2f MB: write %.1f ms, load (grid + frontiers rebuilt) %.1f ms\n",
              data.size() / 1e6, median(serialise_ms), median(load_ms));

  std::printf(
      "  re-init from %zu occupied voxels, %zu poses: %zu coarse rays (%zu blocked), %.0f "
      "ms; free %zu occupied %zu (integrated: free %zu occupied %zu)\n",
      occupied.size(), rs.poses_used, rs.rays, rs.rays_blocked, rs.ms, reinit.boxCounts().free,
      reinit.boxCounts().occupied, map.boxCounts().free, map.boxCounts().occupied);

  if (!image_path.empty()) {
    // Top view of the slab z in [3.6, 4.4] m (the camera height): grey unknown, white free,
    // black occupied; frontier voxels coloured by cluster. 4 px per voxel.
    const v::BoundingBox& b = cfg.bbox;
    const double r = cfg.resolution_m;
    const int W = static_cast<int>(std::round((b.max_W.x() - b.min_W.x()) / r));
    const int H = static_cast<int>(std::round((b.max_W.y() - b.min_W.y()) / r));
    cv::Mat img(H, W, CV_8UC3, cv::Scalar(128, 128, 128));
    for (int j = 0; j < H; ++j) {
      for (int i = 0; i < W; ++i) {
        int occ = 0, fr = 0;
        for (double z = 3.7; z < 4.4; z += r) {
          const v::VoxelState s = map.state(
              Eigen::Vector3d(b.min_W.x() + (i + 0.5) * r, b.max_W.y() - (j + 0.5) * r, z));
          occ += s == v::VoxelState::kOccupied;
          fr += s == v::VoxelState::kFree;
        }
        if (occ > 0) {
          img.at<cv::Vec3b>(j, i) = cv::Vec3b(0, 0, 0);
        } else if (fr > 0) {
          img.at<cv::Vec3b>(j, i) = cv::Vec3b(255, 255, 255);
        }
      }
    }
    const std::vector<v::FrontierCluster> cl = map.frontierClusters();
    for (std::size_t k = 0; k < cl.size(); ++k) {
      cv::Mat hsv(1, 1, CV_8UC3, cv::Scalar(static_cast<int>((k * 47) % 180), 255, 230)), bgr;
      cv::cvtColor(hsv, bgr, cv::COLOR_HSV2BGR);
      for (const Eigen::Vector3d& p : cl[k].voxels_W) {
        if (p.z() < 3.6 || p.z() > 4.4) continue;
        const int i = static_cast<int>((p.x() - b.min_W.x()) / r);
        const int j = static_cast<int>((b.max_W.y() - p.y()) / r);
        if (i >= 0 && i < W && j >= 0 && j < H) img.at<cv::Vec3b>(j, i) = bgr.at<cv::Vec3b>(0, 0);
      }
    }
    for (const c::Transform& T : poses) {
      const Eigen::Vector3d o = T.translation();
      cv::circle(img,
                 cv::Point(static_cast<int>((o.x() - b.min_W.x()) / r),
                           static_cast<int>((b.max_W.y() - o.y()) / r)),
                 2, cv::Scalar(0, 0, 255), -1);
    }
    cv::resize(img, img, cv::Size(), 2.0, 2.0, cv::INTER_NEAREST);
    if (!cv::imwrite(image_path, img)) {
      std::fprintf(stderr, "cannot write %s\n", image_path.c_str());
      return 1;
    }
    std::printf("  wrote %s\n", image_path.c_str());
  }

  if (compare) {
    // OctoMap's own batch insertion of the same points (stride, max range).
    for (bool discretize : {true, false}) {
      octomap::OcTree tree(cfg.resolution_m);
      std::vector<double> ms;
      for (int f = 0; f < frames; ++f) {
        octomap::Pointcloud cloud;
        const cv::Mat& d = depths[f];
        for (int y = 0; y < d.rows; y += cfg.pixel_stride) {
          for (int x = 0; x < d.cols; x += cfg.pixel_stride) {
            const float z = d.at<float>(y, x);
            if (!std::isfinite(z)) continue;
            const Eigen::Vector3d p = poses[f] * cam.unproject(Eigen::Vector2d(x, y), z);
            cloud.push_back(static_cast<float>(p.x()), static_cast<float>(p.y()),
                            static_cast<float>(p.z()));
          }
        }
        const Eigen::Vector3d o = poses[f].translation();
        const auto t0 = std::chrono::steady_clock::now();
        tree.insertPointCloud(cloud, octomap::point3d(o.x(), o.y(), o.z()), cfg.max_range_m, false,
                              discretize);
        ms.push_back(
            std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0)
                .count());
      }
      // Agreement of the states on a lattice of every 3rd box voxel where either map knows.
      std::size_t known = 0, same = 0;
      std::size_t confusion[3][3] = {};
      const v::BoundingBox& b = cfg.bbox;
      const double step = 3.0 * cfg.resolution_m;
      for (double z = b.min_W.z() + 0.5 * cfg.resolution_m; z < b.max_W.z(); z += step) {
        for (double y = b.min_W.y() + 0.5 * cfg.resolution_m; y < b.max_W.y(); y += step) {
          for (double x = b.min_W.x() + 0.5 * cfg.resolution_m; x < b.max_W.x(); x += step) {
            const octomap::OcTreeNode* n = tree.search(x, y, z);
            const v::VoxelState theirs = n == nullptr             ? v::VoxelState::kUnknown
                                         : tree.isNodeOccupied(n) ? v::VoxelState::kOccupied
                                                                  : v::VoxelState::kFree;
            const v::VoxelState ours = map.state(Eigen::Vector3d(x, y, z));
            if (ours == v::VoxelState::kUnknown && theirs == v::VoxelState::kUnknown) continue;
            ++known;
            same += ours == theirs;
            ++confusion[static_cast<int>(ours)][static_cast<int>(theirs)];
          }
        }
      }
      std::printf(
          "  octomap insertPointCloud (discretize=%s): median %.1f ms, leaves %zu, "
          "same state as ours at %.2f %% of %zu known lattice voxels\n",
          discretize ? "true" : "false", median(ms), tree.getNumLeafNodes(),
          100.0 * same / std::max<std::size_t>(known, 1), known);
      std::printf(
          "    ours/theirs: free/unknown %zu, occupied/unknown %zu, unknown/free %zu, "
          "unknown/occupied %zu, free/occupied %zu, occupied/free %zu\n",
          confusion[1][0], confusion[2][0], confusion[0][1], confusion[0][2], confusion[1][2],
          confusion[2][1]);
    }
  }
  std::printf(
      "volumetric: integrate_ms=%.1f frontier_ms=%.2f cluster_ms=%.1f reinit_ms=%.0f stride=%d "
      "voxels=%zu explored_pct=%.1f\n",
      median(integrate_ms), median(frontier_ms), median(cluster_ms), rs.ms, cfg.pixel_stride,
      box.free + box.occupied, 100.0 * map.exploredFraction());
  return 0;
}
