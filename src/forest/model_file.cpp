#include "btrf/forest/model_file.h"

#include <cmath>
#include <cstring>

#include "btrf/error.h"
#include "btrf/io/sealed_file.h"

namespace btrf {
namespace {

constexpr char kMagic[8] = {'B', 'T', 'R', 'F', 'M', 'O', 'D', 'L'};
constexpr size_t kNodeBytes = 4 * 3 + 2 + 4;
constexpr size_t kLeafBytes = 4 * 4 + 4;
constexpr size_t kMaxTrees = 64;

void writeOptions(ByteWriter& w, const TrainingOptions& o, const CameraModel& c) {
  for (int v : {o.num_trees, o.frames_per_tree, o.pixels_per_frame, o.max_depth, o.balance_depth, o.num_features,
                o.num_thresholds, o.min_samples_leaf})
    w.put<int32_t>(v);
  w.put<double>(o.min_spread_m);
  w.put<float>(o.max_offset_pm);
  w.put<double>(o.leaf_mode_radius_m);
  w.put<uint64_t>(o.seed);
  w.put<float>(o.wht.patch_size_pm);
  w.put<float>(o.wht.min_side_px);
  w.put<float>(o.wht.max_side_px);
  for (double v : {c.fx, c.fy, c.cx, c.cy}) w.put<double>(v);
  w.put<int32_t>(c.width);
  w.put<int32_t>(c.height);
}

void readOptions(ByteReader& r, TrainingOptions* o, CameraModel* c) {
  for (int* v : {&o->num_trees, &o->frames_per_tree, &o->pixels_per_frame, &o->max_depth, &o->balance_depth,
                 &o->num_features, &o->num_thresholds, &o->min_samples_leaf})
    *v = r.get<int32_t>();
  o->min_spread_m = r.get<double>();
  o->max_offset_pm = r.get<float>();
  o->leaf_mode_radius_m = r.get<double>();
  o->seed = r.get<uint64_t>();
  o->wht.patch_size_pm = r.get<float>();
  o->wht.min_side_px = r.get<float>();
  o->wht.max_side_px = r.get<float>();
  for (double* v : {&c->fx, &c->fy, &c->cx, &c->cy}) *v = r.get<double>();
  c->width = r.get<int32_t>();
  c->height = r.get<int32_t>();
  try {
    o->validate();
    c->validate();
  } catch (const Error& e) {
    r.fail(e.what());
  }
}

void writeTree(ByteWriter& w, const Tree& t) {
  w.put<uint32_t>(static_cast<uint32_t>(t.nodes.size()));
  w.put<uint32_t>(static_cast<uint32_t>(t.leaves.size()));
  for (const TreeNode& n : t.nodes) {
    w.put<float>(n.feature.dx);
    w.put<float>(n.feature.dy);
    w.put<float>(n.threshold);
    w.put<uint8_t>(n.feature.c1);
    w.put<uint8_t>(n.feature.c2);
    w.put<int32_t>(n.child);
  }
  for (const TreeLeaf& l : t.leaves) {
    for (int k = 0; k < 3; ++k) w.put<float>(l.position[k]);
    w.put<float>(l.spread);
    w.put<uint32_t>(l.count);
  }
  for (size_t l = 0; l < t.leaves.size(); ++l) {  // version 2: 60 quantized values per leaf
    const int8_t* d = t.descriptor(static_cast<int32_t>(l));
    for (int k = 0; k < kDescriptorSize; ++k) w.put<int8_t>(d[k]);
  }
}

Tree readTree(ByteReader& r, uint32_t version) {
  const uint64_t num_nodes = r.get<uint32_t>();
  const uint64_t num_leaves = r.get<uint32_t>();
  if (num_nodes == 0) r.fail("tree without nodes");
  // Checked before allocation: the counts must fit in what is left of the file.
  const size_t descriptor_bytes = version == 1 ? 4 * kDescriptorSize : kDescriptorSize;
  const long double need = static_cast<long double>(num_nodes) * kNodeBytes +
                           static_cast<long double>(num_leaves) * (kLeafBytes + descriptor_bytes);
  if (need > static_cast<long double>(r.left())) r.fail("node and leaf counts exceed the file size");
  Tree t;
  t.nodes.resize(num_nodes);
  std::vector<uint8_t> leaf_seen(num_leaves, 0);
  for (uint64_t i = 0; i < num_nodes; ++i) {
    TreeNode& n = t.nodes[i];
    n.feature.dx = r.getFinite();
    n.feature.dy = r.getFinite();
    n.threshold = r.getFinite();
    n.feature.c1 = r.get<uint8_t>();
    n.feature.c2 = r.get<uint8_t>();
    n.child = r.get<int32_t>();
    if (n.feature.c1 > 2 || n.feature.c2 > 2) r.fail("colour channel out of range");
    if (n.isLeaf()) {
      const int64_t leaf = n.leafIndex();
      if (leaf >= static_cast<int64_t>(num_leaves) || leaf_seen[leaf]) r.fail("bad leaf reference");
      leaf_seen[leaf] = 1;
    } else if (static_cast<uint64_t>(n.child) <= i || static_cast<uint64_t>(n.child) + 1 >= num_nodes) {
      r.fail("child index out of range");  // children come after their parent: no cycles
    }
  }
  t.leaves.resize(num_leaves);
  for (TreeLeaf& l : t.leaves) {
    for (int k = 0; k < 3; ++k) l.position[k] = r.getFinite();
    l.spread = r.getFinite();
    l.count = r.get<uint32_t>();
  }
  t.resetDescriptors();
  if (version == 1) {  // float descriptors: quantized as version 2 stores them
    std::vector<float> values(num_leaves * kDescriptorSize);
    r.getFiniteFloats(values.data(), values.size());
    for (uint64_t l = 0; l < num_leaves; ++l)
      t.setDescriptor(static_cast<int32_t>(l), values.data() + l * kDescriptorSize);
  } else {
    for (uint64_t l = 0; l < num_leaves; ++l)
      r.getBytes(t.descriptors.data() + l * kLeafDescriptorStride, kDescriptorSize);
  }
  for (uint8_t seen : leaf_seen)
    if (!seen) r.fail("leaf not referenced by any node");
  return t;
}

}  // namespace

std::vector<uint8_t> serializeForest(const Forest& forest) {
  ByteWriter payload;
  writeOptions(payload, forest.trainingOptions(), forest.camera());
  payload.put<uint32_t>(static_cast<uint32_t>(forest.numTrees()));
  for (const Tree& t : forest.trees()) writeTree(payload, t);
  return sealPayload(kMagic, kModelFormatVersion, payload.bytes);
}

Forest deserializeForest(const std::vector<uint8_t>& bytes, const std::string& source) {
  const Unsealed u = unsealPayload(bytes, kMagic, kModelFormatVersion, source, "model");
  ByteReader r(u.payload, u.size, source, "model");
  TrainingOptions options;
  CameraModel camera;
  readOptions(r, &options, &camera);
  const uint32_t num_trees = r.get<uint32_t>();
  if (num_trees == 0 || num_trees > kMaxTrees) r.fail("tree count out of range");
  std::vector<Tree> trees;
  for (uint32_t t = 0; t < num_trees; ++t) trees.push_back(readTree(r, u.version));
  if (r.left() != 0) r.fail("trailing bytes after the last tree");
  return Forest(std::move(trees), options, camera);
}

void saveForest(const Forest& forest, const std::string& path) {
  writeFileAtomically(serializeForest(forest), path);
}

Forest loadForest(const std::string& path) {
  return deserializeForest(readModelBytes(path), path);
}

}  // namespace btrf
