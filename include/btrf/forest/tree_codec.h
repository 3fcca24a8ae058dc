#pragma once
// The tree codec both model files share (forest/model_file.h, rgb/rgb_model_file.h), inside the payload of
// btrf/io/sealed_file.h. Trees: a uint32 count (1..kMaxTreesInModel), then per tree
//   uint32 nodes, uint32 leaves,
//   nodes:  the forest's split fields, then int32 child (node_encoding.h),
//   leaves: position 3 x f32, spread f32, count u32 (TreeLeaf, RgbLeaf),
//   the forest's leaf descriptors,
// and nothing after the last tree. A forest supplies a Format:
//   using Tree = ...;  (with nodes and leaves vectors)
//   size_t nodeBytes() const;        bytes of one node record, child included
//   size_t descriptorBytes() const;  bytes of one leaf's descriptor
//   void writeSplit(ByteWriter&, const Node&) const;      the node's fields before `child`
//   void readSplit(ByteReader&, Node*) const;              the same, read
//   void checkSplit(const ByteReader&, const Node&) const; after `child` is read: fail() on a bad field
//   void writeDescriptors(ByteWriter&, const Tree&) const;
//   void readDescriptors(ByteReader&, Tree*) const;        after the leaves are read
// Counts are checked against the bytes left before anything is allocated; every child and leaf reference is
// checked (children after their parent, so no cycles; each leaf referenced exactly once).
#include <cstdint>
#include <string>
#include <vector>

#include "btrf/error.h"
#include "btrf/forest/node_encoding.h"
#include "btrf/geometry/camera.h"
#include "btrf/geometry/pose_uncertainty.h"
#include "btrf/io/sealed_file.h"

