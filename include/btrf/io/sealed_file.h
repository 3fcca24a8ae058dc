#pragma once
// The container both model formats share (forest/model_file.h, rgb/rgb_model_file.h): binary, little-endian.
//   bytes 0-7   magic (8 characters naming the format)
//   bytes 8-11  format version (uint32, at least 1)
//   bytes 12-15 reserved (0)
//   bytes 16-23 payload size in bytes (uint64)
//   payload     the format's own
//   last 8      checksum of the payload (FNV-1a over 64-bit words, see payloadChecksum)
// ByteWriter / ByteReader write and read the payload; ByteReader checks every read against the bytes left and
// names the byte offset of what it rejects. Every error is a btrf::Error whose message names the source and
// the kind of file ("model", "RGB model").
#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

namespace btrf {

constexpr size_t kSealedHeaderSize = 24;

uint64_t payloadChecksum(const uint8_t* data, size_t size);

class ByteWriter {
 public:
  template <typename T>
  void put(T v) {
    const size_t at = bytes.size();
    bytes.resize(at + sizeof(T));
    std::memcpy(bytes.data() + at, &v, sizeof(T));
  }
  void putBytes(const void* data, size_t n) {
    const auto* p = static_cast<const uint8_t*>(data);
    bytes.insert(bytes.end(), p, p + n);
  }
  std::vector<uint8_t> bytes;
};

class ByteReader {
 public:
  // kind: "model", "RGB model" (in "corrupt <kind> file (... at byte N)"); offsets count from the file's start.
  ByteReader(const uint8_t* data, size_t size, std::string source, std::string kind)
      : data_(data), size_(size), source_(std::move(source)), kind_(std::move(kind)) {}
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
  double getFiniteDouble() {
    const double v = get<double>();
    if (!std::isfinite(v)) fail("non-finite value");
    return v;
  }
  void getBytes(void* out, size_t n);
  void getFiniteFloats(float* out, size_t n);  // n finite floats, as written
  void need(size_t n, const char* what) const;
  size_t left() const { return size_ - pos_; }
  [[noreturn]] void fail(const std::string& what) const;

 private:
  const uint8_t* data_;
  size_t size_;
  size_t pos_ = 0;
  std::string source_, kind_;
};

// Header + payload + checksum.
std::vector<uint8_t> sealPayload(const char (&magic)[8], uint32_t version, const std::vector<uint8_t>& payload);

struct Unsealed {
  uint32_t version = 0;
  const uint8_t* payload = nullptr;  // into the bytes given to unsealPayload
  size_t size = 0;
};
// Checks magic, version (1..max_version), payload size and checksum. Throws btrf::Error: "not a btrf <kind>
// file (bad magic number)", "<kind> format version N is newer than this build reads", "truncated or padded
// <kind> file", "corrupt <kind> file (checksum mismatch)".
Unsealed unsealPayload(const std::vector<uint8_t>& bytes, const char (&magic)[8], uint32_t max_version,
                       const std::string& source, const std::string& kind);

// The whole file; "<path>: model file not found" and the like as btrf::Error.
std::vector<uint8_t> readModelBytes(const std::string& path);
// A temporary file beside the target, then rename: a failed write leaves any existing file untouched.
void writeFileAtomically(const std::vector<uint8_t>& bytes, const std::string& path);
// Whether the file at path starts with magic (false when unreadable).
bool fileHasMagic(const std::string& path, const char (&magic)[8]);

}  // namespace btrf
