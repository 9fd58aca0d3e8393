/// \file
/// Features of one rectified stereo pair (issue 14, tracking front end): ORB keypoints on
/// the left and right images, matched along image rows, each match giving a metric depth
/// from the disparity and the baseline (z = fx * b / d). Stereo ORB-SLAM2's front end in
/// spirit (PAPER.md section VI uses stereo ORB-SLAM2); written for this project.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "active_mvs/common/pinhole_camera.h"

namespace active_mvs {
namespace slam {

/// Left keypoints of a stereo pair with their descriptors and (where matched) depth.
struct StereoFeatures {
  std::vector<Eigen::Vector2f> uv;  ///< left pixel coordinates (full resolution)
  std::vector<int> octave;          ///< ORB pyramid level of each keypoint
  std::vector<float> u_right;       ///< matched right column, or -1 when not matched
  std::vector<float> depth_m;       ///< z in the left camera, or -1 when not matched
  cv::Mat descriptors;              ///< CV_8U, one 32-byte ORB descriptor per row
  std::size_t size() const { return uv.size(); }
  std::size_t stereoCount() const;
};

/// ORB extraction and row matching. Not thread safe (holds the OpenCV detector).
class StereoFeatureExtractor {
 public:
  struct Config {
    int max_features = 1200;    ///< ORB features per image
    float scale_factor = 1.2f;  ///< ORB pyramid scale between levels
    int levels = 8;             ///< ORB pyramid levels
    int fast_threshold = 12;    ///< FAST corner threshold (grey levels)
    int grid_cols = 8;          ///< features are detected per cell of this grid ...
    int grid_rows = 5;          ///< ... so that they spread over the image
    int max_row_offset_px = 2;  ///< stereo match: |v_left - v_right| at most this (level 0)
    double min_depth_m = 0.5;   ///< stereo match: nearer is rejected
    double max_depth_m = 60.0;  ///< stereo match: farther is rejected
    int max_hamming = 60;       ///< stereo match: descriptor distance at most this (of 256)
    double ratio = 0.9;         ///< stereo match: best / second best distance below this
    int patch_radius_px = 5;    ///< sub-pixel refinement: SAD patch half size
    int search_radius_px = 3;   ///< sub-pixel refinement: columns searched either side
    double min_zncc = 0.9;  ///< stereo match: patch correlation at the refined disparity, at least
    /// Refine the keypoints of levels 0-2 to sub-pixel corners (cv::cornerSubPix). Off: on
    /// the church flight it made no measurable difference (0.070 vs 0.060 m ATE, 50 m).
    bool subpixel_corners = false;
    bool isValid(std::string* why = nullptr) const;
  };

  StereoFeatureExtractor(const Config& config, const common::PinholeCamera& camera,
                         double baseline_m);
  ~StereoFeatureExtractor();
  StereoFeatureExtractor(const StereoFeatureExtractor&) = delete;
  StereoFeatureExtractor& operator=(const StereoFeatureExtractor&) = delete;

  /// Features of a rectified pair (CV_8UC1, camera size). Returns false with *why on an
  /// image of the wrong size or type; an image without texture gives empty features.
  bool extract(const cv::Mat& left, const cv::Mat& right, StereoFeatures* features,
               std::string* why) const;

  const Config& config() const { return config_; }
  const common::PinholeCamera& camera() const { return camera_; }
  double baseline() const { return baseline_m_; }

 private:
  struct Impl;
  Config config_;
  common::PinholeCamera camera_;
  double baseline_m_;
  Impl* impl_;
};

/// The left-camera point of a stereo match: pixel uv in the left image, u_right in the
/// right one (same row); z = fx * baseline / (u - u_right). Requires u > u_right.
Eigen::Vector3d triangulateStereo(const common::PinholeCamera& camera, double baseline_m,
                                  const Eigen::Vector2d& uv, double u_right);

/// Hamming distance of two 32-byte ORB descriptors.
int hammingDistance(const unsigned char* a, const unsigned char* b);

}  // namespace slam
}  // namespace active_mvs
