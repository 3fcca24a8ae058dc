// libFuzzer target: a ROS colour image, depth image and camera_info into a core frame
// (btrf::ros::frameFromMessages, what the nodelet runs on every synchronized triple). Every field comes from
// the fuzz bytes: encodings (one of the usual ones or any string), endianness, width, height, step, data of
// any length, K, camera_info size, depth present or not. Built from src/ros/conversions.cpp and the ROS
// message headers only (no roscpp).
#include <cmath>
#include <cstdint>
#include <string>

#include <fuzzer/FuzzedDataProvider.h>

#include "btrf/error.h"
#include "btrf/ros/conversions.h"

namespace {

std::string pickEncoding(FuzzedDataProvider& in) {
  static const char* const kEncodings[] = {"bgr8",  "rgb8",  "mono8", "16UC1", "mono16", "32FC1",
                                           "bgra8", "8UC3",  "16SC1", "64FC1", "yuv422", ""};
  constexpr size_t kCount = sizeof(kEncodings) / sizeof(kEncodings[0]);
  const size_t pick = in.ConsumeIntegralInRange<size_t>(0, kCount);
  return pick < kCount ? kEncodings[pick] : in.ConsumeRandomLengthString(16);
}

void fillImage(FuzzedDataProvider& in, sensor_msgs::Image& image, bool depth) {
  image.header.frame_id = in.ConsumeBool() ? "camera" : "";
  image.header.stamp.sec = in.ConsumeIntegral<uint32_t>();
  image.header.stamp.nsec = in.ConsumeIntegralInRange<uint32_t>(0, 999999999);
  image.encoding = in.ConsumeBool() ? (depth ? "16UC1" : "bgr8") : pickEncoding(in);
  image.is_bigendian = in.ConsumeBool();
  // Mostly small sizes (what fits the data), sometimes anything.
  if (in.ConsumeBool()) {
    image.width = in.ConsumeIntegral<uint32_t>();
    image.height = in.ConsumeIntegral<uint32_t>();
    image.step = in.ConsumeIntegral<uint32_t>();
  } else {
    image.width = in.ConsumeIntegralInRange<uint32_t>(0, 12);
    image.height = in.ConsumeIntegralInRange<uint32_t>(0, 12);
    image.step = image.width * in.ConsumeIntegralInRange<uint32_t>(0, 5) + in.ConsumeIntegralInRange<uint32_t>(0, 3);
  }
  const size_t length = in.ConsumeIntegralInRange<size_t>(0, 4096);
  image.data = in.ConsumeBytes<uint8_t>(length);
}

double consumeDouble(FuzzedDataProvider& in) {
  switch (in.ConsumeIntegralInRange<int>(0, 3)) {
    case 0: return in.ConsumeFloatingPoint<double>();
    case 1: return std::nan("");
    default: return in.ConsumeFloatingPointInRange<double>(0.0, 700.0);
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  FuzzedDataProvider in(data, size);
  sensor_msgs::Image color, depth;
  sensor_msgs::CameraInfo info;
  const bool with_depth = in.ConsumeBool();
  fillImage(in, color, false);
  if (with_depth) fillImage(in, depth, true);
  const bool info_from_image = in.ConsumeBool();
  info.width = info_from_image ? color.width : in.ConsumeIntegral<uint32_t>();
  info.height = info_from_image ? color.height : in.ConsumeIntegral<uint32_t>();
  for (double& k : info.K) k = consumeDouble(in);
  info.D.resize(in.ConsumeIntegralInRange<size_t>(0, 8));
  for (double& d : info.D) d = consumeDouble(in);
  // Binning, ROI and P (image_geometry), and whether the topic is a rectified one: the last bytes of an input, so
  // that the older corpus entries keep their meaning.
  for (double& p : info.P) p = consumeDouble(in);
  info.binning_x = in.ConsumeIntegralInRange<uint32_t>(0, 9);
  info.binning_y = in.ConsumeIntegralInRange<uint32_t>(0, 9);
  if (in.ConsumeBool()) {
    info.roi.x_offset = in.ConsumeIntegral<uint32_t>();
    info.roi.y_offset = in.ConsumeIntegral<uint32_t>();
    info.roi.width = in.ConsumeIntegral<uint32_t>();
    info.roi.height = in.ConsumeIntegral<uint32_t>();
  }
  const bool rectified = in.ConsumeBool();
  try {
    const btrf::RgbdFrame frame =
        btrf::ros::frameFromMessages(color, info, with_depth ? &depth : nullptr, rectified);
    // What the conversion promises: 8-bit BGR of the message's size, depth in metres of the same size.
    if (frame.color.type() != CV_8UC3 || frame.color.cols != static_cast<int>(color.width) ||
        frame.color.rows != static_cast<int>(color.height))
      __builtin_trap();
    if (with_depth && (frame.depth.type() != CV_32FC1 || frame.depth.size() != frame.color.size())) __builtin_trap();
    double sum = 0.0;  // read every pixel: ASan checks that the wrapped buffer is large enough
    for (int r = 0; r < frame.color.rows; ++r)
      for (int c = 0; c < frame.color.cols * 3; ++c) sum += frame.color.ptr<uint8_t>(r)[c];
    if (with_depth)
      for (int r = 0; r < frame.depth.rows; ++r)
        for (int c = 0; c < frame.depth.cols; ++c) {
          const float z = frame.depth.at<float>(r, c);
          if (!std::isnan(z) && !(z > 0.f && std::isfinite(z))) __builtin_trap();  // valid depth is positive
        }
    (void)btrf::ros::hasDistortion(info);
    (void)sum;
  } catch (const btrf::Error&) {
  }
  return 0;
}
