#include "btrf/forest/model_file.h"

#include <cmath>
#include <cstring>
#include <limits>
#include <optional>

#include "btrf/error.h"
#include "btrf/forest/tree_codec.h"
#include "btrf/io/sealed_file.h"

namespace btrf {
namespace {

constexpr char kMagic[8] = {'B', 'T', 'R', 'F', 'M', 'O', 'D', 'L'};
// Node record: dx, dy, threshold (f32), c1, c2 (u8), child (i32).
constexpr size_t kNodeBytes = 4 * 3 + 2 + 4;

void writeOptionFields(ByteWriter& w, const TrainingOptions& o) {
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
}

void readOptionFields(ByteReader& r, TrainingOptions* o) {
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
}

// The RGB-D forest's part of the tree codec: pixel-comparison splits, 60 quantized WHT values per leaf (version 2)
// or 60 floats quantized on load (version 1).
struct RgbdTreeFormat {
  using Tree = btrf::Tree;
  uint32_t version = kModelFormatVersion;

  size_t nodeBytes() const { return kNodeBytes; }
  size_t descriptorBytes() const { return version == 1 ? 4 * kDescriptorSize : kDescriptorSize; }
  void writeSplit(ByteWriter& w, const TreeNode& n) const {
    w.put<float>(n.feature.dx);
    w.put<float>(n.feature.dy);
    w.put<float>(n.threshold);
    w.put<uint8_t>(n.feature.c1);
    w.put<uint8_t>(n.feature.c2);
  }
  void readSplit(ByteReader& r, TreeNode* n) const {
    n->feature.dx = r.getFinite();
    n->feature.dy = r.getFinite();
    n->threshold = r.getFinite();
    n->feature.c1 = r.get<uint8_t>();
    n->feature.c2 = r.get<uint8_t>();
  }
  void checkSplit(const ByteReader& r, const TreeNode& n) const {
    if (n.feature.c1 > 2 || n.feature.c2 > 2) r.fail("colour channel out of range");
  }
  void writeDescriptors(ByteWriter& w, const Tree& t) const {
    for (size_t l = 0; l < t.leaves.size(); ++l) w.putBytes(t.descriptor(static_cast<int32_t>(l)), kDescriptorSize);
  }
  void readDescriptors(ByteReader& r, Tree* t) const {
    const size_t num_leaves = t->leaves.size();
    t->resetDescriptors();
    if (version == 1) {  // float descriptors: quantized as version 2 stores them
      std::vector<float> values(num_leaves * kDescriptorSize);
      r.getFiniteFloats(values.data(), values.size());
      for (size_t l = 0; l < num_leaves; ++l)
        t->setDescriptor(static_cast<int32_t>(l), values.data() + l * kDescriptorSize);
    } else {
      for (size_t l = 0; l < num_leaves; ++l)
        r.getBytes(t->descriptors.data() + l * kLeafDescriptorStride, kDescriptorSize);
    }
  }
};

void writeRegistration(ByteWriter& w, const std::optional<DepthRegistration>& registration) {
  w.put<uint8_t>(registration ? 1 : 0);
  if (!registration) return;
  writeCamera(w, registration->depth_camera);
  for (int k = 0; k < 3; ++k) w.put<double>(registration->colour_from_depth[k]);
}

// The colour camera of the registration is the forest's (its training frames were the registered ones).
std::optional<DepthRegistration> readRegistration(ByteReader& r, const CameraModel& colour_camera) {
  const uint8_t flag = r.get<uint8_t>();
  if (flag == 0) return std::nullopt;
  if (flag != 1) r.fail("depth registration flag out of range");
  DepthRegistration g;
  readCamera(r, &g.depth_camera, /*finite_only=*/true);
  for (int k = 0; k < 3; ++k) g.colour_from_depth[k] = r.getFiniteDouble();
  g.colour_camera = colour_camera;
  try {
    g.validate();
  } catch (const Error& e) {
    r.fail(e.what());  // "depth registration: ..."
  }
  return g;
}

// Since version 7: the keypoint map (u32 count, then count x (3 x f32 position, 128 x u8 descriptor)).
void writeKeypointMap(ByteWriter& w, const std::shared_ptr<const KeypointMap>& map) {
  if (map) {
    map->validate();  // the descriptors read below are size() x 128
    if (map->size() > std::numeric_limits<uint32_t>::max())
      throw Error("keypoint map: " + std::to_string(map->size()) + " points do not fit the model file");
  }
  const uint32_t n = map ? static_cast<uint32_t>(map->size()) : 0u;
  w.put<uint32_t>(n);
  for (uint32_t i = 0; i < n; ++i) {
    for (int k = 0; k < 3; ++k) w.put<float>(map->positions[i][k]);
    w.putBytes(map->descriptors.data() + static_cast<size_t>(i) * kKeypointDescriptorSize, kKeypointDescriptorSize);
  }
}

std::shared_ptr<const KeypointMap> readKeypointMap(ByteReader& r) {
  const uint32_t n = r.get<uint32_t>();
  if (n == 0) return nullptr;
  r.need(static_cast<size_t>(n) * (3 * sizeof(float) + kKeypointDescriptorSize), "keypoint map points");
  auto map = std::make_shared<KeypointMap>();
  map->positions.resize(n);
  map->descriptors.resize(static_cast<size_t>(n) * kKeypointDescriptorSize);
  for (uint32_t i = 0; i < n; ++i) {
    for (int k = 0; k < 3; ++k) map->positions[i][k] = r.getFinite();
    r.getBytes(map->descriptors.data() + static_cast<size_t>(i) * kKeypointDescriptorSize, kKeypointDescriptorSize);
  }
  return map;
}

}  // namespace

std::vector<uint8_t> serializeForest(const Forest& forest) {
  ByteWriter payload;
  writeModelHeader(payload, forest.trainingOptions(), forest.camera(), writeOptionFields);
  writePoseCalibration(payload, forest.poseCalibration());
  writeRegistration(payload, forest.depthRegistration());
  writeKeypointMap(payload, forest.keypointMap());
  payload.put<uint8_t>(forest.calibratedWithMapRefinement() ? 1 : 0);  // since version 8
  writeTrees(payload, forest.trees(), RgbdTreeFormat{});
  return sealPayload(kMagic, kModelFormatVersion, payload.bytes);
}

Forest deserializeForest(const std::vector<uint8_t>& bytes, const std::string& source) {
  uint32_t version = 0;
  ByteReader r = openModelPayload(bytes, kMagic, kModelFormatVersion, source, "model", &version);
  const auto header = readModelHeader<TrainingOptions>(r, /*finite_camera=*/false, readOptionFields);
  const PoseCalibration calibration = version >= 3 ? readPoseCalibration(r, version) : PoseCalibration::defaultFit();
  const std::optional<DepthRegistration> registration =
      version >= 6 ? readRegistration(r, header.camera) : std::nullopt;
  std::shared_ptr<const KeypointMap> keypoints = version >= 7 ? readKeypointMap(r) : nullptr;
  bool map_refinement_calibrated = false;
  if (version >= 8) {
    const uint8_t flag = r.get<uint8_t>();
    if (flag > 1) r.fail("the map refinement calibration flag is " + std::to_string(flag) + ", not 0 or 1");
    map_refinement_calibrated = flag == 1;
  }
  Forest forest(readTreesToEnd(r, RgbdTreeFormat{version}), header.options, header.camera);
  forest.setPoseCalibration(calibration);
  forest.setDepthRegistration(registration);
  forest.setKeypointMap(std::move(keypoints));
  forest.setCalibratedWithMapRefinement(map_refinement_calibrated);
  return forest;
}

void saveForest(const Forest& forest, const std::string& path) {
  writeFileAtomically(serializeForest(forest), path);
}

Forest loadForest(const std::string& path) {
  return deserializeForest(readModelBytes(path), path);
}

}  // namespace btrf
