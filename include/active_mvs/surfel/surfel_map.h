/// \file
/// SurfelMap: the surface model F of PAPER.md section IV.C-D. Depth maps are turned into
/// surfels (ElasticFusion-style initialisation, the paper's weights), fused into the
/// existing surfels by projective data association, low-weight surfels that stay unfused are
/// removed, and keyframe pose updates move each surfel with its anchor keyframe (Wang et al.,
/// "Real-time scalable dense surfel mapping", ICRA 2019). See docs/surfel.md.
#pragma once

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <string>
#include <unordered_map>
#include <vector>

#include <Eigen/Geometry>

#include "active_mvs/surfel/surfel.h"

namespace active_mvs {
namespace surfel {

/// What one fuse() call did, for logging and tests.
struct FuseStats {
  bool accepted = false;          ///< false: the frame was rejected (reason in fuse()'s *why)
  std::size_t measurements = 0;   ///< pixels (on the stride grid) that gave a surfel measurement
  std::size_t fused = 0;          ///< measurements fused into an existing surfel
  std::size_t fused_surfels = 0;  ///< surfels that took measurements
  std::size_t merged = 0;         ///< measurements that shared a surfel with another one
  std::size_t created = 0;        ///< new surfels
  std::size_t removed = 0;        ///< inactive low-weight surfels removed
  std::size_t evicted = 0;        ///< surfels removed to stay under max_surfels
  std::size_t dropped_cap = 0;    ///< new surfels not created because the cap was reached
  bool compacted = false;         ///< dead storage slots were reclaimed in this call
  // Pixels with a finite depth that gave no measurement, by reason:
  std::size_t skipped_range = 0;     ///< depth outside [min_depth_m, max_depth_m] or <= 0 / inf
  std::size_t skipped_variance = 0;  ///< converged pixel with a non-finite or negative variance
  std::size_t skipped_weight = 0;    ///< weight <= 0 (sigma >= sigma_max)
  std::size_t skipped_normal = 0;    ///< no normal (missing or discontinuous neighbours)
  std::size_t skipped_grazing = 0;   ///< viewing angle above max_incidence_rad
  double total_ms = 0.0;             ///< wall time of fuse() ...
  double measure_ms = 0.0;           ///< ... checks and measurements
  double project_ms = 0.0;           ///< ... projection of the surfels
  double associate_ms = 0.0;         ///< ... data association
  double update_ms = 0.0;            ///< ... fusion, removal, creation
};

/// The surfel model. Not thread safe (one caller); fuse() uses num_threads worker threads.
class SurfelMap {
 public:
  /// Parameters (docs/surfel.md). Defaults match config/surfel.yaml.
  struct Config {
    double sigma_max_m = 1.0;    ///< paper's sigma_max: w = sigma_max - sigma
    double theta_var_m2 = 0.04;  ///< interpolated pixels: w_const = sigma_max - sqrt(theta_var)
    int stride_px = 2;           ///< one measurement per stride x stride pixels
    int normal_step_px = 3;      ///< neighbour distance of the normal's depth differences
    int normal_smooth_px = 3;    ///< normals use the depth box-averaged over (2r+1)^2 px (0: raw)
    double max_depth_jump_rel = 0.05;  ///< neighbours differing more (relative) are not used
    double min_depth_m = 0.1;
    double max_depth_m = 80.0;
    double max_incidence_rad = 80.0 * M_PI / 180.0;  ///< viewing angle limit of new measurements
    double min_radius_cos = 0.2588190451;  ///< cos(75 deg): clamp of the radius' 1/cos(angle)
    double fuse_depth_rel = 0.03;          ///< depth gate: |z_surfel - z_meas| < rel * z_meas ...
    double fuse_depth_min_m = 0.02;        ///< ... but at least this
    double fuse_normal_rad = 30.0 * M_PI / 180.0;  ///< normal gate
    double max_weight = 30.0;                      ///< cap of the accumulated weight
    int inactive_frames = 10;           ///< unfused for more depth maps than this: inactive
    double min_weight = 1.0;            ///< inactive surfels below this weight are removed
    std::size_t max_surfels = 3000000;  ///< memory cap (docs/surfel.md: eviction policy)
    int num_threads = 2;
    bool isValid(std::string* why) const;
  };

  /// Default parameters.
  SurfelMap();
  /// Throws std::invalid_argument (with the field) when !config.isValid().
  explicit SurfelMap(const Config& config);

  /// Fuses one depth map (section IV.C): checks the frame (sizes, types, camera, pose),
  /// initialises measurements (position, normal, radius, weight, colour), fuses those that
  /// match a surfel, creates the others, then removes inactive low-weight surfels. A rejected
  /// frame changes nothing; stats.accepted is false and *why names the problem.
  FuseStats fuse(const DepthFrame& frame, std::string* why);

