#include "active_mvs/surfel/surfel_map.h"

#include <algorithm>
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

FuseStats SurfelMap::fuse(const DepthFrame& frame, std::string* why) {
  const auto t0 = std::chrono::steady_clock::now();
  FuseStats stats;
  std::string dummy;
  if (why == nullptr) why = &dummy;
  const common::PinholeCamera& cam = frame.camera;
  std::string cam_why;
  if (!cam.isValid(&cam_why)) {
    *why = "invalid camera: " + cam_why;
    return stats;
  }
  if (!checkImage(frame.depth_m, CV_32FC1, cam, "depth", why) ||
      !checkImage(frame.variance_m2, CV_32FC1, cam, "variance", why) ||
      !checkImage(frame.flags, CV_8UC1, cam, "flags", why)) {
    return stats;
  }
  if (!frame.image.empty() &&
      !checkImage(frame.image, frame.image.channels() == 3 ? CV_8UC3 : CV_8UC1, cam, "image",
                  why)) {
    return stats;
  }
  if (!common::isValidTransform(frame.T_W_C, 1e-4)) {
    *why = "the pose T_W_C is not a finite rigid transform";
    return stats;
  }
  const Config& c = config_;
  const int s = c.stride_px;
  const int gw = (cam.width() + s - 1) / s, gh = (cam.height() + s - 1) / s;
  const std::size_t cells = static_cast<std::size_t>(gw) * gh;
  const int nt = c.num_threads;
  const float fx = cam.fx(), fy = cam.fy(), cx = cam.cx(), cy = cam.cy();
  const float f_mean = 0.5f * (fx + fy);
  const std::uint32_t f_now = frame_;
  // The keyframe's slot first: a known keyframe with a new pose moves its surfels now.
  const std::uint32_t slot = anchorSlot(frame.keyframe_id, frame.T_W_C);

  // 1. Measurements on the stride grid (camera frame).
  meas_.assign(cells, Measurement());
  std::vector<FuseStats> tstats(nt);
  const bool rgb = !frame.image.empty() && frame.image.channels() == 3;
  const bool grey = !frame.image.empty() && !rgb;
  const float cos_incidence = std::cos(c.max_incidence_rad);
  const float rel = c.max_depth_jump_rel;
  const int k = c.normal_step_px;
  // The box mean of the valid depths, for the normals: separable sums (horizontal running
  // sums, then 2r+1 rows added), on the worker threads.
  const int r_box = c.normal_smooth_px;
  cv::Mat& smoothed = smoothed_;
  if (r_box > 0) {
    const int W = cam.width(), H = cam.height();
    cv::Mat& hsum = valid_depth_;
    cv::Mat& hcnt = valid_;
    hsum.create(H, W, CV_32F);
    hcnt.create(H, W, CV_32F);
    smoothed.create(H, W, CV_32F);
    const float dmin = c.min_depth_m, dmax = c.max_depth_m;
    common::parallelForRanges(H, nt, 16, [&](std::size_t yb, std::size_t ye, int) {
      std::vector<double> vd(W + 2 * r_box + 1, 0.0);  // double: long rows of large depths
      std::vector<float> vc(W + 2 * r_box + 1, 0.f);
      for (std::size_t y = yb; y < ye; ++y) {
        const float* dr = frame.depth_m.ptr<float>(y);
        // Prefix sums over the row (zero padded by r_box on both sides).
        double sd = 0.0;
        float sc = 0.f;
        for (int x = 0; x < W + 2 * r_box; ++x) {
          const int xi = x - r_box;
          const float d = xi >= 0 && xi < W ? dr[xi] : NAN;
          const bool ok = d >= dmin && d <= dmax;
          sd += ok ? d : 0.f;
          sc += ok ? 1.f : 0.f;
          vd[x + 1] = sd;
          vc[x + 1] = sc;
        }
        float* hs = hsum.ptr<float>(y);
        float* hc = hcnt.ptr<float>(y);
        for (int x = 0; x < W; ++x) {
          hs[x] = static_cast<float>(vd[x + 2 * r_box + 1] - vd[x]);
          hc[x] = vc[x + 2 * r_box + 1] - vc[x];
        }
      }
    });
    common::parallelForRanges(H, nt, 16, [&](std::size_t yb, std::size_t ye, int) {
      std::vector<float> sd(W), sc(W);
      for (std::size_t y = yb; y < ye; ++y) {
        std::fill(sd.begin(), sd.end(), 0.f);
        std::fill(sc.begin(), sc.end(), 0.f);
        const int y0 = std::max(0, static_cast<int>(y) - r_box);
        const int y1 = std::min(H - 1, static_cast<int>(y) + r_box);
        for (int yy = y0; yy <= y1; ++yy) {
          const float* hs = hsum.ptr<float>(yy);
          const float* hc = hcnt.ptr<float>(yy);
          for (int x = 0; x < W; ++x) {
            sd[x] += hs[x];
            sc[x] += hc[x];
          }
        }
        float* out = smoothed.ptr<float>(y);
        for (int x = 0; x < W; ++x) out[x] = sc[x] > 0.f ? sd[x] / sc[x] : NAN;
      }
    });
  }
  const cv::Mat& normal_depth = r_box > 0 ? smoothed : frame.depth_m;
  common::parallelForRanges(gh, nt, 16, [&](std::size_t yb, std::size_t ye, int thread) {
    FuseStats& st = tstats[thread];
    for (std::size_t gy = yb; gy < ye; ++gy) {
      const int y = std::min(static_cast<int>(gy) * s + s / 2, cam.height() - 1);
      const float* drow = frame.depth_m.ptr<float>(y);
      const float* vrow = frame.variance_m2.ptr<float>(y);
      const std::uint8_t* frow = frame.flags.ptr<std::uint8_t>(y);
      for (int gx = 0; gx < gw; ++gx) {
        const int x = std::min(gx * s + s / 2, cam.width() - 1);
        const float d = drow[x];
        if (std::isnan(d)) continue;
        if (!(d >= c.min_depth_m && d <= c.max_depth_m)) {
          ++st.skipped_range;
          continue;
        }
        const double w = pixelWeight(frow[x], vrow[x], c.sigma_max_m, c.theta_var_m2);
        if (std::isnan(w)) {
          ++st.skipped_variance;
          continue;
        }
        if (w <= 0.0) {
          ++st.skipped_weight;
          continue;
        }
        // Normal: cross product of the depth-gradient vectors (central differences where
        // both neighbours are continuous, else one-sided), on the box-smoothed depth.
        auto point = [&](int px, int py, float dd) {
          return Eigen::Vector3f((px - cx) / fx * dd, (py - cy) / fy * dd, dd);
        };
        auto smooth = [&](int px, int py) -> float {
          if (std::isnan(neighbourDepth(frame.depth_m, px, py, d, rel))) return NAN;
          const float mean = normal_depth.at<float>(py, px);
          return std::abs(mean - d) <= rel * d ? mean : NAN;
        };
        const float dc = smooth(x, y);
        if (std::isnan(dc)) {
          ++st.skipped_normal;
          continue;
        }
        const Eigen::Vector3f p = point(x, y, d);
        const Eigen::Vector3f pc = point(x, y, dc);
        const float dl = smooth(x - k, y);
        const float dr = smooth(x + k, y);
        const float du = smooth(x, y - k);
        const float dd = smooth(x, y + k);
        Eigen::Vector3f gxv, gyv;
        if (!std::isnan(dl) && !std::isnan(dr)) {
          gxv = point(x + k, y, dr) - point(x - k, y, dl);
        } else if (!std::isnan(dr)) {
          gxv = point(x + k, y, dr) - pc;
        } else if (!std::isnan(dl)) {
          gxv = pc - point(x - k, y, dl);
        } else {
          ++st.skipped_normal;
          continue;
        }
        if (!std::isnan(du) && !std::isnan(dd)) {
          gyv = point(x, y + k, dd) - point(x, y - k, du);
        } else if (!std::isnan(dd)) {
          gyv = point(x, y + k, dd) - pc;
        } else if (!std::isnan(du)) {
          gyv = pc - point(x, y - k, du);
        } else {
          ++st.skipped_normal;
          continue;
        }
        Eigen::Vector3f n = gxv.cross(gyv);
        const float nn = n.norm();
        if (!(nn > 0.f)) {
          ++st.skipped_normal;
          continue;
        }
        n /= nn;
        const Eigen::Vector3f ray = p.normalized();
        float cosv = n.dot(ray);
        if (cosv > 0.f) {
          n = -n;  // towards the camera
        } else {
          cosv = -cosv;
        }
        if (cosv < cos_incidence) {
          ++st.skipped_grazing;
          continue;
        }
        Measurement& m = meas_[gy * gw + gx];
        m.p_C = p;
        m.n_C = n;
        m.weight = static_cast<float>(w);
        // ElasticFusion's radius (Whelan et al. 2016): the pixel footprint sqrt(2) d / f,
        // times the stride (a measurement stands for stride^2 pixels), over the cosine of the
        // viewing angle (clamped at min_radius_cos).
        m.radius_m = s * d / f_mean * static_cast<float>(M_SQRT2) /
                     std::max(cosv, static_cast<float>(c.min_radius_cos));
        if (rgb) {
          const cv::Vec3b v = frame.image.at<cv::Vec3b>(y, x);
          m.rgb = {{v[0], v[1], v[2]}};
        } else if (grey) {
          const std::uint8_t g = frame.image.at<std::uint8_t>(y, x);
          m.rgb = {{g, g, g}};
        }
        ++st.measurements;
      }
    }
  });
  for (const FuseStats& st : tstats) {
    stats.measurements += st.measurements;
    stats.skipped_range += st.skipped_range;
    stats.skipped_variance += st.skipped_variance;
    stats.skipped_weight += st.skipped_weight;
    stats.skipped_normal += st.skipped_normal;
    stats.skipped_grazing += st.skipped_grazing;
  }

  const auto t1 = std::chrono::steady_clock::now();
  // 2. Projective association: every live surfel in front of the camera, facing it, lands in
  // its stride cell; per cell the one closest in depth to the measurement wins. Surfels that
  // are due for removal are collected on the way.
  const common::Transform T_C_W = frame.T_W_C.inverse(Eigen::Isometry);
  const Eigen::Matrix3f R_C_W = T_C_W.linear().cast<float>();
  const Eigen::Vector3f t_C_W = T_C_W.translation().cast<float>();
  cand_.resize(nt);
  std::vector<std::vector<std::size_t>> doomed(nt);
  const float zmin = c.min_depth_m, zmax = c.max_depth_m;
  const float inv_s = 1.f / s;
  // Frustum half-spaces (planes through the camera centre) for culling chunk boxes.
  const float ax_min = (-0.5f - cx) / fx, ax_max = (cam.width() - 0.5f - cx) / fx;
  const float ay_min = (-0.5f - cy) / fy, ay_max = (cam.height() - 0.5f - cy) / fy;
  const float min_w = c.min_weight;
  const int64_t inactive = c.inactive_frames;
  const bool parallel = storage_.size() >= kMinParallel;
  const std::size_t n_chunks = chunks_.size();
  for (int t = 0; t < (parallel ? nt : 1); ++t) cand_[t].assign(cells, noCandidate());
  common::parallelFor(n_chunks, parallel ? nt : 1, [&](std::size_t k, int thread) {
    Chunk& ch = chunks_[k];
    if (ch.box.isEmpty()) return;
    const bool scan_removal = ch.min_light_frame != kNoFrame &&
                              static_cast<int64_t>(f_now) - ch.min_light_frame > inactive;
    bool visible = true;
    {
      int out_near = 0, out_far = 0, out_l = 0, out_r = 0, out_t = 0, out_b = 0;
      for (int corner = 0; corner < 8; ++corner) {
        const Eigen::Vector3f q =
            R_C_W * ch.box.corner(static_cast<Eigen::AlignedBox3f::CornerType>(corner)) + t_C_W;
        out_near += q.z() <= zmin;
        out_far += q.z() >= zmax;
        out_l += q.x() < ax_min * q.z();
        out_r += q.x() > ax_max * q.z();
        out_t += q.y() < ay_min * q.z();
        out_b += q.y() > ay_max * q.z();
      }
      visible = out_near < 8 && out_far < 8 && out_l < 8 && out_r < 8 && out_t < 8 && out_b < 8;
    }
    if (!visible && !scan_removal) return;
    std::vector<Candidate>& cb = cand_[thread];
    std::vector<std::size_t>& dm = doomed[thread];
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
          dm.push_back(i);
          min_light = std::min(min_light, f_now);  // if it survives, it was fused now
        } else {
          min_light = std::min(min_light, sf.last_fused_frame);
        }
      }
      if (!visible) continue;
      const Eigen::Vector3f p = R_C_W * sf.p_W + t_C_W;
      if (!(p.z() > zmin && p.z() < zmax)) continue;
      const float iz = 1.f / p.z();
      const float u = fx * p.x() * iz + cx + 0.5f, v = fy * p.y() * iz + cy + 0.5f;
      if (!(u >= 0.f && v >= 0.f)) continue;
      const int gx = static_cast<int>(u * inv_s), gy = static_cast<int>(v * inv_s);
      if (gx >= gw || gy >= gh) continue;
      const Eigen::Vector3f n = R_C_W * sf.n_W;
      if (n.dot(p) >= 0.f) continue;  // back-facing
      const std::size_t cell = static_cast<std::size_t>(gy) * gw + gx;
      const Measurement& m = meas_[cell];
      const float score = m.weight > 0.f ? std::abs(p.z() - m.p_C.z()) : p.z();
      Candidate& cd = cb[cell];
      if (score < cd.score) {
        cd.p_C = p;
        cd.n_C = n;
        cd.radius_m = sf.radius_m;
        cd.score = score;
        cd.index = static_cast<std::int32_t>(i);
      }
    }
    ch.box = box;  // exact again
    ch.min_light_frame = min_light;
  });
  std::vector<Candidate>& cand = cand_[0];
  if (parallel) {
    for (int t = 1; t < nt; ++t) {
      const std::vector<Candidate>& other = cand_[t];
      common::parallelForRanges(cells, nt, kMinParallel, [&](std::size_t b, std::size_t e, int) {
        for (std::size_t j = b; j < e; ++j) {
          if (other[j].score < cand[j].score) cand[j] = other[j];
        }
      });
    }
  }

  const auto t2 = std::chrono::steady_clock::now();
  // 3. Each measurement takes the surfel of its own cell if that one matches (depth and normal
  // gates, the measurement on its disc); else, among the 8 neighbouring cells' surfels, the
  // matching one nearest to it in the tangent plane.
  std::vector<std::int32_t>& assoc = assoc_;
  assoc.assign(cells, -1);
  const float cos_normal = std::cos(c.fuse_normal_rad);
  common::parallelForRanges(gh, nt, 16, [&](std::size_t yb, std::size_t ye, int) {
    for (std::size_t gy = yb; gy < ye; ++gy) {
      for (int gx = 0; gx < gw; ++gx) {
        const std::size_t cell = gy * gw + gx;
        const Measurement& m = meas_[cell];
        if (m.weight <= 0.f) continue;
        const float gate = std::max(static_cast<float>(c.fuse_depth_rel) * m.p_C.z(),
                                    static_cast<float>(c.fuse_depth_min_m));
        // Tangential distance if cd matches m, else a negative value.
        auto match = [&](const Candidate& cd) -> float {
          if (cd.index < 0) return -1.f;
          if (std::abs(cd.p_C.z() - m.p_C.z()) > gate) return -1.f;
          if (cd.n_C.dot(m.n_C) < cos_normal) return -1.f;
          const Eigen::Vector3f dp = m.p_C - cd.p_C;
          const float tangential = (dp - dp.dot(cd.n_C) * cd.n_C).norm();
          return tangential > std::max(cd.radius_m, m.radius_m) ? -1.f : tangential;
        };
        if (match(cand[cell]) >= 0.f) {
          assoc[cell] = cand[cell].index;
          continue;
        }
        float best = std::numeric_limits<float>::infinity();
        std::int32_t best_i = -1;
        for (int ny = std::max<int>(0, gy - 1); ny <= std::min<int>(gh - 1, gy + 1); ++ny) {
          for (int nx = std::max(0, gx - 1); nx <= std::min(gw - 1, gx + 1); ++nx) {
            if (ny == static_cast<int>(gy) && nx == gx) continue;
            const Candidate& cd = cand[static_cast<std::size_t>(ny) * gw + nx];
            const float tangential = match(cd);
            if (tangential >= 0.f && tangential < best) {
              best = tangential;
              best_i = cd.index;
            }
          }
        }
        assoc[cell] = best_i;
      }
    }
  });

  const auto t3 = std::chrono::steady_clock::now();
  // 4. The measurements of one surfel are one observation of it: their weighted mean, with
  // their mean weight (so a view adds at most one measurement's weight, however many of its
  // pixels a surfel covers).
  std::vector<Observation>& obs = obs_;  // scratch kept between frames (no page faults)
  obs.clear();
  for (std::size_t cell = 0; cell < cells; ++cell) {
    const std::int32_t j = assoc[cell];
    if (j < 0) continue;
    std::int32_t& cl = claim_[j];
    if (cl < 0) {
      cl = static_cast<std::int32_t>(obs.size());
      obs.emplace_back();
      obs.back().surfel = static_cast<std::size_t>(j);
    } else {
      ++stats.merged;
    }
    Observation& o = obs[cl];
    const Measurement& m = meas_[cell];
    o.sum_p += m.weight * m.p_C;
    o.sum_n += m.weight * m.n_C;
    for (int ch = 0; ch < 3; ++ch) o.sum_rgb[ch] += m.weight * m.rgb[ch];
    o.sum_w += m.weight;
    o.min_radius = std::min(o.min_radius, m.radius_m);
    ++o.count;
    ++stats.fused;
  }

  // 5. Fusion (ElasticFusion): weighted means of position, normal and colour; the weight
  // accumulates up to max_weight; the radius takes the smaller. Re-anchored to this keyframe.
  const Eigen::Matrix3f R_W_C = frame.T_W_C.linear().cast<float>();
  const Eigen::Vector3f t_W_C = frame.T_W_C.translation().cast<float>();
  const float wmax = c.max_weight;
  for (const Observation& o : obs) {
    const std::size_t j = o.surfel;
    claim_[j] = -1;
    Surfel& sf = storage_[j];
    const float inv_sum = 1.f / o.sum_w;
    const Eigen::Vector3f p_W = R_W_C * (o.sum_p * inv_sum) + t_W_C;
    const Eigen::Vector3f n_W = R_W_C * o.sum_n;  // direction only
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
    sf.last_fused_frame = f_now;
    ++sf.fused_count;
    anchor_slot_[j] = slot;
    sf.anchor_keyframe = frame.keyframe_id;
    chunks_[j / kChunk].box.extend(sf.p_W);  // light ones keep their chunk's min_light_frame
  }
  stats.fused_surfels = obs.size();

  // 6. Inactive low-weight surfels (not fused just now) are removed.
  for (const auto& dm : doomed) {
    for (std::size_t i : dm) {
      if (alive_[i] && storage_[i].last_fused_frame != f_now) {
        kill(i);
        ++stats.removed;
      }
    }
  }

  // 7. New surfels from the unmatched measurements, within the memory cap.
  std::size_t new_count = 0;
  for (std::size_t cell = 0; cell < cells; ++cell) {
    new_count += meas_[cell].weight > 0.f && assoc[cell] < 0;
  }
  if (live_ + new_count > c.max_surfels) {
    stats.evicted = evictForRoom(live_ + new_count - c.max_surfels, f_now);
  }
  // Dead slots are reclaimed when they are a quarter of the storage, or when the storage
  // would pass the cap.
  const std::size_t dead = storage_.size() - live_;
  if ((dead > 0 && storage_.size() + new_count > c.max_surfels) ||
      (dead >= kChunk && 4 * dead >= storage_.size())) {
    compact();
    stats.compacted = true;
  }
  for (std::size_t cell = 0; cell < cells; ++cell) {
    const Measurement& m = meas_[cell];
    if (m.weight <= 0.f || assoc[cell] >= 0) continue;
    if (storage_.size() >= c.max_surfels) {
      ++stats.dropped_cap;
      continue;
    }
    Surfel sf;
    sf.p_W = R_W_C * m.p_C + t_W_C;
    sf.n_W = (R_W_C * m.n_C).normalized();
    sf.rgb = m.rgb;
    sf.weight = std::min(m.weight, wmax);
    sf.radius_m = m.radius_m;
    sf.created_keyframe = sf.last_fused_keyframe = sf.anchor_keyframe = frame.keyframe_id;
    sf.created_stamp_s = sf.last_fused_stamp_s = frame.stamp_s;
    sf.last_fused_frame = f_now;
    sf.fused_count = 1;
    addSurfel(sf, slot);
    ++stats.created;
  }
  ++frame_;
  stats.accepted = true;
  const auto t4 = std::chrono::steady_clock::now();
  auto ms = [](auto a, auto b) { return std::chrono::duration<double, std::milli>(b - a).count(); };
  stats.measure_ms = ms(t0, t1);
  stats.project_ms = ms(t1, t2);
  stats.associate_ms = ms(t2, t3);
  stats.update_ms = ms(t3, t4);
  stats.total_ms = ms(t0, t4);
  return stats;
}

}  // namespace surfel
}  // namespace active_mvs
