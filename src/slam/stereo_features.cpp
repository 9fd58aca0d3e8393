#include "active_mvs/slam/stereo_features.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include "active_mvs/common/validation.h"

namespace active_mvs {
namespace slam {

std::size_t StereoFeatures::stereoCount() const {
  return static_cast<std::size_t>(
      std::count_if(depth_m.begin(), depth_m.end(), [](float z) { return z > 0.0f; }));
}

int hammingDistance(const unsigned char* a, const unsigned char* b) {
  int d = 0;
  for (int i = 0; i < 32; i += 8) {
    std::uint64_t x, y;
    std::memcpy(&x, a + i, 8);
    std::memcpy(&y, b + i, 8);
    d += __builtin_popcountll(x ^ y);
  }
  return d;
}

Eigen::Vector3d triangulateStereo(const common::PinholeCamera& camera, double baseline_m,
                                  const Eigen::Vector2d& uv, double u_right) {
  const double z = camera.fx() * baseline_m / (uv.x() - u_right);
  return camera.unproject(uv, z);
}

bool StereoFeatureExtractor::Config::isValid(std::string* why) const {
  if (max_features < 10) return common::invalid(why, "max_features must be >= 10");
  if (!(scale_factor > 1.0f && scale_factor < 2.0f))
    return common::invalid(why, "scale_factor must be in (1, 2)");
  if (levels < 1 || levels > 12) return common::invalid(why, "levels must be in [1, 12]");
  if (fast_threshold < 1) return common::invalid(why, "fast_threshold must be >= 1");
  if (grid_cols < 1 || grid_rows < 1) return common::invalid(why, "grid_cols, grid_rows >= 1");
  if (max_row_offset_px < 0) return common::invalid(why, "max_row_offset_px must be >= 0");
  if (!(min_depth_m > 0.0 && max_depth_m > min_depth_m))
    return common::invalid(why, "need 0 < min_depth_m < max_depth_m");
  if (max_hamming < 1 || max_hamming > 256) return common::invalid(why, "max_hamming in [1, 256]");
  if (!(ratio > 0.0 && ratio <= 1.0)) return common::invalid(why, "ratio must be in (0, 1]");
  if (patch_radius_px < 1) return common::invalid(why, "patch_radius_px must be >= 1");
  if (search_radius_px < 1) return common::invalid(why, "search_radius_px must be >= 1");
  return true;
}

struct StereoFeatureExtractor::Impl {
  cv::Ptr<cv::ORB> orb;
};

StereoFeatureExtractor::StereoFeatureExtractor(const Config& config,
                                               const common::PinholeCamera& camera,
                                               double baseline_m)
    : config_(config), camera_(camera), baseline_m_(baseline_m), impl_(new Impl) {
  // Twice the features asked for are detected, then thinned per grid cell by response.
  impl_->orb = cv::ORB::create(2 * config.max_features, config.scale_factor, config.levels, 19, 0,
                               2, cv::ORB::HARRIS_SCORE, 31, config.fast_threshold);
}

StereoFeatureExtractor::~StereoFeatureExtractor() { delete impl_; }

namespace {

/// Keeps at most `total` keypoints spread over a grid: each cell's strongest first, then
/// the strongest of the rest.
std::vector<cv::KeyPoint> spreadOverGrid(std::vector<cv::KeyPoint> kps, int total, int cols,
                                         int rows, int width, int height) {
  if (static_cast<int>(kps.size()) <= total) return kps;
  std::stable_sort(kps.begin(), kps.end(), [](const cv::KeyPoint& a, const cv::KeyPoint& b) {
    return a.response > b.response;
  });
  const int per_cell = std::max(1, total / (cols * rows));
  std::vector<int> count(cols * rows, 0);
  std::vector<cv::KeyPoint> kept, rest;
  kept.reserve(total);
  for (const cv::KeyPoint& k : kps) {
    const int cx = std::min(cols - 1, static_cast<int>(k.pt.x * cols / width));
    const int cy = std::min(rows - 1, static_cast<int>(k.pt.y * rows / height));
    int& c = count[cy * cols + cx];
    if (c < per_cell) {
      ++c;
      kept.push_back(k);
    } else {
      rest.push_back(k);
    }
  }
  for (const cv::KeyPoint& k : rest) {
    if (static_cast<int>(kept.size()) >= total) break;
    kept.push_back(k);
  }
  return kept;
}

/// Sum of absolute differences of two (2r+1)^2 patches; INT_MAX when one leaves the image.
int patchSad(const cv::Mat& a, int ua, int va, const cv::Mat& b, int ub, int vb, int r) {
  if (ua - r < 0 || va - r < 0 || ua + r >= a.cols || va + r >= a.rows) return INT32_MAX;
  if (ub - r < 0 || vb - r < 0 || ub + r >= b.cols || vb + r >= b.rows) return INT32_MAX;
  int s = 0;
  for (int dy = -r; dy <= r; ++dy) {
    const unsigned char* pa = a.ptr<unsigned char>(va + dy) + ua;
    const unsigned char* pb = b.ptr<unsigned char>(vb + dy) + ub;
    for (int dx = -r; dx <= r; ++dx) s += std::abs(int(pa[dx]) - int(pb[dx]));
  }
  return s;
}

/// Refines the disparity d of the left patch at (ul, vl) by Gauss-Newton on
/// sum (L(x, y) - R(x - d, y))^2, R linearly interpolated along the row. False when it
/// leaves the image, moves more than a pixel or does not settle.
bool refineDisparity(const cv::Mat& L, const cv::Mat& R, int ul, int vl, int r, double* d) {
  const double d0 = *d;
  if (vl - r < 0 || vl + r >= L.rows || ul - r < 0 || ul + r >= L.cols) return false;
  for (int it = 0; it < 8; ++it) {
    const double xs = ul - *d;  // right patch centre
    const int x0 = static_cast<int>(std::floor(xs));
    const double a = xs - x0;
    if (x0 - r - 1 < 0 || x0 + r + 2 >= R.cols) return false;
    double jtr = 0.0, jtj = 0.0;
    for (int dy = -r; dy <= r; ++dy) {
      const unsigned char* pl = L.ptr<unsigned char>(vl + dy);
      const unsigned char* pr = R.ptr<unsigned char>(vl + dy);
      for (int dx = -r; dx <= r; ++dx) {
        const int x = x0 + dx;
        const double r0 = pr[x], r1 = pr[x + 1];
        const double val = r0 + a * (r1 - r0);
        // Row gradient at the sample: central differences, interpolated like the values.
        const double g = 0.5 * ((1.0 - a) * (pr[x + 1] - pr[x - 1]) + a * (pr[x + 2] - pr[x]));
        const double res = pl[ul + dx] - val;  // d(res)/dd = +g (the sample moves left)
        jtr += g * res;
        jtj += g * g;
      }
    }
    if (jtj < 1e-6) return false;
    const double step = -jtr / jtj;
    *d += step;
    if (std::abs(*d - d0) > 1.0) return false;
    if (std::abs(step) < 0.005) break;
  }
  return true;
}

/// Zero-mean normalised cross-correlation of the left patch at (ul, vl) and the right patch
/// at disparity d (interpolated along the row); -1 when it leaves the image or is flat.
double patchZncc(const cv::Mat& L, const cv::Mat& R, int ul, int vl, int r, double d) {
  const double xs = ul - d;
  const int x0 = static_cast<int>(std::floor(xs));
  const double a = xs - x0;
  if (vl - r < 0 || vl + r >= L.rows || ul - r < 0 || ul + r >= L.cols) return -1.0;
  if (x0 - r < 0 || x0 + r + 1 >= R.cols) return -1.0;
  double sl = 0, sr = 0, sll = 0, srr = 0, slr = 0;
  int n = 0;
  for (int dy = -r; dy <= r; ++dy) {
    const unsigned char* pl = L.ptr<unsigned char>(vl + dy);
    const unsigned char* pr = R.ptr<unsigned char>(vl + dy);
    for (int dx = -r; dx <= r; ++dx) {
      const double lv = pl[ul + dx];
      const double rv = pr[x0 + dx] + a * (pr[x0 + dx + 1] - pr[x0 + dx]);
      sl += lv;
      sr += rv;
      sll += lv * lv;
      srr += rv * rv;
      slr += lv * rv;
      ++n;
    }
  }
  const double vl2 = sll - sl * sl / n, vr2 = srr - sr * sr / n;
  if (vl2 < 1e-6 || vr2 < 1e-6) return -1.0;
  return (slr - sl * sr / n) / std::sqrt(vl2 * vr2);
}

}  // namespace

bool StereoFeatureExtractor::extract(const cv::Mat& left, const cv::Mat& right, StereoFeatures* out,
                                     std::string* why) const {
  *out = StereoFeatures();
  for (const cv::Mat* m : {&left, &right}) {
    if (m->type() != CV_8UC1 || m->cols != camera_.width() || m->rows != camera_.height()) {
      if (why != nullptr)
        *why = "stereo image must be mono8 " + std::to_string(camera_.width()) + "x" +
               std::to_string(camera_.height()) + ", got " + std::to_string(m->cols) + "x" +
               std::to_string(m->rows) + " type " + std::to_string(m->type());
      return false;
    }
  }
  const Config& c = config_;
  std::vector<cv::KeyPoint> kl, kr;
  impl_->orb->detect(left, kl);
  impl_->orb->detect(right, kr);
  kl =
      spreadOverGrid(std::move(kl), c.max_features, c.grid_cols, c.grid_rows, left.cols, left.rows);
  kr = spreadOverGrid(std::move(kr), c.max_features, c.grid_cols, c.grid_rows, right.cols,
                      right.rows);
  cv::Mat dl, dr;
  if (!kl.empty()) impl_->orb->compute(left, kl, dl);
  if (!kr.empty()) impl_->orb->compute(right, kr, dr);
  const std::size_t n = kl.size();
  // FAST corners lie on whole pixels (of their pyramid level): refine the fine-level ones
  // to sub-pixel corners, keeping the others (and any that wander off) where they were.
  if (c.subpixel_corners) {
    std::vector<cv::Point2f> pts;
    std::vector<std::size_t> idx;
    for (std::size_t i = 0; i < n; ++i) {
      if (kl[i].octave > 2) continue;
      const cv::Point2f& p = kl[i].pt;
      if (p.x < 8 || p.y < 8 || p.x > left.cols - 9 || p.y > left.rows - 9) continue;
      pts.push_back(p);
      idx.push_back(i);
    }
    if (!pts.empty()) {
      const std::vector<cv::Point2f> before = pts;
      cv::cornerSubPix(left, pts, cv::Size(3, 3), cv::Size(-1, -1),
                       cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 10, 0.01));
      for (std::size_t k = 0; k < pts.size(); ++k) {
        const cv::Point2f d = pts[k] - before[k];
        if (d.dot(d) < 1.0f) kl[idx[k]].pt = pts[k];
      }
    }
  }
  out->uv.resize(n);
  out->octave.resize(n);
  out->u_right.assign(n, -1.0f);
  out->depth_m.assign(n, -1.0f);
  out->descriptors = dl;
  for (std::size_t i = 0; i < n; ++i) {
    out->uv[i] = Eigen::Vector2f(kl[i].pt.x, kl[i].pt.y);
    out->octave[i] = kl[i].octave;
  }
  if (n == 0 || kr.empty()) return true;

