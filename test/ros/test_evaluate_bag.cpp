// Test node of evaluate_bag.test: the fixture scene's test frames, written into a bag by btrf_dataset_to_bag at
// build time, are replayed through launch/evaluate_bag.launch; the JSON that btrf_evaluate_bag writes must
// cover every frame and agree with btrf_evaluate on the same frames (also run at build time).
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <regex>
#include <string>
#include <thread>

#include <gtest/gtest.h>

namespace {

std::string readFile(const std::string& path) {
  std::ifstream in(path);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

double jsonNumber(const std::string& json, const std::string& key) {
  std::smatch m;
  if (!std::regex_search(json, m, std::regex("\"" + key + "\": (-?[0-9.eE+-]+)"))) return std::nan("");
  return std::stod(m[1]);
}

TEST(EvaluateBag, ReplayCoversEveryFrameAndMatchesOfflineAccuracy) {
  const std::string result = BTRF_BAG_RESULT_JSON;
  std::filesystem::remove(result);  // from an earlier run; the launch writes it only after the last frame
  // Written after the last frame (the bag plays for a few seconds after a start-up delay).
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(80);
  while (!std::filesystem::exists(result) && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  ASSERT_TRUE(std::filesystem::exists(result)) << result << " not written";
  const std::string json = readFile(result), baseline = readFile(BTRF_BAG_BASELINE_JSON);
  std::printf("replay: %s\nbtrf_evaluate: %s\n", json.c_str(), baseline.c_str());
  const double frames = jsonNumber(json, "frames"), dropped = jsonNumber(json, "frames_dropped");
  EXPECT_EQ(jsonNumber(json, "frames_ground_truth"), BTRF_BAG_FRAMES);
  EXPECT_EQ(frames + dropped, BTRF_BAG_FRAMES) << json;
  EXPECT_LE(dropped, 3) << json;  // 5 Hz replay: the worker keeps up
  EXPECT_EQ(jsonNumber(json, "results_without_ground_truth"), 0) << json;
  EXPECT_NEAR(jsonNumber(json, "pct_5cm_5deg"), jsonNumber(baseline, "pct_5cm_5deg"), 12.0) << json;
  EXPECT_GE(jsonNumber(json, "pct_5cm_5deg"), 40.0) << json;
  for (const char* key : {"latency_ms_median", "latency_ms_p95"}) {
    EXPECT_GE(jsonNumber(json, key), 0.0) << key << ": " << json;
    EXPECT_LT(jsonNumber(json, key), 2000.0) << key << ": " << json;
  }
  EXPECT_GE(jsonNumber(json, "latency_ms_p95"), jsonNumber(json, "latency_ms_median"));
}

}  // namespace
