/// \file
/// Stereo visual SLAM (issue 14; PAPER.md sections III, IV.D, VI: the paper uses stereo
/// ORB-SLAM2, whose structure this follows; the code is this project's own):
///   - tracking: stereo ORB features (StereoFeatureExtractor), the map points of a local
///     map (recent and covisible keyframes) projected at the constant-velocity prediction
///     and matched by descriptor, PnP + RANSAC, motion-only refinement (Huber), a second
///     matching at the refined pose and a last refinement; inliers reported as quality;
///   - keyframes every keyframe_interval frames (as the ground-truth mode) and when the
///     inliers drop below weak_inliers; new map points from the stereo depth of the
///     keyframe's unmatched features; covisibility by shared map points;
///   - a back end, on its own thread (or run in the caller, for reproducible runs): local
///     bundle adjustment over the newest keyframes (solveBundle), then loop detection
///     against older keyframes near the current one (descriptor matching + PnP RANSAC),
///     a pose graph over all keyframes (optimisePoseGraph), map points moved with their
///     reference keyframes and the loop's points fused;
///   - relocalisation after a lost track against the keyframes near the last pose.
/// Keyframe pose changes (after BA or a loop closure) are handed out by takePoseUpdate().
#pragma once

#include <array>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <opencv2/core.hpp>

#include "active_mvs/common/pinhole_camera.h"
#include "active_mvs/common/se3.h"
#include "active_mvs/slam/bundle_adjustment.h"
#include "active_mvs/slam/pose_estimation.h"
#include "active_mvs/slam/pose_graph.h"
#include "active_mvs/slam/stereo_features.h"

namespace active_mvs {
namespace slam {

/// Tracking states; names in kTrackStateNames.
enum class TrackState { kNotInitialised = 0, kTracking = 1, kLost = 2 };
extern const char* const kTrackStateNames[3];

/// The stereo SLAM system. track() is called from one thread (the camera's); the back end
/// runs on its own thread when config.backend_thread. The other public functions are
/// thread safe.
class StereoSlam {
 public:
  struct Config {
    StereoFeatureExtractor::Config features;
    PoseEstimationConfig tracking;
    BundleConfig bundle;
    PoseGraphConfig pose_graph;
    int keyframe_interval = 10;           ///< a keyframe every N tracked frames
    int weak_inliers = 120;               ///< fewer inliers: a keyframe now (tracking weakens)
    int min_inliers = 30;                 ///< fewer inliers: the frame is lost
    int min_init_stereo = 80;             ///< stereo points needed to start the map
    int local_keyframes = 8;              ///< local map: the newest keyframes ...
    int local_covisible = 8;              ///< ... and the best covisible ones of the newest
    double search_radius_px = 15.0;       ///< matching at the predicted pose: search radius
    double refine_radius_px = 4.0;        ///< matching at the refined pose: search radius
    int max_match_hamming = 70;           ///< matching: descriptor distance at most this
    double match_ratio = 0.9;             ///< matching: best / second best below this
    double max_new_point_depth_m = 40.0;  ///< new map points from stereo at most this deep
    bool local_bundle = true;             ///< run the local BA after each keyframe
    int ba_window = 10;                   ///< local BA: keyframes optimised
    int ba_max_fixed = 20;                ///< local BA: at most this many other keyframes held
    bool global_bundle_after_loop = true;  ///< a BA over all keyframes after a loop closure
    double global_ba_max_time_s = 20.0;    ///< its wall-time limit per round, s
    int max_covisible = 20;               ///< covisible keyframes listed per keyframe
    bool loop_closure = true;             ///< detect and close loops
    int loop_min_gap = 40;                ///< a loop candidate is this many keyframes older
    double loop_search_radius_m = 12.0;   ///< candidates within this of the keyframe
    double loop_max_angle_rad = 0.7;      ///< candidates' optical axes within this angle
    int loop_min_inliers = 60;            ///< verified loop: PnP inliers at least this
    int loop_max_candidates = 3;          ///< candidates verified per keyframe
    double relocalise_radius_m = 15.0;    ///< relocalisation: keyframes within this
    int reinitialise_after_frames = 30;   ///< lost this long: a new map part at the last pose
    bool backend_thread = true;           ///< BA and loop closure on their own thread
    bool isValid(std::string* why = nullptr) const;
  };

  /// What track() made of one frame.
  struct FrameResult {
    TrackState state = TrackState::kNotInitialised;
    bool ok = false;  ///< a pose was estimated for this frame (T_W_C valid)
    common::Transform T_W_C = common::Transform::Identity();
    int features = 0, stereo = 0, matches = 0, inliers = 0;
    bool relocalised = false;
    bool is_keyframe = false;
    std::uint32_t keyframe_id = 0;
    std::vector<std::uint32_t> covisible_ids;      ///< when is_keyframe
    std::vector<std::uint32_t> covisible_weights;  ///< shared map points
  };

  /// Keyframe poses changed by the back end.
  struct PoseUpdate {
    std::vector<std::uint32_t> ids;
    std::vector<common::Transform> T_W_C;
    bool loop_closure = false;
    std::uint32_t loop_keyframe = 0;  ///< when loop_closure: the keyframe that closed it ...
    std::uint32_t loop_match = 0;     ///< ... and the older one it was matched to
  };

  /// Counters, for logs and the benchmark.
  struct Stats {
    std::uint64_t frames = 0, tracked = 0, lost = 0, relocalisations = 0;
    std::uint64_t keyframes = 0, map_points = 0, bundle_runs = 0, loop_closures = 0;
    std::uint64_t loop_candidates_rejected = 0;
    double bundle_ms_total = 0.0, loop_ms_total = 0.0;
  };

