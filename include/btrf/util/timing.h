#pragma once
// Wall-clock stage timings of the core (steady clock, milliseconds).
#include <chrono>

namespace btrf {

inline double msSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace btrf
