#include "active_mvs/depth/tv_regularizer.h"

#include <algorithm>
#include <cmath>
#include <condition_variable>
#include <limits>
#include <mutex>
#include <vector>

#include "active_mvs/common/image.h"
#include "active_mvs/common/parallel_for.h"
#include "active_mvs/common/validation.h"

namespace active_mvs {
namespace depth {

bool TvRegularizer::Config::isValid(std::string* why) const {
  if (!(lambda > 0.0)) return common::invalid(why, "lambda must be > 0");
  if (!(huber_eps >= 0.0)) return common::invalid(why, "huber_eps must be >= 0");
  if (iterations < 0 || iterations > 10000)
    return common::invalid(why, "iterations must be in [0, 10000]");
  if (!(edge_alpha >= 0.0)) return common::invalid(why, "edge_alpha must be >= 0");
  if (!(edge_beta > 0.0)) return common::invalid(why, "edge_beta must be > 0");
  if (num_threads < 1 || num_threads > 64)
    return common::invalid(why, "num_threads must be in [1, 64]");
  return true;
}

cv::Mat TvRegularizer::edgeWeights(const cv::Mat& gray) const {
  cv::Mat mag = common::gradientMagnitude(gray);
  if (config_.edge_beta != 1.0) cv::pow(mag, config_.edge_beta, mag);
  mag *= -config_.edge_alpha;
  cv::Mat g;
  cv::exp(mag, g);
  return g;
}

namespace {

// The smallest squared dual norm divided by (a normal float; below it q is 0 in effect).
constexpr float kMinNormSq = std::numeric_limits<float>::min();
// Bands of fewer rows than this are not worth a thread.
constexpr int kMinBandRows = 16;

// A reusable barrier for the band threads of one regularize() call.
class Barrier {
 public:
  explicit Barrier(int n) : n_(n) {}
  void wait() {
    std::unique_lock<std::mutex> lock(mutex_);
    const long gen = generation_;
    if (++waiting_ == n_) {
      waiting_ = 0;
      ++generation_;
      cv_.notify_all();
      return;
    }
    cv_.wait(lock, [&] { return generation_ != gen; });
  }

