#include "active_mvs/common/image.h"

#include <cmath>

#include <opencv2/imgproc.hpp>

namespace active_mvs {
namespace common {

cv::Mat toGray8(const cv::Mat& img, bool is_rgb, std::string* why) {
  if (img.empty()) {
    if (why != nullptr) *why = "image is empty";
    return cv::Mat();
  }
  if (img.depth() != CV_8U) {
    if (why != nullptr) *why = "image depth must be 8-bit";
    return cv::Mat();
  }
  cv::Mat gray;
  switch (img.channels()) {
    case 1:
      return img;
    case 3:
      cv::cvtColor(img, gray, is_rgb ? cv::COLOR_RGB2GRAY : cv::COLOR_BGR2GRAY);
      return gray;
    case 4:
      cv::cvtColor(img, gray, is_rgb ? cv::COLOR_RGBA2GRAY : cv::COLOR_BGRA2GRAY);
      return gray;
    default:
      if (why != nullptr) *why = "unsupported channel count " + std::to_string(img.channels());
      return cv::Mat();
  }
}

cv::Mat gradientMagnitude(const cv::Mat& gray) {
  CV_Assert(gray.channels() == 1);
  cv::Mat f;
  gray.convertTo(f, CV_32F);
  cv::Mat mag(f.size(), CV_32F, cv::Scalar(0));
  for (int y = 1; y + 1 < f.rows; ++y) {
    const float* up = f.ptr<float>(y - 1);
    const float* mid = f.ptr<float>(y);
    const float* down = f.ptr<float>(y + 1);
    float* out = mag.ptr<float>(y);
    for (int x = 1; x + 1 < f.cols; ++x) {
      const float gx = 0.5f * (mid[x + 1] - mid[x - 1]);
      const float gy = 0.5f * (down[x] - up[x]);
      out[x] = std::sqrt(gx * gx + gy * gy);
    }
  }
  return mag;
}

bool isBlank(const cv::Mat& gray, double min_stddev) {
  if (gray.empty()) return true;
  cv::Scalar mean, stddev;
  cv::meanStdDev(gray, mean, stddev);
  return stddev[0] < min_stddev;
}

cv::Mat colorize(const cv::Mat& values, float lo, float hi) {
  CV_Assert(values.type() == CV_32F);
  cv::Mat scaled(values.size(), CV_8U, cv::Scalar(0));
  cv::Mat valid(values.size(), CV_8U, cv::Scalar(0));
  const float scale = hi > lo ? 255.f / (hi - lo) : 0.f;
  for (int y = 0; y < values.rows; ++y) {
    const float* v = values.ptr<float>(y);
    uchar* s = scaled.ptr<uchar>(y);
    uchar* m = valid.ptr<uchar>(y);
    for (int x = 0; x < values.cols; ++x) {
      if (!std::isfinite(v[x])) continue;
      s[x] = cv::saturate_cast<uchar>((v[x] - lo) * scale);
      m[x] = 255;
    }
  }
  cv::Mat color;
  cv::applyColorMap(scaled, color, cv::COLORMAP_JET);
  cv::Mat out(values.size(), CV_8UC3, cv::Scalar::all(0));
  color.copyTo(out, valid);
  return out;
}

}  // namespace common
}  // namespace active_mvs
