#include "active_mvs/surfel/surfel_map.h"

#include <algorithm>
#include <cassert>
#include <chrono>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "active_mvs/common/parallel_for.h"
#include "active_mvs/common/validation.h"

namespace active_mvs {
namespace surfel {

namespace {

bool checkImage(const cv::Mat& m, int type, const common::PinholeCamera& cam, const char* name,
                std::string* why) {
  std::ostringstream os;
  if (m.empty()) {
    os << name << " is empty";
  } else if (m.type() != type) {
    os << name << " has the wrong type (" << m.type() << ", expected " << type << ")";
  } else if (m.cols != cam.width() || m.rows != cam.height()) {
    os << name << " is " << m.cols << "x" << m.rows << ", the camera " << cam.width() << "x"
       << cam.height();
  } else {
    return true;
  }
  *why = os.str();
  return false;
}

// Depth of pixel (x, y) if finite and within rel of d0, else NaN.
inline float neighbourDepth(const cv::Mat& depth, int x, int y, float d0, float rel) {
  if (x < 0 || y < 0 || x >= depth.cols || y >= depth.rows) return NAN;
  const float d = depth.at<float>(y, x);
  if (!std::isfinite(d) || std::abs(d - d0) > rel * d0) return NAN;
  return d;
}

// fuse()'s first stage: the frame's camera, images (sizes, types) and pose. False with *why
// naming the problem.
bool checkFrame(const DepthFrame& frame, std::string* why) {
  const common::PinholeCamera& cam = frame.camera;
  std::string cam_why;
  if (!cam.isValid(&cam_why)) {
    *why = "invalid camera: " + cam_why;
    return false;
  }
  if (!checkImage(frame.depth_m, CV_32FC1, cam, "depth", why) ||
      !checkImage(frame.variance_m2, CV_32FC1, cam, "variance", why) ||
      !checkImage(frame.flags, CV_8UC1, cam, "flags", why)) {
    return false;
  }
  if (!frame.image.empty() &&
      !checkImage(frame.image, frame.image.channels() == 3 ? CV_8UC3 : CV_8UC1, cam, "image",
                  why)) {
    return false;
  }
  if (!common::isValidTransform(frame.T_W_C, 1e-4)) {
    *why = "the pose T_W_C is not a finite rigid transform";
    return false;
  }
  return true;
}

// Horizontal box sums over 2r+1 px of the depths in [dmin, dmax] (*hsum) and their count
// (*hcnt), per row of depth (CV_32FC1), on nt threads: running sums over the zero-padded row.
void rowBoxSums(const cv::Mat& depth, int r, float dmin, float dmax, int nt, cv::Mat* hsum,
                cv::Mat* hcnt) {
  const int W = depth.cols, H = depth.rows;
  hsum->create(H, W, CV_32F);
  hcnt->create(H, W, CV_32F);
  common::parallelForRanges(H, nt, 16, [&](std::size_t yb, std::size_t ye, int) {
    std::vector<double> vd(W + 2 * r + 1, 0.0);  // double: long rows of large depths
    std::vector<float> vc(W + 2 * r + 1, 0.f);
    for (std::size_t y = yb; y < ye; ++y) {
      const float* dr = depth.ptr<float>(y);
      // Prefix sums over the row (zero padded by r on both sides).
      double sd = 0.0;
      float sc = 0.f;
      for (int x = 0; x < W + 2 * r; ++x) {
        const int xi = x - r;
        const float d = xi >= 0 && xi < W ? dr[xi] : NAN;
        const bool ok = d >= dmin && d <= dmax;
        sd += ok ? d : 0.f;
        sc += ok ? 1.f : 0.f;
        vd[x + 1] = sd;
        vc[x + 1] = sc;
      }
      float* hs = hsum->ptr<float>(y);
      float* hc = hcnt->ptr<float>(y);
      for (int x = 0; x < W; ++x) {
        hs[x] = static_cast<float>(vd[x + 2 * r + 1] - vd[x]);
        hc[x] = vc[x + 2 * r + 1] - vc[x];
      }
    }
  });
}

// The box mean of rowBoxSums' output: the sums of 2r+1 rows (clipped at the image border)
// divided by their count, NaN where the box holds no valid depth; on nt threads.
void columnBoxMean(const cv::Mat& hsum, const cv::Mat& hcnt, int r, int nt, cv::Mat* mean) {
  const int W = hsum.cols, H = hsum.rows;
  mean->create(H, W, CV_32F);
  common::parallelForRanges(H, nt, 16, [&](std::size_t yb, std::size_t ye, int) {
    std::vector<float> sd(W), sc(W);
    for (std::size_t y = yb; y < ye; ++y) {
      std::fill(sd.begin(), sd.end(), 0.f);
      std::fill(sc.begin(), sc.end(), 0.f);
      const int y0 = std::max(0, static_cast<int>(y) - r);
      const int y1 = std::min(H - 1, static_cast<int>(y) + r);
      for (int yy = y0; yy <= y1; ++yy) {
        const float* hs = hsum.ptr<float>(yy);
        const float* hc = hcnt.ptr<float>(yy);
        for (int x = 0; x < W; ++x) {
          sd[x] += hs[x];
          sc[x] += hc[x];
        }
      }
      float* out = mean->ptr<float>(y);
      for (int x = 0; x < W; ++x) out[x] = sc[x] > 0.f ? sd[x] / sc[x] : NAN;
    }
  });
}

// The depths a pixel's normal is taken from: the raw depth map and its box-smoothed copy
// (or the raw one again), with the intrinsics (px) and the continuity limit (relative).
struct NormalSampler {
  const cv::Mat& depth;
  const cv::Mat& normal_depth;
  float fx, fy, cx, cy, rel;

