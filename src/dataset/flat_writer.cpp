// The flat-folder writer (see flat_writer.h).
#include "btrf/dataset/flat_writer.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include <opencv2/imgcodecs.hpp>

#include "btrf/error.h"

namespace btrf {
namespace {

void writeImage(const std::string& path, const cv::Mat& image) {
  bool ok = false;
  try {
    ok = cv::imwrite(path, image);
  } catch (const cv::Exception& e) {
    throw Error("cannot write " + path + ": " + e.what());
  }
  if (!ok) throw Error("cannot write " + path);
}

}  // namespace

std::string flatFrameStem(int index) {
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "frame-%06d", index);
  return buffer;
}

void createFolder(const std::string& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec || !std::filesystem::is_directory(dir))
    throw Error("cannot create folder " + dir + (ec ? ": " + ec.message() : std::string()));
}

std::string matrixText(const Eigen::MatrixXd& m) {
  std::string text;
  char buffer[32];
  for (int r = 0; r < m.rows(); ++r) {
    for (int c = 0; c < m.cols(); ++c) {
      std::snprintf(buffer, sizeof(buffer), c ? " %.9e" : "%.9e", m(r, c));
      text += buffer;
    }
    text += '\n';
  }
  return text;
}

void writeTextFile(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << text;
  out.close();
  if (!out) throw Error("cannot write " + path);
}

cv::Mat depthToMillimetres(const cv::Mat& depth_m) {
  if (depth_m.type() != CV_32FC1) throw Error("depthToMillimetres: depth must be CV_32FC1 metres");
  cv::Mat out(depth_m.size(), CV_16UC1);
  for (int r = 0; r < depth_m.rows; ++r) {
    const float* in = depth_m.ptr<float>(r);
    uint16_t* o = out.ptr<uint16_t>(r);
    for (int c = 0; c < depth_m.cols; ++c) {
      const double mm = std::isfinite(in[c]) && in[c] > 0.f ? std::round(in[c] * 1000.0) : 0.0;
      o[c] = static_cast<uint16_t>(std::min(65534.0, std::max(0.0, mm)));
    }
  }
  return out;
}

void writeFlatIntrinsics(const std::string& dir, const CameraModel& camera) {
  Eigen::Matrix3d k = Eigen::Matrix3d::Identity();
  k(0, 0) = camera.fx;
  k(1, 1) = camera.fy;
  k(0, 2) = camera.cx;
  k(1, 2) = camera.cy;
  writeTextFile(dir + "/camera-intrinsics.txt", matrixText(k));
}

void writeFlatFrame(const std::string& dir, int index, const RgbdFrame& frame) {
  const std::string stem = dir + "/" + flatFrameStem(index);
  writeImage(stem + ".color.png", frame.color);
  if (!frame.depth.empty()) writeImage(stem + ".depth.png", depthToMillimetres(frame.depth));
  if (frame.has_pose) writeTextFile(stem + ".pose.txt", matrixText(frame.world_from_camera));
}

}  // namespace btrf
