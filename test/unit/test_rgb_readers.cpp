// Readers of SfM training data for the RGB-only forest: COLMAP text models and Cambridge Landmarks
// (split files and reconstruction.nvm), on hand-written fixtures including malformed lines; radial
// undistortion; the synthetic scene's COLMAP export read back.
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "btrf/dataset/cambridge.h"
#include "btrf/dataset/colmap.h"
#include "btrf/error.h"

using namespace btrf;
namespace fs = std::filesystem;

namespace {

std::string tempDir(const std::string& name) {
  const std::string dir = testing::TempDir() + "/btrf_rgb_readers_" + name;
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

void write(const std::string& path, const std::string& text) {
  std::ofstream out(path);
  out << text;
}

const char kCameras[] =
    "# Camera list with one line of data per camera:\n"
    "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n"
    "# Number of cameras: 4\n"
    "1 PINHOLE 640 480 525 526 320 240\n"
    "2 SIMPLE_PINHOLE 640 480 500 319.5 239.5\n"
    "3 SIMPLE_RADIAL 640 480 500 320 240 -0.1\n"
    "4 RADIAL 640 480 500 320 240 -0.1 0.02\n";

// Image 1 observes points 10 and 11 (and one untriangulated keypoint); image 2 has an empty points line.
const char kImages[] =
    "# Image list with two lines of data per image:\n"
    "#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME\n"
    "#   POINTS2D[] as (X, Y, POINT3D_ID)\n"
    "1 1 0 0 0 0 0 0 1 seq/a.png\n"
    "320 240 10 100.5 50.25 -1 845 240 11\n"
    "2 0.70710678118654757 0 0.70710678118654757 0 0.5 0 1 4 seq/b.png\n"
    "\n";

const char kPoints[] =
    "# 3D point list with one line of data per point:\n"
    "#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)\n"
    "10 0 0 2 255 0 0 0.5 1 0\n"
    "11 2 0 2 0 255 0 0.5 1 2\n";

std::string writeColmap(const std::string& name, const std::string& cameras = kCameras,
                        const std::string& images = kImages, const std::string& points = kPoints) {
  const std::string dir = tempDir(name);
  write(dir + "/cameras.txt", cameras);
  write(dir + "/images.txt", images);
  write(dir + "/points3D.txt", points);
  return dir;
}

void expectError(const std::function<void()>& f, const std::string& file, const std::string& fragment) {
  try {
    f();
    ADD_FAILURE() << "no error, expected " << file << ": " << fragment;
  } catch (const Error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(file), std::string::npos) << what;
    EXPECT_NE(what.find(fragment), std::string::npos) << what;
  }
}

}  // namespace

TEST(ColmapText, ReadsEveryCameraModelImagesAndPoints) {
  const SfmModel m = readColmapText(writeColmap("good"));
  ASSERT_EQ(m.cameras.size(), 4u);
  EXPECT_EQ(m.cameras.at(1).pinhole.fy, 526.0);
  EXPECT_FALSE(m.cameras.at(1).hasDistortion());
  EXPECT_EQ(m.cameras.at(2).pinhole.fx, 500.0);
  EXPECT_EQ(m.cameras.at(2).pinhole.cx, 319.5);
  EXPECT_EQ(m.cameras.at(3).k1, -0.1);
  EXPECT_EQ(m.cameras.at(4).k2, 0.02);
  ASSERT_EQ(m.images.size(), 2u);
  EXPECT_EQ(m.images[0].name, "seq/a.png");
  ASSERT_EQ(m.images[0].keypoints.size(), 3u);
  EXPECT_EQ(m.images[0].point_ids[1], -1);
  EXPECT_EQ(m.images[0].keypoints[1], Eigen::Vector2d(100.5, 50.25));
  EXPECT_TRUE(m.images[1].keypoints.empty());
  // Image 2: 90 degrees about y, then t = (0.5, 0, 1).
  const Eigen::Vector3d c = m.images[1].camera_from_world * Eigen::Vector3d(1, 0, 0);
  EXPECT_LT((c - Eigen::Vector3d(0.5, 0, 0)).norm(), 1e-9);
  ASSERT_EQ(m.points.size(), 2u);
  EXPECT_EQ(m.points.at(11), Eigen::Vector3d(2, 0, 2));
  // The observations project where images.txt says (identity pose, fx 525, fy 526).
  const std::vector<SfmObservation> obs = projectObservations(m, m.images[0]);
  ASSERT_EQ(obs.size(), 2u);
  EXPECT_LT((obs[0].pixel - Eigen::Vector2d(320, 240)).norm(), 1e-9);
  EXPECT_LT((obs[1].pixel - Eigen::Vector2d(845, 240)).norm(), 1e-9);
}

