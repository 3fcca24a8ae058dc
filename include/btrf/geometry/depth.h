#pragma once
// The one depth conversion of the package: any raw depth image to CV_32FC1 metres, NaN where invalid.
//  - CV_16UC1: value * scale_m (1 mm by default; TUM uses 1/5000 m). 0 and 65535 are invalid.
//  - CV_32FC1: metres as they are (scale ignored). Non-finite and non-positive values are invalid.
#include <opencv2/core.hpp>

namespace btrf {

constexpr double kMillimetre = 0.001;

// Throws btrf::Error for any other type or an empty image.
cv::Mat depthToMetres(const cv::Mat& raw, double scale_m = kMillimetre);

// True when a converted depth value is usable.
inline bool isValidDepth(float d) {
  return d > 0.f && d == d && d < 1e6f;
}

}  // namespace btrf
