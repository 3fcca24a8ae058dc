#pragma once
// What the trainer and the leaf adapter share: the labelled pixels drawn from a frame, and a leaf's position,
// spread and count from the scene coordinates of its samples (the trainer's leaf statistic, Meng et al. 2017
// sec. III-B, with the densest-mode option of TrainingOptions::leaf_mode_radius_m).
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include <Eigen/Core>

#include "btrf/forest/features.h"
#include "btrf/forest/tree.h"
#include "btrf/forest/tree_grower.h"  // LabelStats
#include "btrf/geometry/frame.h"

namespace btrf {

struct LabelledPixel {
  PixelSample pixel;
  Eigen::Vector3f label = Eigen::Vector3f::Zero();  // scene coordinate: world_from_camera * unproject(u, v, D)
};

// Appends up to n pixels with valid depth drawn uniformly from the frame's depth image with *rng (at most 50 n
// draws; a pixel may repeat), labelled with their scene coordinates.
void sampleLabelledPixels(const RgbdFrame& frame, const Eigen::Matrix4d& world_from_camera, int n,
                          std::mt19937_64* rng, std::vector<LabelledPixel>* out);

// Mean shift with a flat kernel of radius_m from the mean and from up to 16 evenly spaced samples (at most 1024
// samples considered); returns the mode with the most samples within the radius. label(i), i in [0, n): a
// sample's scene coordinate.
template <typename LabelAt>
Eigen::Vector3f densestMode(uint32_t n, const LabelAt& label, const Eigen::Vector3f& mean, double radius_m) {
  const uint32_t stride = std::max<uint32_t>(1, n / 1024);
  const float r2 = static_cast<float>(radius_m * radius_m);
  std::vector<Eigen::Vector3f> starts{mean};
  for (uint32_t k = 0; k < 16 && k < n; ++k) starts.push_back(label(k * n / std::min<uint32_t>(n, 16)));
  Eigen::Vector3f best = mean;
  int best_support = -1;
  for (Eigen::Vector3f m : starts) {
    int support = 0;
    for (int it = 0; it < 10; ++it) {
      Eigen::Vector3f sum = Eigen::Vector3f::Zero();
      support = 0;
      for (uint32_t i = 0; i < n; i += stride) {
        const Eigen::Vector3f& x = label(i);
        if ((x - m).squaredNorm() <= r2) {
          sum += x;
          ++support;
        }
      }
      if (support == 0) break;
      const Eigen::Vector3f next = sum / static_cast<float>(support);
      const bool converged = (next - m).squaredNorm() < 1e-8f;
      m = next;
      if (converged) break;
    }
    if (support > best_support) {
      best_support = support;
      best = m;
    }
  }
  return best;
}

// A leaf's count (n), position (the mean of the n labels, or their densest mode when mode_radius_m > 0 and
// n > 2) and spread (sqrt of the mean squared distance to the mean). The descriptor is left alone.
template <typename LabelAt>
void setLeafPosition(uint32_t n, const LabelAt& label, double mode_radius_m, TreeLeaf* leaf) {
  LabelStats st;
  for (uint32_t i = 0; i < n; ++i) st.add(label(i));
  leaf->count = static_cast<uint32_t>(st.n);
  leaf->position = (st.sum / std::max<int64_t>(st.n, 1)).cast<float>();
  if (mode_radius_m > 0.0 && st.n > 2) leaf->position = densestMode(n, label, leaf->position, mode_radius_m);
  leaf->spread = static_cast<float>(std::sqrt(st.variance()));
}

}  // namespace btrf
