#pragma once
// Pixel-comparison split features and Walsh-Hadamard (WHT) patch descriptors (Meng et al. 2017, eq. 4;
// Shotton et al. 2013; Hel-Or and Hel-Or 2005).
#include <array>
#include <cmath>
#include <cstdint>

#include <opencv2/core.hpp>

namespace btrf {

// A query or training pixel: integer position and its (valid) depth in metres.
struct PixelSample {
  uint16_t u = 0;
  uint16_t v = 0;
  float depth = 1.f;
};

// Morton (Z-curve) code of a pixel: the bits of u and v interleaved. Pixels visited in this order probe
// neighbouring image locations one after the other, which keeps the probes in cache.
inline uint32_t mortonCode(uint32_t u, uint32_t v) {
  auto spread = [](uint32_t x) {
    x &= 0xffff;
    x = (x | (x << 8)) & 0x00ff00ff;
    x = (x | (x << 4)) & 0x0f0f0f0f;
    x = (x | (x << 2)) & 0x33333333;
    x = (x | (x << 1)) & 0x55555555;
    return x;
  };
  return spread(u) | (spread(v) << 1);
}

// f(p) = I(p, c1) - I(p + delta / D(p), c2), delta in pixel-metres (dx, dy), channels 0..2 of BGR.
// The probe position is rounded to the nearest pixel (halves up); a probe outside the image reads the nearest border
// pixel (replicated border), so every feature is defined for every pixel with valid depth. The depth at the
// probe is never read, so invalid depth there does not matter; pixels without valid depth are never sampled.
struct PixelFeature {
  float dx = 0.f;
  float dy = 0.f;
  uint8_t c1 = 0;
  uint8_t c2 = 0;
};

// offset_scale multiplies delta (1 when the query camera has the training focal length; f_query / f_train
// otherwise). inv_depth = offset_scale / D(p) is precomputed by the caller.
// Nearest integer (halves up), floor(x + 0.5) without a libm call; clamped far outside any image.
inline int roundToPixel(float x) {
  const float y = std::min(std::max(x, -1.0e6f), 1.0e6f) + 0.5f;
  const int t = static_cast<int>(y);  // truncates towards zero
  return t - (y < static_cast<float>(t) ? 1 : 0);
}

inline float evaluateFeature(const cv::Mat& color, const PixelSample& p, float inv_depth, const PixelFeature& f) {
  const int u2 = std::min(std::max(roundToPixel(p.u + f.dx * inv_depth), 0), color.cols - 1);
  const int v2 = std::min(std::max(roundToPixel(p.v + f.dy * inv_depth), 0), color.rows - 1);
  const uint8_t* a = color.ptr<uint8_t>(p.v) + 3 * p.u;
  const uint8_t* b = color.ptr<uint8_t>(v2) + 3 * u2;
  return static_cast<float>(a[f.c1]) - static_cast<float>(b[f.c2]);
}

constexpr int kWhtPerChannel = 20;
constexpr int kDescriptorSize = 3 * kWhtPerChannel;  // the paper's 60 values
using Descriptor = std::array<float, kDescriptorSize>;

// WHT patch descriptor. The patch is a square of side patch_size_pm / D(p) pixels (pixel-metres, so it
// covers the same surface area at any depth), clamped to [min_side_px, max_side_px], centred on p, and
// sampled on a 16 x 16 grid (nearest pixel, replicated border). Intensities are scaled to [0, 1]; each
// value is the projection on one 2D Walsh-Hadamard kernel divided by 256 (so the first, DC, value is the
// mean intensity and the others lie in [-1, 1]). The 20 kernels per channel are those of lowest sequency,
// in zig-zag order: (i, j) with i + j <= 4 (15 kernels) and (0,5), (1,4), (2,3), (3,2), (4,1). Channel order
// B, G, R.
struct WhtOptions {
  float patch_size_pm = 64.f;
  float min_side_px = 8.f;
  float max_side_px = 64.f;
  void validate() const;
};

void computeWhtDescriptor(const cv::Mat& color, const PixelSample& p, const WhtOptions& options,
                          float* out /* kDescriptorSize values */);

// The 16-point Walsh function of sequency k (k sign changes), values +1/-1; exposed for tests.
int walsh16(int k, int x);

}  // namespace btrf
