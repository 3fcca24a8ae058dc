// The command-line contract of btrf_train and btrf_evaluate: exit status, one-line errors, JSON keys,
// no silent overwrite.
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>

#include "btrf/dataset/flat_writer.h"
#include "btrf/forest/model_file.h"
#include "btrf/geometry/depth_registration.h"
#include "btrf/rgb/rgb_model_file.h"
#include "btrf/synthetic/synthetic.h"

namespace fs = std::filesystem;

namespace {

struct CommandResult {
  int status = -1;
  std::string output;  // stdout and stderr
};

CommandResult runCommand(const std::string& command) {
  CommandResult r;
  FILE* pipe = ::popen((command + " 2>&1").c_str(), "r");
  if (!pipe) return r;
  char buf[4096];
  while (size_t n = std::fread(buf, 1, sizeof(buf), pipe)) r.output.append(buf, n);
  const int status = ::pclose(pipe);
  r.status = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

std::string tool(const std::string& name) {
  return std::string(BTRF_TOOL_DIR) + "/" + name;
}

class Tools : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = fs::temp_directory_path() / ("btrf_tools_test_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    btrf::SyntheticSceneOptions o;
    o.width = 160;
    o.height = 120;
    o.frames = 24;
    o.block = 6;
    btrf::SyntheticScene(o).writeFlatFolder((dir_ / "scene").string());
  }
  static void TearDownTestSuite() { fs::remove_all(dir_); }
  static std::string scene() { return (dir_ / "scene").string(); }
  static fs::path dir_;
};
fs::path Tools::dir_;

}  // namespace

TEST_F(Tools, TrainThenEvaluateWritesJsonWithTheDocumentedKeys) {
  const std::string model = (dir_ / "m.btrf").string();
  const std::string json = (dir_ / "r.json").string();
  const CommandResult train =
      runCommand(tool("btrf_train") + " --dataset " + scene() + " --split " + scene() + "/train.txt --out " + model +
                 " --trees 2 --pixels 500 --max-offset 30 --quiet");
  ASSERT_EQ(train.status, 0) << train.output;
  EXPECT_NE(train.output.find("2 trees"), std::string::npos) << train.output;
  const CommandResult eval =
      runCommand(tool("btrf_evaluate") + " --model " + model + " --dataset " + scene() + " --split " + scene() +
                 "/test.txt --json " + json + " --csv " + (dir_ / "r.csv").string() + " --poses " + (dir_ / "r.poses").string() + " --plots " +
                 (dir_ / "plots").string() + " --sweep 1,4 --min-inlier-ratio 0 --verifier-min-share 0 --verifier-weak-share 0 --quiet");
  ASSERT_EQ(eval.status, 0) << eval.output;
  EXPECT_NE(eval.output.find("within 5 cm / 5 deg"), std::string::npos);
  std::ifstream in(json);
  std::stringstream ss;
  ss << in.rdbuf();
  for (const char* key :
       {"\"frames\": 12", "pct_5cm_5deg", "pct_2cm_2deg", "pct_10cm_10deg", "median_translation_cm",
        "median_rotation_deg", "frames_without_pose", "wrong_accepted", "ms_per_frame_median", "\"sweep\""})
    EXPECT_NE(ss.str().find(key), std::string::npos) << key << " missing in " << ss.str();
  EXPECT_TRUE(fs::exists(dir_ / "plots" / "error_cdf.png"));
  EXPECT_TRUE(fs::exists(dir_ / "plots" / "accuracy_vs_nmax.png"));
  std::ifstream csv(dir_ / "r.csv");
  int lines = 0, successes = 0;
  for (std::string l; std::getline(csv, l);) {
    ++lines;
    if (l.rfind("frame-", 0) == 0 && l.find(",1,") == l.find(',')) ++successes;
  }
  EXPECT_EQ(lines, 13);  // header + 12 test frames
  // --poses: one line per frame with a pose (the CSV's successes), its name and a unit quaternion.
  std::ifstream poses(dir_ / "r.poses");
  int posed = 0;
  for (std::string l; std::getline(poses, l);) {
    if (l.empty() || l[0] == '#') continue;
    std::istringstream ls(l);
    std::string name;
    double v[7];
    ls >> name >> v[0] >> v[1] >> v[2] >> v[3] >> v[4] >> v[5] >> v[6];
    ASSERT_TRUE(ls) << l;
    EXPECT_EQ(name.rfind("frame-", 0), 0u) << l;
    EXPECT_NEAR(v[3] * v[3] + v[4] * v[4] + v[5] * v[5] + v[6] * v[6], 1.0, 1e-6) << l;
    ++posed;
  }
  EXPECT_EQ(posed, successes);
  EXPECT_GT(posed, 6);  // 8 of the 12 frames of this small scene with --min-inlier-ratio 0 and the verifier's bars at 0 (their poses are poor)
}

