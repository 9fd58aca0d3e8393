#include "active_mvs/depth/post_processing.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <unordered_map>

#include <Eigen/Dense>
#include <opencv2/imgproc.hpp>
#include <opencv2/ximgproc.hpp>

#include "active_mvs/common/validation.h"

namespace active_mvs {
namespace depth {

namespace {
constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

/// Calls fn(x, y) for every pixel centre inside the triangle (edge-function test).
template <typename Fn>
void rasterize(const SupportTriangle& t, int cols, int rows, const Fn& fn) {
  const Eigen::Vector2f &a = t.uv[0], &b = t.uv[1], &c = t.uv[2];
  const float area = (b.x() - a.x()) * (c.y() - a.y()) - (b.y() - a.y()) * (c.x() - a.x());
  if (std::abs(area) < 1e-6f) return;
  const int x0 = std::max(0, static_cast<int>(std::floor(std::min({a.x(), b.x(), c.x()}))));
  const int x1 = std::min(cols - 1, static_cast<int>(std::ceil(std::max({a.x(), b.x(), c.x()}))));
  const int y0 = std::max(0, static_cast<int>(std::floor(std::min({a.y(), b.y(), c.y()}))));
  const int y1 = std::min(rows - 1, static_cast<int>(std::ceil(std::max({a.y(), b.y(), c.y()}))));
  const float s = area > 0 ? 1.f : -1.f;
  auto edge = [](const Eigen::Vector2f& p, const Eigen::Vector2f& q, float x, float y) {
    return (q.x() - p.x()) * (y - p.y()) - (q.y() - p.y()) * (x - p.x());
  };
  for (int y = y0; y <= y1; ++y) {
    for (int x = x0; x <= x1; ++x) {
      const float e0 = s * edge(a, b, x, y), e1 = s * edge(b, c, x, y), e2 = s * edge(c, a, x, y);
      if (e0 >= 0 && e1 >= 0 && e2 >= 0) fn(x, y);
    }
  }
}
}  // namespace

bool PostProcessor::Config::isValid(std::string* why) const {
  if (support_radius_px < 1 || support_radius_px > 10)
    return common::invalid(why, "support_radius_px must be in [1, 10]");
  const int n = (2 * support_radius_px + 1) * (2 * support_radius_px + 1) - 1;
  if (min_support < 0 || min_support > n)
    return common::invalid(why, "min_support must be in [0, (2r+1)^2 - 1]");
  if (!(support_rel_depth > 0.0)) return common::invalid(why, "support_rel_depth must be > 0");
  if (!(wls_lambda > 0.0)) return common::invalid(why, "wls_lambda must be > 0");
  if (!(wls_sigma_color > 0.0)) return common::invalid(why, "wls_sigma_color must be > 0");
  if (grid_cell_px < 2) return common::invalid(why, "grid_cell_px must be >= 2");
  if (!(min_cell_fraction > 0.0 && min_cell_fraction <= 1.0))
    return common::invalid(why, "min_cell_fraction must be in (0, 1]");
  if (!(max_edge_m > 0.0)) return common::invalid(why, "max_edge_m must be > 0");
  if (!(plane_thr_m >= 0.0) || !(plane_thr_rel >= 0.0) || plane_thr_m + plane_thr_rel <= 0.0)
    return common::invalid(why, "plane_thr_m and plane_thr_rel must be >= 0, not both 0");
  if (!(min_planarity >= 0.0 && min_planarity <= 1.0))
    return common::invalid(why, "min_planarity must be in [0, 1]");
  if (!(sigma_max_m > 0.0)) return common::invalid(why, "sigma_max_m must be > 0");
  if (!(theta_var_m2 > 0.0) || std::sqrt(theta_var_m2) >= sigma_max_m)
    return common::invalid(why, "theta_var_m2 must be > 0 with sqrt(theta_var_m2) < sigma_max_m");
  return true;
}

int PostProcessor::removeOutliers(cv::Mat* depth_m) const {
  const cv::Mat in = depth_m->clone();
  const int r = config_.support_radius_px;
  const float rel = static_cast<float>(config_.support_rel_depth);
  int removed = 0;
  for (int y = 0; y < in.rows; ++y) {
    const float* row = in.ptr<float>(y);
    float* out = depth_m->ptr<float>(y);
    for (int x = 0; x < in.cols; ++x) {
      const float d = row[x];
      if (!std::isfinite(d)) continue;
      const float thr = rel * d;
      int support = 0;
      for (int dy = -r; dy <= r; ++dy) {
        const int yy = y + dy;
        if (yy < 0 || yy >= in.rows) continue;
        const float* nrow = in.ptr<float>(yy);
        for (int dx = -r; dx <= r; ++dx) {
          const int xx = x + dx;
          if (xx < 0 || xx >= in.cols || (dx == 0 && dy == 0)) continue;
          support += std::abs(nrow[xx] - d) < thr;  // false for NaN
        }
      }
      if (support < config_.min_support) {
        out[x] = kNaN;
        ++removed;
      }
    }
  }
  return removed;
}

cv::Mat PostProcessor::interpolateWls(const cv::Mat& depth_m, const cv::Mat& gray) const {
  // Normalised WLS: smooth (depth * mask, mask) together, divide. Optionally at half size
  // (the interpolation only fills unconverged pixels; its detail is the guide's edges).
  const bool half = config_.wls_half_resolution && depth_m.cols >= 16 && depth_m.rows >= 16;
  cv::Mat both(depth_m.size(), CV_32FC2);
  for (int y = 0; y < depth_m.rows; ++y) {
    const float* d = depth_m.ptr<float>(y);
    cv::Vec2f* o = both.ptr<cv::Vec2f>(y);
    for (int x = 0; x < depth_m.cols; ++x) {
      const bool ok = std::isfinite(d[x]);
      o[x] = cv::Vec2f(ok ? d[x] : 0.f, ok ? 1.f : 0.f);
    }
  }
  cv::Mat guide = gray, src = both;
  if (half) {
    cv::resize(gray, guide, cv::Size(), 0.5, 0.5, cv::INTER_AREA);
    cv::resize(both, src, cv::Size(), 0.5, 0.5, cv::INTER_AREA);
  }
  cv::Mat smooth;
  cv::ximgproc::fastGlobalSmootherFilter(guide, src, smooth,
                                         half ? config_.wls_lambda * 0.25 : config_.wls_lambda,
                                         config_.wls_sigma_color);
  if (half) cv::resize(smooth, smooth, depth_m.size(), 0, 0, cv::INTER_LINEAR);
  cv::Mat out(depth_m.size(), CV_32F);
  for (int y = 0; y < depth_m.rows; ++y) {
    const cv::Vec2f* s = smooth.ptr<cv::Vec2f>(y);
    float* o = out.ptr<float>(y);
    for (int x = 0; x < depth_m.cols; ++x) o[x] = s[x][1] > 1e-3f ? s[x][0] / s[x][1] : kNaN;
  }
  return out;
}

std::vector<std::pair<Eigen::Vector2f, float>> PostProcessor::supportPoints(
    const cv::Mat& depth_m) const {
  std::vector<std::pair<Eigen::Vector2f, float>> out;
  const int cell = config_.grid_cell_px;
  std::vector<std::pair<float, int>> values;
  for (int y0 = 0; y0 < depth_m.rows; y0 += cell) {
    for (int x0 = 0; x0 < depth_m.cols; x0 += cell) {
      values.clear();
      const int y1 = std::min(depth_m.rows, y0 + cell), x1 = std::min(depth_m.cols, x0 + cell);
      for (int y = y0; y < y1; ++y) {
        const float* d = depth_m.ptr<float>(y);
        for (int x = x0; x < x1; ++x) {
          if (std::isfinite(d[x])) values.emplace_back(d[x], y * depth_m.cols + x);
        }
      }
      if (values.size() < config_.min_cell_fraction * (y1 - y0) * (x1 - x0) || values.empty())
        continue;
      auto mid = values.begin() + values.size() / 2;
      std::nth_element(values.begin(), mid, values.end());
      const int idx = mid->second;
      out.emplace_back(Eigen::Vector2f(idx % depth_m.cols, idx / depth_m.cols), mid->first);
    }
  }
  return out;
}

double PostProcessor::planarity(const SupportTriangle& tri, const cv::Mat& d_prime) const {
  Eigen::Matrix3d A;
  Eigen::Vector3d rhs;
  for (int i = 0; i < 3; ++i) {
    A.row(i) << tri.uv[i].x(), tri.uv[i].y(), 1.0;
    rhs(i) = 1.0 / tri.depth_m[i];
  }
  if (std::abs(A.determinant()) < 1e-9) return 0.0;
  const Eigen::Vector3d tau = A.partialPivLu().solve(rhs);
  int total = 0, inliers = 0;
  rasterize(tri, d_prime.cols, d_prime.rows, [&](int x, int y) {
    ++total;
    const double inv = tau(0) * x + tau(1) * y + tau(2);
    const float dp = d_prime.at<float>(y, x);
    if (!(inv > 0.0) || !std::isfinite(dp)) return;
    const double plane = 1.0 / inv;
    if (std::abs(plane - dp) < config_.plane_thr_m + config_.plane_thr_rel * plane) ++inliers;
  });
  return total > 0 ? static_cast<double>(inliers) / total : 0.0;
}

std::vector<SupportTriangle> PostProcessor::planarTriangles(
    const std::vector<std::pair<Eigen::Vector2f, float>>& support, const cv::Mat& interpolated_m,
    const common::PinholeCamera& camera) const {
  std::vector<SupportTriangle> out;
  if (support.size() < 3) return out;
  const int cols = interpolated_m.cols, rows = interpolated_m.rows;
  cv::Subdiv2D subdiv(cv::Rect(0, 0, cols, rows));
  std::unordered_map<long, int> index;
  for (std::size_t i = 0; i < support.size(); ++i) {
    const auto& p = support[i].first;
    subdiv.insert(cv::Point2f(p.x(), p.y()));
    index[static_cast<long>(p.y()) * cols + static_cast<long>(p.x())] = static_cast<int>(i);
  }
  std::vector<cv::Vec6f> list;
  subdiv.getTriangleList(list);
  for (const auto& t : list) {
    SupportTriangle tri;
    bool ok = true;
    Eigen::Vector3d p3[3];
    for (int k = 0; k < 3 && ok; ++k) {
      const float x = t[2 * k], y = t[2 * k + 1];
      if (x < 0 || y < 0 || x >= cols || y >= rows) {
        ok = false;  // a triangle on Subdiv2D's virtual outer vertices
        break;
      }
      const auto it = index.find(static_cast<long>(std::lround(y)) * cols + std::lround(x));
      if (it == index.end()) {
        ok = false;
        break;
      }
      tri.uv[k] = support[it->second].first;
      tri.depth_m[k] = support[it->second].second;
      p3[k] = camera.unproject(tri.uv[k].cast<double>(), tri.depth_m[k]);
    }
    if (!ok) continue;
    for (int k = 0; k < 3; ++k) {
      if ((p3[k] - p3[(k + 1) % 3]).norm() > config_.max_edge_m) tri.long_edge = true;
    }
    if (!tri.long_edge) tri.planarity = planarity(tri, interpolated_m);
    tri.planar = !tri.long_edge && tri.planarity >= config_.min_planarity;
    out.push_back(tri);
  }
  return out;
}

ProcessedDepth PostProcessor::process(const cv::Mat& depth_m, const cv::Mat& variance_m2,
                                      const cv::Mat& gray,
                                      const common::PinholeCamera& camera) const {
  CV_Assert(depth_m.type() == CV_32F && variance_m2.type() == CV_32F && gray.type() == CV_8UC1);
  CV_Assert(depth_m.size() == variance_m2.size() && depth_m.size() == gray.size());
  ProcessedDepth out;
  cv::Mat converged = depth_m.clone();
  out.removed_outliers = removeOutliers(&converged);
  out.depth_m = converged.clone();
  out.variance_m2 = cv::Mat(depth_m.size(), CV_32F, cv::Scalar(kNaN));
  out.flags = cv::Mat(depth_m.size(), CV_8U, cv::Scalar(0));
  for (int y = 0; y < depth_m.rows; ++y) {
    for (int x = 0; x < depth_m.cols; ++x) {
      if (!std::isfinite(converged.at<float>(y, x))) continue;
      out.variance_m2.at<float>(y, x) = variance_m2.at<float>(y, x);
      out.flags.at<uchar>(y, x) = kFlagConverged;
      ++out.converged;
    }
  }
  if (!config_.interpolate || out.converged == 0) return out;
  out.interpolated_m = interpolateWls(converged, gray);
  const float theta_var = static_cast<float>(config_.theta_var_m2);
  auto fill = [&](int x, int y) {
    uchar& f = out.flags.at<uchar>(y, x);
    if (f != 0) return;
    const float d = out.interpolated_m.at<float>(y, x);
    if (!std::isfinite(d) || d <= 0.f) return;
    out.depth_m.at<float>(y, x) = d;
    out.variance_m2.at<float>(y, x) = theta_var;
    f = kFlagInterpolated;
    ++out.interpolated;
  };
  if (!config_.planar_check) {
    for (int y = 0; y < depth_m.rows; ++y)
      for (int x = 0; x < depth_m.cols; ++x) fill(x, y);
    return out;
  }
  out.triangles = planarTriangles(supportPoints(converged), out.interpolated_m, camera);
  for (const auto& tri : out.triangles) {
    if (tri.planar) rasterize(tri, depth_m.cols, depth_m.rows, fill);
  }
  return out;
}

double PostProcessor::surfelWeight(double variance_m2, std::uint8_t flags) const {
  if (flags & kFlagConverged) {
    if (!(variance_m2 >= 0.0)) return 0.0;
    return std::max(0.0, config_.sigma_max_m - std::sqrt(variance_m2));
  }
  if (flags & kFlagInterpolated) return config_.sigma_max_m - std::sqrt(config_.theta_var_m2);
  return 0.0;
}

}  // namespace depth
}  // namespace active_mvs
