#pragma once
// Helpers of the libFuzzer targets: a private scratch folder per process (the dataset readers read files),
// and input splitting. Not part of the library.
#include <unistd.h>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "btrf/io/sealed_file.h"

namespace btrf_fuzz {

namespace fs = std::filesystem;

// A folder of this process under $TMPDIR (or /tmp), removed at exit. The path is never destroyed: a static
// object would be destroyed before the atexit handler (registered during its construction) runs, and the
// folder would stay behind.
inline const fs::path& scratchDir() {
  static const fs::path* const dir = [] {
    const char* tmp = std::getenv("TMPDIR");
    auto* d = new fs::path(fs::path(tmp && *tmp ? tmp : "/tmp") / ("btrf_fuzz_" + std::to_string(::getpid())));
    fs::remove_all(*d);
    fs::create_directories(*d);
    std::atexit([] { std::error_code ec; fs::remove_all(scratchDir(), ec); });
    return d;
  }();
  return *dir;
}

// The model-file targets' input: one flag byte, then the file. Flag bit 0 set: the file is resealed (the
// payload size in the header and the checksum recomputed; the input then carries no checksum of its own), so
// that mutations reach the payload parser instead of stopping at the checksum.
inline std::vector<uint8_t> modelFileInput(const uint8_t* data, size_t size) {
  if (size < 1) return {};
  std::vector<uint8_t> bytes(data + 1, data + size);
  if ((data[0] & 1) && bytes.size() >= btrf::kSealedHeaderSize) {
    const uint64_t payload_size = bytes.size() - btrf::kSealedHeaderSize;
    std::memcpy(bytes.data() + 16, &payload_size, 8);
    const uint64_t checksum = btrf::payloadChecksum(bytes.data() + btrf::kSealedHeaderSize, payload_size);
    const size_t at = bytes.size();
    bytes.resize(at + 8);
    std::memcpy(bytes.data() + at, &checksum, 8);
  }
  return bytes;
}

inline void writeFile(const fs::path& path, const uint8_t* data, size_t size) {
  fs::create_directories(path.parent_path());
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
}

inline void writeFile(const fs::path& path, const std::string& text) {
  writeFile(path, reinterpret_cast<const uint8_t*>(text.data()), text.size());
}

// Splits the input at NUL bytes into at most `parts` pieces (the last piece keeps any further NULs): one
// fuzz input carries several text files. Missing pieces are empty.
inline std::vector<std::string> splitAtNul(const uint8_t* data, size_t size, size_t parts) {
  std::vector<std::string> out(parts);
  size_t k = 0;
  for (size_t i = 0; i < size; ++i) {
    if (data[i] == 0 && k + 1 < parts) {
      ++k;
      continue;
    }
    out[k].push_back(static_cast<char>(data[i]));
  }
  return out;
}

}  // namespace btrf_fuzz