TEST_F(Tools, BenchmarkTimesEveryStageAndComparesTwoConfigurations) {
  const std::string model = (dir_ / "bench.btrf").string();
  ASSERT_EQ(runCommand(tool("btrf_train") + " --dataset " + scene() + " --split " + scene() + "/train.txt --out " +
                       model + " --trees 2 --pixels 300 --max-offset 30 --quiet")
                .status,
            0);
  const CommandResult r =
      runCommand(tool("btrf_benchmark") + " --model " + model + " --dataset " + scene() + " --split " + scene() +
                 "/test.txt --frames 2 --repetitions 2 --threads 1 --compare-max-leaves 1");
  ASSERT_EQ(r.status, 0) << r.output;
  for (const char* line : {"load", "depth conversion", "descriptors (WHT)", "forest (descent+backtrack)",
                           "preemptive RANSAC", "refinement", "end to end", "ratio N_max=1 / baseline", "peak memory"})
    EXPECT_NE(r.output.find(line), std::string::npos) << line << " missing in\n" << r.output;
}

TEST_F(Tools, AdaptRefillsAStructureAndRefusesToOverwriteWithoutForce) {
  const std::string structure = (dir_ / "structure.btrf").string();
  const std::string model = (dir_ / "adapted.btrf").string();
  ASSERT_EQ(runCommand(tool("btrf_train") + " --dataset " + scene() + " --split " + scene() + "/train.txt --out " +
                       structure + " --trees 2 --pixels 300 --max-offset 30 --quiet")
                .status,
            0);
  const std::string adapt = tool("btrf_adapt") + " --model " + structure + " --dataset " + scene() + " --split " +
                            scene() + "/train.txt --out " + model + " --reservoir 8 --pixels 200 --threads 1 --quiet";
  const CommandResult r = runCommand(adapt);
  ASSERT_EQ(r.status, 0) << r.output;
  for (const char* part : {"12 frames", "ms/frame", "leaves filled", "MB"})
    EXPECT_NE(r.output.find(part), std::string::npos) << part << " missing in\n" << r.output;
  const CommandResult again = runCommand(adapt);
  EXPECT_EQ(again.status, 1);
  EXPECT_NE(again.output.find("--force"), std::string::npos) << again.output;
  const CommandResult eval = runCommand(tool("btrf_evaluate") + " --model " + model + " --dataset " + scene() +
                                        " --split " + scene() + "/test.txt --quiet");
  EXPECT_EQ(eval.status, 0) << eval.output;
  EXPECT_NE(eval.output.find("within 5 cm / 5 deg"), std::string::npos) << eval.output;
}

