// Unit tests of the synthetic scene (btrf::SyntheticScene): determinism, exact geometry, noise and holes,
// the split, the flat-folder writer, option validation and the btrf_make_synthetic tool.
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>
#include <Eigen/Geometry>
#include <opencv2/imgcodecs.hpp>

#ifdef _OPENMP
#include <omp.h>
#endif

#include "btrf/synthetic/synthetic.h"
#include "btrf/error.h"
#include "btrf/geometry/depth.h"
#include "btrf/geometry/pose.h"

namespace btrf {
namespace {

namespace fs = std::filesystem;

// Small, fast options (160x120, the default field of view).
SyntheticSceneOptions smallOptions(uint64_t seed = 1) {
  SyntheticSceneOptions o;
  o.seed = seed;
  o.width = 160;
  o.height = 120;
  o.focal_px = 585.0 / 4.0;
  o.frames = 60;
  o.block = 10;
  return o;
}

// Small options without any noise or holes: the depth is the exact geometry.
SyntheticSceneOptions cleanOptions() {
  SyntheticSceneOptions o = smallOptions();
  o.depth_noise_m = 0.0;
  o.hole_fraction = 0.0;
  o.image_noise = 0.0;
  return o;
}

// True when two matrices have the same type, size and bytes (NaN equals NaN).
bool sameBytes(const cv::Mat& a, const cv::Mat& b) {
  if (a.type() != b.type() || a.size() != b.size()) return false;
  for (int r = 0; r < a.rows; ++r) {
    if (std::memcmp(a.ptr(r), b.ptr(r), a.cols * a.elemSize()) != 0) return false;
  }
  return true;
}

// Fraction of pixels with invalid depth.
double invalidFraction(const cv::Mat& depth) {
  int invalid = 0;
  for (int r = 0; r < depth.rows; ++r) {
    for (int c = 0; c < depth.cols; ++c) invalid += isValidDepth(depth.at<float>(r, c)) ? 0 : 1;
  }
  return static_cast<double>(invalid) / depth.total();
}

// A fresh, empty folder under the system temp folder.
fs::path freshFolder(const std::string& name) {
  static std::atomic<int> counter(0);
  const fs::path dir = fs::temp_directory_path() / ("btrf_test_synthetic_" + name + "_" + std::to_string(::getpid()) +
                                                    "_" + std::to_string(counter++));
  fs::remove_all(dir);
  return dir;
}

// Whitespace-separated numbers of a text file.
std::vector<double> readNumbers(const fs::path& path) {
  std::ifstream in(path);
  std::vector<double> values;
  double v;
  while (in >> v) values.push_back(v);
  return values;
}

// Lines of a text file.
std::vector<std::string> readLines(const fs::path& path) {
  std::ifstream in(path);
  std::vector<std::string> lines;
  std::string line;
  while (std::getline(in, line)) lines.push_back(line);
  return lines;
}

// Bilinear depth at (u, v) when the four neighbours are valid and within 2 % of each other.
bool smoothDepthAt(const cv::Mat& depth, double u, double v, double& z) {
  const int c = static_cast<int>(std::floor(u)), r = static_cast<int>(std::floor(v));
  if (c < 0 || r < 0 || c + 1 >= depth.cols || r + 1 >= depth.rows) return false;
  const double a = depth.at<float>(r, c), b = depth.at<float>(r, c + 1);
  const double d = depth.at<float>(r + 1, c), e = depth.at<float>(r + 1, c + 1);
  if (!isValidDepth(a) || !isValidDepth(b) || !isValidDepth(d) || !isValidDepth(e)) return false;
  if (std::max({a, b, d, e}) > 1.02 * std::min({a, b, d, e})) return false;
  const double fu = u - c, fv = v - r;
  z = (a * (1 - fu) + b * fu) * (1 - fv) + (d * (1 - fu) + e * fu) * fv;
  return true;
}

struct Reprojection {
  int compared = 0;
  int within_1cm = 0;
  std::vector<double> depth_errors;
  std::vector<double> colour_errors;
};

// Moves every valid pixel of frame a into frame b and compares depth (and colour) there.
Reprojection reproject(const RgbdFrame& a, const RgbdFrame& b) {
  Reprojection result;
  const Eigen::Matrix4d b_from_a = b.world_from_camera.inverse() * a.world_from_camera;
  for (int r = 0; r < a.depth.rows; ++r) {
    for (int c = 0; c < a.depth.cols; ++c) {
      const float z = a.depth.at<float>(r, c);
      if (!isValidDepth(z)) continue;
      const Eigen::Vector3d p = (b_from_a * a.camera.unproject(c, r, z).homogeneous()).head<3>();
      if (p.z() < 0.1) continue;
      const Eigen::Vector2d uv = b.camera.project(p);
      double zb = 0.0;
      if (!smoothDepthAt(b.depth, uv.x(), uv.y(), zb)) continue;
      const double error = std::abs(zb - p.z());
      ++result.compared;
      result.within_1cm += error < 0.01 ? 1 : 0;
      result.depth_errors.push_back(error);
      if (error < 0.01) {
        const cv::Vec3b ca = a.color.at<cv::Vec3b>(r, c);
        const cv::Vec3b cb =
            b.color.at<cv::Vec3b>(static_cast<int>(std::lround(uv.y())), static_cast<int>(std::lround(uv.x())));
        double diff = 0.0;
        for (int k = 0; k < 3; ++k) diff += std::abs(static_cast<double>(ca[k]) - cb[k]) / 3.0;
        result.colour_errors.push_back(diff);
      }
    }
  }
  return result;
}

double median(std::vector<double> v) {
  if (v.empty()) return std::nan("");
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

TEST(SyntheticScene, SameSeedGivesIdenticalFramesAndPoses) {
  const SyntheticScene a(smallOptions(7)), b(smallOptions(7));
  for (int i : {0, 13, 59}) {
    const RgbdFrame fa = a.render(i), fb = b.render(i);
    EXPECT_TRUE(sameBytes(fa.color, fb.color)) << "frame " << i;
    EXPECT_TRUE(sameBytes(fa.depth, fb.depth)) << "frame " << i;
    EXPECT_EQ(a.pose(i), b.pose(i));
    EXPECT_EQ(fa.world_from_camera, fb.world_from_camera);
  }
  EXPECT_TRUE(sameBytes(a.render(5).color, a.render(5).color));  // rendering twice gives the same frame
}

TEST(SyntheticScene, DifferentSeedGivesDifferentImages) {
  const RgbdFrame a = SyntheticScene(smallOptions(1)).render(0), b = SyntheticScene(smallOptions(2)).render(0);
  cv::Mat diff;
  cv::absdiff(a.color, b.color, diff);
  EXPECT_GT(cv::mean(diff)[0] + cv::mean(diff)[1] + cv::mean(diff)[2], 15.0);
  EXPECT_FALSE(SyntheticScene(smallOptions(1)).pose(0).isApprox(SyntheticScene(smallOptions(2)).pose(0), 1e-3));
}

TEST(SyntheticScene, FrameHasTheDocumentedLayout) {
  const SyntheticScene scene(smallOptions());
  const RgbdFrame f = scene.render(7);
  EXPECT_EQ(f.name, "synthetic/frame-000007");
  EXPECT_EQ(f.color.type(), CV_8UC3);
  EXPECT_EQ(f.depth.type(), CV_32FC1);
  EXPECT_EQ(f.color.cols, 160);
  EXPECT_EQ(f.color.rows, 120);
  EXPECT_TRUE(f.camera == scene.camera());
  EXPECT_DOUBLE_EQ(f.camera.fx, 585.0 / 4.0);
  EXPECT_DOUBLE_EQ(f.camera.fy, 585.0 / 4.0);
  EXPECT_DOUBLE_EQ(f.camera.cx, 80.0);
  EXPECT_DOUBLE_EQ(f.camera.cy, 60.0);
  EXPECT_TRUE(f.has_pose);
  EXPECT_EQ(f.world_from_camera, scene.pose(7));
  EXPECT_NO_THROW(f.validate());
  const Eigen::Matrix3d rotation = f.world_from_camera.topLeftCorner<3, 3>();
  EXPECT_LT((rotation.transpose() * rotation - Eigen::Matrix3d::Identity()).norm(), 1e-9);
  EXPECT_NEAR(rotation.determinant(), 1.0, 1e-9);
  EXPECT_EQ(f.world_from_camera.row(3), Eigen::RowVector4d(0, 0, 0, 1));
  EXPECT_EQ(scene.frameCount(), 60);
}

#ifdef _OPENMP
TEST(SyntheticScene, RenderDoesNotDependOnTheThreadCount) {
  const SyntheticScene scene(smallOptions(3));
  const int threads = omp_get_max_threads();
  omp_set_num_threads(1);
  const RgbdFrame one = scene.render(11);
  omp_set_num_threads(3);
  const RgbdFrame three = scene.render(11);
  omp_set_num_threads(threads);
  EXPECT_TRUE(sameBytes(one.color, three.color));
  EXPECT_TRUE(sameBytes(one.depth, three.depth));
}
#endif

TEST(SyntheticScene, DepthUnprojectsOntoTheRoom) {
  const SyntheticScene scene(cleanOptions());
  const RgbdFrame f = scene.render(21);
  const double lo[3] = {-3.0, -2.5, 0.0}, hi[3] = {3.0, 2.5, 3.0};
  int valid = 0, on_boundary = 0, outside = 0;
  for (int r = 0; r < f.depth.rows; ++r) {
    for (int c = 0; c < f.depth.cols; ++c) {
      const float z = f.depth.at<float>(r, c);
      if (!isValidDepth(z)) continue;
      ++valid;
      const Eigen::Vector3d p = (f.world_from_camera * f.camera.unproject(c, r, z).homogeneous()).head<3>();
      double nearest = 1e9;
      for (int k = 0; k < 3; ++k) {
        if (p[k] < lo[k] - 1e-4 || p[k] > hi[k] + 1e-4) ++outside;
        nearest = std::min({nearest, std::abs(p[k] - lo[k]), std::abs(p[k] - hi[k])});
      }
      on_boundary += nearest < 1e-4 ? 1 : 0;
    }
  }
  EXPECT_GT(valid, 0.9 * f.depth.total());  // no holes asked: only grazing or far pixels are invalid
  EXPECT_EQ(outside, 0);
  EXPECT_GT(on_boundary, 0.3 * valid);  // walls, floor, ceiling seen; the rest are objects
}

TEST(SyntheticScene, DepthIsExactAcrossFrames) {
  const SyntheticScene scene(cleanOptions());
  for (int pair : {0, 1, 2}) {
    const int i = 4 + 17 * pair, j = i + 2;  // some 20 cm and a few degrees apart
    const Reprojection rep = reproject(scene.render(i), scene.render(j));
    ASSERT_GT(rep.compared, 0.5 * 160 * 120) << "frames " << i << ", " << j;
    EXPECT_GT(rep.within_1cm, 0.9 * rep.compared) << "frames " << i << ", " << j;
    EXPECT_LT(median(rep.depth_errors), 0.002) << "frames " << i << ", " << j;
    // Colour is view-independent: the same surface point has about the same colour (subpixel offsets
    // and texture aside).
    EXPECT_LT(median(rep.colour_errors), 6.0) << "frames " << i << ", " << j;
  }
}

TEST(SyntheticScene, DepthNoiseHasTheRequestedSpread) {
  SyntheticSceneOptions o = cleanOptions();
  const RgbdFrame clean = SyntheticScene(o).render(9);
  o.depth_noise_m = 0.01;
  const RgbdFrame noisy = SyntheticScene(o).render(9);
  double sum = 0.0, sum2 = 0.0;
  int n = 0;
  for (int r = 0; r < clean.depth.rows; ++r) {
    for (int c = 0; c < clean.depth.cols; ++c) {
      const double z = clean.depth.at<float>(r, c), zn = noisy.depth.at<float>(r, c);
      if (!isValidDepth(z) || !isValidDepth(zn)) continue;
      const double normalised = (zn - z) / (0.01 * z * z);
      sum += normalised;
      sum2 += normalised * normalised;
      ++n;
    }
  }
  ASSERT_GT(n, 1000);
  EXPECT_NEAR(sum / n, 0.0, 0.05);
  EXPECT_NEAR(std::sqrt(sum2 / n), 1.0, 0.05);
}

TEST(SyntheticScene, ImageNoiseHasTheRequestedSpread) {
  SyntheticSceneOptions o = cleanOptions();
  const RgbdFrame clean = SyntheticScene(o).render(3);
  o.image_noise = 5.0;
  const RgbdFrame noisy = SyntheticScene(o).render(3);
  cv::Mat a, b;
  clean.color.convertTo(a, CV_64FC3);
  noisy.color.convertTo(b, CV_64FC3);
  cv::Mat diff = b - a;
  const cv::Scalar mean = cv::mean(diff);
  const double rms = std::sqrt(cv::mean(diff.mul(diff)).dot(cv::Scalar(1, 1, 1, 0)) / 3.0);
  EXPECT_NEAR((mean[0] + mean[1] + mean[2]) / 3.0, 0.0, 0.3);
  EXPECT_NEAR(rms, 5.0, 0.5);  // rounding adds 1/12 of a grey level squared; clamping removes a little
}

TEST(SyntheticScene, HoleFractionIsRoughlyAsAsked) {
  SyntheticSceneOptions o = cleanOptions();
  const RgbdFrame clean = SyntheticScene(o).render(30);
  EXPECT_LT(invalidFraction(clean.depth), 0.05);
  for (double fraction : {0.03, 0.1, 0.3}) {
    o.hole_fraction = fraction;
    const RgbdFrame holey = SyntheticScene(o).render(30);
    int valid_before = 0, lost = 0, isolated = 0;
    for (int r = 1; r + 1 < clean.depth.rows; ++r) {
      for (int c = 1; c + 1 < clean.depth.cols; ++c) {
        if (!isValidDepth(clean.depth.at<float>(r, c))) continue;
        ++valid_before;
        if (isValidDepth(holey.depth.at<float>(r, c))) continue;
        ++lost;
        const bool neighbour_valid =
            isValidDepth(holey.depth.at<float>(r - 1, c)) && isValidDepth(holey.depth.at<float>(r + 1, c)) &&
            isValidDepth(holey.depth.at<float>(r, c - 1)) && isValidDepth(holey.depth.at<float>(r, c + 1));
        isolated += neighbour_valid ? 1 : 0;
      }
    }
    const double measured = static_cast<double>(lost) / valid_before;
    EXPECT_NEAR(measured, fraction, 0.25 * fraction + 0.01) << "asked " << fraction;
    EXPECT_LT(isolated, 0.1 * lost + 1) << "holes come in blobs, not single pixels";
  }
}

TEST(SyntheticScene, SplitAlternatesByBlocks) {
  SyntheticSceneOptions o = smallOptions();
  o.frames = 23;
  o.block = 5;
  const SyntheticScene scene(o);
  for (int i = 0; i < 23; ++i) EXPECT_EQ(scene.isTraining(i), (i / 5) % 2 == 0) << "frame " << i;
  EXPECT_TRUE(scene.isTraining(0));
  EXPECT_TRUE(scene.isTraining(4));
  EXPECT_FALSE(scene.isTraining(5));
  EXPECT_FALSE(scene.isTraining(9));
  EXPECT_TRUE(scene.isTraining(10));
}

TEST(SyntheticScene, TrajectoryIsSmoothInsideTheRoomAndRevisitsTestViews) {
  SyntheticSceneOptions o;  // the defaults: 200 frames, blocks of 20
  const SyntheticScene scene(o);
  std::vector<double> nearest_train;
  for (int i = 0; i < o.frames; ++i) {
    const Eigen::Matrix4d m = scene.pose(i);
    const double x = m(0, 3), y = m(1, 3), z = m(2, 3);
    EXPECT_GE(std::min(3.0 - std::abs(x), 2.5 - std::abs(y)), 0.8) << "frame " << i;
    EXPECT_LE(std::min(3.0 - std::abs(x), 2.5 - std::abs(y)), 1.5) << "frame " << i;
    EXPECT_TRUE(z >= 1.2 && z <= 1.8) << "frame " << i << " at height " << z;
    if (i > 0) {
      const PoseError step = poseError(m, scene.pose(i - 1));
      EXPECT_LT(step.translation_m, 0.2) << "frame " << i;
      EXPECT_LT(step.rotation_deg, 10.0) << "frame " << i;
    }
    if (scene.isTraining(i)) continue;
    double best = 1e9;
    for (int j = 0; j < o.frames; ++j) {
      const PoseError e = poseError(m, scene.pose(j));
      if (scene.isTraining(j) && e.rotation_deg < 10.0) best = std::min(best, e.translation_m);
    }
    nearest_train.push_back(best);
  }
  // Test views lie beside training views (a few cm, under 10 degrees), not 1 m away along the track.
  EXPECT_LT(median(nearest_train), 0.15);
  EXPECT_GT(median(nearest_train), 0.02);
}

TEST(SyntheticScene, RenderAndPoseRejectFramesOutOfRange) {
  const SyntheticScene scene(smallOptions());
  EXPECT_THROW(scene.render(-1), Error);
  EXPECT_THROW(scene.render(60), Error);
  EXPECT_THROW(scene.pose(60), Error);
  EXPECT_NO_THROW(scene.pose(59));
}

TEST(SyntheticScene, ValidateThrowsOnBadOptions) {
  EXPECT_NO_THROW(SyntheticSceneOptions().validate());
  EXPECT_NO_THROW(smallOptions().validate());
  std::vector<SyntheticSceneOptions> bad(12, smallOptions());
  bad[0].width = 0;
  bad[1].height = -5;
  bad[2].width = 5000;
  bad[3].height = 4097;
  bad[4].frames = 0;
  bad[5].block = 0;
  bad[6].depth_noise_m = -0.001;
  bad[7].image_noise = -1.0;
  bad[8].hole_fraction = -0.1;
  bad[9].hole_fraction = 0.95;
  bad[10].focal_px = 0.0;
  bad[11].focal_px = std::nan("");
  for (size_t k = 0; k < bad.size(); ++k) {
    EXPECT_THROW(bad[k].validate(), Error) << "case " << k;
    EXPECT_THROW(SyntheticScene scene(bad[k]), Error) << "case " << k;
  }
  SyntheticSceneOptions edge = smallOptions();
  edge.hole_fraction = 0.9;
  edge.width = 1;
  edge.height = 1;
  EXPECT_NO_THROW(edge.validate());
  EXPECT_NO_THROW(SyntheticScene(edge).render(0));
}

TEST(SyntheticScene, WriteFlatFolderWritesTheExpectedFiles) {
  SyntheticSceneOptions o = smallOptions(5);
  o.width = 64;
  o.height = 48;
  o.focal_px = 58.5;
  o.frames = 6;
  o.block = 2;
  const SyntheticScene scene(o);
  const fs::path dir = freshFolder("write") / "nested";
  int calls = 0, last = 0;
  scene.writeFlatFolder(dir.string(), [&](int done) {
    ++calls;
    last = std::max(last, done);
  });
  EXPECT_EQ(calls, 6);
  EXPECT_EQ(last, 6);
  EXPECT_EQ(readLines(dir / "train.txt"),
            (std::vector<std::string>{"frame-000000", "frame-000001", "frame-000004", "frame-000005"}));
  EXPECT_EQ(readLines(dir / "test.txt"), (std::vector<std::string>{"frame-000002", "frame-000003"}));
  const std::vector<double> k = readNumbers(dir / "camera-intrinsics.txt");
  EXPECT_EQ(k, (std::vector<double>{58.5, 0, 32, 0, 58.5, 24, 0, 0, 1}));
  for (int i = 0; i < 6; ++i) {
    char stem[32];
    std::snprintf(stem, sizeof(stem), "frame-%06d", i);
    const RgbdFrame f = scene.render(i);
    const cv::Mat color = cv::imread((dir / (std::string(stem) + ".color.png")).string(), cv::IMREAD_UNCHANGED);
    const cv::Mat depth = cv::imread((dir / (std::string(stem) + ".depth.png")).string(), cv::IMREAD_UNCHANGED);
    ASSERT_EQ(color.type(), CV_8UC3) << stem;
    ASSERT_EQ(depth.type(), CV_16UC1) << stem;
    EXPECT_TRUE(sameBytes(color, f.color)) << stem;
    for (int r = 0; r < depth.rows; ++r) {
      for (int c = 0; c < depth.cols; ++c) {
        const float z = f.depth.at<float>(r, c);
        const int expected = isValidDepth(z) ? static_cast<int>(std::lround(z * 1000.0)) : 0;
        ASSERT_EQ(depth.at<uint16_t>(r, c), expected) << stem << " at " << c << ", " << r;
      }
    }
    const std::vector<double> pose = readNumbers(dir / (std::string(stem) + ".pose.txt"));
    ASSERT_EQ(pose.size(), 16u) << stem;
    for (int e = 0; e < 16; ++e) EXPECT_NEAR(pose[e], f.world_from_camera(e / 4, e % 4), 1e-8) << stem;
  }
  fs::remove_all(dir.parent_path());
}

TEST(SyntheticScene, WriteFlatFolderThrowsNamingThePath) {
  const fs::path dir = freshFolder("blocked");
  fs::create_directories(dir);
  std::ofstream(dir / "file.txt") << "not a folder";
  SyntheticSceneOptions o = smallOptions();
  o.frames = 2;
  const std::string target = (dir / "file.txt" / "sub").string();
  try {
    SyntheticScene(o).writeFlatFolder(target);
    ADD_FAILURE() << "no exception";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(target), std::string::npos) << e.what();
  }
  fs::remove_all(dir);
}

#ifdef BTRF_TOOL_DIR
// Runs a shell command; its exit status.
int runSyntheticToolCommand(const std::string& command) {
  const int status = std::system((command + " >/dev/null 2>&1").c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

TEST(SyntheticTool, WritesAFolderAndRefusesToOverwrite) {
  const std::string tool = std::string(BTRF_TOOL_DIR) + "/btrf_make_synthetic";
  ASSERT_TRUE(fs::exists(tool)) << tool << " not built (it is a dependency of btrf_unit_tests)";
  const fs::path dir = freshFolder("tool");
  const std::string base = tool + " --out " + dir.string() + " --frames 3 --width 64 --height 48 --block 1";
  EXPECT_EQ(runSyntheticToolCommand(base), 0);
  EXPECT_TRUE(fs::exists(dir / "frame-000002.depth.png"));
  EXPECT_EQ(readLines(dir / "test.txt"), std::vector<std::string>{"frame-000001"});
  EXPECT_EQ(runSyntheticToolCommand(base), 1);  // not empty
  EXPECT_EQ(runSyntheticToolCommand(base + " --force"), 0);
  EXPECT_EQ(runSyntheticToolCommand(base + " --force --frames x"), 1);
  EXPECT_EQ(runSyntheticToolCommand(tool + " --bogus 3"), 1);
  EXPECT_EQ(runSyntheticToolCommand(tool + " --frames 3"), 1);  // no --out
  EXPECT_EQ(runSyntheticToolCommand(tool + " --help"), 0);
  fs::remove_all(dir);
}
#endif

}  // namespace
}  // namespace btrf