TEST(ColmapText, WriteThenReadKeepsTheModel) {
  const SfmModel m = readColmapText(writeColmap("roundtrip_in"));
  const std::string out = tempDir("roundtrip_out");
  writeColmapText(m, out);
  const SfmModel back = readColmapText(out);
  ASSERT_EQ(back.images.size(), m.images.size());
  EXPECT_LT((back.images[1].camera_from_world.matrix() - m.images[1].camera_from_world.matrix()).norm(), 1e-12);
  EXPECT_EQ(back.cameras.at(4).k2, 0.02);
  EXPECT_EQ(back.cameras.at(2).pinhole.fx, 500.0);
  EXPECT_EQ(back.points.size(), 2u);
}

TEST(ColmapText, RadialUndistortionInvertsDistortion) {
  const SfmModel m = readColmapText(writeColmap("radial"));
  for (int id : {3, 4}) {
    const SfmCamera& c = m.cameras.at(id);
    for (const Eigen::Vector2d p : {Eigen::Vector2d(10, 15), Eigen::Vector2d(600, 400), Eigen::Vector2d(320, 240)}) {
      const Eigen::Vector2d u = c.undistort(p);
      EXPECT_LT((c.distort(u) - p).norm(), 1e-6) << "camera " << id;
    }
    // Barrel distortion (k1 < 0) moves corner pixels outwards when undistorted.
    EXPECT_GT((c.undistort({10, 15}) - Eigen::Vector2d(320, 240)).norm(),
              (Eigen::Vector2d(10, 15) - Eigen::Vector2d(320, 240)).norm());
  }
  EXPECT_EQ(m.cameras.at(1).undistort({10, 15}), Eigen::Vector2d(10, 15));
}

TEST(ColmapText, MalformedLinesNameTheFileAndLine) {
  const std::string bad_model = std::string(kCameras) + "5 OPENCV 640 480 500 500 320 240 0 0 0 0\n";
  expectError([&] { readColmapText(writeColmap("bad_model", bad_model)); }, "cameras.txt line 8",
              "OPENCV is not supported");
  expectError([&] { readColmapText(writeColmap("bad_params", "1 PINHOLE 640 480 525 320 240\n")); },
              "cameras.txt line 1", "takes 4 parameters");
  expectError([&] { readColmapText(writeColmap("bad_number", "1 PINHOLE 640 480 525 x 320 240\n")); },
              "cameras.txt line 1", "");
  const std::string bad_header = "1 1 0 0 0 0 0 0 1\n\n";
  expectError([&] { readColmapText(writeColmap("bad_header", kCameras, bad_header)); }, "images.txt line 1",
              "IMAGE_ID");
  const std::string bad_triples = "1 1 0 0 0 0 0 0 1 a.png\n320 240\n";
  expectError([&] { readColmapText(writeColmap("bad_triples", kCameras, bad_triples)); }, "images.txt line 2",
              "triples");
  const std::string bad_camera = "1 1 0 0 0 0 0 0 9 a.png\n\n";
  expectError([&] { readColmapText(writeColmap("bad_camera", kCameras, bad_camera)); }, "images.txt line 1",
              "unknown camera");
  const std::string bad_quat = "1 2 0 0 0 0 0 0 1 a.png\n\n";
  expectError([&] { readColmapText(writeColmap("bad_quat", kCameras, bad_quat)); }, "images.txt line 1", "unit");
  expectError([&] { readColmapText(writeColmap("bad_point", kCameras, kImages, "10 0 0 2 255 0 0\n")); },
              "points3D.txt line 1", "POINT3D_ID");
  expectError([&] { readColmapText(writeColmap("missing_point", kCameras, kImages, "10 0 0 2 255 0 0 0.5\n")); },
              "images.txt", "observes point 11");
  expectError([&] { readColmapText(tempDir("nothing") + "/absent"); }, "absent", "not found");
}

