#pragma once
// Small dataset folders of each layout, written once per process into the scratch folder, for the dataset
// reader targets: the fuzzed text file is written into a copy of one of them and the folder opened with
// btrf::openDataset, as the tools do.
#include <string>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "fuzz_util.h"

namespace btrf_fuzz {

constexpr int kWidth = 8;
constexpr int kHeight = 6;

inline void writeImages(const fs::path& color, const fs::path& depth) {
  fs::create_directories(color.parent_path());
  fs::create_directories(depth.parent_path());
  cv::Mat c(kHeight, kWidth, CV_8UC3, cv::Scalar(10, 120, 230));
  cv::Mat d(kHeight, kWidth, CV_16UC1, cv::Scalar(1500));
  cv::imwrite(color.string(), c);
  cv::imwrite(depth.string(), d);
}

inline const std::string kIdentityPose = "1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n";

inline void writeFrame(const fs::path& folder, const std::string& stem) {
  writeImages(folder / (stem + ".color.png"), folder / (stem + ".depth.png"));
  writeFile(folder / (stem + ".pose.txt"), kIdentityPose);
}

// DIR/seq-01/frame-00000{0,1}, DIR/seq-02/frame-000000 (7-Scenes).
inline fs::path sevenScenesDir() {
  static const fs::path dir = [] {
    const fs::path d = scratchDir() / "seven";
    writeFrame(d / "seq-01", "frame-000000");
    writeFrame(d / "seq-01", "frame-000001");
    writeFrame(d / "seq-02", "frame-000000");
    return d;
  }();
  return dir;
}

// DIR/frame-00000{0,1,2} (flat).
inline fs::path flatDir() {
  static const fs::path dir = [] {
    const fs::path d = scratchDir() / "flat";
    for (const char* stem : {"frame-000000", "frame-000001", "frame-000002"}) writeFrame(d, stem);
    return d;
  }();
  return dir;
}

// DIR/rgb/{1.0,1.5}.png, DIR/depth/{1.0,1.5}.png and their lists (TUM RGB-D).
inline fs::path tumDir() {
  static const fs::path dir = [] {
    const fs::path d = scratchDir() / "tum";
    writeImages(d / "rgb" / "1.000000.png", d / "depth" / "1.000000.png");
    writeImages(d / "rgb" / "1.500000.png", d / "depth" / "1.500000.png");
    writeFile(d / "rgb.txt", "# rgb\n1.000000 rgb/1.000000.png\n1.500000 rgb/1.500000.png\n");
    writeFile(d / "depth.txt", "# depth\n1.001000 depth/1.000000.png\n1.499000 depth/1.500000.png\n");
    writeFile(d / "groundtruth.txt", "# gt\n1.0 0 0 0 0 0 0 1\n1.5 0.1 0 0 0 0 0 1\n");
    return d;
  }();
  return dir;
}

}  // namespace btrf_fuzz
