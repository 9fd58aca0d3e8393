// A synthetic world of axis-aligned boxes for the planner's unit tests: exact depth maps by
// ray-box intersection (NaN where a ray hits nothing within range), so that a volumetric
// map can be built from views as a flight would build it, in milliseconds.
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "active_mvs/common/pinhole_camera.h"
#include "active_mvs/common/se3.h"
#include "active_mvs/planning/view_sampling.h"
#include "active_mvs/volumetric/volumetric_map.h"

namespace active_mvs {
namespace planning {
namespace test {

struct BoxWorld {
  std::vector<Eigen::AlignedBox3d> boxes;

  // Distance along the unit ray to the nearest box, +inf if none.
  double cast(const Eigen::Vector3d& o, const Eigen::Vector3d& d) const {
    double best = std::numeric_limits<double>::infinity();
    for (const auto& b : boxes) {
      double t0 = 0.0, t1 = std::numeric_limits<double>::infinity();
      bool hit = true;
      for (int i = 0; i < 3 && hit; ++i) {
        if (std::abs(d[i]) < 1e-12) {
          if (o[i] < b.min()[i] || o[i] > b.max()[i]) hit = false;
          continue;
        }
        double a = (b.min()[i] - o[i]) / d[i], c = (b.max()[i] - o[i]) / d[i];
        if (a > c) std::swap(a, c);
        t0 = std::max(t0, a);
        t1 = std::min(t1, c);
        if (t0 > t1) hit = false;
      }
      if (hit && t0 < best) best = t0;
    }
    return best;
  }

  // Depth along the optical axis (NaN beyond range_m or where nothing is hit).
  cv::Mat depth(const common::PinholeCamera& cam, const common::Transform& T_W_C,
                double range_m) const {
    cv::Mat out(cam.height(), cam.width(), CV_32FC1);
    for (int y = 0; y < cam.height(); ++y) {
      for (int x = 0; x < cam.width(); ++x) {
        const Eigen::Vector3d ray_C = cam.unproject(Eigen::Vector2d(x, y), 1.0);
        const Eigen::Vector3d d_W = (T_W_C.linear() * ray_C).normalized();
        const double s = cast(T_W_C.translation(), d_W);
        const double z = s / ray_C.norm();  // depth along the optical axis
        out.at<float>(y, x) = (std::isfinite(s) && s <= range_m)
                                  ? static_cast<float>(z)
                                  : std::numeric_limits<float>::quiet_NaN();
      }
    }
    return out;
  }

  bool inside(const Eigen::Vector3d& p, double margin) const {
    for (const auto& b : boxes) {
      const Eigen::Vector3d lo = b.min().array() - margin, hi = b.max().array() + margin;
      if ((p.array() >= lo.array()).all() && (p.array() <= hi.array()).all()) return true;
    }
    return false;
  }
};

// A 4 x 3 x 3 m block on a ground slab, in a 16 x 16 x 6 m box.
inline BoxWorld blockWorld() {
  BoxWorld w;
  w.boxes.emplace_back(Eigen::Vector3d(-30, -30, -1), Eigen::Vector3d(30, 30, 0));
  w.boxes.emplace_back(Eigen::Vector3d(-2, -1.5, 0), Eigen::Vector3d(2, 1.5, 3));
  return w;
}

inline volumetric::VolumetricMap::Config blockMapConfig() {
  volumetric::VolumetricMap::Config c;
  c.resolution_m = 0.2;
  c.bbox.min_W = Eigen::Vector3d(-8, -8, 0);
  c.bbox.max_W = Eigen::Vector3d(8, 8, 6);
  c.max_range_m = 10.0;
  // Ground-truth depth: a pixel without depth saw nothing within range.
  c.free_no_depth_range_m = 10.0;
  c.pixel_stride = 1;
  return c;
}

inline ViewCamera smallViewCamera() {
  ViewCamera vc;
  vc.camera = common::PinholeCamera::fromHorizontalFov(96, 64, M_PI / 2);
  vc.pitch_down_rad = 5.0 * M_PI / 180.0;
  vc.range_m = 10.0;
  vc.border_px = 1.0;
  return vc;
}

// Integrates what the camera sees from q.
inline void observe(const BoxWorld& world, const ViewCamera& vc, const ViewPose& q,
                    volumetric::VolumetricMap* map) {
  const common::Transform T = vc.cameraPose(q);
  map->integrateDepth(world.depth(vc.camera, T, vc.range_m), vc.camera, T);
}

// A turn on the spot in steps (what the planner does first).
inline void lookAround(const BoxWorld& world, const ViewCamera& vc, const Eigen::Vector3d& p,
                       volumetric::VolumetricMap* map, int steps = 8) {
  for (int k = 0; k < steps; ++k) observe(world, vc, {p, 2.0 * M_PI * k / steps}, map);
}

// The block world's map after a look-around from each of 12 points of a 6 m ring around the
// block at 1.5 m (the space around it known free), built once per test binary: the
// integration is most of a test's time.
inline const volumetric::VolumetricMap& blockRingMap() {
  static const volumetric::VolumetricMap map = [] {
    volumetric::VolumetricMap m(blockMapConfig());
    const BoxWorld world = blockWorld();
    const ViewCamera camera = smallViewCamera();
    for (int k = 0; k < 12; ++k) {
      const double a = 2.0 * M_PI * k / 12;
      lookAround(world, camera, Eigen::Vector3d(6.0 * std::cos(a), 6.0 * std::sin(a), 1.5), &m, 4);
    }
    return m;
  }();
  return map;
}

}  // namespace test
}  // namespace planning
}  // namespace active_mvs
