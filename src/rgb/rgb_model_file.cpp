#include "btrf/rgb/rgb_model_file.h"

#include <cmath>
#include <cstring>

#include "btrf/error.h"
#include "btrf/forest/tree_codec.h"
#include "btrf/io/sealed_file.h"

namespace btrf {
namespace {

constexpr char kMagic[8] = {'B', 'T', 'R', 'F', 'R', 'G', 'B', 'M'};
// Node record: dim (u16), threshold (f32), child (i32).
constexpr size_t kNodeBytes = 2 + 4 + 4;

void writeOptionFields(ByteWriter& w, const RgbTrainingOptions& o) {
  for (int v : {o.num_trees, o.max_depth, o.balance_depth, o.num_features, o.min_samples_leaf, o.descriptor_dims,
                o.max_samples_per_tree, o.sift.max_keypoints, o.sift.octave_layers})
    w.put<int32_t>(v);
  for (double v : {o.min_spread_m, o.max_depth_step, o.sift.contrast_threshold, o.sift.edge_threshold, o.sift.sigma,
                   o.sift.image_scale})
    w.put<double>(v);
  w.put<uint64_t>(o.seed);
}

void readOptionFields(ByteReader& r, RgbTrainingOptions* o) {
  for (int* v : {&o->num_trees, &o->max_depth, &o->balance_depth, &o->num_features, &o->min_samples_leaf,
                 &o->descriptor_dims, &o->max_samples_per_tree, &o->sift.max_keypoints, &o->sift.octave_layers})
    *v = r.get<int32_t>();
  for (double* v : {&o->min_spread_m, &o->max_depth_step, &o->sift.contrast_threshold, &o->sift.edge_threshold,
                    &o->sift.sigma, &o->sift.image_scale})
    *v = r.getFiniteDouble();
  o->seed = r.get<uint64_t>();
}

// The RGB forest's part of the tree codec: one descriptor dimension per split, dims int8 values per leaf.
struct RgbTreeFormat {
  using Tree = RgbTree;
  int dims = kSiftSize;

  size_t nodeBytes() const { return kNodeBytes; }
  size_t descriptorBytes() const { return static_cast<size_t>(dims); }
  void writeSplit(ByteWriter& w, const RgbNode& n) const {
    w.put<uint16_t>(n.dim);
    w.put<float>(n.threshold);
  }
  void readSplit(ByteReader& r, RgbNode* n) const {
    n->dim = r.get<uint16_t>();
    n->threshold = r.getFinite();
  }
  void checkSplit(const ByteReader& r, const RgbNode& n) const {
    if (!n.isLeaf() && n.dim >= dims) r.fail("split dimension out of range");
  }
  void writeDescriptors(ByteWriter& w, const Tree& t) const { w.putBytes(t.descriptors.data(), t.descriptors.size()); }
  void readDescriptors(ByteReader& r, Tree* t) const {
    t->descriptors.resize(t->leaves.size() * dims);
    r.getBytes(t->descriptors.data(), t->descriptors.size());
  }
};

}  // namespace

std::vector<uint8_t> serializeRgbForest(const RgbForest& forest) {
  ByteWriter payload;
  writeModelHeader(payload, forest.trainingOptions(), forest.camera(), writeOptionFields);
  writePoseCalibration(payload, forest.poseCalibration());
  const DescriptorProjection& p = forest.projection();
  payload.put<int32_t>(p.dims());
  payload.put<uint8_t>(p.isIdentity() ? 0 : 1);
  if (!p.isIdentity()) {
    for (float v : p.mean()) payload.put<float>(v);
    for (float v : p.basis()) payload.put<float>(v);
  }
  const RgbPointMap& map = forest.pointMap();
  payload.put<uint64_t>(map.size());
  for (const Eigen::Vector3f& x : map.positions)
    for (int k = 0; k < 3; ++k) payload.put<float>(x[k]);
  payload.putBytes(map.descriptors.data(), map.descriptors.size());
  writeTrees(payload, forest.trees(), RgbTreeFormat{p.dims()});
  return sealPayload(kMagic, kRgbModelFormatVersion, payload.bytes);
}

RgbForest deserializeRgbForest(const std::vector<uint8_t>& bytes, const std::string& source) {
  uint32_t version = 0;
  ByteReader r = openModelPayload(bytes, kMagic, kRgbModelFormatVersion, source, "RGB model", &version);
  const auto header = readModelHeader<RgbTrainingOptions>(r, /*finite_camera=*/true, readOptionFields);
  const PoseCalibration calibration =
      version >= 2 ? readPoseCalibration(r, version) : PoseCalibration::defaultRgbFit();
  const RgbTrainingOptions& options = header.options;
  const int32_t dims = r.get<int32_t>();
  if (dims < 1 || dims > kSiftSize) r.fail("descriptor size out of range");
  const uint8_t has_basis = r.get<uint8_t>();
  if (has_basis > 1) r.fail("bad projection flag");
  DescriptorProjection projection;
  if (has_basis) {
    std::vector<float> mean(kSiftSize), basis(static_cast<size_t>(dims) * kSiftSize);
    for (float& v : mean) v = r.getFinite();
    for (float& v : basis) v = r.getFinite();
    projection = DescriptorProjection(std::move(mean), std::move(basis), dims);
  } else if (dims != kSiftSize) {
    r.fail("an identity projection must be 128-d");
  }
  if (dims != options.descriptor_dims) r.fail("descriptor size disagrees with the training options");
  RgbPointMap map;
  if (version >= 3) {
    const uint64_t points = r.get<uint64_t>();
    if (points > r.left() / (12 + static_cast<uint64_t>(dims))) r.fail("point map larger than the file");
    map.dims = dims;
    map.positions.resize(points);
    for (Eigen::Vector3f& x : map.positions)
      for (int k = 0; k < 3; ++k) x[k] = r.getFinite();
    map.descriptors.resize(points * static_cast<uint64_t>(dims));
    r.getBytes(map.descriptors.data(), map.descriptors.size());
  }
  std::vector<RgbTree> trees = readTreesToEnd(r, RgbTreeFormat{dims});
  RgbForest forest(std::move(trees), options, header.camera, std::move(projection));
  forest.setPoseCalibration(calibration);
  forest.setPointMap(std::move(map));
  return forest;
}

void saveRgbForest(const RgbForest& forest, const std::string& path) {
  writeFileAtomically(serializeRgbForest(forest), path);
}

RgbForest loadRgbForest(const std::string& path) {
  return deserializeRgbForest(readModelBytes(path), path);
}

bool isRgbModelFile(const std::string& path) {
  return fileHasMagic(path, kMagic);
}

}  // namespace btrf