  // Right keypoints by row: a keypoint at level o occupies rows v +- r * scale^o.
  std::vector<std::vector<int>> rows(right.rows);
  std::vector<float> level_scale(c.levels + 1, 1.0f);
  for (int l = 1; l <= c.levels; ++l) level_scale[l] = level_scale[l - 1] * c.scale_factor;
  for (std::size_t j = 0; j < kr.size(); ++j) {
    const float r = c.max_row_offset_px * level_scale[std::min(kr[j].octave, c.levels)];
    const int y0 = std::max(0, static_cast<int>(std::floor(kr[j].pt.y - r)));
    const int y1 = std::min(right.rows - 1, static_cast<int>(std::ceil(kr[j].pt.y + r)));
    for (int y = y0; y <= y1; ++y) rows[y].push_back(static_cast<int>(j));
  }
  const double fb = camera_.fx() * baseline_m_;
  const double d_min = fb / c.max_depth_m, d_max = fb / c.min_depth_m;
  for (std::size_t i = 0; i < n; ++i) {
    const float u = kl[i].pt.x, v = kl[i].pt.y;
    const int row = std::min(right.rows - 1, std::max(0, static_cast<int>(std::lround(v))));
    int best = 257, second = 257, best_j = -1;
    for (int j : rows[row]) {
      const float du = u - kr[j].pt.x;
      if (du < d_min - 1.0 || du > d_max) continue;
      if (std::abs(kr[j].octave - kl[i].octave) > 1) continue;
      const int d = hammingDistance(dl.ptr<unsigned char>(i), dr.ptr<unsigned char>(j));
      if (d < best) {
        second = best;
        best = d;
        best_j = j;
      } else if (d < second) {
        second = d;
      }
    }
    if (best_j < 0 || best > c.max_hamming || best >= c.ratio * second) continue;
    // Sub-pixel disparity: the best integer offset by SAD around the ORB match, then 1-D
    // Gauss-Newton on the squared patch difference with the right image interpolated
    // along the row (a parabola through SAD costs locks to whole pixels by ~0.1 px, which
    // is 3 % of depth at 15 m).
    const int ul = static_cast<int>(std::lround(u)), vl = static_cast<int>(std::lround(v));
    const int ur0 = static_cast<int>(std::lround(kr[best_j].pt.x));
    const int R = c.search_radius_px;
    int best_k = 0, best_sad = INT32_MAX;
    for (int k = -R; k <= R; ++k) {
      const int sad = patchSad(left, ul, vl, right, ur0 + k, vl, c.patch_radius_px);
      if (sad < best_sad) {
        best_sad = sad;
        best_k = k;
      }
    }
    if (best_sad == INT32_MAX || best_k == -R || best_k == R) continue;  // no clean minimum
    double disparity = ul - (ur0 + best_k);
    if (!refineDisparity(left, right, ul, vl, c.patch_radius_px, &disparity)) continue;
    // Weak texture: a patch that slid to a look-alike correlates poorly.
    if (patchZncc(left, right, ul, vl, c.patch_radius_px, disparity) < c.min_zncc) continue;
    if (disparity < d_min || disparity > d_max) continue;
    out->u_right[i] = static_cast<float>(u - disparity);
    out->depth_m[i] = static_cast<float>(fb / disparity);
  }
  return true;
}

}  // namespace slam
}  // namespace active_mvs