  StereoSlam(const Config& config, const common::PinholeCamera& camera, double baseline_m);
  ~StereoSlam();
  StereoSlam(const StereoSlam&) = delete;
  StereoSlam& operator=(const StereoSlam&) = delete;

  /// The pose the map starts at (T_W_C of the first frame); identity by default. Only
  /// before the first frame.
  void setInitialPose(const common::Transform& T_W_C0) { T_W_C0_ = T_W_C0; }

  /// Tracks one rectified stereo pair (mono8, camera size) taken at stamp_s. Returns false
  /// with *why on bad input (wrong size or type, time not increasing): nothing changes.
  /// Returns true otherwise; result->ok says whether the frame got a pose.
  bool track(const cv::Mat& left, const cv::Mat& right, double stamp_s, FrameResult* result,
             std::string* why);

  /// Moves the oldest pending keyframe pose update into *update; false when none.
  bool takePoseUpdate(PoseUpdate* update);
  /// Blocks until the back end has handled every keyframe given so far.
  void waitIdle();
  /// Current keyframe poses (index = id) and map points (world, for display).
  std::vector<common::Transform> keyframePoses() const;
  std::vector<Eigen::Vector3d> mapPoints() const;
  Stats stats() const;
  const Config& config() const { return config_; }

 private:
  struct MapPoint {
    Eigen::Vector3d p_W;
    std::array<unsigned char, 32> descriptor;
    int ref_keyframe = -1;
    std::vector<std::pair<int, int>> obs;  ///< (keyframe, feature)
    bool bad = false;
  };
  struct Keyframe {
    common::Transform T_W_C;
    StereoFeatures features;
    std::vector<int> point;  ///< map point of each feature, or -1
  };
  struct LocalPoint {
    int id;
    Eigen::Vector3d p_W;
    const unsigned char* descriptor;
  };
  struct Match {
    int point = -1;
    Eigen::Vector3d p_W;
  };

  bool initialise(const StereoFeatures& f, FrameResult* r);
  std::vector<LocalPoint> localMap(std::vector<std::array<unsigned char, 32>>* descriptors);
  /// Projects the local points at T_W_C and matches them to the frame's features.
  std::vector<Match> matchProjected(const StereoFeatures& f, const std::vector<LocalPoint>& local,
                                    const common::Transform& T_W_C, double radius_px) const;
  /// Pose from matches: PnP RANSAC (seeded by the guess if given) then refinement.
  PoseEstimate estimate(const StereoFeatures& f, const std::vector<Match>& matches,
                        const common::Transform& T_W_C_guess, bool ransac, unsigned seed) const;
  bool trackLocalMap(const StereoFeatures& f, FrameResult* r);
  bool relocalise(const StereoFeatures& f, FrameResult* r);
  /// The points of keyframe kf and of its `span` neighbours either side (copies). Caller
  /// holds map_mutex_.
  std::vector<LocalPoint> keyframePoints(int kf, int span,
                                         std::vector<std::array<unsigned char, 32>>* desc) const;
  /// Matches f's descriptors to the points by brute force (ratio test) and verifies by PnP
  /// RANSAC: the pose of f's camera in the map frame, matches per feature.
  PoseEstimate matchPoints(const StereoFeatures& f, const std::vector<LocalPoint>& points,
                           std::vector<Match>* matches, unsigned seed) const;
  /// f against keyframe kf's points and its neighbours' (keyframePoints, span 2, taken under
  /// the map's lock), verified by matchPoints: relocalisation and loop detection.
  PoseEstimate matchKeyframe(const StereoFeatures& f, int kf, std::vector<Match>* matches,
                             unsigned seed) const;
  void insertKeyframe(StereoFeatures f, const common::Transform& T_W_C,
                      const std::vector<Match>& matches, const std::vector<bool>& inlier,
                      FrameResult* r);
  void backendLoop();
  void processKeyframe(int kf);
  /// Bundle adjustment of keyframes kf - window + 1 .. kf (others seeing their points held).
  void localBundle(int kf, int window, const BundleConfig& config);
  bool detectAndCloseLoop(int kf);
  double scaleSigma(int octave) const;

  Config config_;
  common::PinholeCamera camera_;
  double baseline_m_;
  StereoFeatureExtractor extractor_;
  common::Transform T_W_C0_ = common::Transform::Identity();

  // Tracking thread only.
  TrackState state_ = TrackState::kNotInitialised;
  double last_stamp_s_ = -1e300;
  common::Transform T_W_last_ = common::Transform::Identity();
  common::Transform velocity_ = common::Transform::Identity();  ///< T_last-1_last
  int frames_since_keyframe_ = 0;
  int lost_frames_ = 0;
  std::uint64_t frame_index_ = 0;

  // The map, guarded by map_mutex_.
  mutable std::mutex map_mutex_;
  std::vector<Keyframe> keyframes_;
  std::vector<MapPoint> points_;
  /// A loop closure's correction of the newest keyframe, T_W_new * T_W_old^-1, for the
  /// tracker's last pose (applied at the next frame).
  bool correction_pending_ = false;
  common::Transform correction_ = common::Transform::Identity();
  std::deque<PoseUpdate> updates_;
  Stats stats_;

  // The back end's queue.
  std::mutex queue_mutex_;
  std::condition_variable queue_cv_, idle_cv_;
  std::deque<int> queue_;
  bool busy_ = false;
  bool stop_ = false;
  int last_loop_keyframe_ = -1000000;
  std::thread backend_;
};

}  // namespace slam
}  // namespace active_mvs
