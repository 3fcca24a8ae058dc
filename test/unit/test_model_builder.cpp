// The one recipe and builder of an RGB-D model (learning/model_builder.h) and the model's codec
// (pipeline/model.h): every stage in order with its progress, a stop that abandons the build, the parts a recipe
// asks for and none it does not, and a saved model that reopens with the same parts.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>
#include <vector>

#include "btrf/learning/model_builder.h"
#include "btrf/pipeline/model.h"
#include "btrf/synthetic/synthetic.h"

namespace {

std::vector<btrf::RgbdFrame> frames(int n) {
  btrf::SyntheticSceneOptions o;
  o.width = 160;
  o.height = 120;
  o.focal_px = 146.25;
  o.frames = n;
  o.block = 10;
  const btrf::SyntheticScene scene(o);
  std::vector<btrf::RgbdFrame> out;
  for (int i = 0; i < n; ++i) out.push_back(scene.render(i));
  return out;
}

btrf::ModelRecipe smallRecipe() {
  btrf::ModelRecipe r;
  r.training.num_trees = 2;
  r.training.pixels_per_frame = 300;
  r.training.threads = 1;
  r.calibration.folds = 0;
  r.relocalizer.threads = 1;
  return r;
}

}  // namespace

TEST(ModelBuilder, BuildsEveryStageOfTheRecipeInOrder) {
  const std::vector<btrf::RgbdFrame> f = frames(40);
  btrf::ModelRecipe recipe = smallRecipe();
  recipe.training.pixels_per_frame = 1000;
  recipe.calibration.folds = 2;
  recipe.calibration.blocks = 4;
  recipe.calibration.run = 4;
  std::vector<std::string> stages;
  btrf::BuildHooks hooks;
  hooks.progress = [&](const btrf::BuildProgress& p) {
    if (stages.empty() || stages.back() != p.stage) stages.push_back(p.stage);
  };
  btrf::BuildReport report;
  const btrf::Model model = btrf::buildModel(f, recipe, hooks, &report);
  const std::vector<std::string> expected{"forest", "calibration", "keypoints", "map", "done"};
  EXPECT_EQ(stages, expected);
  ASSERT_TRUE(model.forest);
  EXPECT_EQ(model.forest->numTrees(), 2u);
  ASSERT_TRUE(report.calibration) << report.calibration_error;
  EXPECT_GT(model.forest->poseCalibration().fitted_poses, 0);
  ASSERT_TRUE(model.forest->keypointMap());
  EXPECT_EQ(model.forest->keypointMap()->size(), report.keypoints);
  ASSERT_TRUE(model.map);
  EXPECT_EQ(model.map->size(), report.map_points);
  EXPECT_TRUE(model.refiner) << report.map_warning;
  EXPECT_FALSE(model.sift) << "no SIFT forest unless the recipe asks";
  EXPECT_NE(model.describe().find("fitted on"), std::string::npos) << model.describe();
}

TEST(ModelBuilder, LeavesOutWhatTheRecipeTurnsOffAndStopsWhenAsked) {
  const std::vector<btrf::RgbdFrame> f = frames(12);
  btrf::ModelRecipe recipe = smallRecipe();
  recipe.keypoint_map = false;
  recipe.map.voxel_m = 0.0;
  const btrf::Model model = btrf::buildModel(f, recipe);
  EXPECT_FALSE(model.forest->keypointMap());
  EXPECT_FALSE(model.map);
  EXPECT_FALSE(model.refiner);
  EXPECT_EQ(model.forest->poseCalibration().fitted_poses, 0) << "folds 0: the default fit";
  int calls = 0;
  btrf::BuildHooks stop;
  stop.stop = [&] { return ++calls > 3; };
  EXPECT_THROW(btrf::buildModel(f, recipe, stop), btrf::BuildStopped);
  EXPECT_THROW(btrf::buildModel({}, recipe), btrf::Error) << "no frame";
  recipe.training.num_trees = 0;
  EXPECT_THROW(btrf::buildModel(f, recipe), btrf::Error) << "a recipe is validated first";
}

TEST(ModelBuilder, SavedModelReopensWithItsPartsAndIsNeverOverwrittenSilently) {
  const btrf::Model model = btrf::buildModel(frames(12), smallRecipe());
  const std::string dir = ::testing::TempDir() + "btrf_model_codec";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  const std::string path = dir + "/m.btrf";
  btrf::saveModel(model, path, false);
  const auto before = std::filesystem::last_write_time(path);
  EXPECT_THROW(btrf::saveModel(model, path, false), btrf::Error);
  EXPECT_EQ(std::filesystem::last_write_time(path), before);
  const btrf::Model back = btrf::loadModel(path);
  ASSERT_TRUE(back.forest && back.map && back.forest->keypointMap());
  EXPECT_EQ(back.map->size(), model.map->size());
  EXPECT_EQ(back.forest->keypointMap()->size(), model.forest->keypointMap()->size());
  EXPECT_EQ(back.describe(), model.describe());
  btrf::saveModel(model, path, true);  // force: replaced
  std::filesystem::remove(btrf::mapPathFor(path));
  EXPECT_FALSE(btrf::loadModel(path).map) << "the map is optional";
  EXPECT_THROW(btrf::loadModel(dir + "/missing.btrf"), btrf::Error);
  std::filesystem::remove_all(dir);
}
