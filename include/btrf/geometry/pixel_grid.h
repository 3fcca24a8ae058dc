#pragma once
// Image points bucketed by square pixel cells (compressed rows): the points within a radius of a pixel without a
// pass over all of them. The RGB label refinement (keypoints of the training frames) and the guided matching
// (projected map points) search with it.
#include <algorithm>
#include <cmath>
#include <utility>
#include <vector>

#include <Eigen/Core>

namespace btrf {

class PixelGrid {
 public:
  PixelGrid() = default;
  // Points of a width x height image, cells of `cell` pixels (> 0); points outside the image go to the border
  // cells. The grid keeps a copy of the points.
  PixelGrid(std::vector<Eigen::Vector2f> points, int width, int height, double cell)
      : points_(std::move(points)), cell_(cell) {
    cols_ = std::max(1, static_cast<int>(std::ceil(width / cell)));
    rows_ = std::max(1, static_cast<int>(std::ceil(height / cell)));
    std::vector<int> cell_of(points_.size());
    first_.assign(static_cast<size_t>(cols_) * rows_ + 1, 0);
    for (size_t i = 0; i < points_.size(); ++i) {
      cell_of[i] = cellIndex(column(points_[i].x()), row(points_[i].y()));
      ++first_[cell_of[i] + 1];
    }
    for (size_t c = 1; c < first_.size(); ++c) first_[c] += first_[c - 1];
    index_.resize(points_.size());
    std::vector<int> fill(first_.begin(), first_.end() - 1);
    for (size_t i = 0; i < points_.size(); ++i) index_[fill[cell_of[i]]++] = static_cast<int>(i);
  }

  size_t size() const { return points_.size(); }
  const Eigen::Vector2f& point(int i) const { return points_[i]; }

  // Calls f(i) for every point i within `radius` pixels of (u, v), cell by cell (row-major), in insertion order
  // within a cell.
  template <typename F>
  void forEachWithin(double u, double v, double radius, F&& f) const {
    if (points_.empty()) return;
    const double r2 = radius * radius;
    const int c0 = column(u - radius), c1 = column(u + radius);
    const int r0 = row(v - radius), r1 = row(v + radius);
    for (int cy = r0; cy <= r1; ++cy)
      for (int cx = c0; cx <= c1; ++cx) {
        const int c = cellIndex(cx, cy);
        for (int k = first_[c]; k < first_[c + 1]; ++k) {
          const int i = index_[k];
          const double du = points_[i].x() - u, dv = points_[i].y() - v;
          if (du * du + dv * dv <= r2) f(i);
        }
      }
  }

 private:
  int column(double u) const { return std::clamp(static_cast<int>(std::floor(u / cell_)), 0, cols_ - 1); }
  int row(double v) const { return std::clamp(static_cast<int>(std::floor(v / cell_)), 0, rows_ - 1); }
  int cellIndex(int cx, int cy) const { return cy * cols_ + cx; }

  std::vector<Eigen::Vector2f> points_;
  double cell_ = 1.0;
  int cols_ = 1, rows_ = 1;
  std::vector<int> first_, index_;  // cell c holds index_[first_[c], first_[c + 1])
};

}  // namespace btrf