TEST_F(Tools, TrainWritesTheMapBesideTheModelAndExportMapWritesPcd) {
  const fs::path model = dir_ / "mapped.btrf";
  const CommandResult train =
      runCommand(tool("btrf_train") + " --dataset " + scene() + " --split " + scene() + "/train.txt --out " +
                 model.string() + " --trees 1 --pixels 200 --max-offset 30 --quiet");
  ASSERT_EQ(train.status, 0) << train.output;
  const fs::path map = dir_ / "mapped.map.pcd";
  ASSERT_TRUE(fs::exists(map)) << train.output;
  EXPECT_NE(train.output.find("points (voxel 0.020 m)"), std::string::npos) << train.output;
  // The map beside the model, copied; then one built from the frames with another voxel size.
  const fs::path out = dir_ / "exported.pcd";
  CommandResult c = runCommand(tool("btrf_export_map") + " --model " + model.string() + " --pcd " + out.string());
  ASSERT_EQ(c.status, 0) << c.output;
  EXPECT_EQ(fs::file_size(out), fs::file_size(map));
  c = runCommand(tool("btrf_export_map") + " --model " + model.string() + " --pcd " + out.string());
  EXPECT_EQ(c.status, 1);
  EXPECT_NE(c.output.find("--force"), std::string::npos) << c.output;
  c = runCommand(tool("btrf_export_map") + " --model " + model.string() + " --pcd " + out.string() + " --dataset " +
                 scene() + " --voxel 0.2 --force --quiet");
  ASSERT_EQ(c.status, 0) << c.output;
  EXPECT_LT(fs::file_size(out), fs::file_size(map));  // 20 cm voxels: fewer points than 2 cm ones
  // A model trained with --map-voxel 0 has no map: export says so and how to get one.
  const fs::path bare = dir_ / "bare.btrf";
  ASSERT_EQ(runCommand(tool("btrf_train") + " --dataset " + scene() + " --out " + bare.string() +
                       " --trees 1 --pixels 200 --max-offset 30 --map-voxel 0 --quiet")
                .status,
            0);
  EXPECT_FALSE(fs::exists(dir_ / "bare.map.pcd"));
  c = runCommand(tool("btrf_export_map") + " --model " + bare.string() + " --pcd " + (dir_ / "x.pcd").string());
  EXPECT_EQ(c.status, 1);
  EXPECT_NE(c.output.find("--dataset"), std::string::npos) << c.output;
  // An existing map is never replaced without --force (the model does not exist yet).
  const fs::path other = dir_ / "other.btrf";
  std::ofstream(dir_ / "other.map.pcd") << "mine";
  c = runCommand(tool("btrf_train") + " --dataset " + scene() + " --out " + other.string() + " --trees 1 --quiet");
  EXPECT_EQ(c.status, 1);
  EXPECT_FALSE(fs::exists(other));
  EXPECT_EQ(fs::file_size(dir_ / "other.map.pcd"), 4u);
}

// --sift-forest 1: the SIFT forest of the same frames beside the model (MODEL.sift.btrf), taken by btrf_evaluate
// without a flag (its describe line says so); an existing one is never replaced without --force.
TEST_F(Tools, TrainWritesTheSiftForestBesideTheModelAndEvaluateTakesIt) {
  const std::string textured = (dir_ / "textured").string();  // btrf_make_synthetic's scene: SIFT keypoints on it
  ASSERT_EQ(runCommand(tool("btrf_make_synthetic") + " --out " + textured + " --frames 24 --width 160 --height 120 "
                       "--block 6 --force").status, 0);
  const fs::path model = dir_ / "with_sift.btrf";
  const std::string train = tool("btrf_train") + " --dataset " + textured + " --split " + textured + "/train.txt --out " +
                            model.string() + " --trees 1 --pixels 200 --calibration-folds 0 --sift-forest 1";
  const CommandResult r = runCommand(train + " --quiet");
  ASSERT_EQ(r.status, 0) << r.output;
  const fs::path sift = dir_ / "with_sift.sift.btrf";
  ASSERT_TRUE(fs::exists(sift)) << r.output;
  EXPECT_NE(r.output.find("SIFT forest, 5 trees"), std::string::npos) << r.output;
  const CommandResult eval = runCommand(tool("btrf_evaluate") + " --model " + model.string() + " --dataset " +
                                        textured + " --split " + textured + "/test.txt");
  ASSERT_EQ(eval.status, 0) << eval.output;
  EXPECT_NE(eval.output.find("with a SIFT forest of 5 trees"), std::string::npos) << eval.output;
  const auto size = fs::file_size(sift);
  fs::remove(model);
  const CommandResult again = runCommand(train + " --quiet");  // the model is gone, the SIFT forest is not
  EXPECT_EQ(again.status, 1);
  EXPECT_NE(again.output.find("--force"), std::string::npos) << again.output;
  EXPECT_EQ(fs::file_size(sift), size);
  EXPECT_FALSE(fs::exists(model));
  const CommandResult bad = runCommand(train + " --sift-forest 2 --force --quiet");
  EXPECT_EQ(bad.status, 1);
  EXPECT_NE(bad.output.find("--sift-forest must be 0 or 1"), std::string::npos) << bad.output;
}

