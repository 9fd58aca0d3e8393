/// \file
/// The modes of slam_node (STYLE.md habit 13: one table of names).
#pragma once

#include <string>

namespace active_mvs {
namespace slam {

enum class SlamMode {
  kGroundTruth = 0,       ///< true poses, keyframes at an interval (issue 4)
  kNoisyGroundTruth = 1,  ///< true poses with drift and noise (NoisyPoseModel)
  kVisual = 2,            ///< stereo visual SLAM (StereoSlam)
};
/// Names as in config/slam.yaml `mode`, indexed by the enum's value.
extern const char* const kSlamModeNames[3];

/// The mode named `name`; false with the known names in *why for an unknown one.
bool parseSlamMode(const std::string& name, SlamMode* mode, std::string* why);

}  // namespace slam
}  // namespace active_mvs
