// Several models in one relocalizer (ModelSet): each frame placed in the model that explains it, in the set's map
// frame; two copies of one model 5 m apart refused without a prior and told apart by one; the first stage keeps
// the time near one model's.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <memory>

#include <unistd.h>

#include <Eigen/Geometry>

#include "btrf/error.h"
#include "btrf/forest/model_file.h"
#include "btrf/forest/trainer.h"
#include "btrf/map/map_cloud.h"
#include "btrf/map/map_refinement.h"
#include "btrf/pipeline/evaluation.h"
#include "btrf/pipeline/model_loader.h"
#include "btrf/pipeline/model_set.h"
#include "btrf/pipeline/rgbd_relocalizer.h"
#include "btrf/synthetic/synthetic.h"
#include "rgb_scene.h"

namespace btrf {
namespace {

struct Room {
  std::vector<RgbdFrame> train, test;
  std::shared_ptr<const Relocalizer> relocalizer;
};

// A synthetic room (seed: its textures and path) with its forest and map, the verifier on.
Room makeRoom(uint64_t seed) {
  Room room;
  SyntheticSceneOptions so = test::endToEndSceneOptions();
  so.seed = seed;
  const SyntheticScene scene(so);
  for (int i = 0; i < scene.frameCount(); ++i) (scene.isTraining(i) ? room.train : room.test).push_back(scene.render(i));
  const TrainingOptions t = test::endToEndTrainingOptions();  // the end-to-end test's: about 55 % within 5 cm / 5 deg
  auto forest = std::make_shared<const Forest>(trainForest(room.train, t));
  MapCloudBuilder builder;
  for (const RgbdFrame& f : room.train) builder.add(f, f.world_from_camera);
  room.relocalizer = std::make_shared<const RgbdRelocalizer>(forest, RgbdRelocalizerOptions{}, nullptr, nullptr,
                                                             std::make_shared<const MapRefiner>(builder.cloud()));
  return room;
}

const Room& roomA() {
  static const Room r = makeRoom(1);
  return r;
}
const Room& roomB() {
  static const Room r = makeRoom(7);
  return r;
}

Pose shifted(double x) {
  Pose p = Pose::Identity();
  p.translation() = Eigen::Vector3d(x, 0.0, 0.0);
  return p;
}

TEST(ModelSet, EachFrameIsPlacedInTheModelThatExplainsItInTheMapFrame) {
  // Room B placed 10 m along x in the map frame.
  const ModelSet set({{"a", roomA().relocalizer, Pose::Identity()}, {"b", roomB().relocalizer, shifted(10.0)}});
  EXPECT_NE(set.describe().find("2 models"), std::string::npos) << set.describe();
  int alone = 0, placed = 0, wrong_model = 0, frames = 0;
  for (const auto& [room, index, offset] : {std::tuple{&roomA(), 0, 0.0}, std::tuple{&roomB(), 1, 10.0}}) {
    for (const RgbdFrame& f : room->test) {
      ++frames;
      const RelocalizationResult single = room->relocalizer->relocalize(f);
      alone += single.success;
      const RelocalizationResult r = set.relocalize(f);
      if (!r.success) {
        EXPECT_EQ(r.model, -1);
        continue;
      }
      ++placed;
      if (r.model != index) {
        ++wrong_model;
        continue;
      }
      EXPECT_EQ(r.model_name, index == 0 ? "a" : "b");
      // The pose is in the map frame: the model's own pose moved by its placement.
      if (single.success) {
        EXPECT_NEAR(r.world_from_camera.translation().x(), single.world_from_camera.translation().x() + offset, 1e-6);
        const Eigen::Vector3d p = single.world_from_camera.translation();
        EXPECT_TRUE(covarianceForPosition(r.covariance, r.world_from_camera.translation())
                        .isApprox(covarianceForPosition(single.covariance, p), 1e-6))
            << "the covariance about the camera's centre does not change with the placement";
      }
    }
  }
  std::printf("model set of two synthetic rooms: %d of %d frames placed (each model alone: %d), %d in the wrong model\n",
              placed, frames, alone, wrong_model);
  EXPECT_EQ(wrong_model, 0);
  EXPECT_GE(placed, alone - 2) << "the first stage loses at most a frame or two the right model alone places";
}

TEST(ModelSet, TwoCopiesAreRefusedWithoutAPriorAndToldApartByOne) {
  const ModelSet copies({{"here", roomA().relocalizer, Pose::Identity()}, {"there", roomA().relocalizer, shifted(5.0)}});
  int refused = 0, with_prior_here = 0, with_prior_there = 0, posed_alone = 0;
  for (const RgbdFrame& f : roomA().test) {
    const RelocalizationResult alone = roomA().relocalizer->relocalize(f);
    if (!alone.success) continue;
    ++posed_alone;
    const RelocalizationResult r = copies.relocalize(f);
    EXPECT_FALSE(r.success) << "two copies explain the frame alike: no pose without a prior; " << r.model << " " << r.world_from_camera.translation().transpose() << " alone " << alone.world_from_camera.translation().transpose();
    if (!r.success && r.failure_reason.find("cannot tell the models apart") != std::string::npos) ++refused;
    // A prior near the copy 5 m along x: the pose goes there.
    PosePrior prior;
    prior.world_from_camera = shifted(5.0) * Pose(f.world_from_camera);
    prior.covariance = Covariance6d::Identity() * 0.04;  // 20 cm, 0.2 rad
    const RelocalizationResult there = copies.relocalize(f, &prior);
    if (there.success) {
      with_prior_there += there.model == 1;
      EXPECT_EQ(there.model_name, "there");
      EXPECT_NEAR(there.world_from_camera.translation().x(), alone.world_from_camera.translation().x() + 5.0, 0.25);
    }
    prior.world_from_camera = Pose(f.world_from_camera);
    const RelocalizationResult here = copies.relocalize(f, &prior);
    if (here.success) with_prior_here += here.model == 0;
  }
  std::printf("two copies 5 m apart: %d frames posed alone; %d refused without a prior, %d and %d placed with a prior "
              "near either copy\n", posed_alone, refused, with_prior_here, with_prior_there);
  ASSERT_GT(posed_alone, 10);
  EXPECT_EQ(refused, posed_alone);
  EXPECT_GE(with_prior_here, posed_alone * 3 / 4);
  EXPECT_GE(with_prior_there, posed_alone * 3 / 4);
}

TEST(ModelSet, RefusesBadSetsAndTransformsPriorsBothWays) {
  EXPECT_THROW(ModelSet({}), Error);
  EXPECT_THROW(ModelSet({{"a", nullptr, Pose::Identity()}}), Error);
  EXPECT_THROW(ModelSet({{"a", roomA().relocalizer, Pose::Identity()}, {"a", roomB().relocalizer, Pose::Identity()}}),
               Error);
  ModelSetOptions bad;
  bad.screen_keep_ratio = 2.0;
  EXPECT_THROW(ModelSet({{"a", roomA().relocalizer, Pose::Identity()}}, bad), Error);
  // A prior moved into a frame and back is the prior (pose and covariance), for a rotated and shifted placement.
  Pose m = Pose::Identity();
  m.linear() = Eigen::AngleAxisd(0.7, Eigen::Vector3d(0.2, 1.0, -0.3).normalized()).toRotationMatrix();
  m.translation() = Eigen::Vector3d(3.0, -1.0, 0.5);
  PosePrior p;
  p.world_from_camera.translation() = Eigen::Vector3d(0.5, 0.2, 1.0);
  p.covariance = Covariance6d::Identity();
  p.covariance(0, 4) = p.covariance(4, 0) = 0.3;
  const PosePrior back = transformPrior(transformPrior(p, m), m.inverse());
  EXPECT_TRUE(back.world_from_camera.isApprox(p.world_from_camera, 1e-9));
  EXPECT_TRUE(back.covariance.isApprox(p.covariance, 1e-9));
  // A prior's distance is the same in either frame (the covariance moves with the pose).
  Pose q = p.world_from_camera;
  q.translation() += Eigen::Vector3d(0.1, -0.05, 0.02);
  const PosePrior moved = transformPrior(p, m);
  EXPECT_NEAR(priorDistance2(p, q, Covariance6d::Zero()), priorDistance2(moved, m * q, Covariance6d::Zero()), 1e-6);
}

// openModels: the model files of a set, each named by its file and placed by the placement file beside it (written
// and read back; a malformed one is an error naming it); one file is that model alone.
TEST(ModelSet, OpensModelFilesWithTheirPlacements) {
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("btrf_model_set_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string a = (dir / "kitchen.btrf").string(), b = (dir / "office.btrf").string();
  saveForest(static_cast<const RgbdRelocalizer&>(*roomA().relocalizer).forest(), a);
  saveForest(static_cast<const RgbdRelocalizer&>(*roomB().relocalizer).forest(), b);
  EXPECT_EQ(placementPathFor(b), (dir / "office.placement.yaml").string());
  Pose m = Pose::Identity();
  m.linear() = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  m.translation() = Eigen::Vector3d(12.0, -3.5, 0.0);
  writePlacement(placementPathFor(b), m);
  EXPECT_TRUE(readPlacement(placementPathFor(b)).isApprox(m, 1e-6));
  EXPECT_EQ(splitModelList(" " + a + ", " + b + ","), (std::vector<std::string>{a, b}));
  const auto set = openModels({a, b}, PipelineOptions{});
  ASSERT_NE(dynamic_cast<const ModelSet*>(set.get()), nullptr);
  const auto& models = static_cast<const ModelSet&>(*set);
  ASSERT_EQ(models.size(), 2u);
  EXPECT_EQ(models.model(0).name, "kitchen");
  EXPECT_EQ(models.model(1).name, "office");
  EXPECT_TRUE(models.model(0).map_from_model.isApprox(Pose::Identity()));
  EXPECT_TRUE(models.model(1).map_from_model.isApprox(m, 1e-6));
  EXPECT_EQ(dynamic_cast<const ModelSet*>(openModels({a}, PipelineOptions{}).get()), nullptr) << "one model: itself";
  std::ofstream(placementPathFor(b)) << "map_from_model: [1, 2, 3]\n";
  try {
    openModels({a, b}, PipelineOptions{});
    ADD_FAILURE() << "a malformed placement is an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("office.placement.yaml"), std::string::npos) << e.what();
  }
  EXPECT_THROW(openModels({}, PipelineOptions{}), Error);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace btrf