// --model twice: one set; --true-model names the scene's own; the table and --json say how many poses went to the
// wrong model and how many to each. A second copy of the same model: every pose of it is in a wrong model or none.
TEST_F(Tools, EvaluateTakesSeveralModelsAndCountsPosesInTheWrongOne) {
  const std::string a = (dir_ / "room_a.btrf").string(), b = (dir_ / "room_b.btrf").string();
  for (const std::string& m : {a, b})
    ASSERT_EQ(runCommand(tool("btrf_train") + " --dataset " + scene() + " --split " + scene() + "/train.txt --out " +
                         m + " --trees 1 --pixels 200 --max-offset 30 --calibration-folds 0 --quiet")
                  .status,
              0);
  const std::string json = (dir_ / "set.json").string();
  const std::string eval = tool("btrf_evaluate") + " --model " + a + " --model " + b + " --dataset " + scene() +
                           " --split " + scene() + "/test.txt --min-inlier-ratio 0 --min-inlier-ratio-cv-factor 0";
  const CommandResult r = runCommand(eval + " --true-model 1 --json " + json);
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("2 models (room_a, room_b [true])"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("wrong model"), std::string::npos) << r.output;
  std::ifstream in(json);
  const std::string text((std::istreambuf_iterator<char>(in)), {});
  EXPECT_NE(text.find("\"wrong_model\": "), std::string::npos) << text;
  EXPECT_NE(text.find("\"frames_per_model\": {\"room_a\": "), std::string::npos) << text;
  for (const std::string& bad : {eval + " --true-model 2", tool("btrf_evaluate") + " --model " + a + " --dataset " +
                                                              scene() + " --true-model 0"}) {
    const CommandResult e = runCommand(bad);
    EXPECT_EQ(e.status, 1) << bad;
    EXPECT_NE(e.output.find("--true-model"), std::string::npos) << e.output;
  }
}

// --placement: the model's placement in a set's map frame, written beside it (MODEL.placement.yaml, read by
// btrf_evaluate --model A --model B and the node's model list); checked before any training, never replaced
// without --force.
TEST_F(Tools, TrainWritesThePlacementBesideTheModel) {
  const std::string model = (dir_ / "placed.btrf").string(), placement = (dir_ / "placed.placement.yaml").string();
  const std::string train = tool("btrf_train") + " --dataset " + scene() + " --split " + scene() + "/train.txt --out " +
                            model + " --trees 1 --pixels 200 --max-offset 30 --calibration-folds 0 --quiet";
  CommandResult r = runCommand(train + " --placement 1,2,3,0,0,0,1");
  ASSERT_EQ(r.status, 0) << r.output;
  std::ifstream in(placement);
  const std::string text((std::istreambuf_iterator<char>(in)), {});
  EXPECT_NE(text.find("map_from_model: [1, 2, 3, 0, 0, 0, 1]"), std::string::npos) << text;
  r = runCommand(train + " --force --placement 1,2,3");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.output.find("--placement: map_from_model needs 7 numbers"), std::string::npos) << r.output;
  fs::remove(model);
  r = runCommand(train + " --placement 0,0,0,0,0,0,1");
  EXPECT_EQ(r.status, 1) << "an existing placement is kept";
  EXPECT_NE(r.output.find("placement.yaml (the placement beside the model) exists"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(model)) << "refused before training";
}

TEST_F(Tools, TrainRefusesToOverwriteWithoutForce) {
  const fs::path model = dir_ / "existing.btrf";
  std::ofstream(model) << "keep me";
  const CommandResult r =
      runCommand(tool("btrf_train") + " --dataset " + scene() + " --out " + model.string() + " --quiet");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.output.find("--force"), std::string::npos) << r.output;
  std::ifstream in(model);
  std::string s;
  std::getline(in, s);
  EXPECT_EQ(s, "keep me");
}

TEST_F(Tools, BadInputExitsOneWithAOneLineMessage) {
  const std::vector<std::string> commands = {
      tool("btrf_train") + " --dataset /no/such/dir --out " + (dir_ / "x.btrf").string(),
      tool("btrf_train") + " --dataset " + scene() + " --out " + (dir_ / "x.btrf").string() + " --trees zero",
      tool("btrf_train") + " --dataset " + scene() + " --out " + (dir_ / "x.btrf").string() + " --bogus 1",
      tool("btrf_train") + " --dataset " + scene(),
      tool("btrf_evaluate") + " --model /no/such/model.btrf --dataset " + scene(),
      tool("btrf_evaluate") + " --model " + scene() + "/train.txt --dataset " + scene(),
      tool("btrf_evaluate") + " --dataset " + scene() + " --model x --max-leaves 0",
      tool("btrf_evaluate") + " --dataset " + scene() + " --model x --sift-weight 2",
      tool("btrf_register_depth") + " --dataset /no/such/dir",
  };
  for (const std::string& c : commands) {
    const CommandResult r = runCommand(c);
    EXPECT_EQ(r.status, 1) << c << "\n" << r.output;
    EXPECT_EQ(std::count(r.output.begin(), r.output.end(), '\n'), 1) << c << "\n" << r.output;
    EXPECT_NE(r.output.find(": error: "), std::string::npos) << r.output;
  }
}

