#include "active_mvs/depth/depth_filter.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <ctime>
#include <limits>
#include <vector>

#include <opencv2/imgproc.hpp>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "active_mvs/common/image.h"
#include "active_mvs/common/parallel_for.h"
#include "active_mvs/common/validation.h"

namespace active_mvs {
namespace depth {

namespace {

constexpr int kMaxSamples = 4096;

/// One score buffer of kMaxSamples per thread, allocated once per update (not per row).
class ScoreBuffers {
 public:
  explicit ScoreBuffers(int n_threads) : buf_(static_cast<std::size_t>(n_threads) * kMaxSamples) {}
  float* scores(int thread) { return buf_.data() + static_cast<std::size_t>(thread) * kMaxSamples; }

 private:
  std::vector<float> buf_;
};

/// CPU time of the whole process (all threads), milliseconds.
double processCpuMs() {
  timespec ts;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}
constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

using common::parallelFor;

/// Intrinsics of one pyramid level (level 1 pixel i <-> level 0 pixel 2i, as cv::pyrDown).
struct Intrinsics {
  double fx, fy, cx, cy;
  int width, height;
};

Intrinsics levelIntrinsics(const common::PinholeCamera& cam, const cv::Mat& img, int level) {
  const double s = level == 0 ? 1.0 : 0.5;
  return {cam.fx() * s, cam.fy() * s, cam.cx() * s, cam.cy() * s, img.cols, img.rows};
}

/// Largest Config::patch_half_px: patches of up to 11 x 11 pixels.
constexpr int kMaxPatchHalfPx = 5;
constexpr int kMaxPatchWidth = 2 * kMaxPatchHalfPx + 1;
/// Widest patch row rounded up to whole 8-lane SIMD words (16).
constexpr int kRowLanes = (kMaxPatchWidth + 7) & ~7;
/// Bytes readable past the right end of every source row (SourceLevel pads its images):
/// a patch row is read as whole 8-byte words.
constexpr int kRowPadBytes = kRowLanes;

/// A reference patch in integers, ready for ZNCC against source patches. The zero-mean
/// values n * r - sum(r) (int16: |n r - sum| <= 121 * 255) make the ZNCC numerator a plain
/// dot product with the source patch, n sum(r s) - sum(r) sum(s) = sum((n r - sum(r)) s).
struct RefPatch {
  alignas(16) std::int16_t zm[kMaxPatchWidth][kRowLanes];  // patch rows, zero past its width
  int n = 0;
  int sum = 0;
  double var = 0.0;     // n * sum(r^2) - sum(r)^2
  float inv_std = 0.f;  // 1 / sqrt(var)
};

/// The patch statistics from its sums; false for a flat patch.
template <int kHalf>
bool finishRefPatch(RefPatch* p, long sum, long sum2) {
  constexpr int kW = 2 * kHalf + 1, kN = kW * kW;
  p->n = kN;
  p->sum = static_cast<int>(sum);
  p->var = static_cast<double>(kN) * sum2 - static_cast<double>(sum) * sum;
  if (!(p->var > 1e-6)) return false;
  p->inv_std = static_cast<float>(1.0 / std::sqrt(p->var));
  return true;
}

/// The patch of `img` (a SourceLevel-style padded view: whole 8-byte words readable past
/// each row) centred on (x, y). False for a flat patch.
template <int kHalf>
bool loadRefPatchFixed(const cv::Mat& img, int x, int y, RefPatch* p) {
  constexpr int kW = 2 * kHalf + 1, kN = kW * kW;
  constexpr int kLanes = (kW + 7) & ~7;
#if defined(__SSE2__)
  if constexpr (kW <= 8) {
    // One word per row: sums with madd, then zm = (n * v - sum) masked to the patch width.
    const __m128i zero = _mm_setzero_si128();
    const __m128i ones = _mm_set1_epi16(1);
    alignas(16) std::int16_t mask_lanes[8];
    for (int c = 0; c < 8; ++c) mask_lanes[c] = c < kW ? -1 : 0;
    const __m128i mask = _mm_load_si128(reinterpret_cast<const __m128i*>(mask_lanes));
    __m128i v16[kW];
    __m128i acc = zero, acc2 = zero;
    const uchar* row = img.ptr<uchar>(y - kHalf) + (x - kHalf);
    for (int r = 0; r < kW; ++r, row += img.step[0]) {
      const __m128i s8 = _mm_loadl_epi64(reinterpret_cast<const __m128i*>(row));
      v16[r] = _mm_and_si128(_mm_unpacklo_epi8(s8, zero), mask);
      acc = _mm_add_epi32(acc, _mm_madd_epi16(v16[r], ones));
      acc2 = _mm_add_epi32(acc2, _mm_madd_epi16(v16[r], v16[r]));
    }
    acc = _mm_add_epi32(acc, _mm_shuffle_epi32(acc, _MM_SHUFFLE(1, 0, 3, 2)));
    acc = _mm_add_epi32(acc, _mm_shuffle_epi32(acc, _MM_SHUFFLE(2, 3, 0, 1)));
    acc2 = _mm_add_epi32(acc2, _mm_shuffle_epi32(acc2, _MM_SHUFFLE(1, 0, 3, 2)));
    acc2 = _mm_add_epi32(acc2, _mm_shuffle_epi32(acc2, _MM_SHUFFLE(2, 3, 0, 1)));
    const int sum = _mm_cvtsi128_si32(acc), sum2 = _mm_cvtsi128_si32(acc2);
    if (!finishRefPatch<kHalf>(p, sum, sum2)) return false;
    const __m128i n16 = _mm_set1_epi16(static_cast<short>(kN));
    const __m128i sum16 = _mm_set1_epi16(static_cast<short>(sum));
    for (int r = 0; r < kW; ++r) {
      const __m128i z = _mm_and_si128(_mm_sub_epi16(_mm_mullo_epi16(v16[r], n16), sum16), mask);
      _mm_store_si128(reinterpret_cast<__m128i*>(p->zm[r]), z);
    }
    return true;
  }
#endif
  long sum = 0, sum2 = 0;
  for (int dy = -kHalf; dy <= kHalf; ++dy) {
    const uchar* row = img.ptr<uchar>(y + dy) + x;
    for (int dx = -kHalf; dx <= kHalf; ++dx) {
      sum += row[dx];
      sum2 += row[dx] * row[dx];
    }
  }
  if (!finishRefPatch<kHalf>(p, sum, sum2)) return false;
  for (int r = 0; r < kW; ++r) {
    const uchar* row = img.ptr<uchar>(y - kHalf + r) + (x - kHalf);
    for (int c = 0; c < kW; ++c) p->zm[r][c] = static_cast<std::int16_t>(kN * row[c] - sum);
    for (int c = kW; c < kLanes; ++c) p->zm[r][c] = 0;
  }
  return true;
}

bool loadRefPatch(const cv::Mat& img, int x, int y, int half, RefPatch* p) {
  switch (half) {
    case 1:
      return loadRefPatchFixed<1>(img, x, y, p);
    case 2:
      return loadRefPatchFixed<2>(img, x, y, p);
    case 3:
      return loadRefPatchFixed<3>(img, x, y, p);
    case 4:
      return loadRefPatchFixed<4>(img, x, y, p);
    default:
      static_assert(kMaxPatchHalfPx == 5, "one case per patch size up to the largest");
      return loadRefPatchFixed<kMaxPatchHalfPx>(img, x, y, p);
  }
}

/// A source image with the inverse standard deviation of the patch centred on each pixel,
/// 1 / sqrt(n sum(s^2) - sum(s)^2) (0: a flat patch, or the image border), so that a ZNCC
/// costs one dot product and two multiplications. `img` is a view into a buffer with
/// kRowPadBytes more columns, so that a patch row may be read as whole words.
struct SourceLevel {
  cv::Mat img;
  cv::Mat inv_std;  // CV_32F
};

/// A copy of img in a buffer kRowPadBytes wider (zeros), as a view of img's size.
cv::Mat paddedCopy(const cv::Mat& img) {
  cv::Mat padded;
  cv::copyMakeBorder(img, padded, 0, 0, 0, kRowPadBytes, cv::BORDER_CONSTANT, cv::Scalar(0));
  return padded(cv::Rect(0, 0, img.cols, img.rows));
}

SourceLevel makeSourceLevel(const cv::Mat& img, int half) {
  SourceLevel l;
  l.img = paddedCopy(img);
  // Exact integer patch sums: column sums over the patch's rows, then a window along x.
  const int rows = img.rows, cols = img.cols, w = 2 * half + 1, n = w * w;
  l.inv_std = cv::Mat(rows, cols, CV_32F, cv::Scalar(0.f));
  // Column sums over rows [y - half, y + half], slid down the image.
  std::vector<int> col_sum(cols, 0), col_sum2(cols, 0);
  for (int yy = 0; yy < 2 * half && yy < rows; ++yy) {
    const uchar* r = img.ptr<uchar>(yy);
    for (int x = 0; x < cols; ++x) {
      col_sum[x] += r[x];
      col_sum2[x] += r[x] * r[x];
    }
  }
  for (int y = half; y < rows - half; ++y) {
    const uchar* add = img.ptr<uchar>(y + half);
    for (int x = 0; x < cols; ++x) {
      col_sum[x] += add[x];
      col_sum2[x] += add[x] * add[x];
    }
    float* out = l.inv_std.ptr<float>(y);
    long s = 0, s2 = 0;
    for (int x = 0; x < w - 1 && x < cols; ++x) {
      s += col_sum[x];
      s2 += col_sum2[x];
    }
    for (int x = half; x < cols - half; ++x) {
      s += col_sum[x + half];
      s2 += col_sum2[x + half];
      const long var = static_cast<long>(n) * s2 - s * s;
      out[x] = var > 0 ? static_cast<float>(1.0 / std::sqrt(static_cast<double>(var))) : 0.f;
      s -= col_sum[x - half];
      s2 -= col_sum2[x - half];
    }
    const uchar* sub = img.ptr<uchar>(y - half);
    for (int x = 0; x < cols; ++x) {
      col_sum[x] -= sub[x];
      col_sum2[x] -= sub[x] * sub[x];
    }
  }
  return l;
}

/// sum over the patch of zm * s, for the source patch centred on integer (x, y).
template <int kHalf>
inline int patchDot(const SourceLevel& src, int x, int y, const RefPatch& ref) {
  constexpr int kW = 2 * kHalf + 1;
#if defined(__SSE2__)
  const __m128i zero = _mm_setzero_si128();
  __m128i acc = _mm_setzero_si128();
  const uchar* row = src.img.ptr<uchar>(y - kHalf) + (x - kHalf);
  const std::size_t step = src.img.step[0];
  for (int r = 0; r < kW; ++r, row += step) {
    for (int c = 0; c < kW; c += 8) {
      const __m128i s8 = _mm_loadl_epi64(reinterpret_cast<const __m128i*>(row + c));
      const __m128i s16 = _mm_unpacklo_epi8(s8, zero);
      const __m128i z = _mm_load_si128(reinterpret_cast<const __m128i*>(&ref.zm[r][c]));
      acc = _mm_add_epi32(acc, _mm_madd_epi16(s16, z));
    }
  }
  acc = _mm_add_epi32(acc, _mm_shuffle_epi32(acc, _MM_SHUFFLE(1, 0, 3, 2)));
  acc = _mm_add_epi32(acc, _mm_shuffle_epi32(acc, _MM_SHUFFLE(2, 3, 0, 1)));
  return _mm_cvtsi128_si32(acc);
#else
  int dot = 0;
  for (int r = 0; r < kW; ++r) {
    const uchar* row = src.img.ptr<uchar>(y - kHalf + r) + (x - kHalf);
    for (int c = 0; c < kW; ++c) dot += row[c] * ref.zm[r][c];
  }
  return dot;
#endif
}

/// ZNCC of the reference patch against the source patch centred on integer (x, y); -1 for
/// a flat source patch.
template <int kHalf>
inline float znccIntFixed(const SourceLevel& src, int x, int y, const RefPatch& ref) {
  const float inv_s = src.inv_std.ptr<float>(y)[x];
  if (inv_s == 0.f) return -1.f;
  return static_cast<float>(patchDot<kHalf>(src, x, y, ref)) * inv_s * ref.inv_std;
}

/// ZNCC against the bilinearly sampled source patch centred on (x, y).
float znccBilinear(const cv::Mat& src, float x, float y, int half, const RefPatch& ref) {
  const int x0 = static_cast<int>(std::floor(x));
  const int y0 = static_cast<int>(std::floor(y));
  const float ax = x - x0, ay = y - y0;
  const float w00 = (1 - ax) * (1 - ay), w01 = ax * (1 - ay), w10 = (1 - ax) * ay, w11 = ax * ay;
  double s_sum = 0, s_sum2 = 0, num = 0;
  for (int dy = -half; dy <= half; ++dy) {
    const uchar* r0 = src.ptr<uchar>(y0 + dy) + x0;
    const uchar* r1 = src.ptr<uchar>(y0 + dy + 1) + x0;
    const std::int16_t* zm = ref.zm[dy + half];
    for (int dx = -half; dx <= half; ++dx) {
      const float s = w00 * r0[dx] + w01 * r0[dx + 1] + w10 * r1[dx] + w11 * r1[dx + 1];
      s_sum += s;
      s_sum2 += s * s;
      num += s * zm[dx + half];  // n sum(r s) - sum(r) sum(s)
    }
  }
  const double var_s = ref.n * s_sum2 - s_sum * s_sum;
  if (var_s < 1e-6) return -1.f;
  return static_cast<float>(num / std::sqrt(ref.var * var_s));
}

/// The geometry of one update: the reference camera seen from the source.
struct PairGeometry {
  Eigen::Matrix3d R_SR;
  Eigen::Vector3d t_SR;
  Eigen::Matrix3d R_RS;
  Eigen::Vector3d c_R;  // source centre in the reference frame
  double min_source_depth;
};

/// Unit-z ray of reference pixel (u, v) (level 0 coordinates).
inline Eigen::Vector3d refRay(const Intrinsics& k, double u, double v) {
  return Eigen::Vector3d((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0);
}

/// The epipolar segment of ray f for depths [z_lo, z_hi] in the source image of level
/// intrinsics k, clipped to the image minus `border` pixels. p0 is the z_lo end.
bool epipolarSegment(const PairGeometry& g, const Intrinsics& k, const Eigen::Vector3d& f,
                     double z_lo, double z_hi, double border, Eigen::Vector2d* p0,
                     Eigen::Vector2d* p1) {
  const Eigen::Vector3d a = g.R_SR * f;
  const Eigen::Vector3d& t = g.t_SR;
  // Keep the part in front of the source: z * a.z + t.z >= min_source_depth.
  const double m = g.min_source_depth;
  if (std::abs(a.z()) < 1e-12) {
    if (t.z() < m) return false;
  } else if (a.z() > 0) {
    z_lo = std::max(z_lo, (m - t.z()) / a.z());
  } else {
    z_hi = std::min(z_hi, (m - t.z()) / a.z());
  }
  if (!(z_lo < z_hi)) return false;
  const Eigen::Vector3d q0 = z_lo * a + t;
  const Eigen::Vector3d q1 = z_hi * a + t;
  Eigen::Vector2d s0(k.fx * q0.x() / q0.z() + k.cx, k.fy * q0.y() / q0.z() + k.cy);
  Eigen::Vector2d s1(k.fx * q1.x() / q1.z() + k.cx, k.fy * q1.y() / q1.z() + k.cy);
  // Liang-Barsky clipping to [border, size - 1 - border].
  const double xmin = border, xmax = k.width - 1 - border;
  const double ymin = border, ymax = k.height - 1 - border;
  const Eigen::Vector2d d = s1 - s0;
  double t0 = 0.0, t1 = 1.0;
  const double pp[4] = {-d.x(), d.x(), -d.y(), d.y()};
  const double qq[4] = {s0.x() - xmin, xmax - s0.x(), s0.y() - ymin, ymax - s0.y()};
  for (int i = 0; i < 4; ++i) {
    if (std::abs(pp[i]) < 1e-12) {
      if (qq[i] < 0) return false;
    } else {
      const double r = qq[i] / pp[i];
      if (pp[i] < 0) {
        t0 = std::max(t0, r);
      } else {
        t1 = std::min(t1, r);
      }
    }
  }
  if (t0 > t1) return false;
  *p0 = s0 + t0 * d;
  *p1 = s0 + t1 * d;
  return true;
}

/// Depth along the reference ray f of the point seen at source pixel q (level k).
inline double triangulate(const PairGeometry& g, const Intrinsics& k, const Eigen::Vector3d& f,
                          const Eigen::Vector2d& q) {
  const Eigen::Vector3d b =
      g.R_RS * Eigen::Vector3d((q.x() - k.cx) / k.fx, (q.y() - k.cy) / k.fy, 1.0);
  const double ff = f.dot(f), bb = b.dot(b), fb = f.dot(b);
  const double fc = f.dot(g.c_R), bc = b.dot(g.c_R);
  const double det = ff * bb - fb * fb;
  if (det < 1e-12 * ff * bb) return kNaN;
  return (fc * bb - fb * bc) / det;
}

/// ZNCC scores of the n samples (x0, y0) + i (dx, dy), rounded to integer positions.
template <int kHalf>
void scanPositions(const SourceLevel& src, const RefPatch& ref, double x0, double y0, double dx,
                   double dy, int n, float* out) {
  const int w = src.img.cols, h = src.img.rows;
  for (int i = 0; i < n; ++i) {
    // Coordinates are positive here: truncation of x + 0.5 rounds.
    int x = static_cast<int>(x0 + i * dx + 0.5);
    int y = static_cast<int>(y0 + i * dy + 0.5);
    // The shift may move the first or last sample half a pixel past the clipped segment.
    x = std::clamp(x, kHalf, w - 1 - kHalf);
    y = std::clamp(y, kHalf, h - 1 - kHalf);
    out[i] = znccIntFixed<kHalf>(src, x, y, ref);
  }
}

/// Samples the segment p0 + i * d (i = 0..n-1, |d|_inf = 1) at rounded positions; scores
/// into out. p0 is first moved along d (by at most half a step) so that its coordinate on
/// the major axis is an integer: every sample then lies exactly on the line along that axis
/// and within half a pixel across it. Returns the shift (in steps) applied to p0.
double scanSegment(const SourceLevel& src, int half, const RefPatch& ref, const Eigen::Vector2d& p0,
                   const Eigen::Vector2d& d, int n, float* out) {
  double shift = 0.0;
  if (std::abs(d.x()) >= std::abs(d.y()) && std::abs(d.x()) > 0.5) {
    shift = (std::round(p0.x()) - p0.x()) / d.x();
  } else if (std::abs(d.y()) > 0.5) {
    shift = (std::round(p0.y()) - p0.y()) / d.y();
  }
  const double x0 = p0.x() + shift * d.x(), y0 = p0.y() + shift * d.y();
  switch (half) {
    case 1:
      scanPositions<1>(src, ref, x0, y0, d.x(), d.y(), n, out);
      break;
    case 2:
      scanPositions<2>(src, ref, x0, y0, d.x(), d.y(), n, out);
      break;
    case 3:
      scanPositions<3>(src, ref, x0, y0, d.x(), d.y(), n, out);
      break;
    case 4:
      scanPositions<4>(src, ref, x0, y0, d.x(), d.y(), n, out);
      break;
    default:
      static_assert(kMaxPatchHalfPx == 5, "one case per patch size up to the largest");
      scanPositions<kMaxPatchHalfPx>(src, ref, x0, y0, d.x(), d.y(), n, out);
      break;
  }
  return shift;
}

/// Best score index, rejecting weak and ambiguous peaks; -1 if rejected.
int pickBest(const float* scores, int n, float min_score, float margin) {
  int best = -1;
  float best_score = -2.f;
  for (int i = 0; i < n; ++i) {
    if (scores[i] > best_score) {
      best_score = scores[i];
      best = i;
    }
  }
  if (best < 0 || best_score < min_score) return -1;
  float second = -2.f;
  for (int i = 0; i < n; ++i) {
    if (std::abs(i - best) > 2) second = std::max(second, scores[i]);
  }
  if (second > best_score - margin) return -1;
  return best;
}

}  // namespace

bool bayesianUpdate(double x, double tau2, double range_m, PixelEstimate* est) {
  const double mu = est->mu, sigma2 = est->sigma2, a = est->a, b = est->b;
  const double s2 = 1.0 / (1.0 / sigma2 + 1.0 / tau2);
  const double m = s2 * (mu / sigma2 + x / tau2);
  const double var = sigma2 + tau2;
  double c1 =
      a / (a + b) * std::exp(-0.5 * (x - mu) * (x - mu) / var) / std::sqrt(2.0 * M_PI * var);
  double c2 = b / (a + b) / range_m;
  const double norm = c1 + c2;
  if (!(norm > 0.0)) return false;
  c1 /= norm;
  c2 /= norm;
  const double f = c1 * (a + 1.0) / (a + b + 1.0) + c2 * a / (a + b + 1.0);
  const double e = c1 * (a + 1.0) * (a + 2.0) / ((a + b + 1.0) * (a + b + 2.0)) +
                   c2 * a * (a + 1.0) / ((a + b + 1.0) * (a + b + 2.0));
  const double mu_new = c1 * m + c2 * mu;
  const double sigma2_new = c1 * (s2 + m * m) + c2 * (sigma2 + mu * mu) - mu_new * mu_new;
  const double a_new = (e - f) / (f - e / f);
  const double b_new = a_new * (1.0 - f) / f;
  if (!std::isfinite(mu_new) || !(sigma2_new > 0.0) || !(a_new > 0.0) || !(b_new > 0.0))
    return false;
  est->mu = mu_new;
  est->sigma2 = sigma2_new;
  est->a = a_new;
  est->b = b_new;
  return true;
}

bool DepthFilter::Config::isValid(std::string* why) const {
  if (patch_half_px < 1 || patch_half_px > kMaxPatchHalfPx)
    return common::invalid(why,
                           "patch_half_px must be in [1, " + std::to_string(kMaxPatchHalfPx) + "]");
  if (!(k_sigma > 0.0)) return common::invalid(why, "k_sigma must be > 0");
  if (!(min_zncc > -1.0 && min_zncc < 1.0))
    return common::invalid(why, "min_zncc must be in (-1, 1)");
  if (!(min_zncc_coarse > -1.0 && min_zncc_coarse < 1.0))
    return common::invalid(why, "min_zncc_coarse must be in (-1, 1)");
  if (!(ambiguity_margin >= 0.0)) return common::invalid(why, "ambiguity_margin must be >= 0");
  if (!(min_patch_stddev >= 0.0)) return common::invalid(why, "min_patch_stddev must be >= 0");
  if (coarse_threshold_px < 2) return common::invalid(why, "coarse_threshold_px must be >= 2");
  if (fine_radius_px < 1) return common::invalid(why, "fine_radius_px must be >= 1");
  if (!(a0 > 0.0) || !(b0 > 0.0)) return common::invalid(why, "a0 and b0 must be > 0");
  if (!(theta_inlier > 0.0 && theta_inlier < 1.0))
    return common::invalid(why, "theta_inlier must be in (0, 1)");
  if (!(theta_outlier >= 0.0 && theta_outlier < theta_inlier))
    return common::invalid(why, "theta_outlier must be in [0, theta_inlier)");
  if (!(theta_var_m2 > 0.0)) return common::invalid(why, "theta_var_m2 must be > 0");
  if (!(min_source_depth_m > 0.0)) return common::invalid(why, "min_source_depth_m must be > 0");
  if (!(first_sigma_scale >= 1.0)) return common::invalid(why, "first_sigma_scale must be >= 1");
  if (num_threads < 1 || num_threads > 64)
    return common::invalid(why, "num_threads must be in [1, 64]");
  return true;
}

DepthFilter::DepthFilter(const Config& config, const common::PinholeCamera& camera,
                         const cv::Mat& gray, double min_depth_m, double max_depth_m)
    : config_(config), camera_(camera), min_depth_m_(min_depth_m), max_depth_m_(max_depth_m) {
  init(gray, cv::Mat(), -1.0);
}

DepthFilter::DepthFilter(const Config& config, const common::PinholeCamera& camera,
                         const cv::Mat& gray, double min_depth_m, double max_depth_m,
                         const cv::Mat& prior_mu, double sigma0_m)
    : config_(config), camera_(camera), min_depth_m_(min_depth_m), max_depth_m_(max_depth_m) {
  init(gray, prior_mu, sigma0_m);
}

void DepthFilter::init(const cv::Mat& gray, const cv::Mat& prior_mu, double sigma0_m) {
  CV_Assert(config_.isValid());
  CV_Assert(camera_.isValid());
  CV_Assert(gray.type() == CV_8UC1 && gray.cols == camera_.width() &&
            gray.rows == camera_.height());
  CV_Assert(min_depth_m_ > 0.0 && max_depth_m_ > min_depth_m_);
  CV_Assert(prior_mu.empty() || (prior_mu.type() == CV_32F && prior_mu.size() == gray.size()));
  gray_[0] = gray.clone();
  cv::pyrDown(gray_[0], gray_[1]);
  const cv::Size size = gray.size();
  const double range = max_depth_m_ - min_depth_m_;
  const double sigma0 = sigma0_m > 0.0 ? sigma0_m : range / 6.0;
  const float mid = static_cast<float>(0.5 * (min_depth_m_ + max_depth_m_));
  mu_.create(size, CV_32F);
  mu_.setTo(mid);
  if (!prior_mu.empty()) {
    for (int y = 0; y < size.height; ++y) {
      const float* p = prior_mu.ptr<float>(y);
      float* m = mu_.ptr<float>(y);
      for (int x = 0; x < size.width; ++x) {
        if (std::isfinite(p[x]))
          m[x] =
              std::clamp(p[x], static_cast<float>(min_depth_m_), static_cast<float>(max_depth_m_));
      }
    }
  }
  sigma2_ = cv::Mat(size, CV_32F, cv::Scalar(sigma0 * sigma0));
  a_ = cv::Mat(size, CV_32F, cv::Scalar(config_.a0));
  b_ = cv::Mat(size, CV_32F, cv::Scalar(config_.b0));
  count_ = cv::Mat(size, CV_8U, cv::Scalar(0));
  // Texture: the patch standard deviation.
  const int w = 2 * config_.patch_half_px + 1;
  cv::Mat f, f2, mean, mean2;
  gray.convertTo(f, CV_32F);
  cv::boxFilter(f, mean, CV_32F, cv::Size(w, w));
  cv::boxFilter(f.mul(f), mean2, CV_32F, cv::Size(w, w));
  state_ = cv::Mat(size, CV_8U, cv::Scalar(kNoTexture));
  const int border = config_.patch_half_px + 2;
  const float min_var = static_cast<float>(config_.min_patch_stddev * config_.min_patch_stddev);
  for (int y = border; y < size.height - border; ++y) {
    const float* m = mean.ptr<float>(y);
    const float* m2 = mean2.ptr<float>(y);
    uchar* s = state_.ptr<uchar>(y);
    for (int x = border; x < size.width - border; ++x) {
      if (m2[x] - m[x] * m[x] >= min_var && min_var >= 0.f) s[x] = kActive;
    }
  }
}

int DepthFilter::countState(PixelState s) const {
  int n = 0;
  for (int y = 0; y < state_.rows; ++y) {
    const uchar* p = state_.ptr<uchar>(y);
    for (int x = 0; x < state_.cols; ++x) n += p[x] == s;
  }
  return n;
}

namespace {

// The filter's per-pixel maps that an update reads and writes (DepthFilter's members).
struct FilterMaps {
  cv::Mat& state;
  cv::Mat& mu;
  cv::Mat& sigma2;
  cv::Mat& a;
  cv::Mat& b;
  cv::Mat& count;
};

// The depth prior range of the filter, metres.
struct DepthRange {
  double min_m, max_m;
};

// What one update knows of the reference / source pair: the source pyramid (full and half
// resolution), the relative pose, the intrinsics of both levels and the search borders.
struct StereoPair {
  SourceLevel src[2];
  PairGeometry g;
  Intrinsics k0, k1;
  double border0 = 0.0, border1 = 0.0;
};

// Per-pixel scratch of one update: the search range [z_lo, z_hi] and mode of each pixel
// (0 none, 1 narrow: full-resolution search of its own segment, 2 wide: around the coarse
// match), and the coarse match of each 2x2 block (NaN: none).
struct SearchRanges {
  cv::Mat z_lo, z_hi, mode, z_coarse;
};

// Per-thread counts of the full-resolution pass.
struct FineCounts {
  int searched = 0, matched = 0, converged = 0, diverged = 0;
};

constexpr std::uint8_t kModeNone = 0, kModeNarrow = 1, kModeWide = 2;
// A segment through a single depth still gets a direction: that of the line from z to
// z * kPointSegmentScale (+ 1 um).
constexpr double kPointSegmentScale = 1.001;

StereoPair makeStereoPair(const cv::Mat& source_gray, const common::Transform& T_S_R,
                          const common::PinholeCamera& camera, const DepthFilter::Config& cfg) {
  const int half = cfg.patch_half_px;
  StereoPair pair;
  cv::Mat src_half;
  cv::pyrDown(source_gray, src_half);
  pair.src[0] = makeSourceLevel(source_gray, half);
  pair.src[1] = makeSourceLevel(src_half, half);
  PairGeometry& g = pair.g;
  g.R_SR = T_S_R.linear();
  g.t_SR = T_S_R.translation();
  g.R_RS = g.R_SR.transpose();
  g.c_R = -g.R_RS * g.t_SR;
  g.min_source_depth = cfg.min_source_depth_m;
  pair.k0 = levelIntrinsics(camera, pair.src[0].img, 0);
  pair.k1 = levelIntrinsics(camera, pair.src[1].img, 1);
  pair.border0 = half + 2;
  pair.border1 = half + 1;
  return pair;
}

// Pass B: a half-resolution search for each 2x2 block with a wide pixel, over the union of
// their ranges; fills ranges->z_coarse. Returns the number of searches.
int coarseSearch(const StereoPair& pair, const DepthFilter::Config& cfg, const cv::Mat& gray1,
                 SearchRanges* ranges) {
  const int half = cfg.patch_half_px;
  const int rows = ranges->mode.rows, cols = ranges->mode.cols;
  const int rows1 = gray1.rows, cols1 = gray1.cols;
  ranges->z_coarse = cv::Mat(rows1, cols1, CV_32F, cv::Scalar(kNaN));
  const SearchRanges& r = *ranges;
  std::vector<int> counts(cfg.num_threads, 0);
  ScoreBuffers scratch(cfg.num_threads);
  parallelFor(rows1, cfg.num_threads, [&](int i, int thread) {
    float* scores = scratch.scores(thread);
    float* zc = ranges->z_coarse.ptr<float>(i);
    for (int j = 0; j < cols1; ++j) {
      double zl = std::numeric_limits<double>::infinity(), zh = -zl;
      for (int dy = 0; dy < 2; ++dy) {
        const int y = 2 * i + dy;
        if (y >= rows) continue;
        for (int dx = 0; dx < 2; ++dx) {
          const int x = 2 * j + dx;
          if (x >= cols || r.mode.at<uchar>(y, x) != kModeWide) continue;
          zl = std::min(zl, static_cast<double>(r.z_lo.at<float>(y, x)));
          zh = std::max(zh, static_cast<double>(r.z_hi.at<float>(y, x)));
        }
      }
      if (!(zl < zh)) continue;
      if (j < half + 1 || i < half + 1 || j >= cols1 - half - 1 || i >= rows1 - half - 1) continue;
      RefPatch ref;
      if (!loadRefPatch(gray1, j, i, half, &ref)) continue;
      const Eigen::Vector3d f = refRay(pair.k0, 2.0 * j, 2.0 * i);
      Eigen::Vector2d p0, p1;
      if (!epipolarSegment(pair.g, pair.k1, f, zl, zh, pair.border1, &p0, &p1)) continue;
      const double len = (p1 - p0).lpNorm<Eigen::Infinity>();
      const int n = std::min(kMaxSamples, static_cast<int>(std::floor(len)) + 1);
      const Eigen::Vector2d d =
          len > 1e-9 ? Eigen::Vector2d((p1 - p0) / len) : Eigen::Vector2d(0, 0);
      const double shift = scanSegment(pair.src[1], half, ref, p0, d, n, scores);
      ++counts[thread];
      const int best = pickBest(scores, n, static_cast<float>(cfg.min_zncc_coarse),
                                static_cast<float>(cfg.ambiguity_margin));
      if (best < 0) continue;
      zc[j] = static_cast<float>(triangulate(pair.g, pair.k1, f, p0 + (best + shift) * d));
    }
  });
  int total = 0;
  for (const int c : counts) total += c;
  return total;
}

// Pass C, the segment of wide pixel (x, y) to search at full resolution: the coarse match
// +- fine_radius_px along its epipolar line. False: none.
bool fineSegment(const StereoPair& pair, const DepthFilter::Config& cfg, const SearchRanges& r,
                 int x, int y, const Eigen::Vector3d& f, Eigen::Vector2d* p0, Eigen::Vector2d* p1) {
  const int rows = r.mode.rows, cols = r.mode.cols;
  const double zl = r.z_lo.at<float>(y, x), zh = r.z_hi.at<float>(y, x);
  const double zc = r.z_coarse.at<float>(y / 2, x / 2);
  if (!(zc >= zl && zc <= zh)) return false;
  Eigen::Vector2d q0, q1;
  if (!epipolarSegment(pair.g, pair.k0, f, zc, std::min(zc * kPointSegmentScale, zh + 1e-6), 0.0,
                       &q0, &q1))
    return false;
  Eigen::Vector2d dir = q1 - q0;
  const double dl = dir.lpNorm<Eigen::Infinity>();
  if (!(dl > 1e-12)) return false;
  dir /= dl;
  *p0 = q0 - cfg.fine_radius_px * dir;
  *p1 = q0 + cfg.fine_radius_px * dir;
  const double b = pair.border0;
  const Eigen::Vector2d lo(b, b), hi(cols - 1 - b, rows - 1 - b);
  return !((p0->array() < lo.array()).any() || (p0->array() > hi.array()).any() ||
           (p1->array() < lo.array()).any() || (p1->array() > hi.array()).any());
}

// Pass C, the sub-pixel position of the best sample along p0 + t d: a parabola through the
// scores one sample either side, or bilinear ZNCC at the exact line positions (slower,
// Config::bilinear_refinement).
Eigen::Vector2d subPixelMatch(const StereoPair& pair, const DepthFilter::Config& cfg,
                              const RefPatch& ref, const Eigen::Vector2d& p0,
                              const Eigen::Vector2d& d, const float* scores, int n, int best,
                              double shift) {
  const int half = cfg.patch_half_px;
  const cv::Mat& img = pair.src[0].img;
  double offset = 0.0;
  Eigen::Vector2d qb = p0 + (best + shift) * d;
  if (cfg.bilinear_refinement) {
    qb = p0 + best * d;
    const Eigen::Vector2d qm = qb - d, qp = qb + d;
    const Eigen::Vector2d lo(half + 1, half + 1), hi(img.cols - half - 2, img.rows - half - 2);
    if ((qm.array() >= lo.array()).all() && (qm.array() <= hi.array()).all() &&
        (qp.array() >= lo.array()).all() && (qp.array() <= hi.array()).all()) {
      const float sm = znccBilinear(img, qm.x(), qm.y(), half, ref);
      const float s0 = znccBilinear(img, qb.x(), qb.y(), half, ref);
      const float sp = znccBilinear(img, qp.x(), qp.y(), half, ref);
      const float denom = sm - 2.f * s0 + sp;
      if (denom < 0.f) offset = std::clamp(0.5f * (sm - sp) / denom, -1.f, 1.f);
    }
  } else if (best > 0 && best + 1 < n) {
    const float sm = scores[best - 1], s0 = scores[best], sp = scores[best + 1];
    const float denom = sm - 2.f * s0 + sp;
    if (denom < 0.f) offset = std::clamp(0.5f * (sm - sp) / denom, -0.5f, 0.5f);
  }
  return qb + offset * d;
}

// Searches the level-0 segment p0-p1 of pixel (x, y) (ray f, range starting at z_lo) and
// triangulates the match. True with the depth *z and tau (the depth change for one pixel of
// disparity, *tau_m) of a measurement.
bool measureSegment(const StereoPair& pair, const DepthFilter::Config& cfg, const DepthRange& depth,
                    const cv::Mat& gray0, double z_lo, int x, int y, const Eigen::Vector3d& f,
                    const Eigen::Vector2d& p0, const Eigen::Vector2d& p1, float* scores,
                    FineCounts* counts, double* z, double* tau_m) {
  const int half = cfg.patch_half_px;
  RefPatch ref;
  if (!loadRefPatch(gray0, x, y, half, &ref)) return false;
  const double len = (p1 - p0).lpNorm<Eigen::Infinity>();
  const int n = std::min(kMaxSamples, static_cast<int>(std::floor(len)) + 1);
  Eigen::Vector2d d = len > 1e-9 ? Eigen::Vector2d((p1 - p0) / len) : Eigen::Vector2d(0, 0);
  if (len <= 1e-9) {
    // A point-like segment: still search one pixel either way along the line.
    Eigen::Vector2d q0, q1;
    if (!epipolarSegment(pair.g, pair.k0, f, z_lo, z_lo * kPointSegmentScale + 1e-6, 0.0, &q0, &q1))
      return false;
    d = q1 - q0;
    if (!(d.lpNorm<Eigen::Infinity>() > 1e-12)) return false;
    d /= d.lpNorm<Eigen::Infinity>();
  }
  const double shift = scanSegment(pair.src[0], half, ref, p0, d, n, scores);
  ++counts->searched;
  const int best = pickBest(scores, n, static_cast<float>(cfg.min_zncc),
                            static_cast<float>(cfg.ambiguity_margin));
  if (best < 0) return false;
  const Eigen::Vector2d q = subPixelMatch(pair, cfg, ref, p0, d, scores, n, best, shift);
  *z = triangulate(pair.g, pair.k0, f, q);
  if (!(*z >= depth.min_m && *z <= depth.max_m)) return false;
  const double z1 = triangulate(pair.g, pair.k0, f, q + d / d.norm());
  *tau_m = std::abs(z1 - *z);
  return *tau_m > 0.0 && std::isfinite(*tau_m);
}

// Pass C for wide pixel (x, y): its segment around the coarse match, then measureSegment.
bool measureWidePixel(const StereoPair& pair, const DepthFilter::Config& cfg,
                      const DepthRange& depth, const cv::Mat& gray0, const SearchRanges& r, int x,
                      int y, float* scores, FineCounts* counts, double* z, double* tau_m) {
  const Eigen::Vector3d f = refRay(pair.k0, x, y);
  Eigen::Vector2d p0, p1;
  if (!fineSegment(pair, cfg, r, x, y, f, &p0, &p1)) return false;
  return measureSegment(pair, cfg, depth, gray0, r.z_lo.at<float>(y, x), x, y, f, p0, p1, scores,
                        counts, z, tau_m);
}

// Pass C, the Bayesian update of pixel (x, y) with measurement z +- tau (PAPER.md IV.A) and
// its new state.
void fuseMeasurement(const DepthFilter::Config& cfg, const DepthRange& depth, double z, double tau,
                     int x, int y, FilterMaps* maps, FineCounts* counts) {
  float& mu = maps->mu.at<float>(y, x);
  float& s2 = maps->sigma2.at<float>(y, x);
  float& pa = maps->a.at<float>(y, x);
  float& pb = maps->b.at<float>(y, x);
  uchar& cnt = maps->count.at<uchar>(y, x);
  PixelEstimate est{mu, s2, pa, pb};
  if (cnt == 0) {
    // The first measurement replaces the broad prior (a Gaussian approximation of the
    // uniform prior would pull it towards the middle of the range); the Beta stays at
    // the prior, one match says nothing about the inlier ratio.
    est.mu = z;
    est.sigma2 = cfg.first_sigma_scale * cfg.first_sigma_scale * tau * tau;
  } else if (!bayesianUpdate(z, tau * tau, depth.max_m - depth.min_m, &est)) {
    return;
  }
  mu = static_cast<float>(est.mu);
  s2 = static_cast<float>(est.sigma2);
  pa = static_cast<float>(est.a);
  pb = static_cast<float>(est.b);
  if (cnt < 255) ++cnt;
  ++counts->matched;
  const double rho = est.a / (est.a + est.b);
  uchar& st = maps->state.at<uchar>(y, x);
  if (rho > cfg.theta_inlier && s2 < static_cast<float>(cfg.theta_var_m2)) {
    st = kConverged;
    ++counts->converged;
  } else if (rho < cfg.theta_outlier) {
    st = kDiverged;
    ++counts->diverged;
  }
}

void addCounts(const std::vector<FineCounts>& counts, DepthFilter::UpdateStats* stats) {
  for (const FineCounts& c : counts) {
    stats->searched += c.searched;
    stats->matched += c.matched;
    stats->newly_converged += c.converged;
    stats->newly_diverged += c.diverged;
  }
}

// Pass A: each active pixel's search range (mu +- k_sigma sigma within the prior range) and
// mode, from the length of its epipolar segment. A narrow pixel (short segment) needs no
// coarse match: it is searched and updated here, with the segment just computed.
SearchRanges rangesAndNarrowSearch(const StereoPair& pair, const DepthFilter::Config& cfg,
                                   const DepthRange& depth, const cv::Mat& gray0, FilterMaps* maps,
                                   DepthFilter::UpdateStats* stats) {
  const int rows = maps->state.rows, cols = maps->state.cols;
  SearchRanges r;
  r.z_lo.create(rows, cols, CV_32F);
  r.z_hi.create(rows, cols, CV_32F);
  r.mode = cv::Mat(rows, cols, CV_8U, cv::Scalar(kModeNone));
  std::vector<FineCounts> counts(cfg.num_threads);
  ScoreBuffers scratch(cfg.num_threads);
  parallelFor(rows, cfg.num_threads, [&](int y, int thread) {
    float* scores = scratch.scores(thread);
    const uchar* st = maps->state.ptr<uchar>(y);
    const float* mu = maps->mu.ptr<float>(y);
    const float* s2 = maps->sigma2.ptr<float>(y);
    float* lo = r.z_lo.ptr<float>(y);
    float* hi = r.z_hi.ptr<float>(y);
    uchar* md = r.mode.ptr<uchar>(y);
    for (int x = 0; x < cols; ++x) {
      if (st[x] != kActive) continue;
      const double sigma = std::sqrt(static_cast<double>(s2[x]));
      // The range as stored (float), so that both passes search the same segment.
      const double zl = static_cast<float>(std::max(mu[x] - cfg.k_sigma * sigma, depth.min_m));
      const double zh = static_cast<float>(std::min(mu[x] + cfg.k_sigma * sigma, depth.max_m));
      const Eigen::Vector3d f = refRay(pair.k0, x, y);
      Eigen::Vector2d p0, p1;
      if (!(zl < zh) || !epipolarSegment(pair.g, pair.k0, f, zl, zh, pair.border0, &p0, &p1))
        continue;
      lo[x] = static_cast<float>(zl);
      hi[x] = static_cast<float>(zh);
      const double len = (p1 - p0).lpNorm<Eigen::Infinity>();
      if (len > cfg.coarse_threshold_px) {
        md[x] = kModeWide;
        continue;
      }
      md[x] = kModeNarrow;
      double z = 0.0, tau = 0.0;
      if (measureSegment(pair, cfg, depth, gray0, zl, x, y, f, p0, p1, scores, &counts[thread], &z,
                         &tau))
        fuseMeasurement(cfg, depth, z, tau, x, y, maps, &counts[thread]);
    }
  });
  addCounts(counts, stats);
  return r;
}

// Pass C: full-resolution search of every wide pixel around the coarse match, sub-pixel
// refinement, triangulation and the Bayesian update.
void wideSearchAndUpdate(const StereoPair& pair, const DepthFilter::Config& cfg,
                         const DepthRange& depth, const cv::Mat& gray0, const SearchRanges& r,
                         FilterMaps* maps, DepthFilter::UpdateStats* stats) {
  std::vector<FineCounts> counts(cfg.num_threads);
  ScoreBuffers scratch(cfg.num_threads);
  parallelFor(r.mode.rows, cfg.num_threads, [&](int y, int thread) {
    float* scores = scratch.scores(thread);
    const uchar* md = r.mode.ptr<uchar>(y);
    for (int x = 0; x < r.mode.cols; ++x) {
      if (md[x] != kModeWide) continue;
      double z = 0.0, tau = 0.0;
      if (measureWidePixel(pair, cfg, depth, gray0, r, x, y, scores, &counts[thread], &z, &tau))
        fuseMeasurement(cfg, depth, z, tau, x, y, maps, &counts[thread]);
    }
  });
  addCounts(counts, stats);
}

}  // namespace

DepthFilter::UpdateStats DepthFilter::update(const cv::Mat& source_gray,
                                             const common::Transform& T_S_R) {
  const auto t_start = std::chrono::steady_clock::now();
  const double cpu_start = processCpuMs();
  CV_Assert(source_gray.type() == CV_8UC1 && source_gray.size() == gray_[0].size());
  const StereoPair pair = makeStereoPair(source_gray, T_S_R, camera_, config_);
  const DepthRange depth{min_depth_m_, max_depth_m_};
  FilterMaps maps{state_, mu_, sigma2_, a_, b_, count_};
  UpdateStats stats;
  // The reference patches are read as whole words too.
  const cv::Mat ref0 = paddedCopy(gray_[0]);
  SearchRanges ranges = rangesAndNarrowSearch(pair, config_, depth, ref0, &maps, &stats);
  stats.coarse_searched = coarseSearch(pair, config_, paddedCopy(gray_[1]), &ranges);
  wideSearchAndUpdate(pair, config_, depth, ref0, ranges, &maps, &stats);
  ++num_updates_;
  stats.elapsed_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t_start).count();
  stats.cpu_ms = processCpuMs() - cpu_start;
  return stats;
}

}  // namespace depth
}  // namespace active_mvs
