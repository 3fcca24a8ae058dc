// Regression tests of the fuzzing findings (fuzz/, README, Reliability). Each input also lies in
// fuzz/corpus/<target>/regression_*, replayed by scripts/fuzz.sh; these tests keep the guard in the quick run
// and build the bad input through the API, so that they do not depend on the byte layout of the model file.
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "btrf/dataset/colmap.h"
#include "btrf/error.h"
#include "btrf/forest/model_file.h"
#include "btrf/rgb/rgb_model_file.h"

using namespace btrf;

namespace {

// A one-split tree: node 0 splits into leaves 0 and 1.
Forest twoLeafForest(int32_t first_leaf_child) {
  Tree t;
  t.nodes.resize(3);
  t.nodes[0].child = 1;
  t.nodes[1].child = first_leaf_child;
  t.nodes[2].child = TreeNode::leafChild(1);
  t.leaves.resize(2);
  t.resetDescriptors();
  TrainingOptions options;
  options.num_trees = 1;
  CameraModel camera{100, 100, 32, 24, 64, 48};
  std::vector<Tree> trees;
  trees.push_back(t);
  return Forest(std::move(trees), options, camera);
}

}  // namespace

TEST(FuzzRegression, ModelFileWithLeafChildInt32MinIsRejected) {
  // fuzz_model_file found -child - 1 overflowing (UBSan) for child = INT32_MIN in TreeNode::leafIndex.
  const TreeNode node{PixelFeature{}, 0.f, std::numeric_limits<int32_t>::min()};
  EXPECT_TRUE(node.isLeaf());
  EXPECT_EQ(node.leafIndex(), std::numeric_limits<int32_t>::max());
  const std::vector<uint8_t> bytes = serializeForest(twoLeafForest(std::numeric_limits<int32_t>::min()));
  EXPECT_THROW(deserializeForest(bytes, "int32_min"), Error);
  // The same tree with a valid leaf reference loads: the rejection is the bad child, nothing else.
  EXPECT_NO_THROW(deserializeForest(serializeForest(twoLeafForest(TreeNode::leafChild(0))), "valid"));
}

TEST(FuzzRegression, RgbModelFileWithLeafChildInt32MinIsRejected) {
  // fuzz_rgb_model_file found the same overflow in RgbNode::leafIndex (UBSan, child = INT32_MIN).
  const RgbNode node{0, 0.f, std::numeric_limits<int32_t>::min()};
  EXPECT_TRUE(node.isLeaf());
  EXPECT_EQ(node.leafIndex(), std::numeric_limits<int32_t>::max());
  // The fuzzer's input, resealed as the harness does (flag byte 1: payload size and checksum recomputed).
  std::ifstream in(std::string(BTRF_SOURCE_DIR) + "/fuzz/corpus/fuzz_rgb_model_file/regression_child_int32_min.bin",
                   std::ios::binary);
  ASSERT_TRUE(in) << "fuzz corpus file missing";
  std::vector<uint8_t> input((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  ASSERT_GT(input.size(), 25u);
  ASSERT_EQ(input[0] & 1, 1);
  std::vector<uint8_t> bytes(input.begin() + 1, input.end());
  const uint64_t payload_size = bytes.size() - kSealedHeaderSize;
  std::memcpy(bytes.data() + 16, &payload_size, 8);
  const uint64_t checksum = payloadChecksum(bytes.data() + kSealedHeaderSize, payload_size);
  bytes.resize(bytes.size() + 8);
  std::memcpy(bytes.data() + bytes.size() - 8, &checksum, 8);
  try {
    deserializeRgbForest(bytes, "int32_min");
    FAIL() << "accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("bad leaf reference"), std::string::npos) << e.what();
  }
}

namespace {

// DIR/cameras.txt, DIR/images.txt, DIR/points3D.txt under the test's temporary folder.
std::string writeColmapModel(const std::string& name, const std::string& cameras, const std::string& images,
                             const std::string& points) {
  const std::string dir = testing::TempDir() + "/btrf_fuzz_regression_" + name;
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  std::ofstream(dir + "/cameras.txt") << cameras;
  std::ofstream(dir + "/images.txt") << images;
  std::ofstream(dir + "/points3D.txt") << points;
  return dir;
}

std::string colmapError(const std::string& dir) {
  try {
    readColmapText(dir);
  } catch (const Error& e) {
    return e.what();
  }
  return "no error";
}

}  // namespace

TEST(FuzzRegression, ColmapIntegersBeyondIntAreLineErrors) {
  // fuzz_colmap found a camera width of 10678118654757 cast to int (UBSan, float-cast-overflow) in
  // readColmapText: camera ids, sizes and the camera id of an image must fit an int.
  const std::string image = "1 1 0 0 0 0 0 0 1 a.png\n\n";
  std::string what =
      colmapError(writeColmapModel("width", "1 PINHOLE 10678118654757 480 525 525 320 240\n", image, ""));
  EXPECT_NE(what.find("cameras.txt line 1: not an integer"), std::string::npos) << what;
  EXPECT_NE(what.find("10678118654757"), std::string::npos) << what;
  what = colmapError(writeColmapModel("id", "# c\n2147483648 PINHOLE 640 480 525 525 320 240\n", image, ""));
  EXPECT_NE(what.find("cameras.txt line 2: not an integer"), std::string::npos) << what;
  what = colmapError(
      writeColmapModel("image_camera", "1 PINHOLE 640 480 525 525 320 240\n", "1 1 0 0 0 0 0 0 -3e9 a.png\n\n", ""));
  EXPECT_NE(what.find("images.txt line 1: not an integer"), std::string::npos) << what;
  // The limits themselves are integers of int: INT_MAX as a camera id reads.
  const SfmModel m = readColmapText(writeColmapModel("int_max", "2147483647 PINHOLE 640 480 525 525 320 240\n",
                                                     "1 1 0 0 0 0 0 0 2147483647 a.png\n\n", ""));
  ASSERT_EQ(m.images.size(), 1u);
  EXPECT_EQ(m.images[0].camera, std::numeric_limits<int>::max());
}