TEST_F(Tools, RegisterDepthFlagsAreCheckedWithAMessage) {
  const std::string train = tool("btrf_train") + " --dataset " + scene() + " --out " + (dir_ / "x.btrf").string();
  const std::vector<std::pair<std::string, std::string>> cases = {
      {train + " --register-depth 0.03,0", "or TX,TY,TZ"},
      {train + " --register-depth 0.03,0,0,", "or TX,TY,TZ"},
      {train + " --register-depth 1,0,0", "at most 0.5 m"},
      {tool("btrf_train") + " --bag x.bag --out " + (dir_ / "x.btrf").string() + " --register-depth 0,0,0",
       "applies to --dataset only"},
      {train + " --mode rgb --register-depth 0,0,0 --depth-fx 585", "exclude each other"},
      {tool("btrf_register_depth") + " --dataset " + scene() + " --register-depth 0,0,0", "nothing to override"},
      {tool("btrf_register_depth") + " --dataset " + scene() + " --frames 0", "--frames"},
      {tool("btrf_register_depth") + " --dataset " + scene() + " --max-fx -3", "must be positive"},
  };
  for (const auto& [command, message] : cases) {
    const CommandResult r = runCommand(command);
    EXPECT_EQ(r.status, 1) << command << "\n" << r.output;
    EXPECT_EQ(std::count(r.output.begin(), r.output.end(), '\n'), 1) << command << "\n" << r.output;
    EXPECT_NE(r.output.find(message), std::string::npos) << command << "\n" << r.output;
  }
  EXPECT_FALSE(fs::exists(dir_ / "x.btrf"));
}

// A synthetic scene's depth is registered: the estimate is the identity (its own focal length, no translation),
// and the printed flags parse.
TEST_F(Tools, RegisterDepthFindsARegisteredSceneRegisteredAndPrintsFlagsThatParse) {
  btrf::SyntheticSceneOptions o;
  o.width = 320;
  o.height = 240;
  o.focal_px = 292.5;
  o.frames = 30;
  const fs::path d = dir_ / "scene320";
  btrf::SyntheticScene(o).writeFlatFolder(d.string());
  const CommandResult r = runCommand(tool("btrf_register_depth") + " --dataset " + d.string());
  ASSERT_EQ(r.status, 0) << r.output;
  const size_t at = r.output.find("flags: ");
  ASSERT_NE(at, std::string::npos) << r.output;
  double fx = 0, fy = 0, cx = 0, cy = 0, tx = 1, ty = 1, tz = 1;
  ASSERT_EQ(
      std::sscanf(r.output.c_str() + at, "flags: --fx %lf --fy %lf --cx %lf --cy %lf --register-depth %lf,%lf,%lf", &fx,
                  &fy, &cx, &cy, &tx, &ty, &tz),
      7)
      << r.output;
  EXPECT_NEAR(fx, 292.5, 3.0);
  EXPECT_EQ(fx, fy);
  EXPECT_EQ(cx, 160.0);
  EXPECT_EQ(cy, 120.0);
  EXPECT_LE(std::abs(tx), 0.004);
  EXPECT_LE(std::abs(ty), 0.004);
  EXPECT_EQ(tz, 0.0);
  // The printed flags are accepted by a dataset tool: it gets as far as the missing model.
  const std::string flags = r.output.substr(at + 7, r.output.find('\n', at) - at - 7);
  const CommandResult e = runCommand(tool("btrf_export_map") + " --model none.btrf --dataset " + d.string() + " " +
                                     flags + " --pcd " + (dir_ / "reg.pcd").string() + " --quiet");
  EXPECT_EQ(e.status, 1) << e.output;
  EXPECT_NE(e.output.find("no model"), std::string::npos) << e.output;
}

