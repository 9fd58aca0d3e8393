/// \file
/// Small image utilities shared by the modules (OpenCV core types only).
#pragma once

#include <string>

#include <opencv2/core.hpp>

namespace active_mvs {
namespace common {

/// Bilinear sample of a single-channel CV_8U or CV_32F image at (u, v), pixel centres
/// at integers. The caller guarantees 0 <= u < cols - 1 and 0 <= v < rows - 1.
inline float bilinear(const cv::Mat& img, float u, float v) {
  const int x = static_cast<int>(u);
  const int y = static_cast<int>(v);
  const float ax = u - x;
  const float ay = v - y;
  if (img.depth() == CV_8U) {
    const uchar* r0 = img.ptr<uchar>(y) + x;
    const uchar* r1 = r0 + img.step[0];
    return (1.f - ay) * ((1.f - ax) * r0[0] + ax * r0[1]) + ay * ((1.f - ax) * r1[0] + ax * r1[1]);
  }
  const float* r0 = img.ptr<float>(y) + x;
  const float* r1 = reinterpret_cast<const float*>(reinterpret_cast<const uchar*>(r0) + img.step[0]);
  return (1.f - ay) * ((1.f - ax) * r0[0] + ax * r0[1]) + ay * ((1.f - ax) * r1[0] + ax * r1[1]);
}

/// Converts an 8-bit mono, BGR, RGB, BGRA or RGBA image to mono8. is_rgb says whether a
/// 3- or 4-channel input is in RGB order. Returns an empty Mat (and the reason in *why)
/// for an unsupported type.
cv::Mat toGray8(const cv::Mat& img, bool is_rgb, std::string* why = nullptr);

/// Per-pixel gradient magnitude (central differences, CV_32F, 0 on the border) of a
/// single-channel image.
cv::Mat gradientMagnitude(const cv::Mat& gray);

/// True if the single-channel image has (almost) no contrast: its intensity standard
/// deviation is below min_stddev (e.g. an all-black frame).
bool isBlank(const cv::Mat& gray, double min_stddev = 1.0);

/// Maps a CV_32F image to a false-colour CV_8UC3 (BGR, JET colour map) over [lo, hi];
/// non-finite pixels become black. For saving depth and error images.
cv::Mat colorize(const cv::Mat& values, float lo, float hi);

}  // namespace common
}  // namespace active_mvs
