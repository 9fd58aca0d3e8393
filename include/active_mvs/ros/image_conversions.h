/// \file
/// sensor_msgs/Image to cv::Mat, with the checks cv_bridge leaves out: the declared encoding
/// among the accepted ones, a step and data size that hold the declared size. Used for every
/// image of a DepthMap (depth, variance, flags, reference image) by the nodes that read it.
/// Returns false and names the problem in *why; never throws.
#pragma once

#include <initializer_list>
#include <string>

#include <opencv2/core.hpp>
#include <sensor_msgs/Image.h>

namespace active_mvs {
namespace ros_conv {

/// *out = a copy of image converted to encoding `to` (an 8UC1 image is kept as 8UC1, which
/// cv_bridge will not turn into mono8), if image.encoding is one of `accepted`, its size is
/// not zero and its data holds step * height bytes with step >= width * pixel size. `name`
/// is the field's name for the message in *why ("depth", "flags", ...).
bool imageFromMsg(const sensor_msgs::Image& image, const char* name,
                  std::initializer_list<std::string> accepted, const std::string& to,
                  cv::Mat* out, std::string* why);

}  // namespace ros_conv
}  // namespace active_mvs