  /// Moves every surfel anchored to keyframe ids[i] by T_new * T_old^-1 (PAPER.md IV.D),
  /// where T_old is the keyframe's pose at its last fusion or update. Ids the map never saw
  /// are ignored; non-finite or improper poses are skipped. Returns the number of surfels moved.
  std::size_t updatePoses(const std::vector<std::uint32_t>& ids,
                          const std::vector<common::Transform>& T_W_C);

  /// Number of live surfels.
  std::size_t size() const { return live_; }
  /// Copies of the live surfels (in storage order).
  std::vector<Surfel> surfels() const;
  /// Calls f(const Surfel&) for each live surfel.
  template <typename F>
  void forEach(const F& f) const {
    for (std::size_t i = 0; i < storage_.size(); ++i) {
      if (alive_[i]) f(storage_[i]);
    }
  }
  /// True if the surfel is inactive (not fused for more than inactive_frames depth maps).
  bool isInactive(const Surfel& s) const;
  /// Number of depth maps fused so far.
  std::uint32_t frames() const { return frame_; }
  /// The pose of a keyframe as the map knows it (false if unknown).
  bool keyframePose(std::uint32_t id, common::Transform* T_W_C) const;
  const Config& config() const { return config_; }
  /// Removes every surfel and keyframe.
  void clear();

  /// Writes the whole map to path as a checkpoint (issue 15: a respawned surfel_node
  /// restores it): every live surfel with all its fields and the id of its anchor keyframe,
  /// the keyframe poses and the count of fused depth maps. Binary, field by field
  /// (a checkpoint is for the same program, not an exchange format: that is writePly),
  /// through a temporary file renamed into place. False with the cause in *why.
  bool writeCheckpoint(const std::string& path, std::string* why) const;
  /// Replaces the map by a checkpoint of writeCheckpoint. A missing or unreadable file, a
  /// foreign or truncated one, another layout or a surfel anchored to a keyframe the file does
  /// not hold: false with the cause in *why, and the map unchanged.
  bool readCheckpoint(const std::string& path, std::string* why);

  /// Surfel weight of a pixel (paper section IV.C): converged: sigma_max - sqrt(variance),
  /// interpolated only: sigma_max - sqrt(theta_var); NaN for a bad variance. May be <= 0.
  static double pixelWeight(std::uint8_t flags, float variance_m2, double sigma_max_m,
                            double theta_var_m2);

 private:
  /// A surfel measurement of one stride cell, camera frame.
  struct Measurement {
    Eigen::Vector3f p_C = Eigen::Vector3f::Zero();
    Eigen::Vector3f n_C = Eigen::Vector3f::Zero();
    float weight = 0.f;  ///< 0: no measurement in this cell
    float radius_m = 0.f;
    std::array<std::uint8_t, 3> rgb = {{128, 128, 128}};
  };
  /// The surfel projecting into a stride cell that matches it best, camera frame.
  struct Candidate {
    Eigen::Vector3f p_C;
    Eigen::Vector3f n_C;
    float radius_m;
    float score;         ///< |z - z_meas| (or z where the cell has no measurement); lower wins
    std::int32_t index;  ///< storage slot, -1: none
  };
  /// The measurements matched to one surfel in one depth map (camera frame, weighted sums).
  struct Observation {
    std::size_t surfel = 0;
    Eigen::Vector3f sum_p = Eigen::Vector3f::Zero(), sum_n = Eigen::Vector3f::Zero();
    float sum_rgb[3] = {0.f, 0.f, 0.f};
    float sum_w = 0.f, min_radius = std::numeric_limits<float>::infinity();
    int count = 0;
  };
  static Candidate noCandidate();
  static constexpr std::size_t kChunk = 4096;  ///< storage slots per culling chunk
  static constexpr std::uint32_t kNoFrame = 0xFFFFFFFFu;
  /// A block of kChunk storage slots: bounds of its live surfels (conservative between
  /// rescans) for frustum culling, and the oldest last fusion among its light surfels (so
  /// chunks out of view are scanned for removal only when one may be due).
  struct Chunk {
    Eigen::AlignedBox3f box;  ///< empty when no surfel was added since the last rescan
    std::uint32_t min_light_frame = kNoFrame;
  };
  static constexpr std::size_t kMaxReserve = 4000000;
  static constexpr std::size_t kMinParallel = 4096;  ///< fewer surfels / cells: one thread
  void reserveStorage();
  std::uint32_t anchorSlot(std::uint32_t keyframe_id, const common::Transform& T_W_C);
  std::size_t moveAnchored(const std::vector<std::uint8_t>& changed,
                           const std::vector<common::Transform>& delta);
  void kill(std::size_t index);
  void compact();  ///< drops the dead slots (stable: chunks stay coherent)
  void addSurfel(const Surfel& s, std::uint32_t anchor_slot);
  std::size_t evictForRoom(std::size_t needed, std::uint32_t f_now);

