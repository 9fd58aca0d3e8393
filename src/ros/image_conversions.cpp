#include "active_mvs/ros/image_conversions.h"

#include <cstdint>
#include <exception>
#include <sstream>

#include <cv_bridge/cv_bridge.h>
#include <sensor_msgs/image_encodings.h>

namespace active_mvs {
namespace ros_conv {

namespace enc = sensor_msgs::image_encodings;

bool imageFromMsg(const sensor_msgs::Image& image, const char* name,
                  std::initializer_list<std::string> accepted, const std::string& to,
                  cv::Mat* out, std::string* why) {
  std::ostringstream err;
  bool ok_enc = false;
  for (const std::string& a : accepted) ok_enc |= image.encoding == a;
  if (image.width == 0 || image.height == 0) {
    err << name << " is empty";
  } else if (!ok_enc) {
    err << name << " has encoding '" << image.encoding << "'";
  } else {
    const int bpp = enc::bitDepth(image.encoding) / 8 * enc::numChannels(image.encoding);
    if (image.step < image.width * static_cast<std::uint32_t>(bpp) ||
        image.data.size() < static_cast<std::size_t>(image.step) * image.height) {
      err << name << " has " << image.data.size() << " bytes for " << image.width << "x"
          << image.height << " (step " << image.step << ")";
    } else {
      try {
        // cv_bridge refuses 8UC1 -> mono8 ("not a color format"): keep 8UC1 as it is.
        *out = cv_bridge::toCvCopy(image, image.encoding == enc::TYPE_8UC1 ? std::string() : to)
                   ->image;
        return true;
      } catch (const std::exception& e) {
        err << name << " conversion failed: " << e.what();
      }
    }
  }
  if (why) *why = err.str();
  *out = cv::Mat();
  return false;
}

}  // namespace ros_conv
}  // namespace active_mvs