namespace btrf {

constexpr uint32_t kMaxTreesInModel = 64;
constexpr size_t kLeafRecordBytes = 4 * 4 + 4;

// The payload of a sealed model file (unsealPayload's checks), ready to read; *version: the file's format version.
inline ByteReader openModelPayload(const std::vector<uint8_t>& bytes, const char (&magic)[8], uint32_t max_version,
                                   const std::string& source, const std::string& kind, uint32_t* version = nullptr) {
  const Unsealed u = unsealPayload(bytes, magic, max_version, source, kind);
  if (version) *version = u.version;
  return ByteReader(u.payload, u.size, source, kind);
}

// What opens both payloads: the training options and the camera of the training frames.
template <typename Options>
struct ModelHeader {
  Options options;
  CameraModel camera;
};

// The camera record of both formats: fx, fy, cx, cy (f64), width, height (i32).
inline void writeCamera(ByteWriter& w, const CameraModel& c) {
  for (double v : {c.fx, c.fy, c.cx, c.cy}) w.put<double>(v);
  w.put<int32_t>(c.width);
  w.put<int32_t>(c.height);
}
inline void readCamera(ByteReader& r, CameraModel* c, bool finite_only) {
  for (double* v : {&c->fx, &c->fy, &c->cx, &c->cy}) *v = finite_only ? r.getFiniteDouble() : r.get<double>();
  c->width = r.get<int32_t>();
  c->height = r.get<int32_t>();
}

// The header of both payloads: the forest's training option fields (write_fields(w, options)), then the camera.
template <typename Options, typename WriteFields>
void writeModelHeader(ByteWriter& w, const Options& options, const CameraModel& camera, WriteFields&& write_fields) {
  write_fields(w, options);
  writeCamera(w, camera);
}

// Reads what writeModelHeader wrote (read_fields(r, &options)); options or camera whose validate() fails make
// the reader's "corrupt ... file". finite_camera: a non-finite camera value fails as such (the RGB format).
template <typename Options, typename ReadFields>
ModelHeader<Options> readModelHeader(ByteReader& r, bool finite_camera, ReadFields&& read_fields) {
  ModelHeader<Options> h;
  read_fields(r, &h.options);
  readCamera(r, &h.camera, finite_camera);
  try {
    h.options.validate();
    h.camera.validate();
  } catch (const Error& e) {
    r.fail(e.what());
  }
  return h;
}

// The pose calibration record (RGB-D format 3, RGB format 2), after the header: effective_inliers,
// floor_translation_m, floor_rotation_deg (f64), fitted_poses (i32), fitted_median_position_nees,
// fitted_inside_95_pct (f64); since RGB-D format 4 and RGB format 4 also fitted_inlier_ratio_p5 (f64), since format 5
// of both fitted_inliers_p5 (f64); 0 when read from an older file.
constexpr size_t kPoseCalibrationBytesBefore4 = 3 * 8 + 4 + 2 * 8;
constexpr size_t kPoseCalibrationBytesBefore5 = kPoseCalibrationBytesBefore4 + 8;
constexpr size_t kPoseCalibrationBytes = kPoseCalibrationBytesBefore5 + 8;
inline void writePoseCalibration(ByteWriter& w, const PoseCalibration& c) {
  for (double v : {c.effective_inliers, c.floor_translation_m, c.floor_rotation_deg}) w.put<double>(v);
  w.put<int32_t>(c.fitted_poses);
  w.put<double>(c.fitted_median_position_nees);
  w.put<double>(c.fitted_inside_95_pct);
  w.put<double>(c.fitted_inlier_ratio_p5);
  w.put<double>(c.fitted_inliers_p5);
}
// format_version: the model file's (RGB-D or RGB: the record's fields were added at the same versions of both).
inline PoseCalibration readPoseCalibration(ByteReader& r, uint32_t format_version) {
  PoseCalibration c;
  for (double* v : {&c.effective_inliers, &c.floor_translation_m, &c.floor_rotation_deg}) *v = r.getFiniteDouble();
  c.fitted_poses = r.get<int32_t>();
  c.fitted_median_position_nees = r.getFiniteDouble();
  c.fitted_inside_95_pct = r.getFiniteDouble();
  if (format_version >= 4) c.fitted_inlier_ratio_p5 = r.getFiniteDouble();
  if (format_version >= 5) c.fitted_inliers_p5 = r.getFiniteDouble();
  try {
    c.validate();
  } catch (const Error& e) {
    r.fail(e.what());
  }
  return c;
}

template <typename Format>
void writeTree(ByteWriter& w, const typename Format::Tree& t, const Format& format) {
  w.put<uint32_t>(static_cast<uint32_t>(t.nodes.size()));
  w.put<uint32_t>(static_cast<uint32_t>(t.leaves.size()));
  for (const auto& n : t.nodes) {
    format.writeSplit(w, n);
    w.put<int32_t>(n.child);
  }
  for (const auto& l : t.leaves) {
    for (int k = 0; k < 3; ++k) w.put<float>(l.position[k]);
    w.put<float>(l.spread);
    w.put<uint32_t>(l.count);
  }
  format.writeDescriptors(w, t);
}

// Reads and checks nodes->size() nodes referring to num_leaves leaves; returns which leaves they reference.
template <typename Format, typename Node>
std::vector<uint8_t> readNodes(ByteReader& r, const Format& format, uint64_t num_leaves, std::vector<Node>* nodes) {
  std::vector<uint8_t> leaf_seen(num_leaves, 0);
  const uint64_t num_nodes = nodes->size();
  for (uint64_t i = 0; i < num_nodes; ++i) {
    Node& n = (*nodes)[i];
    format.readSplit(r, &n);
    n.child = r.get<int32_t>();
    format.checkSplit(r, n);
    if (isLeafChild(n.child)) {
      const int64_t leaf = leafIndexOfChild(n.child);
      if (leaf >= static_cast<int64_t>(num_leaves) || leaf_seen[leaf]) r.fail("bad leaf reference");
      leaf_seen[leaf] = 1;
    } else if (static_cast<uint64_t>(n.child) <= i || static_cast<uint64_t>(n.child) + 1 >= num_nodes) {
      r.fail("child index out of range");  // children come after their parent: no cycles
    }
  }
  return leaf_seen;
}

template <typename Format>
typename Format::Tree readTree(ByteReader& r, const Format& format) {
  const uint64_t num_nodes = r.get<uint32_t>();
  const uint64_t num_leaves = r.get<uint32_t>();
  if (num_nodes == 0) r.fail("tree without nodes");
  // Checked before allocation: the counts must fit in what is left of the file.
  const long double need = static_cast<long double>(num_nodes) * format.nodeBytes() +
                           static_cast<long double>(num_leaves) * (kLeafRecordBytes + format.descriptorBytes());
  if (need > static_cast<long double>(r.left())) r.fail("node and leaf counts exceed the file size");
  typename Format::Tree t;
  t.nodes.resize(num_nodes);
  const std::vector<uint8_t> leaf_seen = readNodes(r, format, num_leaves, &t.nodes);
  t.leaves.resize(num_leaves);
  for (auto& l : t.leaves) {
    for (int k = 0; k < 3; ++k) l.position[k] = r.getFinite();
    l.spread = r.getFinite();
    l.count = r.get<uint32_t>();
  }
  format.readDescriptors(r, &t);
  for (uint8_t seen : leaf_seen)
    if (!seen) r.fail("leaf not referenced by any node");
  return t;
}

template <typename Format>
void writeTrees(ByteWriter& w, const std::vector<typename Format::Tree>& trees, const Format& format) {
  w.put<uint32_t>(static_cast<uint32_t>(trees.size()));
  for (const auto& t : trees) writeTree(w, t, format);
}

// The tree count, the trees, and the end of the payload.
template <typename Format>
std::vector<typename Format::Tree> readTreesToEnd(ByteReader& r, const Format& format) {
  const uint32_t num_trees = r.get<uint32_t>();
  if (num_trees == 0 || num_trees > kMaxTreesInModel) r.fail("tree count out of range");
  std::vector<typename Format::Tree> trees;
  for (uint32_t t = 0; t < num_trees; ++t) trees.push_back(readTree(r, format));
  if (r.left() != 0) r.fail("trailing bytes after the last tree");
  return trees;
}

}  // namespace btrf