 private:
  const int n_;
  int waiting_ = 0;
  long generation_ = 0;
  std::mutex mutex_;
  std::condition_variable cv_;
};

struct TvStep {
  float sigma, tau, inv_huber;
};

// Dual ascent of row y: p <- proj_{|p| <= g}((p + sigma grad u_bar) / (1 + sigma eps)).
// scratch: 2 * cols floats.
void dualStep(const TvStep& s, int y, const cv::Mat& u_bar, const cv::Mat& g, cv::Mat* px,
              cv::Mat* py, float* scratch) {
  const int rows = u_bar.rows, cols = u_bar.cols;
  float* gx = scratch;
  float* gy = scratch + cols;
  const float* ub = u_bar.ptr<float>(y);
  const float* gg = g.ptr<float>(y);
  float* pxr = px->ptr<float>(y);
  float* pyr = py->ptr<float>(y);
  for (int x = 0; x + 1 < cols; ++x) gx[x] = ub[x + 1] - ub[x];
  gx[cols - 1] = 0.f;
  if (y + 1 < rows) {
    const float* ub_down = u_bar.ptr<float>(y + 1);
    for (int x = 0; x < cols; ++x) gy[x] = ub_down[x] - ub[x];
  } else {
    for (int x = 0; x < cols; ++x) gy[x] = 0.f;
  }
  for (int x = 0; x < cols; ++x) {
    const float qx = (pxr[x] + s.sigma * gx[x]) * s.inv_huber;
    const float qy = (pyr[x] + s.sigma * gy[x]) * s.inv_huber;
    const float n2 = qx * qx + qy * qy;
    // min(1, g / |q|) is 1 where |q| <= g, g / |q| where |q| > g: the projection, without
    // a branch (vectorisable). n2 is kept off 0 (where q = 0 and the scale is irrelevant).
    const float n2_safe = n2 > kMinNormSq ? n2 : kMinNormSq;
    const float shrink = gg[x] / std::sqrt(n2_safe);
    const float scale = shrink < 1.f ? shrink : 1.f;
    pxr[x] = qx * scale;
    pyr[x] = qy * scale;
  }
}

// Primal descent of row y: u <- (u + tau div p + tau lw f) / (1 + tau lw), then the
// over-relaxation u_bar = 2 u_new - u_old. div p = p_x(x) - p_x(x-1) + p_y(y) - p_y(y-1),
// with p(-1) = 0 and p(last) = 0 (the negative adjoint of the forward-difference gradient).
// scratch: cols floats (past the dual step's).
void primalStep(const TvStep& s, int y, const cv::Mat& px, const cv::Mat& py, const cv::Mat& tlf,
                const cv::Mat& inv_den, cv::Mat* u, cv::Mat* u_bar, float* scratch) {
  const int rows = u->rows, cols = u->cols;
  float* div = scratch + 2 * cols;
  const float* pxr = px.ptr<float>(y);
  const float* pyr = py.ptr<float>(y);
  const float* pyr_up = y > 0 ? py.ptr<float>(y - 1) : nullptr;
  const float* tr = tlf.ptr<float>(y);
  const float* ir = inv_den.ptr<float>(y);
  float* ur = u->ptr<float>(y);
  float* ubr = u_bar->ptr<float>(y);
  div[0] = pxr[0];
  for (int x = 1; x + 1 < cols; ++x) div[x] = pxr[x] - pxr[x - 1];
  div[cols - 1] = -pxr[cols - 2];
  if (y + 1 < rows) {
    for (int x = 0; x < cols; ++x) div[x] += pyr[x];
  }
  if (pyr_up != nullptr) {
    for (int x = 0; x < cols; ++x) div[x] -= pyr_up[x];
  }
  for (int x = 0; x < cols; ++x) {
    const float u_old = ur[x];
    const float u_new = (u_old + s.tau * div[x] + tr[x]) * ir[x];
    ur[x] = u_new;
    ubr[x] = 2.f * u_new - u_old;
  }
}

}  // namespace

cv::Mat TvRegularizer::regularize(const cv::Mat& f, const cv::Mat& w, const cv::Mat& g_in) const {
  return regularize(f, w, g_in, cv::Rect(0, 0, f.cols, f.rows));
}

cv::Mat TvRegularizer::regularize(const cv::Mat& f, const cv::Mat& w, const cv::Mat& g_in,
                                  const cv::Rect& needed) const {
  CV_Assert(f.type() == CV_32F && w.type() == CV_32F && w.size() == f.size());
  const int rows = f.rows, cols = f.cols;
  cv::Mat g = g_in.empty() ? cv::Mat(f.size(), CV_32F, cv::Scalar(1.f)) : g_in;
  CV_Assert(g.type() == CV_32F && g.size() == f.size());
  // Start from the data where there is data, from the mean of the data elsewhere.
  double sum = 0.0;
  int n = 0;
  for (int y = 0; y < rows; ++y) {
    for (int x = 0; x < cols; ++x) {
      if (w.at<float>(y, x) > 0.f) {
        sum += f.at<float>(y, x);
        ++n;
      }
    }
  }
  const float fill = n > 0 ? static_cast<float>(sum / n) : 0.f;
  cv::Mat u(f.size(), CV_32F), fd(f.size(), CV_32F), lw(f.size(), CV_32F);
  const float lambda = static_cast<float>(config_.lambda);
  for (int y = 0; y < rows; ++y) {
    for (int x = 0; x < cols; ++x) {
      const bool has = w.at<float>(y, x) > 0.f;
      u.at<float>(y, x) = has ? f.at<float>(y, x) : fill;
      fd.at<float>(y, x) = has ? f.at<float>(y, x) : 0.f;
      lw.at<float>(y, x) = has ? lambda * w.at<float>(y, x) : 0.f;
    }
  }
  cv::Mat u_bar = u.clone();
  cv::Mat px(f.size(), CV_32F, cv::Scalar(0.f)), py(f.size(), CV_32F, cv::Scalar(0.f));
  // Step sizes with tau * sigma * L^2 <= 1, L^2 = 8 for the forward-difference gradient.
  const float sigma = 0.5f, tau = 0.25f;
  const float eps = static_cast<float>(config_.huber_eps);
  const float huber_div = 1.f + sigma * eps;
  const float inv_huber = 1.f / huber_div;
  // One fused pass per iteration: the dual step of row y needs u_bar of rows y and y+1
  // before this iteration's primal step touches them, the primal step of row y needs p of
  // rows y-1 and y after this iteration's dual step: so dual(y) then primal(y), row by row,
  // is exactly the usual two-pass iteration, with the rows still in cache.
  // Constant per pixel over the iterations: tau * lw * f and 1 / (1 + tau * lw).
  cv::Mat tlf(f.size(), CV_32F), inv_den(f.size(), CV_32F);
  for (int y = 0; y < rows; ++y) {
    for (int x = 0; x < cols; ++x) {
      const float l = lw.at<float>(y, x);
      tlf.at<float>(y, x) = tau * l * fd.at<float>(y, x);
      inv_den.at<float>(y, x) = 1.f / (1.f + tau * l);
    }
  }
  // The region the iterations need: `needed` grown by the distance information travels.
  const cv::Rect image(0, 0, f.cols, f.rows);
  const cv::Rect need = needed & image;
  if (need.empty()) return u;
  const int margin = config_.iterations + 1;
  const cv::Rect work = cv::Rect(need.x - margin, need.y - margin, need.width + 2 * margin,
                                 need.height + 2 * margin) &
                        image;
  cv::Mat u_w = u(work), u_bar_w = u_bar(work), g_w = g(work), px_w = px(work), py_w = py(work);
  cv::Mat tlf_w = tlf(work), inv_den_w = inv_den(work);
  const int work_rows = work.height, work_cols = work.width;
  // Rows split into one band per thread. The fused row order needs, at the first row m of
  // a band, this iteration's p of row m - 1 (the band above) before its primal step, and the
  // band above needs the previous iteration's u_bar of row m for its last dual step: so the
  // primal step of each band's first row waits for the first barrier, and the next
  // iteration for the second. The result is the serial iteration's, bit for bit.
  const int n_bands = std::max(1, std::min(config_.num_threads, work_rows / kMinBandRows));
  std::vector<int> band_begin(n_bands + 1);
  for (int t = 0; t <= n_bands; ++t)
    band_begin[t] = static_cast<int>(static_cast<long>(work_rows) * t / n_bands);
  const TvStep step{sigma, tau, inv_huber};
  Barrier barrier(n_bands);
  common::runOnThreads(n_bands, [&](int t) {
    std::vector<float> scratch(3 * work_cols);
    const int b = band_begin[t], e = band_begin[t + 1];
    for (int it = 0; it < config_.iterations; ++it) {
      for (int y = b; y < e; ++y) {
        dualStep(step, y, u_bar_w, g_w, &px_w, &py_w, scratch.data());
        if (y > b || t == 0)
          primalStep(step, y, px_w, py_w, tlf_w, inv_den_w, &u_w, &u_bar_w, scratch.data());
      }
      if (n_bands > 1) {
        barrier.wait();
        if (t > 0)
          primalStep(step, b, px_w, py_w, tlf_w, inv_den_w, &u_w, &u_bar_w, scratch.data());
        barrier.wait();
      }
    }
  });
  return u;
}

double TvRegularizer::energy(const cv::Mat& u, const cv::Mat& f, const cv::Mat& w,
                             const cv::Mat& g) const {
  const double eps = config_.huber_eps;
  double e = 0.0;
  for (int y = 0; y < u.rows; ++y) {
    for (int x = 0; x < u.cols; ++x) {
      const double gx = x + 1 < u.cols ? u.at<float>(y, x + 1) - u.at<float>(y, x) : 0.0;
      const double gy = y + 1 < u.rows ? u.at<float>(y + 1, x) - u.at<float>(y, x) : 0.0;
      const double n = std::sqrt(gx * gx + gy * gy);
      const double huber = n <= eps ? n * n / (2.0 * eps) : n - eps / 2.0;
      e += (g.empty() ? 1.0 : g.at<float>(y, x)) * huber;
      const float wv = w.at<float>(y, x);
      if (wv > 0.f) {
        const double d = u.at<float>(y, x) - f.at<float>(y, x);
        e += 0.5 * config_.lambda * wv * d * d;
      }
    }
  }
  return e;
}

}  // namespace depth
}  // namespace active_mvs
