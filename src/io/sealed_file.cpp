#include "btrf/io/sealed_file.h"

#include <unistd.h>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "btrf/error.h"

namespace btrf {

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

void ByteReader::getBytes(void* out, size_t n) {
  need(n, "byte array");
  if (n == 0) return;  // out may be null (an empty vector's data()): memcpy must not see it
  std::memcpy(out, data_ + pos_, n);
  pos_ += n;
}

void ByteReader::getFiniteFloats(float* out, size_t n) {
  need(n * sizeof(float), "float array");
  std::memcpy(out, data_ + pos_, n * sizeof(float));
  pos_ += n * sizeof(float);
  bool finite = true;
  for (size_t i = 0; i < n; ++i) finite &= std::isfinite(out[i]);
  if (!finite) fail("non-finite value in a float array");
}

void ByteReader::need(size_t n, const char* what) const {
  if (n > size_ - pos_) fail(std::string("truncated: ") + what + " needs more bytes than the file has");
}

void ByteReader::fail(const std::string& what) const {
  std::ostringstream s;
  s << source_ << ": corrupt " << kind_ << " file (" << what << " at byte " << pos_ + kSealedHeaderSize << ")";
  throw Error(s.str());
}

std::vector<uint8_t> sealPayload(const char (&magic)[8], uint32_t version, const std::vector<uint8_t>& payload) {
  ByteWriter w;
  w.putBytes(magic, 8);
  w.put<uint32_t>(version);
  w.put<uint32_t>(0);
  w.put<uint64_t>(payload.size());
  w.putBytes(payload.data(), payload.size());
  w.put<uint64_t>(payloadChecksum(payload.data(), payload.size()));
  return w.bytes;
}

Unsealed unsealPayload(const std::vector<uint8_t>& bytes, const char (&magic)[8], uint32_t max_version,
                       const std::string& source, const std::string& kind) {
  if (bytes.size() < kSealedHeaderSize + 8 || std::memcmp(bytes.data(), magic, 8) != 0)
    throw Error(source + ": not a btrf " + kind + " file (bad magic number)");
  Unsealed u;
  std::memcpy(&u.version, bytes.data() + 8, 4);
  if (u.version > max_version) {
    throw Error(source + ": " + kind + " format version " + std::to_string(u.version) +
                " is newer than this build reads (" + std::to_string(max_version) + ")");
  }
  if (u.version == 0) throw Error(source + ": corrupt " + kind + " file (format version 0)");
  uint64_t payload_size;
  std::memcpy(&payload_size, bytes.data() + 16, 8);
  if (payload_size != bytes.size() - kSealedHeaderSize - 8) {
    throw Error(source + ": truncated or padded " + kind + " file (header says " + std::to_string(payload_size) +
                " payload bytes, file has " + std::to_string(bytes.size() - kSealedHeaderSize - 8) + ")");
  }
  u.payload = bytes.data() + kSealedHeaderSize;
  u.size = payload_size;
  uint64_t checksum;
  std::memcpy(&checksum, u.payload + u.size, 8);
  if (checksum != payloadChecksum(u.payload, u.size))
    throw Error(source + ": corrupt " + kind + " file (checksum mismatch)");
  return u;
}

std::vector<uint8_t> readModelBytes(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) throw Error(path + ": model file not found");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path + ": cannot open model file");
  const auto size = std::filesystem::file_size(path, ec);
  if (ec) throw Error(path + ": cannot read model file size");
  std::vector<uint8_t> bytes(size);
  in.read(reinterpret_cast<char*>(bytes.data()), static_cast<std::streamsize>(size));
  if (!in) throw Error(path + ": cannot read model file");
  return bytes;
}

void writeFileAtomically(const std::vector<uint8_t>& bytes, const std::string& path) {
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

bool fileHasMagic(const std::string& path, const char (&magic)[8]) {
  std::ifstream in(path, std::ios::binary);
  char head[8] = {};
  if (!in.read(head, 8)) return false;
  return std::memcmp(head, magic, 8) == 0;
}

}  // namespace btrf
