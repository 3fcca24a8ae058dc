#pragma once
// The one seed mixer of the project: splitmix64's finaliser (Steele, Lea and Flood 2014), a deterministic
// 64-bit mix used to derive per-tree, per-node and per-frame seeds from one master seed, and as a hash.
#include <cstdint>

namespace btrf {

constexpr uint64_t kGoldenGamma = 0x9E3779B97F4A7C15ULL;  // splitmix64's increment: 2^64 / golden ratio

constexpr uint64_t mixSeed(uint64_t x) {
  x += kGoldenGamma;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ULL;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBULL;
  return x ^ (x >> 31);
}

}  // namespace btrf
