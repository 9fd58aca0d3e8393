#include "active_mvs/depth/ground_truth_depth.h"

#include <cmath>
#include <limits>
#include <sstream>

#include "active_mvs/common/validation.h"

namespace active_mvs {
namespace depth {

bool GroundTruthDepthConfig::isValid(std::string* why) const {
  std::ostringstream err;
  if (!(min_depth_m >= 0.0 && max_depth_m > min_depth_m && std::isfinite(max_depth_m)))
    err << "ground_truth depth range must satisfy 0 <= min_depth_m < max_depth_m";
  else if (!(variance_m2 > 0.0 && std::isfinite(variance_m2)))
    err << "ground_truth/variance_m2 must be > 0";
  if (err.tellp() == 0) return true;
  return common::invalid(why, err.str());
}

bool groundTruthDepth(const cv::Mat& depth_m, const GroundTruthDepthConfig& config,
                      ProcessedDepth* out, std::string* why) {
  if (depth_m.empty() || depth_m.type() != CV_32FC1) {
    if (why != nullptr) *why = "the true depth map must be a non-empty CV_32FC1 image";
    return false;
  }
  const float nan = std::numeric_limits<float>::quiet_NaN();
  *out = ProcessedDepth();
  out->depth_m = cv::Mat(depth_m.size(), CV_32FC1, cv::Scalar(nan));
  out->variance_m2 = cv::Mat(depth_m.size(), CV_32FC1, cv::Scalar(nan));
  out->flags = cv::Mat::zeros(depth_m.size(), CV_8UC1);
  for (int y = 0; y < depth_m.rows; ++y) {
    const float* in = depth_m.ptr<float>(y);
    float* d = out->depth_m.ptr<float>(y);
    float* v = out->variance_m2.ptr<float>(y);
    std::uint8_t* f = out->flags.ptr<std::uint8_t>(y);
    for (int x = 0; x < depth_m.cols; ++x) {
      const float z = in[x];
      if (!std::isfinite(z) || z < config.min_depth_m || z > config.max_depth_m) continue;
      d[x] = z;
      v[x] = static_cast<float>(config.variance_m2);
      f[x] = kFlagConverged;
      ++out->converged;
    }
  }
  return true;
}

}  // namespace depth
}  // namespace active_mvs
