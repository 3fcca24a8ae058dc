#include "common/plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace btrf {
namespace plot {
namespace {

constexpr int kWidth = 800, kHeight = 580, kLeft = 80, kRight = 30, kTop = 72, kBottom = 70;

std::string format(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), std::fabs(v) >= 100 || v == std::floor(v) ? "%.0f" : "%.1f", v);
  return buf;
}

}  // namespace

void writeLinePlot(const std::string& path, const Axes& axes, const std::vector<Series>& series) {
  cv::Mat img(kHeight, kWidth, CV_8UC3, cv::Scalar(255, 255, 255));
  const double x0 = axes.log2_x ? std::log2(axes.x_min) : axes.x_min;
  const double x1 = axes.log2_x ? std::log2(axes.x_max) : axes.x_max;
  auto px = [&](double x) {
    const double xv = axes.log2_x ? std::log2(std::max(x, 1e-12)) : x;
    return kLeft + (xv - x0) / (x1 - x0) * (kWidth - kLeft - kRight);
  };
  auto py = [&](double y) {
    return kHeight - kBottom - (y - axes.y_min) / (axes.y_max - axes.y_min) * (kHeight - kTop - kBottom);
  };
  const cv::Scalar grid(225, 225, 225), black(0, 0, 0);
  for (int k = 0; k <= 10; ++k) {  // horizontal grid and y tick labels
    const double yv = axes.y_min + k * (axes.y_max - axes.y_min) / 10;
    cv::line(img, {kLeft, int(py(yv))}, {kWidth - kRight, int(py(yv))}, grid, 1);
    cv::putText(img, format(yv), {34, int(py(yv)) + 5}, cv::FONT_HERSHEY_SIMPLEX, 0.45, black, 1, cv::LINE_AA);
  }
  std::vector<double> xticks;  // powers of two on a log2 axis, ten steps otherwise
  if (axes.log2_x) {
    for (double v = std::pow(2.0, std::ceil(x0)); v <= axes.x_max * (1 + 1e-9); v *= 2) xticks.push_back(v);
  } else {
    for (int k = 0; k <= 10; ++k) xticks.push_back(axes.x_min + k * (axes.x_max - axes.x_min) / 10);
  }
  for (double xv : xticks) {
    cv::line(img, {int(px(xv)), kTop}, {int(px(xv)), kHeight - kBottom}, grid, 1);
    cv::putText(img, format(xv), {int(px(xv)) - 12, kHeight - kBottom + 20}, cv::FONT_HERSHEY_SIMPLEX, 0.45, black, 1,
                cv::LINE_AA);
  }
  cv::rectangle(img, {kLeft, kTop}, {kWidth - kRight, kHeight - kBottom}, black, 1);
  cv::putText(img, axes.title, {kLeft, 32}, cv::FONT_HERSHEY_SIMPLEX, 0.7, black, 2, cv::LINE_AA);
  int baseline = 0;
  const int label_width = cv::getTextSize(axes.x_label, cv::FONT_HERSHEY_SIMPLEX, 0.55, 1, &baseline).width;
  cv::putText(img, axes.x_label, {(kLeft + kWidth - kRight - label_width) / 2, kHeight - 20}, cv::FONT_HERSHEY_SIMPLEX,
              0.55, black, 1, cv::LINE_AA);
  cv::Mat ylab(30, kHeight, CV_8UC3, cv::Scalar(255, 255, 255));
  cv::putText(ylab, axes.y_label, {kHeight / 2 - 100, 20}, cv::FONT_HERSHEY_SIMPLEX, 0.55, black, 1, cv::LINE_AA);
  cv::rotate(ylab, ylab, cv::ROTATE_90_COUNTERCLOCKWISE);
  ylab.copyTo(img(cv::Rect(0, 0, ylab.cols, ylab.rows)));
  int legend_x = kLeft;  // one row under the title, outside the plot area

  for (const Series& s : series) {
    std::vector<cv::Point> pts;
    for (size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
      if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) continue;
      pts.emplace_back(int(px(std::clamp(s.x[i], axes.x_min, axes.x_max))),
                       int(py(std::clamp(s.y[i], axes.y_min, axes.y_max))));
    }
    if (pts.size() > 1) cv::polylines(img, pts, false, s.color, 2, cv::LINE_AA);
    if (s.markers)
      for (const auto& p : pts) cv::circle(img, p, 4, s.color, cv::FILLED, cv::LINE_AA);
    cv::line(img, {legend_x, 55}, {legend_x + 30, 55}, s.color, 3);
    cv::putText(img, s.label, {legend_x + 38, 60}, cv::FONT_HERSHEY_SIMPLEX, 0.5, black, 1, cv::LINE_AA);
    legend_x += 38 + cv::getTextSize(s.label, cv::FONT_HERSHEY_SIMPLEX, 0.5, 1, &baseline).width + 30;
  }
  if (!cv::imwrite(path, img)) throw std::runtime_error("cannot write plot " + path);
}

Series cumulative(const std::string& label, const std::vector<double>& values, double max, cv::Scalar color) {
  Series s;
  s.label = label;
  s.color = color;
  std::vector<double> sorted(values);
  std::sort(sorted.begin(), sorted.end());
  const int steps = 200;
  for (int k = 0; k <= steps; ++k) {
    const double t = max * k / steps;
    const auto n = std::upper_bound(sorted.begin(), sorted.end(), t) - sorted.begin();
    s.x.push_back(t);
    s.y.push_back(sorted.empty() ? 0.0 : 100.0 * n / sorted.size());
  }
  return s;
}

}  // namespace plot
}  // namespace btrf