namespace {

const char kSplit[] =
    "Visual Landmark Dataset V1\n"
    "ImageFile, Camera Position [X Y Z W P Q R]\n"
    "\n"
    "seq1/frame00001.png 1.0 2.0 3.0 1 0 0 0\n"
    "seq1/frame00002.png 0.5 0 0 0.70710678118654757 0 0.70710678118654757 0\n";

const char kNvm[] =
    "NVM_V3\n"
    "\n"
    "2\n"
    "seq1/frame00001.jpg 1600 1 0 0 0 1 2 3 0.01 0\n"
    "seq1/frame00002.jpg 1650 0.70710678118654757 0 0.70710678118654757 0 0.5 0 0 0 0\n"
    "\n"
    "2\n"
    "0 0 5 255 255 255 1 0 7 -10.5 20\n"
    "1 1 5 10 20 30 2 0 8 1 2 1 3 -4 5\n";

}  // namespace

TEST(Cambridge, ReadsSplitFilesAsCameraCentreAndWorldToCameraQuaternion) {
  const std::string dir = tempDir("cambridge");
  write(dir + "/dataset_train.txt", kSplit);
  const std::vector<CambridgeFrame> f = readCambridgeSplit(dir + "/dataset_train.txt");
  ASSERT_EQ(f.size(), 2u);
  EXPECT_EQ(f[0].name, "seq1/frame00001.png");
  EXPECT_EQ(Eigen::Vector3d(f[0].world_from_camera.topRightCorner<3, 1>()), Eigen::Vector3d(1, 2, 3));
  // Frame 2: camera_from_world rotates 90 degrees about y; its optical axis (camera z) is world -x.
  const Eigen::Vector3d axis = f[1].world_from_camera.topLeftCorner<3, 3>() * Eigen::Vector3d::UnitZ();
  EXPECT_LT((axis - Eigen::Vector3d(-1, 0, 0)).norm(), 1e-9);
  CameraModel cam;
  cam.fx = cam.fy = 1670;
  cam.cx = 960;
  cam.cy = 540;
  cam.width = 1920;
  cam.height = 1080;
  const Dataset d = openCambridge(dir, "train", cam);
  ASSERT_EQ(d.frames.size(), 2u);
  EXPECT_TRUE(d.frames[1].has_pose);
  EXPECT_TRUE(d.frames[1].depth_path.empty());
  EXPECT_EQ(d.frames[0].color_path, dir + "/seq1/frame00001.png");
  EXPECT_THROW(openCambridge(dir, "validation", cam), Error);
}

TEST(Cambridge, ReadsTheNvmModel) {
  const std::string dir = tempDir("nvm");
  write(dir + "/reconstruction.nvm", kNvm);
  const SfmModel m = readNvm(dir + "/reconstruction.nvm", 1920, 1080);
  ASSERT_EQ(m.images.size(), 2u);
  EXPECT_EQ(m.cameras.at(1).pinhole.fx, 1650.0);
  EXPECT_EQ(m.cameras.at(0).pinhole.cx, 960.0);
  // Camera 0: identity rotation, centre (1, 2, 3): t = -c.
  EXPECT_LT((m.images[0].camera_from_world.translation() - Eigen::Vector3d(-1, -2, -3)).norm(), 1e-12);
  ASSERT_EQ(m.points.size(), 2u);
  ASSERT_EQ(m.images[0].keypoints.size(), 2u);  // points 0 and 1
  EXPECT_EQ(m.images[0].keypoints[0], Eigen::Vector2d(960 - 10.5, 540 + 20));
  EXPECT_EQ(m.images[1].point_ids, std::vector<int64_t>{1});
  EXPECT_EQ(m.images[1].keypoints[0], Eigen::Vector2d(960 - 4, 540 + 5));
}

