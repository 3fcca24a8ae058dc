#pragma once
// Small line plots written as PNG with OpenCV drawing (no plotting dependency).
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace btrf {
namespace plot {

struct Series {
  std::string label;
  std::vector<double> x;
  std::vector<double> y;
  cv::Scalar color{200, 80, 20};  // BGR
  bool markers = false;
};

struct Axes {
  std::string title;
  std::string x_label;
  std::string y_label;
  double x_min = 0, x_max = 1, y_min = 0, y_max = 1;
  bool log2_x = false;  // x axis in log2 scale (for N_max)
};

// Throws std::runtime_error when the file cannot be written.
void writeLinePlot(const std::string& path, const Axes& axes, const std::vector<Series>& series);

// Cumulative distribution: for each threshold in [0, max], % of values <= threshold (values may be inf).
Series cumulative(const std::string& label, const std::vector<double>& values, double max, cv::Scalar color);

}  // namespace plot
}  // namespace btrf