  // fuse()'s stages, in the order it calls them (surfel_map.cpp). Each works on the frame
  // fuse() has checked, with frame_ still the number of the depth map being fused.
  struct FrameView;  ///< the grid, intrinsics, pose and frustum of one depth map
  /// The depth the normals are taken from: depth_m box-averaged over (2r+1)^2 px into
  /// smoothed_ (r = normal_smooth_px), or depth_m itself for r = 0.
  const cv::Mat& normalDepth(const cv::Mat& depth_m);
  /// 1. meas_ (one per stride cell, weight 0: none) and the measurement and skip counts.
  void measure(const DepthFrame& frame, const FrameView& view, FuseStats* stats);
  /// 1, for grid row gy (meas_ sized to the grid, normal_depth from normalDepth()).
  void measureRow(const DepthFrame& frame, const cv::Mat& normal_depth, const FrameView& view,
                  int gy, FuseStats* st);
  /// 2. Projective association: per stride cell, in cand_[0], the live surfel in view (in
  /// front of the camera, facing it) closest in depth to the cell's measurement. Needs meas_.
  /// Returns, per thread, the light surfels that are due for removal unless fused now.
  std::vector<std::vector<std::size_t>> projectSurfels(const FrameView& view);
  /// 2, for chunk k into one thread's candidates; also makes the chunk's bounds exact.
  void projectChunk(const FrameView& view, std::size_t k, std::vector<Candidate>* cand,
                    std::vector<std::size_t>* doomed);
  /// 2, for live surfel i: the cell's candidate if it lands in one and scores better.
  inline void offerCandidate(const FrameView& view, std::size_t i,
                             std::vector<Candidate>* cand) const;
  /// 2, the per-thread candidates (cand_[1..]) into cand_[0], the lower score winning.
  void mergeCandidates(std::size_t cells);
  /// 3. assoc_: per cell with a measurement the matching surfel (its own cell's candidate,
  /// else the nearest in the tangent plane among the 8 neighbours'), -1 for none.
  void associate(const FrameView& view);
  /// 3, for the measurement of cell (gx, gy).
  std::int32_t matchCell(const FrameView& view, int gx, int gy, float cos_normal) const;
  /// 3: the tangential distance of m from cd's centre if cd matches m (depth gate, normal
  /// gate, on the larger disc), else a negative value.
  static inline float tangentialDistance(const Candidate& cd, const Measurement& m, float gate,
                                         float cos_normal);
  /// 4. obs_: the measurements of each matched surfel as one observation (via claim_).
  void collectObservations(std::size_t cells, FuseStats* stats);
  /// 5. Fuses obs_ into their surfels, re-anchored to anchor_slot; resets their claim_.
  /// Returns the number of surfels fused.
  std::size_t fuseObservations(const DepthFrame& frame, const FrameView& view,
                               std::uint32_t anchor_slot);
  /// 6. Removes those of projectSurfels()' doomed that were not fused now; returns how many.
  std::size_t removeDoomed(const std::vector<std::vector<std::size_t>>& doomed);
  /// 7. New surfels from the measurements assoc_ left unmatched, within max_surfels.
  void createSurfels(const DepthFrame& frame, const FrameView& view, std::uint32_t anchor_slot,
                     FuseStats* stats);
  /// 7: evicts and compacts so that new_count more surfels fit under max_surfels if they can.
  void makeRoom(std::size_t new_count, FuseStats* stats);

  Config config_;
  std::vector<Surfel> storage_;
  std::vector<std::uint8_t> alive_;
  std::vector<std::uint32_t> anchor_slot_;  ///< per storage slot, index into keyframes_
  std::size_t live_ = 0;
  std::uint32_t frame_ = 0;
  struct KeyframeSlot {
    std::uint32_t id = 0;
    common::Transform T_W_C = common::Transform::Identity();
  };
  std::vector<KeyframeSlot> keyframes_;
  std::vector<Chunk> chunks_;
  std::unordered_map<std::uint32_t, std::uint32_t> keyframe_slot_;
  // Scratch buffers reused between frames.
  std::vector<std::int32_t> claim_;           ///< per storage slot: measurement that fused into it
  std::vector<Measurement> meas_;             ///< per stride cell
  std::vector<std::vector<Candidate>> cand_;  ///< per thread, per stride cell
  std::vector<std::int32_t> assoc_;           ///< per stride cell: matched surfel or -1
  std::vector<Observation> obs_;              ///< per fused surfel of the current frame
  cv::Mat valid_depth_, valid_, smoothed_;    ///< normal smoothing
};

}  // namespace surfel
}  // namespace active_mvs
