#include "btrf/rgb/rgb_model_file.h"

#include <cmath>
#include <cstring>

#include "btrf/error.h"
#include "btrf/io/sealed_file.h"

namespace btrf {
namespace {

constexpr char kMagic[8] = {'B', 'T', 'R', 'F', 'R', 'G', 'B', 'M'};
constexpr size_t kNodeBytes = 2 + 4 + 4;
constexpr size_t kLeafBytes = 4 * 4 + 4;
constexpr size_t kMaxTrees = 64;

void writeOptions(ByteWriter& w, const RgbTrainingOptions& o, const CameraModel& c) {
  for (int v : {o.num_trees, o.max_depth, o.balance_depth, o.num_features, o.min_samples_leaf, o.descriptor_dims,
                o.max_samples_per_tree, o.sift.max_keypoints, o.sift.octave_layers})
    w.put<int32_t>(v);
  for (double v : {o.min_spread_m, o.max_depth_step, o.sift.contrast_threshold, o.sift.edge_threshold, o.sift.sigma,
                   o.sift.image_scale})
    w.put<double>(v);
  w.put<uint64_t>(o.seed);
  for (double v : {c.fx, c.fy, c.cx, c.cy}) w.put<double>(v);
  w.put<int32_t>(c.width);
  w.put<int32_t>(c.height);
}

void readOptions(ByteReader& r, RgbTrainingOptions* o, CameraModel* c) {
  for (int* v : {&o->num_trees, &o->max_depth, &o->balance_depth, &o->num_features, &o->min_samples_leaf,
                 &o->descriptor_dims, &o->max_samples_per_tree, &o->sift.max_keypoints, &o->sift.octave_layers})
    *v = r.get<int32_t>();
  for (double* v : {&o->min_spread_m, &o->max_depth_step, &o->sift.contrast_threshold, &o->sift.edge_threshold,
                    &o->sift.sigma, &o->sift.image_scale})
    *v = r.getFiniteDouble();
  o->seed = r.get<uint64_t>();
  for (double* v : {&c->fx, &c->fy, &c->cx, &c->cy}) *v = r.getFiniteDouble();
  c->width = r.get<int32_t>();
  c->height = r.get<int32_t>();
  try {
    o->validate();
    c->validate();
  } catch (const Error& e) {
    r.fail(e.what());
  }
}

void writeTree(ByteWriter& w, const RgbTree& t) {
  w.put<uint32_t>(static_cast<uint32_t>(t.nodes.size()));
  w.put<uint32_t>(static_cast<uint32_t>(t.leaves.size()));
  for (const RgbNode& n : t.nodes) {
    w.put<uint16_t>(n.dim);
    w.put<float>(n.threshold);
    w.put<int32_t>(n.child);
  }
  for (const RgbLeaf& l : t.leaves) {
    for (int k = 0; k < 3; ++k) w.put<float>(l.position[k]);
    w.put<float>(l.spread);
    w.put<uint32_t>(l.count);
  }
  w.putBytes(t.descriptors.data(), t.descriptors.size());
}

RgbTree readTree(ByteReader& r, int dims) {
  const uint64_t num_nodes = r.get<uint32_t>();
  const uint64_t num_leaves = r.get<uint32_t>();
  if (num_nodes == 0) r.fail("tree without nodes");
  const long double need =
      static_cast<long double>(num_nodes) * kNodeBytes + static_cast<long double>(num_leaves) * (kLeafBytes + dims);
  if (need > static_cast<long double>(r.left())) r.fail("node and leaf counts exceed the file size");
  RgbTree t;
  t.nodes.resize(num_nodes);
  std::vector<uint8_t> leaf_seen(num_leaves, 0);
  for (uint64_t i = 0; i < num_nodes; ++i) {
    RgbNode& n = t.nodes[i];
    n.dim = r.get<uint16_t>();
    n.threshold = r.getFinite();
    n.child = r.get<int32_t>();
    if (n.isLeaf()) {
      const int64_t leaf = n.leafIndex();
      if (leaf >= static_cast<int64_t>(num_leaves) || leaf_seen[leaf]) r.fail("bad leaf reference");
      leaf_seen[leaf] = 1;
    } else {
      if (n.dim >= dims) r.fail("split dimension out of range");
      if (static_cast<uint64_t>(n.child) <= i || static_cast<uint64_t>(n.child) + 1 >= num_nodes)
        r.fail("child index out of range");  // children come after their parent: no cycles
    }
  }
  t.leaves.resize(num_leaves);
  for (RgbLeaf& l : t.leaves) {
    for (int k = 0; k < 3; ++k) l.position[k] = r.getFinite();
    l.spread = r.getFinite();
    l.count = r.get<uint32_t>();
  }
  t.descriptors.resize(num_leaves * dims);
  r.getBytes(t.descriptors.data(), t.descriptors.size());
  for (uint8_t seen : leaf_seen)
    if (!seen) r.fail("leaf not referenced by any node");
  return t;
}

}  // namespace

std::vector<uint8_t> serializeRgbForest(const RgbForest& forest) {
  ByteWriter payload;
  writeOptions(payload, forest.trainingOptions(), forest.camera());
  const DescriptorProjection& p = forest.projection();
  payload.put<int32_t>(p.dims());
  payload.put<uint8_t>(p.isIdentity() ? 0 : 1);
  if (!p.isIdentity()) {
    for (float v : p.mean()) payload.put<float>(v);
    for (float v : p.basis()) payload.put<float>(v);
  }
  payload.put<uint32_t>(static_cast<uint32_t>(forest.numTrees()));
  for (const RgbTree& t : forest.trees()) writeTree(payload, t);
  return sealPayload(kMagic, kRgbModelFormatVersion, payload.bytes);
}

RgbForest deserializeRgbForest(const std::vector<uint8_t>& bytes, const std::string& source) {
  const Unsealed u = unsealPayload(bytes, kMagic, kRgbModelFormatVersion, source, "RGB model");
  ByteReader r(u.payload, u.size, source, "RGB model");
  RgbTrainingOptions options;
  CameraModel camera;
  readOptions(r, &options, &camera);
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
  const uint32_t num_trees = r.get<uint32_t>();
  if (num_trees == 0 || num_trees > kMaxTrees) r.fail("tree count out of range");
  std::vector<RgbTree> trees;
  for (uint32_t t = 0; t < num_trees; ++t) trees.push_back(readTree(r, dims));
  if (r.left() != 0) r.fail("trailing bytes after the last tree");
  return RgbForest(std::move(trees), options, camera, std::move(projection));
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