TEST(Cambridge, OpenDatasetDetectsTheFolderAndNeedsTheFocalLength) {
  const std::string dir = tempDir("cambridge_open");
  write(dir + "/dataset_train.txt", kSplit);
  write(dir + "/dataset_test.txt", kSplit);
  std::filesystem::create_directories(dir + "/seq1");
  ASSERT_TRUE(cv::imwrite(dir + "/seq1/frame00001.png", cv::Mat(24, 32, CV_8UC3, cv::Scalar(1, 2, 3))));
  EXPECT_EQ(detectDatasetFormat(dir), DatasetFormat::Cambridge);
  expectError([&] { openDataset(dir); }, "carry no intrinsics", "--fx");
  DatasetOptions o;
  o.intrinsics.fx = 30.0;
  const Dataset both = openDataset(dir, o);
  EXPECT_EQ(both.format, DatasetFormat::Cambridge);
  EXPECT_EQ(both.frames.size(), 4u);  // train then test
  EXPECT_EQ(both.camera.width, 32);
  EXPECT_EQ(both.camera.height, 24);
  EXPECT_EQ(both.camera.fy, 30.0);
  EXPECT_EQ(both.camera.cx, 16.0);
  o.split_file = "dataset_test.txt";
  o.intrinsics.cy = 11.0;
  const Dataset test = openDataset(dir, o);
  EXPECT_EQ(test.frames.size(), 2u);
  EXPECT_EQ(test.camera.cy, 11.0);
  EXPECT_EQ(test.frames[0].color_path, dir + "/seq1/frame00001.png");
}

TEST(Cambridge, OpenNvmTakesTheImageSizeFromTheFirstImage) {
  const std::string dir = tempDir("nvm_open");
  write(dir + "/reconstruction.nvm", kNvm);
  expectError([&] { openNvm(dir + "/reconstruction.nvm", dir); }, "cannot read the first NVM image", "");
  std::filesystem::create_directories(dir + "/seq1");
  // Listed as .jpg, present as .png (as the Cambridge images are often converted).
  ASSERT_TRUE(cv::imwrite(dir + "/seq1/frame00001.png", cv::Mat(1080, 1920, CV_8UC3, cv::Scalar(0, 0, 0))));
  const SfmModel m = openNvm(dir + "/reconstruction.nvm", dir);
  ASSERT_EQ(m.images.size(), 2u);
  EXPECT_EQ(m.images[0].name, "seq1/frame00001.png");
  EXPECT_EQ(m.images[1].name, "seq1/frame00002.png");  // no .jpg there either: the .png name
  EXPECT_EQ(m.images[0].keypoints[0], Eigen::Vector2d(960 - 10.5, 540 + 20));  // shifted by the image centre
}

TEST(Cambridge, MalformedLinesNameTheFileAndLine) {
  const std::string dir = tempDir("cambridge_bad");
  write(dir + "/a.txt", std::string(kSplit) + "seq1/frame00003.png 1 2 3 1 0 0\n");
  expectError([&] { readCambridgeSplit(dir + "/a.txt"); }, "a.txt line 6", "ImageFile X Y Z W P Q R");
  write(dir + "/b.txt", "ImageFile, Camera Position\n");
  expectError([&] { readCambridgeSplit(dir + "/b.txt"); }, "b.txt line 1", "Visual Landmark Dataset");
  write(dir + "/c.txt", std::string(kSplit) + "seq1/frame00003.png 1 2 3 2 0 0 0\n");
  expectError([&] { readCambridgeSplit(dir + "/c.txt"); }, "c.txt line 6", "unit norm");
  write(dir + "/a.nvm", "NVM_V2\n");
  expectError([&] { readNvm(dir + "/a.nvm", 1920, 1080); }, "a.nvm line 1", "NVM_V3");
  std::string nvm = kNvm;
  nvm.replace(nvm.find("1 1 5 10 20 30 2"), 16, "1 1 5 10 20 30 3");
  write(dir + "/b.nvm", nvm);
  expectError([&] { readNvm(dir + "/b.nvm", 1920, 1080); }, "b.nvm line 9", "3 measurements");
  nvm = kNvm;
  nvm.replace(nvm.find("0 7 -10.5"), 1, "5");
  write(dir + "/c.nvm", nvm);
  expectError([&] { readNvm(dir + "/c.nvm", 1920, 1080); }, "c.nvm line 8", "camera 5");
  expectError([&] { readNvm(dir + "/absent.nvm", 1920, 1080); }, "absent.nvm", "");
}