  // Camera-frame point of pixel (px, py) at depth dd.
  Eigen::Vector3f point(int px, int py, float dd) const {
    return Eigen::Vector3f((px - cx) / fx * dd, (py - cy) / fy * dd, dd);
  }
  // The smoothed depth at (px, py) if both it and the raw depth there are within rel of the
  // centre's depth d, else NaN.
  float smooth(int px, int py, float d) const {
    if (std::isnan(neighbourDepth(depth, px, py, d, rel))) return NAN;
    const float mean = normal_depth.at<float>(py, px);
    return std::abs(mean - d) <= rel * d ? mean : NAN;
  }
  // The depth-gradient vector at (x, y) along (dx, dy) (one of them 0): a central difference
  // where both neighbours are continuous, else one-sided from pc (the centre's smoothed
  // point); false where neither is.
  bool gradient(int x, int y, int dx, int dy, float d, const Eigen::Vector3f& pc,
                Eigen::Vector3f* g) const {
    const float lo = smooth(x - dx, y - dy, d);
    const float hi = smooth(x + dx, y + dy, d);
    if (!std::isnan(lo) && !std::isnan(hi)) {
      *g = point(x + dx, y + dy, hi) - point(x - dx, y - dy, lo);
    } else if (!std::isnan(hi)) {
      *g = point(x + dx, y + dy, hi) - pc;
    } else if (!std::isnan(lo)) {
      *g = pc - point(x - dx, y - dy, lo);
    } else {
      return false;
    }
    return true;
  }
  // The unit normal (camera frame, not yet oriented) at pixel (x, y) of raw depth d: the cross
  // product of the depth-gradient vectors k px apart on the smoothed depth. False where a
  // neighbour is missing or discontinuous.
  bool normal(int x, int y, float d, int k, Eigen::Vector3f* n_C) const {
    const float dc = smooth(x, y, d);
    if (std::isnan(dc)) return false;
    const Eigen::Vector3f pc = point(x, y, dc);
    Eigen::Vector3f gxv, gyv;
    if (!gradient(x, y, k, 0, d, pc, &gxv) || !gradient(x, y, 0, k, d, pc, &gyv)) return false;
    Eigen::Vector3f n = gxv.cross(gyv);
    const float nn = n.norm();
    if (!(nn > 0.f)) return false;
    n /= nn;
    *n_C = n;
    return true;
  }
};

// Turns the unit normal *n_C towards the camera that sees it at p_C; returns the cosine of
// the viewing angle.
float faceCamera(const Eigen::Vector3f& p_C, Eigen::Vector3f* n_C) {
  const float cosv = n_C->dot(p_C.normalized());
  if (cosv > 0.f) {
    *n_C = -*n_C;
    return cosv;
  }
  return -cosv;
}

// ElasticFusion's radius (Whelan et al. 2016) of a measurement at depth d_m: the pixel
// footprint sqrt(2) d / f, times the stride (a measurement stands for stride^2 pixels), over
// the cosine of the viewing angle (clamped at min_cos).
float surfelRadius(int stride_px, float d_m, float f_px, float cos_view, double min_cos) {
  return stride_px * d_m / f_px * static_cast<float>(M_SQRT2) /
         std::max(cos_view, static_cast<float>(min_cos));
}

// The colour of pixel (x, y) of a CV_8UC3 (RGB order) or CV_8UC1 image (r = g = b).
std::array<std::uint8_t, 3> pixelColour(const cv::Mat& image, int x, int y) {
  if (image.channels() == 3) {
    const cv::Vec3b v = image.at<cv::Vec3b>(y, x);
    return {{v[0], v[1], v[2]}};
  }
  const std::uint8_t g = image.at<std::uint8_t>(y, x);
  return {{g, g, g}};
}

double msBetween(std::chrono::steady_clock::time_point a, std::chrono::steady_clock::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}

}  // namespace

constexpr std::size_t SurfelMap::kMinParallel;

SurfelMap::Candidate SurfelMap::noCandidate() {
  Candidate c;
  c.p_C.setZero();
  c.n_C.setZero();
  c.radius_m = 0.f;
  c.score = std::numeric_limits<float>::infinity();
  c.index = -1;
  return c;
}

bool SurfelMap::Config::isValid(std::string* why) const {
  if (!(sigma_max_m > 0.0) || !std::isfinite(sigma_max_m))
    return common::invalid(why, "sigma_max_m must be > 0");
  if (!(theta_var_m2 >= 0.0) || !std::isfinite(theta_var_m2))
    return common::invalid(why, "theta_var_m2 must be >= 0");
  if (stride_px < 1) return common::invalid(why, "stride_px must be >= 1");
  if (normal_step_px < 1) return common::invalid(why, "normal_step_px must be >= 1");
  if (normal_smooth_px < 0 || normal_smooth_px > 32)
    return common::invalid(why, "normal_smooth_px must be in [0, 32]");
  if (!(max_depth_jump_rel > 0.0)) return common::invalid(why, "max_depth_jump_rel must be > 0");
  if (!(min_depth_m > 0.0) || !(max_depth_m > min_depth_m) || !std::isfinite(max_depth_m))
    return common::invalid(why, "need 0 < min_depth_m < max_depth_m < inf");
  if (!(max_incidence_rad > 0.0 && max_incidence_rad < M_PI / 2))
    return common::invalid(why, "max_incidence_rad must be in (0, pi/2)");
  if (!(min_radius_cos > 0.0 && min_radius_cos <= 1.0))
    return common::invalid(why, "min_radius_cos must be in (0, 1]");
  if (!(fuse_depth_rel >= 0.0) || !(fuse_depth_min_m >= 0.0) ||
      !(fuse_depth_rel > 0.0 || fuse_depth_min_m > 0.0))
    return common::invalid(why,
                           "fuse_depth_rel and fuse_depth_min_m must be >= 0, one of them > 0");
  if (!(fuse_normal_rad > 0.0 && fuse_normal_rad <= M_PI))
    return common::invalid(why, "fuse_normal_rad must be in (0, pi]");
  if (!(max_weight > 0.0) || !std::isfinite(max_weight))
    return common::invalid(why, "max_weight must be > 0");
  if (inactive_frames < 0) return common::invalid(why, "inactive_frames must be >= 0");
  if (!(min_weight >= 0.0) || !std::isfinite(min_weight))
    return common::invalid(why, "min_weight must be >= 0");
  if (max_surfels < 1 || max_surfels > (std::size_t{1} << 31))
    return common::invalid(why, "max_surfels must be in [1, 2^31]");
  if (num_threads < 1 || num_threads > 64)
    return common::invalid(why, "num_threads must be in [1, 64]");
  return true;
}

SurfelMap::SurfelMap() : SurfelMap(Config()) {}

SurfelMap::SurfelMap(const Config& config) : config_(config) {
  std::string why;
  if (!config_.isValid(&why)) throw std::invalid_argument("SurfelMap::Config: " + why);
  reserveStorage();
}

double SurfelMap::pixelWeight(std::uint8_t flags, float variance_m2, double sigma_max_m,
                              double theta_var_m2) {
  if (!(flags & kFlagConverged) && (flags & kFlagInterpolated)) {
    return sigma_max_m - std::sqrt(theta_var_m2);
  }
  // Converged (or unflagged): the filter's variance.
  if (!std::isfinite(variance_m2) || variance_m2 < 0.f) return NAN;
  return sigma_max_m - std::sqrt(static_cast<double>(variance_m2));
}

bool SurfelMap::isInactive(const Surfel& s) const {
  if (frame_ == 0) return false;
  return static_cast<int64_t>(frame_ - 1) - static_cast<int64_t>(s.last_fused_frame) >
         config_.inactive_frames;
}

std::vector<Surfel> SurfelMap::surfels() const {
  std::vector<Surfel> out;
  out.reserve(live_);
  forEach([&out](const Surfel& s) { out.push_back(s); });
  return out;
}

bool SurfelMap::keyframePose(std::uint32_t id, common::Transform* T_W_C) const {
  const auto it = keyframe_slot_.find(id);
  if (it == keyframe_slot_.end()) return false;
  *T_W_C = keyframes_[it->second].T_W_C;
  return true;
}

void SurfelMap::clear() {
  storage_.clear();
  alive_.clear();
  anchor_slot_.clear();
  claim_.clear();
  keyframes_.clear();
  keyframe_slot_.clear();
  chunks_.clear();
  live_ = 0;
  frame_ = 0;
  reserveStorage();
}

void SurfelMap::reserveStorage() {
  // Address space only (pages are touched when used): no reallocation spikes while growing.
  const std::size_t n = std::min<std::size_t>(config_.max_surfels, kMaxReserve);
  storage_.reserve(n);
  alive_.reserve(n);
  anchor_slot_.reserve(n);
  claim_.reserve(n);
}

void SurfelMap::kill(std::size_t i) {
  if (!alive_[i]) return;
  alive_[i] = 0;
  --live_;
}

void SurfelMap::addSurfel(const Surfel& s, std::uint32_t anchor_slot) {
  // Appended (never into a dead slot): a chunk holds surfels made close in time, hence close
  // in space, and its box stays tight for culling. compact() reclaims the dead slots.
  const std::size_t i = storage_.size();
  storage_.push_back(s);
  alive_.push_back(1);
  anchor_slot_.push_back(anchor_slot);
  claim_.push_back(-1);
  const std::size_t k = i / kChunk;
  if (chunks_.size() <= k) chunks_.resize(k + 1);
  chunks_[k].box.extend(s.p_W);
  if (s.weight < config_.min_weight) {
    chunks_[k].min_light_frame = std::min(chunks_[k].min_light_frame, s.last_fused_frame);
  }
  ++live_;
}

void SurfelMap::compact() {
  std::size_t w = 0;
  for (std::size_t i = 0; i < storage_.size(); ++i) {
    if (!alive_[i]) continue;
    if (w != i) {
      storage_[w] = storage_[i];
      anchor_slot_[w] = anchor_slot_[i];
    }
    ++w;
  }
  storage_.resize(w);
  anchor_slot_.resize(w);
  alive_.assign(w, 1);
  claim_.assign(w, -1);
  chunks_.assign((w + kChunk - 1) / kChunk, Chunk());
  const float min_w = config_.min_weight;
  common::parallelFor(chunks_.size(), config_.num_threads, [&](std::size_t k, int) {
    Chunk& ch = chunks_[k];
    const std::size_t b = k * kChunk, e = std::min(w, b + kChunk);
    for (std::size_t i = b; i < e; ++i) {
      ch.box.extend(storage_[i].p_W);
      if (storage_[i].weight < min_w) {
        ch.min_light_frame = std::min(ch.min_light_frame, storage_[i].last_fused_frame);
      }
    }
  });
}

std::size_t SurfelMap::evictForRoom(std::size_t needed, std::uint32_t f_now) {
  // Surfels inactive after this frame (not fused now), lowest weight first (docs/surfel.md:
  // memory cap).
  std::vector<std::pair<float, std::size_t>> inactive;
  for (std::size_t i = 0; i < storage_.size(); ++i) {
    const Surfel& s = storage_[i];
    if (alive_[i] && s.last_fused_frame != f_now &&
        static_cast<int64_t>(f_now) - static_cast<int64_t>(s.last_fused_frame) >
            config_.inactive_frames) {
      inactive.emplace_back(s.weight, i);
    }
  }
  const std::size_t k = std::min(needed, inactive.size());
  if (k == 0) return 0;
  std::nth_element(inactive.begin(), inactive.begin() + (k - 1), inactive.end());
  for (std::size_t j = 0; j < k; ++j) kill(inactive[j].second);
  return k;
}

std::uint32_t SurfelMap::anchorSlot(std::uint32_t id, const common::Transform& T_W_C) {
  const auto it = keyframe_slot_.find(id);
  if (it != keyframe_slot_.end()) {
    const std::uint32_t slot = it->second;
    const common::Transform& T_old = keyframes_[slot].T_W_C;
    // A depth map of a known keyframe with another pose: a pose update of that keyframe.
    if (!T_old.matrix().isApprox(T_W_C.matrix(), 1e-9)) {
      std::vector<std::uint8_t> changed(keyframes_.size(), 0);
      std::vector<common::Transform> delta(keyframes_.size(), common::Transform::Identity());
      changed[slot] = 1;
      delta[slot] = T_W_C * T_old.inverse(Eigen::Isometry);
      moveAnchored(changed, delta);
      keyframes_[slot].T_W_C = T_W_C;
    }
    return slot;
  }
  const std::uint32_t slot = static_cast<std::uint32_t>(keyframes_.size());
  keyframes_.push_back({id, T_W_C});
  keyframe_slot_.emplace(id, slot);
  return slot;
}

std::size_t SurfelMap::moveAnchored(const std::vector<std::uint8_t>& changed,
                                    const std::vector<common::Transform>& delta) {
  std::vector<Eigen::Matrix3f> R(delta.size());
  std::vector<Eigen::Vector3f> t(delta.size());
  for (std::size_t k = 0; k < delta.size(); ++k) {
    R[k] = delta[k].linear().cast<float>();
    t[k] = delta[k].translation().cast<float>();
  }
  std::vector<std::size_t> moved(config_.num_threads, 0);
  common::parallelForRanges(storage_.size(), config_.num_threads, kMinParallel,
                            [&](std::size_t b, std::size_t e, int thread) {
                              for (std::size_t i = b; i < e; ++i) {
                                if (!alive_[i]) continue;
                                const std::uint32_t k = anchor_slot_[i];
                                if (!changed[k]) continue;
                                Surfel& s = storage_[i];
                                s.p_W = R[k] * s.p_W + t[k];
                                s.n_W = (R[k] * s.n_W).normalized();
                                ++moved[thread];
                              }
                            });
  std::size_t n = 0;
  for (std::size_t m : moved) n += m;
  if (n > 0) {
    common::parallelFor(chunks_.size(), config_.num_threads, [&](std::size_t k, int) {
      Eigen::AlignedBox3f box;
      const std::size_t b = k * kChunk, e = std::min(storage_.size(), b + kChunk);
      for (std::size_t i = b; i < e; ++i) {
        if (alive_[i]) box.extend(storage_[i].p_W);
      }
      chunks_[k].box = box;
    });
  }
  return n;
}

std::size_t SurfelMap::updatePoses(const std::vector<std::uint32_t>& ids,
                                   const std::vector<common::Transform>& T_W_C) {
  std::vector<std::uint8_t> changed(keyframes_.size(), 0);
  std::vector<common::Transform> delta(keyframes_.size(), common::Transform::Identity());
  bool any = false;
  const std::size_t n = std::min(ids.size(), T_W_C.size());
  for (std::size_t i = 0; i < n; ++i) {
    const auto it = keyframe_slot_.find(ids[i]);
    if (it == keyframe_slot_.end() || !common::isValidTransform(T_W_C[i], 1e-4)) continue;
    const std::uint32_t slot = it->second;
    const common::Transform& T_old = keyframes_[slot].T_W_C;
    if (T_old.matrix().isApprox(T_W_C[i].matrix(), 1e-12)) continue;
    delta[slot] = T_W_C[i] * T_old.inverse(Eigen::Isometry);
    changed[slot] = 1;
    keyframes_[slot].T_W_C = T_W_C[i];
    any = true;
  }
  if (!any) return 0;
  return moveAnchored(changed, delta);
}

/// The constants of one depth map that fuse()'s stages share: the stride grid, the intrinsics
/// (as float), the pose both ways, and the view frustum (depth range, and the half-spaces
/// through the camera centre bounding the image) for culling chunks.
struct SurfelMap::FrameView {
  FrameView(const DepthFrame& frame, const Config& c)
      : stride(c.stride_px),
        width(frame.camera.width()),
        height(frame.camera.height()),
        gw((width + stride - 1) / stride),
        gh((height + stride - 1) / stride),
        cells(static_cast<std::size_t>(gw) * gh),
        fx(frame.camera.fx()),
        fy(frame.camera.fy()),
        cx(frame.camera.cx()),
        cy(frame.camera.cy()),
        f_mean(0.5f * (fx + fy)),
        inv_stride(1.f / stride),
        zmin(c.min_depth_m),
        zmax(c.max_depth_m),
        ax_min((-0.5f - cx) / fx),
        ax_max((width - 0.5f - cx) / fx),
        ay_min((-0.5f - cy) / fy),
        ay_max((height - 0.5f - cy) / fy) {
    const common::Transform T_C_W = frame.T_W_C.inverse(Eigen::Isometry);
    R_C_W = T_C_W.linear().cast<float>();
    t_C_W = T_C_W.translation().cast<float>();
    R_W_C = frame.T_W_C.linear().cast<float>();
    t_W_C = frame.T_W_C.translation().cast<float>();
  }