// btrf_train --register-depth auto (the default) on a synthetic sensor whose depth is not registered (7-Scenes'
// kind: a depth camera with a 10 % longer focal length, 3 cm from the colour camera) estimates the registration,
// trains on the registered depth and stores it in the model; btrf_evaluate registers the test frames as the
// model says. On a registered scene the same default leaves the depth as it is.
TEST_F(Tools, TrainingRegistersUnregisteredDepthByDefaultAndTheModelCarriesIt) {
  btrf::SyntheticSceneOptions o;
  o.width = 320;
  o.height = 240;
  o.focal_px = 292.5;
  o.frames = 30;
  o.block = 5;
  const btrf::SyntheticScene synthetic(o);
  const fs::path d = dir_ / "unregistered";
  btrf::createFolder(d.string());
  btrf::CameraModel depth_camera = synthetic.camera();
  depth_camera.fx = depth_camera.fy = 1.1 * o.focal_px;
  const Eigen::Vector3d t(-0.03, 0.0, 0.0);  // colour-from-depth
  const btrf::DepthRegistration to_depth{synthetic.camera(), depth_camera, -t};
  Eigen::Matrix4d colour_from_depth = Eigen::Matrix4d::Identity();
  colour_from_depth.block<3, 1>(0, 3) = t;
  std::string train, test;
  for (int i = 0; i < o.frames; ++i) {
    btrf::RgbdFrame f = synthetic.render(i);
    f.depth = btrf::registerDepth(f.depth, to_depth);  // the colour camera's depth seen from the depth camera
    f.world_from_camera = f.world_from_camera * colour_from_depth;
    btrf::writeFlatFrame(d.string(), i, f);
    ((i / o.block) % 2 ? test : train) += btrf::flatFrameStem(i) + "\n";
  }
  Eigen::Matrix3d k = Eigen::Matrix3d::Identity();
  k << depth_camera.fx, 0, depth_camera.cx, 0, depth_camera.fy, depth_camera.cy, 0, 0, 1;
  btrf::writeTextFile((d / "depth-intrinsics.txt").string(), btrf::matrixText(k));
  btrf::writeTextFile((d / "train.txt").string(), train);
  btrf::writeTextFile((d / "test.txt").string(), test);

  const std::string model = (dir_ / "registered.btrf").string();
  const std::string common = " --trees 2 --pixels 500 --max-offset 30 --calibration-folds 0 --map-voxel 0 --quiet";
  const CommandResult r = runCommand(tool("btrf_train") + " --dataset " + d.string() + " --split " + d.string() +
                                     "/train.txt --out " + model + common);
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("depth registered to colour, estimated from 15 training frames"), std::string::npos)
      << r.output;
  const btrf::Forest forest = btrf::loadForest(model);
  ASSERT_TRUE(forest.depthRegistration()) << r.output;
  const btrf::DepthRegistration& g = *forest.depthRegistration();
  EXPECT_NEAR(g.colour_from_depth.x(), t.x(), 0.004);
  EXPECT_NEAR(g.colour_from_depth.y(), t.y(), 0.004);
  EXPECT_EQ(g.depth_camera.fx, depth_camera.fx);
  EXPECT_NEAR(forest.camera().fx, o.focal_px, 0.02 * o.focal_px) << "the model's camera is the colour camera";

  const std::string eval = tool("btrf_evaluate") + " --model " + model + " --dataset " + d.string() + " --split " +
                           d.string() + "/test.txt --min-inlier-ratio 0 --quiet";
  const CommandResult e = runCommand(eval);
  ASSERT_EQ(e.status, 0) << e.output;
  EXPECT_NE(e.output.find("depth registered to colour as the model's training frames were"), std::string::npos)
      << e.output;
  // The same scene trained and evaluated with the depth read at the same pixel: the registered model is closer.
  const std::string same_pixel_model = (dir_ / "same_pixel.btrf").string();
  const CommandResult n = runCommand(tool("btrf_train") + " --dataset " + d.string() + " --split " + d.string() +
                                     "/train.txt --out " + same_pixel_model + common + " --register-depth none");
  ASSERT_EQ(n.status, 0) << n.output;
  EXPECT_EQ(n.output.find("depth registered"), std::string::npos) << n.output;
  EXPECT_EQ(n.output.find("depth used"), std::string::npos) << n.output;
  EXPECT_FALSE(btrf::loadForest(same_pixel_model).depthRegistration());
  const std::string eval_same_pixel = tool("btrf_evaluate") + " --model " + same_pixel_model + " --dataset " +
                                      d.string() + " --split " + d.string() + "/test.txt --min-inlier-ratio 0 --quiet";
  const CommandResult plain = runCommand(eval_same_pixel);
  ASSERT_EQ(plain.status, 0) << plain.output;
  EXPECT_EQ(plain.output.find("depth registered"), std::string::npos) << plain.output;
  const auto median_cm = [](const std::string& out) {
    const size_t at = out.find("median translation");
    double v = -1;
    if (at != std::string::npos) std::sscanf(out.c_str() + at, "median translation %lf", &v);
    return v;
  };
  EXPECT_GT(median_cm(e.output), 0.0) << e.output;
  EXPECT_LT(median_cm(e.output), median_cm(plain.output)) << e.output << plain.output;
  std::printf("median %.2f cm registered, %.2f cm at the same pixel\n", median_cm(e.output), median_cm(plain.output));
  // --register-depth none on the registered model: its frames are read at the same pixel, and it says nothing.
  const CommandResult none = runCommand(eval + " --register-depth none");
  ASSERT_EQ(none.status, 0) << none.output;
  EXPECT_EQ(none.output.find("depth registered"), std::string::npos) << none.output;

  // btrf_adapt refills the leaves from frames registered as the model says, and its model says so; with
  // --register-depth none its frames are read at the same pixel and its model carries no registration.
  const std::string adapt = tool("btrf_adapt") + " --model " + model + " --dataset " + d.string() + " --split " +
                            d.string() + "/train.txt --quiet --out ";
  const CommandResult a = runCommand(adapt + (dir_ / "unregistered_scene_adapted.btrf").string());
  ASSERT_EQ(a.status, 0) << a.output;
  EXPECT_NE(a.output.find("depth registered to colour as the model's training frames were"), std::string::npos)
      << a.output;
  ASSERT_TRUE(btrf::loadForest((dir_ / "unregistered_scene_adapted.btrf").string()).depthRegistration());
  EXPECT_EQ(
      btrf::loadForest((dir_ / "unregistered_scene_adapted.btrf").string()).depthRegistration()->colour_from_depth,
      g.colour_from_depth);
  const CommandResult an =
      runCommand(adapt + (dir_ / "unregistered_scene_adapted_none.btrf").string() + " --register-depth none");
  ASSERT_EQ(an.status, 0) << an.output;
  EXPECT_FALSE(btrf::loadForest((dir_ / "unregistered_scene_adapted_none.btrf").string()).depthRegistration());

  // The folder states the colour camera too (camera-intrinsics.txt beside depth-intrinsics.txt): it is kept, and
  // only the translation is estimated.
  btrf::writeFlatIntrinsics(d.string(), synthetic.camera());
  const std::string stated = (dir_ / "stated_colour.btrf").string();
  const CommandResult sc = runCommand(tool("btrf_train") + " --dataset " + d.string() + " --split " + d.string() +
                                      "/train.txt --out " + stated + common);
  ASSERT_EQ(sc.status, 0) << sc.output;
  const btrf::Forest stated_forest = btrf::loadForest(stated);
  ASSERT_TRUE(stated_forest.depthRegistration()) << sc.output;
  EXPECT_EQ(stated_forest.camera().fx, o.focal_px) << sc.output;
  EXPECT_EQ(stated_forest.depthRegistration()->depth_camera.fx, depth_camera.fx);
  EXPECT_NEAR(stated_forest.depthRegistration()->colour_from_depth.x(), t.x(), 0.004) << sc.output;

  const std::string registered_model = (dir_ / "plain.btrf").string();
  const CommandResult p = runCommand(tool("btrf_train") + " --dataset " + scene() + " --split " + scene() +
                                     "/train.txt --out " + registered_model + common);
  ASSERT_EQ(p.status, 0) << p.output;
  EXPECT_NE(p.output.find("depth used as registered"), std::string::npos) << p.output;
  EXPECT_FALSE(btrf::loadForest(registered_model).depthRegistration());
}

