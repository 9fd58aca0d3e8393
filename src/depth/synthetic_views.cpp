#include "active_mvs/depth/synthetic_views.h"

#include <cmath>
#include <limits>

namespace active_mvs {
namespace depth {

namespace {

inline double latticeValue(std::int64_t i, std::int64_t j, std::uint32_t seed) {
  std::uint64_t h =
      static_cast<std::uint64_t>(i) * 0x9E3779B97F4A7C15ull ^
      (static_cast<std::uint64_t>(j) + 0x632BE59BD9B4E019ull) * 0xC2B2AE3D27D4EB4Full ^
      seed * 0x165667B19E3779F9ull;
  h ^= h >> 31;
  h *= 0xBF58476D1CE4E5B9ull;
  h ^= h >> 29;
  return static_cast<double>(h & 0xFFFF) / 65535.0;
}

inline double valueNoise(double x, double y, std::uint32_t seed) {
  const double fx = std::floor(x), fy = std::floor(y);
  const auto i = static_cast<std::int64_t>(fx);
  const auto j = static_cast<std::int64_t>(fy);
  double ax = x - fx, ay = y - fy;
  ax = ax * ax * (3 - 2 * ax);
  ay = ay * ay * (3 - 2 * ay);
  const double v00 = latticeValue(i, j, seed), v10 = latticeValue(i + 1, j, seed);
  const double v01 = latticeValue(i, j + 1, seed), v11 = latticeValue(i + 1, j + 1, seed);
  return (1 - ay) * ((1 - ax) * v00 + ax * v10) + ay * ((1 - ax) * v01 + ax * v11);
}

/// Texture intensity in [0, 255] at plane coordinates (metres).
double texture(const TexturedRect& r, double s_m, double t_m) {
  double v = 0.0, w = 0.0, amp = 1.0, scale = 1.0 / r.texel_m;
  for (int octave = 0; octave < 4; ++octave) {
    v += amp * valueNoise(s_m * scale, t_m * scale, r.seed + octave * 7919u);
    w += amp;
    amp *= 1.6;
    scale *= 0.35;
  }
  v /= w;
  return 128.0 + r.contrast * (v - 0.5) * 2.0 * 110.0;
}

}  // namespace

TexturedRect texturedRect(const Eigen::Vector3d& origin_W, const Eigen::Vector3d& axis_u_W,
                          const Eigen::Vector3d& axis_v_W, double texel_m, std::uint32_t seed) {
  TexturedRect r;
  r.origin_W = origin_W;
  r.axis_u_W = axis_u_W;
  r.axis_v_W = axis_v_W;
  r.texel_m = texel_m;
  r.seed = seed;
  return r;
}

SyntheticView renderRects(const common::PinholeCamera& camera, const common::Transform& T_W_C,
                          const std::vector<TexturedRect>& rects) {
  SyntheticView out;
  out.image = cv::Mat(camera.height(), camera.width(), CV_8U, cv::Scalar(128));
  out.depth_m = cv::Mat(camera.height(), camera.width(), CV_32F,
                        cv::Scalar(std::numeric_limits<float>::quiet_NaN()));
  const Eigen::Matrix3d R = T_W_C.linear();
  const Eigen::Vector3d c = T_W_C.translation();
  struct Prepared {
    Eigen::Vector3d n, u_hat, v_hat;
    double lu, lv;
  };
  std::vector<Prepared> prep;
  for (const auto& r : rects) {
    Prepared p;
    p.lu = r.axis_u_W.norm();
    p.lv = r.axis_v_W.norm();
    p.u_hat = r.axis_u_W / p.lu;
    p.v_hat = r.axis_v_W / p.lv;
    p.n = r.axis_u_W.cross(r.axis_v_W).normalized();
    prep.push_back(p);
  }
  // Returns the nearest hit along ray dir_W: depth along the optical axis and intensity.
  auto trace = [&](const Eigen::Vector3d& ray_C, double* z, double* value) {
    const Eigen::Vector3d d = R * ray_C;
    double best = std::numeric_limits<double>::infinity();
    for (std::size_t k = 0; k < rects.size(); ++k) {
      const double denom = prep[k].n.dot(d);
      if (std::abs(denom) < 1e-12) continue;
      const double lambda = prep[k].n.dot(rects[k].origin_W - c) / denom;
      if (!(lambda > 0.0) || lambda >= best) continue;
      const Eigen::Vector3d rel = c + lambda * d - rects[k].origin_W;
      const double s = rel.dot(prep[k].u_hat), t = rel.dot(prep[k].v_hat);
      if (s < 0 || t < 0 || s > prep[k].lu || t > prep[k].lv) continue;
      best = lambda;
      *value = texture(rects[k], s, t);
    }
    if (!std::isfinite(best)) return false;
    *z = best * ray_C.z();
    return true;
  };
  for (int y = 0; y < camera.height(); ++y) {
    for (int x = 0; x < camera.width(); ++x) {
      double sum = 0.0;
      int hits = 0;
      for (int sy = 0; sy < 2; ++sy) {
        for (int sx = 0; sx < 2; ++sx) {
          const double u = x - 0.25 + 0.5 * sx, v = y - 0.25 + 0.5 * sy;
          const Eigen::Vector3d ray((u - camera.cx()) / camera.fx(),
                                    (v - camera.cy()) / camera.fy(), 1.0);
          double z = 0.0, value = 0.0;
          if (trace(ray, &z, &value)) {
            sum += value;
            ++hits;
          } else {
            sum += 128.0;
          }
        }
      }
      out.image.at<uchar>(y, x) = cv::saturate_cast<uchar>(sum / 4.0);
      double z = 0.0, value = 0.0;
      const Eigen::Vector3d ray((x - camera.cx()) / camera.fx(), (y - camera.cy()) / camera.fy(),
                                1.0);
      if (hits > 0 && trace(ray, &z, &value)) out.depth_m.at<float>(y, x) = static_cast<float>(z);
    }
  }
  return out;
}

}  // namespace depth
}  // namespace active_mvs
