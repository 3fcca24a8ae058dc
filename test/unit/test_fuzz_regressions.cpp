// Regression tests of the fuzzing findings (fuzz/, README, Reliability). Each input also lies in
// fuzz/corpus/<target>/regression_*, replayed by scripts/fuzz.sh; these tests keep the guard in the quick run
// and build the bad input through the API, so that they do not depend on the byte layout of the model file.
#include <cstdint>
#include <limits>
#include <vector>

#include <gtest/gtest.h>

#include "btrf/error.h"
#include "btrf/forest/model_file.h"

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
