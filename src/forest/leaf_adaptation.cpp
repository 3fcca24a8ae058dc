#include "btrf/forest/leaf_adaptation.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include <Eigen/LU>  // determinant
#include <omp.h>

#include "btrf/error.h"
#include "btrf/forest/leaf_statistics.h"
#include "btrf/util/seed.h"

namespace btrf {
namespace {

// A finite rigid transform: last row 0 0 0 1, rotation orthonormal with determinant +1 (within 1e-3).
bool isRigid(const Eigen::Matrix4d& m) {
  if (!m.allFinite()) return false;
  if ((m.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).cwiseAbs().maxCoeff() > 1e-6) return false;
  const Eigen::Matrix3d r = m.topLeftCorner<3, 3>();
  return (r.transpose() * r - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() < 1e-3 && r.determinant() > 0.0;
}

constexpr uint64_t kReservoirStream = 0xA5A5A5A5ULL;

}  // namespace

void LeafAdaptationOptions::validate() const {
  auto check = [](bool ok, const char* what) {
    if (!ok) throw Error(std::string("invalid leaf adaptation option: ") + what);
  };
  check(reservoir_size >= 1 && reservoir_size <= 1000000, "reservoir_size must be in [1, 1e6]");
  check(pixels_per_frame >= 1 && pixels_per_frame <= 1000000, "pixels_per_frame must be in [1, 1e6]");
  check(threads >= 0, "threads must be >= 0");
}

LeafAdapter::LeafAdapter(const Forest& structure, const LeafAdaptationOptions& options)
    : trees_(structure.trees()),
      training_(structure.trainingOptions()),
      camera_(structure.camera()),
      calibration_(structure.poseCalibration()),
      options_(options) {
  options_.validate();
  if (trees_.empty()) throw Error("leaf adaptation needs a forest with at least one tree");
  reset();
}

void LeafAdapter::reset() {
  reservoirs_.assign(trees_.size(), {});
  for (size_t t = 0; t < trees_.size(); ++t) {
    Tree& tree = trees_[t];
    tree.leaves.assign(tree.leaves.size(), TreeLeaf{});
    tree.resetDescriptors();
    reservoirs_[t].resize(tree.leaves.size());
  }
  dirty_.clear();
  rng_.seed(mixSeed(options_.seed ^ kReservoirStream));
  frames_ = 0;
  samples_seen_ = 0;
}

// Reservoir sampling (Vitter's algorithm R): the first reservoir_size samples are kept, then sample k (1-based)
// replaces a uniformly chosen one with probability reservoir_size / k. Capacity grows to reservoir_size at most.
void LeafAdapter::insert(int tree, int32_t leaf, const Eigen::Vector3f& point, const int16_t* descriptor) {
  Reservoir& r = reservoirs_[tree][leaf];
  ++r.seen;
  const size_t cap = static_cast<size_t>(options_.reservoir_size);
  size_t slot = r.points.size();
  if (slot < cap) {
    if (slot == r.points.capacity()) {
      const size_t grown = std::min(cap, std::max<size_t>(4, 2 * slot));
      r.points.reserve(grown);
      r.descriptors.reserve(grown * kDescriptorSize);
    }
    r.points.push_back(point);
    r.descriptors.insert(r.descriptors.end(), descriptor, descriptor + kDescriptorSize);
  } else {
    slot = std::uniform_int_distribution<uint64_t>(0, r.seen - 1)(rng_);
    if (slot >= cap) return;  // not kept: the leaf is unchanged
    r.points[slot] = point;
    std::copy(descriptor, descriptor + kDescriptorSize, r.descriptors.begin() + slot * kDescriptorSize);
  }
  if (!r.dirty) {
    r.dirty = true;
    dirty_.emplace_back(tree, leaf);
  }
}

int64_t LeafAdapter::addFrame(const RgbdFrame& frame, const Eigen::Matrix4d& world_from_camera) {
  frame.validate();
  if (frame.depth.empty()) throw Error("leaf adaptation frame " + frame.name + " has no depth");
  if (!isRigid(world_from_camera))
    throw Error("leaf adaptation frame " + frame.name + ": world_from_camera is not a finite rigid transform");
  std::mt19937_64 pixel_rng(mixSeed(mixSeed(options_.seed) + static_cast<uint64_t>(frames_)));
  std::vector<LabelledPixel> pixels;
  pixels.reserve(options_.pixels_per_frame);
  sampleLabelledPixels(frame, world_from_camera, options_.pixels_per_frame, &pixel_rng, &pixels);
  ++frames_;

  // Descriptors and leaves in parallel, insertion in pixel order: the result does not depend on the threads.
  const size_t n = pixels.size();
  const size_t t_count = trees_.size();
  const float offset_scale = static_cast<float>(frame.camera.fx / camera_.fx);
  std::vector<int16_t> descriptors(n * kDescriptorSize);
  std::vector<int32_t> leaves(n * t_count);
  const int threads = options_.threads > 0 ? options_.threads : omp_get_max_threads();
#pragma omp parallel for schedule(dynamic, 64) num_threads(threads)
  for (long i = 0; i < static_cast<long>(n); ++i) {
    const PixelSample& p = pixels[i].pixel;
    float values[kDescriptorSize];
    computeWhtDescriptor(frame.color, p, training_.wht, values);
    QueryDescriptor q;
    quantizeQuery(values, &q);
    std::copy(q.v, q.v + kDescriptorSize, descriptors.begin() + i * kDescriptorSize);
    for (size_t t = 0; t < t_count; ++t) leaves[i * t_count + t] = trees_[t].descend(frame.color, p, offset_scale / p.depth);
  }
  for (size_t t = 0; t < t_count; ++t)
    for (size_t i = 0; i < n; ++i)
      insert(static_cast<int>(t), leaves[i * t_count + t], pixels[i].label, descriptors.data() + i * kDescriptorSize);
  samples_seen_ += static_cast<int64_t>(n * t_count);
  return static_cast<int64_t>(n);
}

// The trainer's leaf statistic over the reservoir; count: the samples that reached the leaf.
void LeafAdapter::recompute(int tree, int32_t leaf) {
  const Reservoir& r = reservoirs_[tree][leaf];
  TreeLeaf& out = trees_[tree].leaves[leaf];
  const uint32_t n = static_cast<uint32_t>(r.points.size());
  setLeafPosition(
      n, [&](uint32_t i) -> const Eigen::Vector3f& { return r.points[i]; }, training_.leaf_mode_radius_m, &out);
  out.count = static_cast<uint32_t>(std::min<uint64_t>(r.seen, std::numeric_limits<uint32_t>::max()));
  if (n == 0) out = TreeLeaf{};
  float mean[kDescriptorSize];
  for (int k = 0; k < kDescriptorSize; ++k) {
    int64_t sum = 0;
    for (uint32_t i = 0; i < n; ++i) sum += r.descriptors[size_t(i) * kDescriptorSize + k];
    mean[k] = static_cast<float>(static_cast<double>(sum) / std::max<uint32_t>(n, 1) / descriptorScale(k));
  }
  trees_[tree].setDescriptor(leaf, mean);
}

int64_t LeafAdapter::updateLeaves(int64_t max_leaves) {
  const size_t count = max_leaves <= 0 ? dirty_.size() : std::min<size_t>(dirty_.size(), max_leaves);
  std::vector<std::pair<int, int32_t>> batch(dirty_.begin(), dirty_.begin() + count);
  dirty_.erase(dirty_.begin(), dirty_.begin() + count);
  for (const auto& [tree, leaf] : batch) reservoirs_[tree][leaf].dirty = false;
  const int threads = options_.threads > 0 ? options_.threads : omp_get_max_threads();
#pragma omp parallel for schedule(dynamic, 16) num_threads(threads)
  for (long k = 0; k < static_cast<long>(batch.size()); ++k) recompute(batch[k].first, batch[k].second);
  return static_cast<int64_t>(count);
}

Forest LeafAdapter::forest() const {
  Forest out(trees_, training_, camera_);
  out.setPoseCalibration(calibration_);
  return out;
}

LeafAdaptationStats LeafAdapter::stats() const {
  LeafAdaptationStats s;
  s.frames = frames_;
  s.leaves_dirty = static_cast<int64_t>(dirty_.size());
  s.samples_seen = samples_seen_;
  for (size_t t = 0; t < trees_.size(); ++t) {
    s.leaves_total += static_cast<int64_t>(trees_[t].leaves.size());
    for (const TreeLeaf& l : trees_[t].leaves) s.leaves_filled += l.count > 0;
    for (const Reservoir& r : reservoirs_[t]) {
      s.samples += static_cast<int64_t>(r.points.size());
      s.bytes += static_cast<int64_t>(sizeof(Reservoir) + r.points.capacity() * sizeof(Eigen::Vector3f) +
                                      r.descriptors.capacity() * sizeof(int16_t));
    }
  }
  return s;
}

}  // namespace btrf
