#include "btrf/forest/features.h"

#include <algorithm>

#include "btrf/error.h"

namespace btrf {
namespace {

constexpr int kGrid = 16;
constexpr int kMaxOrder = 6;  // 1D sequencies 0..5 are enough for the 20 kernels

// Rows of the 16x16 Hadamard matrix sorted by sequency (number of sign changes).
struct WalshTable {
  std::array<std::array<int8_t, kGrid>, kGrid> w{};
  WalshTable() {
    std::array<std::array<int8_t, kGrid>, kGrid> h{};
    for (int r = 0; r < kGrid; ++r)
      for (int c = 0; c < kGrid; ++c) h[r][c] = (__builtin_popcount(r & c) % 2) ? -1 : 1;
    for (int r = 0; r < kGrid; ++r) {
      int changes = 0;
      for (int c = 1; c < kGrid; ++c) changes += h[r][c] != h[r][c - 1];
      w[changes] = h[r];  // sequencies of a Hadamard matrix are a permutation of 0..15
    }
  }
};

const WalshTable& walshTable() {
  static const WalshTable table;
  return table;
}

// The (vertical, horizontal) sequency pairs of the 20 kernels, in zig-zag order.
constexpr std::array<std::array<int, 2>, kWhtPerChannel> kKernels = {
    {{0, 0}, {0, 1}, {1, 0}, {0, 2}, {1, 1}, {2, 0}, {0, 3}, {1, 2}, {2, 1}, {3, 0},
     {0, 4}, {1, 3}, {2, 2}, {3, 1}, {4, 0}, {0, 5}, {1, 4}, {2, 3}, {3, 2}, {4, 1}}};

}  // namespace

void WhtOptions::validate() const {
  if (!(patch_size_pm > 0.f) || !(min_side_px >= 1.f) || !(max_side_px >= min_side_px))
    throw Error("invalid WHT options: need patch_size_pm > 0 and 1 <= min_side_px <= max_side_px");
}

int walsh16(int k, int x) {
  return walshTable().w.at(k).at(x);
}

void computeWhtDescriptor(const cv::Mat& color, const PixelSample& p, const WhtOptions& options, float* out) {
  const auto& w = walshTable().w;
  const float side = std::clamp(options.patch_size_pm / p.depth, options.min_side_px, options.max_side_px);
  const float step = side / kGrid;
  const float origin_u = p.u - 0.5f * side + 0.5f * step;
  const float origin_v = p.v - 0.5f * side + 0.5f * step;
  std::array<int, kGrid> cols{};
  for (int x = 0; x < kGrid; ++x)
    cols[x] = std::clamp(static_cast<int>(std::lround(origin_u + x * step)), 0, color.cols - 1);

  // rows[c][y][j]: projection of grid row y of channel c on the 1D Walsh function j.
  float rows[3][kGrid][kMaxOrder];
  for (int y = 0; y < kGrid; ++y) {
    const int v = std::clamp(static_cast<int>(std::lround(origin_v + y * step)), 0, color.rows - 1);
    const uint8_t* row = color.ptr<uint8_t>(v);
    float acc[3][kMaxOrder] = {};
    for (int x = 0; x < kGrid; ++x) {
      const uint8_t* px = row + 3 * cols[x];
      for (int j = 0; j < kMaxOrder; ++j) {
        const float s = w[j][x];
        acc[0][j] += s * px[0];
        acc[1][j] += s * px[1];
        acc[2][j] += s * px[2];
      }
    }
    for (int c = 0; c < 3; ++c)
      for (int j = 0; j < kMaxOrder; ++j) rows[c][y][j] = acc[c][j];
  }
  constexpr float kNorm = 1.f / (255.f * kGrid * kGrid);
  for (int c = 0; c < 3; ++c) {
    for (int k = 0; k < kWhtPerChannel; ++k) {
      const int i = kKernels[k][0];
      const int j = kKernels[k][1];
      float sum = 0.f;
      for (int y = 0; y < kGrid; ++y) sum += w[i][y] * rows[c][y][j];
      out[c * kWhtPerChannel + k] = sum * kNorm;
    }
  }
}

}  // namespace btrf
