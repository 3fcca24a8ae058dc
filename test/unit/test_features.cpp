// Split features and WHT descriptors.
#include <gtest/gtest.h>

#include "btrf/forest/features.h"

using namespace btrf;

namespace {
cv::Mat gradientImage(int w, int h) {
  cv::Mat img(h, w, CV_8UC3);
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u) img.at<cv::Vec3b>(v, u) = cv::Vec3b(u % 256, v % 256, (u + v) % 256);
  return img;
}
}  // namespace

TEST(PixelFeature, ComparesChannelsAtDepthScaledOffset) {
  const cv::Mat img = gradientImage(100, 80);
  PixelFeature f{20.f, 10.f, 0, 1};  // dx = 20 px*m, dy = 10 px*m
  PixelSample p{30, 40, 2.f};        // at 2 m the probe is (+10, +5) pixels away
  EXPECT_FLOAT_EQ(evaluateFeature(img, p, 1.f / p.depth, f), 30.f - 45.f);
  // Twice the focal length (offset_scale 2) doubles the pixel offset.
  EXPECT_FLOAT_EQ(evaluateFeature(img, p, 2.f / p.depth, f), 30.f - 50.f);
}

TEST(PixelFeature, ProbeOutsideImageReadsNearestBorderPixel) {
  const cv::Mat img = gradientImage(100, 80);
  PixelFeature f{-500.f, 1000.f, 2, 0};
  PixelSample p{5, 5, 1.f};  // probe at (-495, 1005): clamped to (0, 79)
  EXPECT_FLOAT_EQ(evaluateFeature(img, p, 1.f, f), float((5 + 5) % 256) - 0.f);
  PixelFeature g{1e6f, -1e6f, 1, 1};
  EXPECT_FLOAT_EQ(evaluateFeature(img, p, 1.f, g), 5.f - 0.f);  // clamped to (99, 0): channel 1 = v = 0
}

TEST(PixelFeature, ZeroOffsetSameChannelIsZero) {
  const cv::Mat img = gradientImage(50, 50);
  EXPECT_FLOAT_EQ(evaluateFeature(img, {10, 10, 1.f}, 1.f, PixelFeature{0.f, 0.f, 2, 2}), 0.f);
}

TEST(Walsh, FunctionsAreOrthogonalAndOrderedBySequency) {
  for (int a = 0; a < 16; ++a) {
    int changes = 0;
    for (int x = 1; x < 16; ++x) changes += walsh16(a, x) != walsh16(a, x - 1);
    EXPECT_EQ(changes, a);
    for (int b = 0; b < 16; ++b) {
      int dot = 0;
      for (int x = 0; x < 16; ++x) dot += walsh16(a, x) * walsh16(b, x);
      EXPECT_EQ(dot, a == b ? 16 : 0);
    }
  }
}

TEST(WhtDescriptor, UniformPatchHasOnlyDcPerChannel) {
  cv::Mat img(64, 64, CV_8UC3, cv::Scalar(51, 102, 255));
  float d[kDescriptorSize];
  computeWhtDescriptor(img, {32, 32, 1.f}, WhtOptions{}, d);
  EXPECT_NEAR(d[0], 51.f / 255.f, 1e-5);
  EXPECT_NEAR(d[20], 102.f / 255.f, 1e-5);
  EXPECT_NEAR(d[40], 1.f, 1e-5);
  for (int c = 0; c < 3; ++c)
    for (int k = 1; k < kWhtPerChannel; ++k) EXPECT_NEAR(d[c * 20 + k], 0.f, 1e-6);
}

TEST(WhtDescriptor, HorizontalStepLoadsFirstHorizontalKernel) {
  cv::Mat img(200, 200, CV_8UC3, cv::Scalar(0, 0, 0));
  img.colRange(100, 200).setTo(cv::Scalar(255, 255, 255));
  float d[kDescriptorSize];
  WhtOptions o;  // at 2 m the patch is 32 px wide; centred on the edge
  computeWhtDescriptor(img, {100, 100, 2.f}, o, d);
  EXPECT_NEAR(d[0], 0.5f, 1e-5);             // DC: half white
  EXPECT_NEAR(std::fabs(d[1]), 0.5f, 1e-5);  // kernel (0,1): one sign change along x
  EXPECT_NEAR(d[2], 0.f, 1e-6);              // kernel (1,0): vertical, sees no change
}

TEST(WhtDescriptor, PatchScalesWithDepthAndStaysInsideImageAtBorders) {
  cv::Mat img(120, 160, CV_8UC3);
  cv::randu(img, 0, 255);
  float a[kDescriptorSize], b[kDescriptorSize];
  computeWhtDescriptor(img, {0, 0, 0.5f}, WhtOptions{}, a);  // corner, largest patch: clamped reads
  computeWhtDescriptor(img, {159, 119, 8.f}, WhtOptions{}, b);
  for (int k = 0; k < kDescriptorSize; ++k) {
    EXPECT_TRUE(std::isfinite(a[k]));
    EXPECT_LE(std::fabs(b[k]), 1.f + 1e-6);
  }
}

TEST(PixelFeature, RoundToPixelIsFloorOfXPlusHalf) {
  for (float x : {0.f, 0.49f, 0.5f, 0.51f, 1.f, 99.45f, 99.5f, -0.49f, -0.5f, -0.51f, -1.5f, -2.7f, 3e9f, -3e9f})
    EXPECT_EQ(roundToPixel(x), static_cast<int>(std::floor(std::min(std::max(x, -1e6f), 1e6f) + 0.5f))) << x;
}
