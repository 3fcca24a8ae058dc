#include "btrf/forest/model_file.h"

#include <unistd.h>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "btrf/error.h"

namespace btrf {
namespace {

constexpr char kMagic[8] = {'B', 'T', 'R', 'F', 'M', 'O', 'D', 'L'};
constexpr size_t kHeaderSize = 24;
constexpr size_t kNodeBytes = 4 * 3 + 2 + 4;
constexpr size_t kLeafBytes = 4 * 4 + 4;
constexpr size_t kMaxTrees = 64;

class Writer {
 public:
  template <typename T>
  void put(T v) {
    const size_t at = bytes.size();
    bytes.resize(at + sizeof(T));
    std::memcpy(bytes.data() + at, &v, sizeof(T));
  }
  std::vector<uint8_t> bytes;
};

class Reader {
 public:
  Reader(const uint8_t* data, size_t size, std::string source) : data_(data), size_(size), source_(std::move(source)) {}
  template <typename T>
  T get() {
    need(sizeof(T), "value");
    T v;
    std::memcpy(&v, data_ + pos_, sizeof(T));
    pos_ += sizeof(T);
    return v;
  }
  float getFinite() {
    const float v = get<float>();
    if (!std::isfinite(v)) fail("non-finite value");
    return v;
  }
  void need(size_t n, const char* what) const {
    if (n > size_ - pos_) fail(std::string("truncated: ") + what + " needs more bytes than the file has");
  }
  size_t left() const { return size_ - pos_; }
  void getBytes(void* out, size_t n) {
    need(n, "byte array");
    std::memcpy(out, data_ + pos_, n);
    pos_ += n;
  }
  // Bulk read of n finite floats (little-endian, as written).
  void getFiniteFloats(float* out, size_t n) {
    need(n * sizeof(float), "float array");
    std::memcpy(out, data_ + pos_, n * sizeof(float));
    pos_ += n * sizeof(float);
    bool finite = true;
    for (size_t i = 0; i < n; ++i) finite &= std::isfinite(out[i]);
    if (!finite) fail("non-finite value in a float array");
  }
  [[noreturn]] void fail(const std::string& what) const {
    std::ostringstream s;
    s << source_ << ": corrupt model file (" << what << " at byte " << pos_ + kHeaderSize << ")";
    throw Error(s.str());
  }

 private:
  const uint8_t* data_;
  size_t size_;
  size_t pos_ = 0;
  std::string source_;
};

void writeOptions(Writer& w, const TrainingOptions& o, const CameraModel& c) {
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

void readOptions(Reader& r, TrainingOptions* o, CameraModel* c) {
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

void writeTree(Writer& w, const Tree& t) {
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

Tree readTree(Reader& r, uint32_t version) {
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

uint64_t payloadChecksum(const uint8_t* data, size_t size) {
  // FNV-1a over little-endian 64-bit words (then the tail bytes): one multiply per 8 bytes.
  uint64_t h = 1469598103934665603ULL;
  size_t i = 0;
  for (; i + 8 <= size; i += 8) {
    uint64_t w;
    std::memcpy(&w, data + i, 8);
    h = (h ^ w) * 1099511628211ULL;
  }
  for (; i < size; ++i) h = (h ^ data[i]) * 1099511628211ULL;
  return h;
}

std::vector<uint8_t> serializeForest(const Forest& forest) {
  Writer payload;
  writeOptions(payload, forest.trainingOptions(), forest.camera());
  payload.put<uint32_t>(static_cast<uint32_t>(forest.numTrees()));
  for (const Tree& t : forest.trees()) writeTree(payload, t);

  Writer w;
  for (char c : kMagic) w.put<char>(c);
  w.put<uint32_t>(kModelFormatVersion);
  w.put<uint32_t>(0);
  w.put<uint64_t>(payload.bytes.size());
  w.bytes.insert(w.bytes.end(), payload.bytes.begin(), payload.bytes.end());
  w.put<uint64_t>(payloadChecksum(payload.bytes.data(), payload.bytes.size()));
  return w.bytes;
}

Forest deserializeForest(const std::vector<uint8_t>& bytes, const std::string& source) {
  if (bytes.size() < kHeaderSize + 8 || std::memcmp(bytes.data(), kMagic, 8) != 0)
    throw Error(source + ": not a btrf model file (bad magic number)");
  uint32_t version;
  std::memcpy(&version, bytes.data() + 8, 4);
  if (version > kModelFormatVersion) {
    throw Error(source + ": model format version " + std::to_string(version) + " is newer than this build reads (" +
                std::to_string(kModelFormatVersion) + ")");
  }
  if (version == 0) throw Error(source + ": corrupt model file (format version 0)");
  uint64_t payload_size;
  std::memcpy(&payload_size, bytes.data() + 16, 8);
  if (payload_size != bytes.size() - kHeaderSize - 8) {
    throw Error(source + ": truncated or padded model file (header says " + std::to_string(payload_size) +
                " payload bytes, file has " + std::to_string(bytes.size() - kHeaderSize - 8) + ")");
  }
  const uint8_t* payload = bytes.data() + kHeaderSize;
  uint64_t checksum;
  std::memcpy(&checksum, payload + payload_size, 8);
  if (checksum != payloadChecksum(payload, payload_size))
    throw Error(source + ": corrupt model file (checksum mismatch)");

  Reader r(payload, payload_size, source);
  TrainingOptions options;
  CameraModel camera;
  readOptions(r, &options, &camera);
  const uint32_t num_trees = r.get<uint32_t>();
  if (num_trees == 0 || num_trees > kMaxTrees) r.fail("tree count out of range");
  std::vector<Tree> trees;
  for (uint32_t t = 0; t < num_trees; ++t) trees.push_back(readTree(r, version));
  if (r.left() != 0) r.fail("trailing bytes after the last tree");
  return Forest(std::move(trees), options, camera);
}

void saveForest(const Forest& forest, const std::string& path) {
  const std::vector<uint8_t> bytes = serializeForest(forest);
  const std::string tmp = path + ".tmp." + std::to_string(::getpid());
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw Error("cannot write " + tmp);
    out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
    out.close();
    if (!out) {
      std::filesystem::remove(tmp);
      throw Error("cannot write " + tmp + " (disk full?)");
    }
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::filesystem::remove(tmp);
    throw Error("cannot move model into place at " + path + ": " + ec.message());
  }
}

Forest loadForest(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) throw Error(path + ": model file not found");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path + ": cannot open model file");
  const auto size = std::filesystem::file_size(path, ec);
  if (ec) throw Error(path + ": cannot read model file size");
  std::vector<uint8_t> bytes(size);
  in.read(reinterpret_cast<char*>(bytes.data()), static_cast<std::streamsize>(size));
  if (!in) throw Error(path + ": cannot read model file");
  return deserializeForest(bytes, path);
}

}  // namespace btrf