TEST_F(Tools, HelpExitsZero) {
  EXPECT_EQ(runCommand(tool("btrf_train") + " --help").status, 0);
  EXPECT_EQ(runCommand(tool("btrf_evaluate") + " --help").status, 0);
  EXPECT_EQ(runCommand(tool("btrf_register_depth") + " --help").status, 0);
}

// (Suite ToolsRgb: scripts/run_hardening.sh's Tools* filter leaves it out of asan-ci, which builds no tool.)
// btrf_train --mode rgb fits the model's pose calibration by cross-validation by default (every block a fold:
// docs/method.md, "RGB-only models") and stores it; --calibration-folds 0 gives the documented default fit.
TEST(ToolsRgb, TrainingFitsThePoseCalibrationByCrossValidationByDefault) {
  const fs::path dir = fs::temp_directory_path() / ("btrf_rgb_calibration_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  btrf::SyntheticSceneOptions o;
  o.width = 320;
  o.height = 240;
  o.focal_px = 292.5;
  o.frames = 60;
  o.block = 10;
  const std::string scene = (dir / "scene").string();
  btrf::SyntheticScene(o).writeFlatFolder(scene);
  const std::string train = tool("btrf_train") + " --mode rgb --dataset " + scene + " --split " + scene +
                            "/train.txt --trees 2 --dims 32 --out ";
  const CommandResult fitted = runCommand(train + (dir / "fitted.btrf").string());
  ASSERT_EQ(fitted.status, 0) << fitted.output;
  EXPECT_NE(fitted.output.find("calibration fold 5/5"), std::string::npos) << fitted.output;
  EXPECT_NE(fitted.output.find("pose calibration from"), std::string::npos) << fitted.output;
  const btrf::PoseCalibration c = btrf::loadRgbForest((dir / "fitted.btrf").string()).poseCalibration();
  EXPECT_GE(c.fitted_poses, 5);
  EXPECT_NO_THROW(c.validate());
  const CommandResult off = runCommand(train + (dir / "off.btrf").string() + " --calibration-folds 0 --quiet");
  ASSERT_EQ(off.status, 0) << off.output;
  const btrf::PoseCalibration d = btrf::loadRgbForest((dir / "off.btrf").string()).poseCalibration();
  EXPECT_EQ(d.fitted_poses, 0);
  EXPECT_EQ(d.effective_inliers, btrf::PoseCalibration::defaultRgbFit().effective_inliers);
  fs::remove_all(dir);
}

// Model files written by main at c40fb43 (before the shared forest skeleton) by the same two commands: today's
// code loads them, evaluates them, and trains the very same forest from the same scene and seed (the same bytes
// once the old file is re-saved in today's format, which adds the pose calibration: the default fit for both, the
// trainings without their cross-validation; and for RGB an empty point map, the training without the label
// refinement, which c40fb43 did not have; for RGB-D no keypoint map, which it did not have either).
TEST(ModelCompatibility, FilesOfC40fb43LoadAndTrainingGivesTheSameBytes) {
  const fs::path dir = fs::temp_directory_path() / ("btrf_compat_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  const std::string scene = (dir / "scene").string();
  ASSERT_EQ(runCommand(tool("btrf_make_synthetic") + " --out " + scene +
                       " --frames 20 --width 160 --height 120 --block 5 --force")
                .status,
            0);
  const std::string train = tool("btrf_train") + " --dataset " + scene + " --split " + scene + "/train.txt --seed 3 ";
  const std::string data = std::string(BTRF_SOURCE_DIR) + "/test/data/models/";
  const auto bytes = [](const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
  };
  struct Case {
    std::string golden, flags;
  };
  for (const Case& c :
       {Case{"rgbd_c40fb43.btrf", "--trees 1 --pixels 150 --calibration-folds 0 --keypoint-map 0"},
        Case{"rgb_c40fb43.btrf", "--mode rgb --trees 1 --dims 16 --triangulate 0 --calibration-folds 0"}}) {
    const std::string out = (dir / c.golden).string();
    const CommandResult t = runCommand(train + c.flags + " --out " + out + " --quiet");
    ASSERT_EQ(t.status, 0) << t.output;
    const std::string golden = bytes(data + c.golden);
    ASSERT_FALSE(golden.empty()) << data + c.golden;
    const bool rgb = c.flags.find("--mode rgb") != std::string::npos;
    const std::vector<uint8_t> resaved =
        rgb ? btrf::serializeRgbForest(btrf::loadRgbForest(data + c.golden))
            : btrf::serializeForest(btrf::loadForest(data + c.golden));
    EXPECT_TRUE(bytes(out) == std::string(resaved.begin(), resaved.end()))
        << c.golden << ": training with the same seed no longer gives the same forest";
    const CommandResult e = runCommand(tool("btrf_evaluate") + " --model " + data + c.golden + " --dataset " + scene +
                                       " --split " + scene + "/test.txt --quiet");
    EXPECT_EQ(e.status, 0) << e.output;
    EXPECT_NE(e.output.find("within 5 cm / 5 deg"), std::string::npos) << e.output;
  }
  fs::remove_all(dir);
}
