#include "btrf/geometry/depth.h"

#include <cmath>
#include <limits>

#include "btrf/error.h"

namespace btrf {

cv::Mat depthToMetres(const cv::Mat& raw, double scale_m) {
  if (raw.empty()) throw Error("depth image is empty");
  if (raw.channels() != 1) throw Error("depth image must have one channel");
  const float nan = std::numeric_limits<float>::quiet_NaN();
  cv::Mat out(raw.rows, raw.cols, CV_32FC1);
  if (raw.depth() == CV_16U) {
    if (!(scale_m > 0.0) || !std::isfinite(scale_m)) throw Error("depth scale must be positive");
    for (int r = 0; r < raw.rows; ++r) {
      const uint16_t* in = raw.ptr<uint16_t>(r);
      float* o = out.ptr<float>(r);
      for (int c = 0; c < raw.cols; ++c) {
        const uint16_t v = in[c];
        o[c] = (v == 0 || v == 65535) ? nan : static_cast<float>(v * scale_m);
      }
    }
  } else if (raw.depth() == CV_32F) {
    for (int r = 0; r < raw.rows; ++r) {
      const float* in = raw.ptr<float>(r);
      float* o = out.ptr<float>(r);
      for (int c = 0; c < raw.cols; ++c) {
        const float v = in[c];
        o[c] = (std::isfinite(v) && v > 0.f) ? v : nan;
      }
    }
  } else {
    throw Error("depth image must be 16-bit unsigned (millimetres) or 32-bit float (metres)");
  }
  return out;
}

}  // namespace btrf
