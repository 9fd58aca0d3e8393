#include "active_mvs/slam/slam_mode.h"

#include "active_mvs/common/validation.h"

namespace active_mvs {
namespace slam {

const char* const kSlamModeNames[3] = {"ground_truth", "noisy_ground_truth", "visual"};

bool parseSlamMode(const std::string& name, SlamMode* mode, std::string* why) {
  for (int i = 0; i < 3; ++i) {
    if (name == kSlamModeNames[i]) {
      *mode = static_cast<SlamMode>(i);
      return true;
    }
  }
  return common::invalid(
      why, "mode must be one of ground_truth, noisy_ground_truth, visual; got \"" + name + "\"");
}

}  // namespace slam
}  // namespace active_mvs