  /// False only if the box lies wholly outside one of the frustum's six half-spaces.
  bool sees(const Eigen::AlignedBox3f& box_W) const {
    int out_near = 0, out_far = 0, out_l = 0, out_r = 0, out_t = 0, out_b = 0;
    for (int corner = 0; corner < 8; ++corner) {
      const Eigen::Vector3f q =
          R_C_W * box_W.corner(static_cast<Eigen::AlignedBox3f::CornerType>(corner)) + t_C_W;
      out_near += q.z() <= zmin;
      out_far += q.z() >= zmax;
      out_l += q.x() < ax_min * q.z();
      out_r += q.x() > ax_max * q.z();
      out_t += q.y() < ay_min * q.z();
      out_b += q.y() > ay_max * q.z();
    }
    return out_near < 8 && out_far < 8 && out_l < 8 && out_r < 8 && out_t < 8 && out_b < 8;
  }

  int stride, width, height;  ///< px
  int gw, gh;                 ///< grid cells per row, grid rows
  std::size_t cells;
  float fx, fy, cx, cy, f_mean;  ///< px
  float inv_stride;
  float zmin, zmax;                      ///< config's depth range, m
  float ax_min, ax_max, ay_min, ay_max;  ///< x / z and y / z at the image's outer edges
  Eigen::Matrix3f R_C_W, R_W_C;
  Eigen::Vector3f t_C_W, t_W_C;
};

FuseStats SurfelMap::fuse(const DepthFrame& frame, std::string* why) {
  const auto t0 = std::chrono::steady_clock::now();
  FuseStats stats;
  std::string dummy;
  if (!checkFrame(frame, why != nullptr ? why : &dummy)) return stats;  // changes nothing
  const FrameView view(frame, config_);
  // The keyframe's slot first: a known keyframe with a new pose moves its surfels now.
  const std::uint32_t slot = anchorSlot(frame.keyframe_id, frame.T_W_C);
  measure(frame, view, &stats);  // 1. meas_
  const auto t1 = std::chrono::steady_clock::now();
  const std::vector<std::vector<std::size_t>> doomed = projectSurfels(view);  // 2. cand_[0]
  const auto t2 = std::chrono::steady_clock::now();
  associate(view);  // 3. assoc_
  const auto t3 = std::chrono::steady_clock::now();
  collectObservations(view.cells, &stats);                    // 4. obs_
  stats.fused_surfels = fuseObservations(frame, view, slot);  // 5.
  stats.removed = removeDoomed(doomed);                       // 6., after 5: the fused ones stay
  createSurfels(frame, view, slot, &stats);                   // 7.
  ++frame_;
  stats.accepted = true;
  const auto t4 = std::chrono::steady_clock::now();
  stats.measure_ms = msBetween(t0, t1);
  stats.project_ms = msBetween(t1, t2);
  stats.associate_ms = msBetween(t2, t3);
  stats.update_ms = msBetween(t3, t4);
  stats.total_ms = msBetween(t0, t4);
  return stats;
}

const cv::Mat& SurfelMap::normalDepth(const cv::Mat& depth_m) {
  const int r = config_.normal_smooth_px;
  if (r <= 0) return depth_m;
  const float dmin = config_.min_depth_m, dmax = config_.max_depth_m;
  rowBoxSums(depth_m, r, dmin, dmax, config_.num_threads, &valid_depth_, &valid_);
  columnBoxMean(valid_depth_, valid_, r, config_.num_threads, &smoothed_);
  return smoothed_;
}

void SurfelMap::measure(const DepthFrame& frame, const FrameView& view, FuseStats* stats) {
  meas_.assign(view.cells, Measurement());
  const cv::Mat& normal_depth = normalDepth(frame.depth_m);
  std::vector<FuseStats> per_thread(config_.num_threads);
  common::parallelForRanges(
      view.gh, config_.num_threads, 16, [&](std::size_t yb, std::size_t ye, int thread) {
        for (std::size_t gy = yb; gy < ye; ++gy) {
          measureRow(frame, normal_depth, view, static_cast<int>(gy), &per_thread[thread]);
        }
      });
  for (const FuseStats& st : per_thread) {
    stats->measurements += st.measurements;
    stats->skipped_range += st.skipped_range;
    stats->skipped_variance += st.skipped_variance;
    stats->skipped_weight += st.skipped_weight;
    stats->skipped_normal += st.skipped_normal;
    stats->skipped_grazing += st.skipped_grazing;
  }
}

void SurfelMap::measureRow(const DepthFrame& frame, const cv::Mat& normal_depth,
                           const FrameView& view, int gy, FuseStats* st) {
  assert(meas_.size() == view.cells && gy >= 0 && gy < view.gh);
  const Config& c = config_;
  const int s = view.stride;
  const float rel = c.max_depth_jump_rel;
  const NormalSampler sampler{frame.depth_m, normal_depth, view.fx, view.fy, view.cx, view.cy, rel};
  const float cos_incidence = std::cos(c.max_incidence_rad);
  const int y = std::min(gy * s + s / 2, view.height - 1);
  const float* drow = frame.depth_m.ptr<float>(y);
  const float* vrow = frame.variance_m2.ptr<float>(y);
  const std::uint8_t* frow = frame.flags.ptr<std::uint8_t>(y);
  for (int gx = 0; gx < view.gw; ++gx) {
    const int x = std::min(gx * s + s / 2, view.width - 1);
    const float d = drow[x];
    if (std::isnan(d)) continue;
    if (!(d >= c.min_depth_m && d <= c.max_depth_m)) {
      ++st->skipped_range;
      continue;
    }
    const double w = pixelWeight(frow[x], vrow[x], c.sigma_max_m, c.theta_var_m2);
    if (std::isnan(w)) {
      ++st->skipped_variance;
      continue;
    }
    if (w <= 0.0) {
      ++st->skipped_weight;
      continue;
    }
    Eigen::Vector3f n;
    if (!sampler.normal(x, y, d, c.normal_step_px, &n)) {
      ++st->skipped_normal;
      continue;
    }
    const Eigen::Vector3f p = sampler.point(x, y, d);
    const float cosv = faceCamera(p, &n);
    if (cosv < cos_incidence) {
      ++st->skipped_grazing;
      continue;
    }
    Measurement& m = meas_[static_cast<std::size_t>(gy) * view.gw + gx];
    m.p_C = p;
    m.n_C = n;
    m.weight = static_cast<float>(w);
    m.radius_m = surfelRadius(s, d, view.f_mean, cosv, c.min_radius_cos);
    if (!frame.image.empty()) m.rgb = pixelColour(frame.image, x, y);
    ++st->measurements;
  }
}

std::vector<std::vector<std::size_t>> SurfelMap::projectSurfels(const FrameView& view) {
  assert(meas_.size() == view.cells);  // measure() first
  const int nt = config_.num_threads;
  cand_.resize(nt);
  std::vector<std::vector<std::size_t>> doomed(nt);
  const bool parallel = storage_.size() >= kMinParallel;
  for (int t = 0; t < (parallel ? nt : 1); ++t) cand_[t].assign(view.cells, noCandidate());
  common::parallelFor(chunks_.size(), parallel ? nt : 1, [&](std::size_t k, int thread) {
    projectChunk(view, k, &cand_[thread], &doomed[thread]);
  });
  if (parallel) mergeCandidates(view.cells);
  return doomed;
}

void SurfelMap::projectChunk(const FrameView& view, std::size_t k, std::vector<Candidate>* cand,
                             std::vector<std::size_t>* doomed) {
  Chunk& ch = chunks_[k];
  if (ch.box.isEmpty()) return;
  const std::uint32_t f_now = frame_;
  const int64_t inactive = config_.inactive_frames;
  const bool scan_removal =
      ch.min_light_frame != kNoFrame && static_cast<int64_t>(f_now) - ch.min_light_frame > inactive;
  const bool visible = view.sees(ch.box);
  if (!visible && !scan_removal) return;
  const float min_w = config_.min_weight;
  Eigen::AlignedBox3f box;
  std::uint32_t min_light = kNoFrame;
  const std::size_t b = k * kChunk, e = std::min(storage_.size(), b + kChunk);
  for (std::size_t i = b; i < e; ++i) {
    if (!alive_[i]) continue;
    const Surfel& sf = storage_[i];
    box.extend(sf.p_W);
    if (sf.weight < min_w) {
      // Would be inactive after this frame unless fused now, and light: removal candidate.
      if (static_cast<int64_t>(f_now) - static_cast<int64_t>(sf.last_fused_frame) > inactive) {
        doomed->push_back(i);
        min_light = std::min(min_light, f_now);  // if it survives, it was fused now
      } else {
        min_light = std::min(min_light, sf.last_fused_frame);
      }
    }
    if (visible) offerCandidate(view, i, cand);
  }
  ch.box = box;  // exact again
  ch.min_light_frame = min_light;
}

inline void SurfelMap::offerCandidate(const FrameView& view, std::size_t i,
                                      std::vector<Candidate>* cand) const {
  const Surfel& sf = storage_[i];
  const Eigen::Vector3f p = view.R_C_W * sf.p_W + view.t_C_W;
  if (!(p.z() > view.zmin && p.z() < view.zmax)) return;
  const float iz = 1.f / p.z();
  const float u = view.fx * p.x() * iz + view.cx + 0.5f;
  const float v = view.fy * p.y() * iz + view.cy + 0.5f;
  if (!(u >= 0.f && v >= 0.f)) return;
  const int gx = static_cast<int>(u * view.inv_stride), gy = static_cast<int>(v * view.inv_stride);
  if (gx >= view.gw || gy >= view.gh) return;
  const Eigen::Vector3f n = view.R_C_W * sf.n_W;
  if (n.dot(p) >= 0.f) return;  // back-facing
  const std::size_t cell = static_cast<std::size_t>(gy) * view.gw + gx;
  const Measurement& m = meas_[cell];
  const float score = m.weight > 0.f ? std::abs(p.z() - m.p_C.z()) : p.z();
  Candidate& cd = (*cand)[cell];
  if (score < cd.score) {
    cd.p_C = p;
    cd.n_C = n;
    cd.radius_m = sf.radius_m;
    cd.score = score;
    cd.index = static_cast<std::int32_t>(i);
  }
}

void SurfelMap::mergeCandidates(std::size_t cells) {
  const int nt = config_.num_threads;
  std::vector<Candidate>& cand = cand_[0];
  for (int t = 1; t < nt; ++t) {
    const std::vector<Candidate>& other = cand_[t];
    common::parallelForRanges(cells, nt, kMinParallel, [&](std::size_t b, std::size_t e, int) {
      for (std::size_t j = b; j < e; ++j) {
        if (other[j].score < cand[j].score) cand[j] = other[j];
      }
    });
  }
}

void SurfelMap::associate(const FrameView& view) {
  assert(cand_.size() >= 1 && cand_[0].size() == view.cells);  // projectSurfels() first
  assoc_.assign(view.cells, -1);
  const float cos_normal = std::cos(config_.fuse_normal_rad);
  common::parallelForRanges(
      view.gh, config_.num_threads, 16, [&](std::size_t yb, std::size_t ye, int) {
        for (std::size_t gy = yb; gy < ye; ++gy) {
          for (int gx = 0; gx < view.gw; ++gx) {
            const std::size_t cell = gy * view.gw + gx;
            if (meas_[cell].weight <= 0.f) continue;
            assoc_[cell] = matchCell(view, gx, static_cast<int>(gy), cos_normal);
          }
        }
      });
}

std::int32_t SurfelMap::matchCell(const FrameView& view, int gx, int gy, float cos_normal) const {
  const std::vector<Candidate>& cand = cand_[0];
  const std::size_t cell = static_cast<std::size_t>(gy) * view.gw + gx;
  const Measurement& m = meas_[cell];
  const float gate = std::max(static_cast<float>(config_.fuse_depth_rel) * m.p_C.z(),
                              static_cast<float>(config_.fuse_depth_min_m));
  if (tangentialDistance(cand[cell], m, gate, cos_normal) >= 0.f) return cand[cell].index;
  float best = std::numeric_limits<float>::infinity();
  std::int32_t best_i = -1;
  for (int ny = std::max(0, gy - 1); ny <= std::min(view.gh - 1, gy + 1); ++ny) {
    for (int nx = std::max(0, gx - 1); nx <= std::min(view.gw - 1, gx + 1); ++nx) {
      if (ny == gy && nx == gx) continue;
      const Candidate& cd = cand[static_cast<std::size_t>(ny) * view.gw + nx];
      const float tangential = tangentialDistance(cd, m, gate, cos_normal);
      if (tangential >= 0.f && tangential < best) {
        best = tangential;
        best_i = cd.index;
      }
    }
  }
  return best_i;
}

inline float SurfelMap::tangentialDistance(const Candidate& cd, const Measurement& m, float gate,
                                           float cos_normal) {
  if (cd.index < 0) return -1.f;
  if (std::abs(cd.p_C.z() - m.p_C.z()) > gate) return -1.f;
  if (cd.n_C.dot(m.n_C) < cos_normal) return -1.f;
  const Eigen::Vector3f dp = m.p_C - cd.p_C;
  const float tangential = (dp - dp.dot(cd.n_C) * cd.n_C).norm();
  return tangential > std::max(cd.radius_m, m.radius_m) ? -1.f : tangential;
}

void SurfelMap::collectObservations(std::size_t cells, FuseStats* stats) {
  assert(assoc_.size() == cells && claim_.size() == storage_.size());  // associate() first
  obs_.clear();  // scratch kept between frames (no page faults)
  for (std::size_t cell = 0; cell < cells; ++cell) {
    const std::int32_t j = assoc_[cell];
    if (j < 0) continue;
    std::int32_t& cl = claim_[j];
    if (cl < 0) {
      cl = static_cast<std::int32_t>(obs_.size());
      obs_.emplace_back();
      obs_.back().surfel = static_cast<std::size_t>(j);
    } else {
      ++stats->merged;
    }
    Observation& o = obs_[cl];
    const Measurement& m = meas_[cell];
    o.sum_p += m.weight * m.p_C;
    o.sum_n += m.weight * m.n_C;
    for (int ch = 0; ch < 3; ++ch) o.sum_rgb[ch] += m.weight * m.rgb[ch];
    o.sum_w += m.weight;
    o.min_radius = std::min(o.min_radius, m.radius_m);
    ++o.count;
    ++stats->fused;
  }
}

std::size_t SurfelMap::fuseObservations(const DepthFrame& frame, const FrameView& view,
                                        std::uint32_t anchor_slot) {
  const float wmax = config_.max_weight;
  for (const Observation& o : obs_) {
    const std::size_t j = o.surfel;
    claim_[j] = -1;
    Surfel& sf = storage_[j];
    const float inv_sum = 1.f / o.sum_w;
    const Eigen::Vector3f p_W = view.R_W_C * (o.sum_p * inv_sum) + view.t_W_C;
    const Eigen::Vector3f n_W = view.R_W_C * o.sum_n;  // direction only
    const float w0 = sf.weight, a = o.sum_w / o.count, inv = 1.f / (w0 + a);
    sf.p_W = (w0 * sf.p_W + a * p_W) * inv;
    const Eigen::Vector3f n = w0 * sf.n_W + a * n_W.normalized();
    if (n.squaredNorm() > 1e-12f) sf.n_W = n.normalized();
    for (int ch = 0; ch < 3; ++ch) {
      sf.rgb[ch] = static_cast<std::uint8_t>(std::lround(
          std::clamp((w0 * sf.rgb[ch] + a * o.sum_rgb[ch] * inv_sum) * inv, 0.f, 255.f)));
    }
    sf.weight = std::min(w0 + a, wmax);
    sf.radius_m = std::min(sf.radius_m, o.min_radius);
    sf.last_fused_keyframe = frame.keyframe_id;
    sf.last_fused_stamp_s = frame.stamp_s;
    sf.last_fused_frame = frame_;
    ++sf.fused_count;
    anchor_slot_[j] = anchor_slot;
    sf.anchor_keyframe = frame.keyframe_id;
    chunks_[j / kChunk].box.extend(sf.p_W);  // light ones keep their chunk's min_light_frame
  }
  return obs_.size();
}

std::size_t SurfelMap::removeDoomed(const std::vector<std::vector<std::size_t>>& doomed) {
  std::size_t removed = 0;
  for (const auto& dm : doomed) {
    for (std::size_t i : dm) {
      if (alive_[i] && storage_[i].last_fused_frame != frame_) {
        kill(i);
        ++removed;
      }
    }
  }
  return removed;
}

void SurfelMap::createSurfels(const DepthFrame& frame, const FrameView& view,
                              std::uint32_t anchor_slot, FuseStats* stats) {
  assert(assoc_.size() == view.cells && meas_.size() == view.cells);
  std::size_t new_count = 0;
  for (std::size_t cell = 0; cell < view.cells; ++cell) {
    new_count += meas_[cell].weight > 0.f && assoc_[cell] < 0;
  }
  makeRoom(new_count, stats);
  for (std::size_t cell = 0; cell < view.cells; ++cell) {
    const Measurement& m = meas_[cell];
    if (m.weight <= 0.f || assoc_[cell] >= 0) continue;
    if (storage_.size() >= config_.max_surfels) {
      ++stats->dropped_cap;
      continue;
    }
    Surfel sf;
    sf.p_W = view.R_W_C * m.p_C + view.t_W_C;
    sf.n_W = (view.R_W_C * m.n_C).normalized();
    sf.rgb = m.rgb;
    sf.weight = std::min(m.weight, static_cast<float>(config_.max_weight));
    sf.radius_m = m.radius_m;
    sf.created_keyframe = sf.last_fused_keyframe = sf.anchor_keyframe = frame.keyframe_id;
    sf.created_stamp_s = sf.last_fused_stamp_s = frame.stamp_s;
    sf.last_fused_frame = frame_;
    sf.fused_count = 1;
    addSurfel(sf, anchor_slot);
    ++stats->created;
  }
}

void SurfelMap::makeRoom(std::size_t new_count, FuseStats* stats) {
  const std::size_t cap = config_.max_surfels;
  if (live_ + new_count > cap) stats->evicted = evictForRoom(live_ + new_count - cap, frame_);
  // Dead slots are reclaimed when they are a quarter of the storage, or when the storage
  // would pass the cap.
  const std::size_t dead = storage_.size() - live_;
  if ((dead > 0 && storage_.size() + new_count > cap) ||
      (dead >= kChunk && 4 * dead >= storage_.size())) {
    compact();
    stats->compacted = true;
  }
}

}  // namespace surfel
}  // namespace active_mvs
