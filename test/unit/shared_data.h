#pragma once
// The shared real data of the tests (../shared/data beside the repository, BTRF_SHARED_DATA_DIR): a test that
// needs it and cannot find it fails, saying so.
#include <filesystem>
#include <string>

#include <gtest/gtest.h>

namespace btrf {
namespace test {

inline std::string sharedData(const std::string& sub) {
  const std::string dir = std::string(BTRF_SHARED_DATA_DIR) + "/" + sub;
  if (!std::filesystem::is_directory(dir))
    ADD_FAILURE() << "shared test data is missing: " << dir << " (the tests need ../shared/data beside the repo)";
  return dir;
}

}  // namespace test
}  // namespace btrf
