#include "active_mvs/surfel/synthetic_frames.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

namespace active_mvs {
namespace surfel {

namespace {

std::uint32_t hash3(std::uint32_t a, std::uint32_t b, std::uint32_t c) {
  std::uint32_t h =
      a * 0x9E3779B1u ^ (b + 0x7F4A7C15u) * 0x85EBCA77u ^ (c + 0x165667B1u) * 0xC2B2AE3Du;
  h ^= h >> 15;
  h *= 0x2C1B3C6Du;
  h ^= h >> 12;
  return h;
}

}  // namespace

DepthFrame renderSyntheticFrame(const common::PinholeCamera& camera, const common::Transform& T_W_C,
                                const std::vector<SyntheticRect>& rects,
                                const SyntheticNoise& noise, std::uint32_t keyframe_id,
                                double stamp_s) {
  DepthFrame f;
  f.keyframe_id = keyframe_id;
  f.stamp_s = stamp_s;
  f.camera = camera;
  f.T_W_C = T_W_C;
  const int w = camera.width(), h = camera.height();
  f.depth_m = cv::Mat(h, w, CV_32F, cv::Scalar(std::numeric_limits<float>::quiet_NaN()));
  f.variance_m2 = cv::Mat(h, w, CV_32F, cv::Scalar(0.f));
  f.flags = cv::Mat(h, w, CV_8U, cv::Scalar(0));
  f.image = cv::Mat(h, w, CV_8U, cv::Scalar(128));
  std::mt19937 rng(noise.seed * 7919u + keyframe_id);
  std::normal_distribution<double> gauss(0.0, 1.0);
  const Eigen::Vector3d c_W = T_W_C.translation();
  const Eigen::Matrix3d R_W_C = T_W_C.linear();
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const Eigen::Vector3d ray_C = camera.unproject(Eigen::Vector2d(x, y), 1.0);
      const Eigen::Vector3d ray_W = R_W_C * ray_C;
      double best_t = std::numeric_limits<double>::infinity();
      for (const SyntheticRect& r : rects) {
        const Eigen::Vector3d n = r.axis_u_W.cross(r.axis_v_W);
        const double den = n.dot(ray_W);
        if (std::abs(den) < 1e-12) continue;
        const double t = n.dot(r.origin_W - c_W) / den;
        if (!(t > 0.0) || t >= best_t) continue;
        const Eigen::Vector3d q = c_W + t * ray_W - r.origin_W;
        const double su = q.dot(r.axis_u_W) / r.axis_u_W.squaredNorm();
        const double sv = q.dot(r.axis_v_W) / r.axis_v_W.squaredNorm();
        if (su < 0.0 || su > 1.0 || sv < 0.0 || sv > 1.0) continue;
        best_t = t;
      }
      if (!std::isfinite(best_t)) continue;
      // t is the depth along the optical axis (ray_C.z() == 1).
      const double sigma = noise.sigma_rel * best_t;
      f.depth_m.at<float>(y, x) = static_cast<float>(best_t + sigma * gauss(rng));
      f.variance_m2.at<float>(y, x) = static_cast<float>(sigma * sigma);
      const bool interp = noise.interpolated_fraction > 0.0 &&
                          (hash3(x / 16, y / 16, keyframe_id + noise.seed) & 0xFFFF) <
                              noise.interpolated_fraction * 65536.0;
      f.flags.at<std::uint8_t>(y, x) = interp ? kFlagInterpolated : kFlagConverged;
      const Eigen::Vector3d p = c_W + best_t * ray_W;
      const int checker =
          (static_cast<int>(std::floor(p.x() * 2)) + static_cast<int>(std::floor(p.y() * 2)) +
           static_cast<int>(std::floor(p.z() * 2))) &
          1;
      f.image.at<std::uint8_t>(y, x) = checker ? 200 : 60;
    }
  }
  return f;
}

double distanceToRects(const Eigen::Vector3d& p_W, const std::vector<SyntheticRect>& rects) {
  double best = std::numeric_limits<double>::infinity();
  for (const SyntheticRect& r : rects) {
    const Eigen::Vector3d q = p_W - r.origin_W;
    const double su = std::clamp(q.dot(r.axis_u_W) / r.axis_u_W.squaredNorm(), 0.0, 1.0);
    const double sv = std::clamp(q.dot(r.axis_v_W) / r.axis_v_W.squaredNorm(), 0.0, 1.0);
    best = std::min(best, (r.origin_W + su * r.axis_u_W + sv * r.axis_v_W - p_W).norm());
  }
  return best;
}

}  // namespace surfel
}  // namespace active_mvs
