// Tests of the dataset readers (include/btrf/dataset/dataset.h): the real 7-Scenes layout fixture and the
// redkitchen flat folder of shared/data, plus synthetic flat, 7-Scenes, 12-Scenes and TUM folders written
// into temporary folders, with every malformed-input case.
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "btrf/dataset/dataset.h"
#include "btrf/error.h"

namespace {

namespace fs = std::filesystem;
using btrf::Dataset;
using btrf::DatasetFormat;
using btrf::DatasetOptions;

const cv::Size kSize(64, 48);

// ---------------------------------------------------------------- helpers

// A fresh folder under the GoogleTest temporary folder, removed at the end of the test.
class ScratchDir {
 public:
  ScratchDir() {
    static int counter = 0;
    const testing::TestInfo* info = testing::UnitTest::GetInstance()->current_test_info();
    path_ =
        fs::path(testing::TempDir()) / ("btrf_dataset_" + std::string(info->test_suite_name()) + "_" + info->name() +
                                        "_" + std::to_string(::getpid()) + "_" + std::to_string(counter++));
    fs::remove_all(path_);
    fs::create_directories(path_);
  }
  ~ScratchDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  ScratchDir(const ScratchDir&) = delete;
  ScratchDir& operator=(const ScratchDir&) = delete;
  const fs::path& path() const { return path_; }
  std::string str() const { return path_.string(); }

 private:
  fs::path path_;
};

std::string sharedDataPath(const std::string& sub) {
  return std::string(BTRF_SHARED_DATA_DIR) + "/" + sub;
}

// Fails (never skips) a test whose real data is not there.
testing::AssertionResult sharedDataPresent(const std::string& path) {
  if (fs::is_directory(path)) return testing::AssertionSuccess();
  return testing::AssertionFailure() << "shared test data is missing: " << path
                                     << " does not exist (see shared/data/README.md)";
}

const std::string kSevenScenesStairs = sharedDataPath("7scenes-layout-fixture/stairs");
const std::string kRedKitchen = sharedDataPath("7scenes-redkitchen");

// Runs fn; success when it throws btrf::Error whose message contains every needle.
testing::AssertionResult throwsErrorWith(const std::function<void()>& fn, const std::vector<std::string>& needles) {
  try {
    fn();
  } catch (const btrf::Error& e) {
    const std::string message = e.what();
    for (const std::string& needle : needles) {
      if (message.find(needle) == std::string::npos) {
        return testing::AssertionFailure() << "message '" << message << "' lacks '" << needle << "'";
      }
    }
    return testing::AssertionSuccess();
  } catch (const std::exception& e) {
    return testing::AssertionFailure() << "threw a non-btrf exception: " << e.what();
  }
  return testing::AssertionFailure() << "did not throw";
}

void writeText(const fs::path& path, const std::string& text) {
  fs::create_directories(path.parent_path());
  std::ofstream(path) << text;
}

void writeColor(const fs::path& path, cv::Size size, int value = 100) {
  fs::create_directories(path.parent_path());
  ASSERT_TRUE(cv::imwrite(path.string(), cv::Mat(size, CV_8UC3, cv::Scalar(value, value / 2, 255 - value))));
}

// 16-bit depth with every pixel at raw, except pixel (0, 0) which is 0 (invalid).
void writeDepth(const fs::path& path, cv::Size size, uint16_t raw) {
  fs::create_directories(path.parent_path());
  cv::Mat depth(size, CV_16UC1, cv::Scalar(raw));
  depth.at<uint16_t>(0, 0) = 0;
  ASSERT_TRUE(cv::imwrite(path.string(), depth));
}

// A pose with translation (index, 2 * index, 3 * index) and identity rotation.
std::string poseText(int index) {
  return "1 0 0 " + std::to_string(index) + "\n0 1 0 " + std::to_string(2 * index) + "\n0 0 1 " +
         std::to_string(3 * index) + "\n0 0 0 1\n";
}

std::string frameStem(int index) {
  char stem[32];
  std::snprintf(stem, sizeof(stem), "frame-%06d", index);
  return stem;
}

// frame-%06d.{color.png, depth.png (index * 100 + 1000 mm), pose.txt} in folder.
void writeFrame(const fs::path& folder, int index, cv::Size size = kSize, const std::string& color_ext = "png") {
  const std::string stem = frameStem(index);
  writeColor(folder / (stem + ".color." + color_ext), size);
  writeDepth(folder / (stem + ".depth.png"), size, static_cast<uint16_t>(1000 + 100 * index));
  writeText(folder / (stem + ".pose.txt"), poseText(index));
}

DatasetOptions withSplit(const std::string& split_file) {
  DatasetOptions options;
  options.split_file = split_file;
  return options;
}

std::vector<std::string> namesOf(const Dataset& dataset) {
  std::vector<std::string> names;
  for (const btrf::FrameRecord& record : dataset.frames) names.push_back(record.name);
  return names;
}

// A 12-Scenes folder: depth 64x48 (shift 2000 per metre), colour 128x96; frame 1 has a -inf pose.
void writeTwelveScenes(const fs::path& root, bool in_data_folder = true) {
  writeText(root / "info.txt",
            "m_versionNumber = 4\nm_sensorName = StructureSensor\nm_colorWidth = 128\nm_colorHeight = 96\n"
            "m_depthWidth = 64\nm_depthHeight = 48\nm_depthShift = 2000\n"
            "m_calibrationColorIntrinsic = 117 0 64 0 0 117 48 0 0 0 1 0 0 0 0 1\n"
            "m_calibrationDepthIntrinsic = 57 0 32.5 0 0 58 24.5 0 0 0 1 0 0 0 0 1\n"
            "m_calibrationColorExtrinsic = 1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1\n"
            "m_frames.size = 2\n");
  const fs::path data = in_data_folder ? root / "data" : root;
  for (int i = 0; i < 2; ++i) {
    writeColor(data / (frameStem(i) + ".color.jpg"), cv::Size(128, 96));
    writeDepth(data / (frameStem(i) + ".depth.png"), kSize, 3000);
  }
  writeText(data / "frame-000000.pose.txt", poseText(5));
  writeText(data / "frame-000001.pose.txt",
            "-inf -inf -inf -inf\n-inf -inf -inf -inf\n"
            "-inf -inf -inf -inf\n-inf -inf -inf -inf\n");
}

// A TUM folder: rgb 1.000 and 1.033 match depth 1.010 (1 m) and 1.040 (2 m); rgb 1.500 has no depth
// within 0.02 s; rgb 2.000 has depth but no ground truth within 0.02 s.
void writeTum(const fs::path& root) {
  writeText(root / "rgb.txt",
            "# color images\n# timestamp filename\n1.000000 rgb/1.000000.png\n"
            "1.033000 rgb/1.033000.png\n1.500000 rgb/1.500000.png\n2.000000 rgb/2.000000.png\n");
  writeText(root / "depth.txt",
            "# depth maps\n1.010000 depth/1.010000.png\n1.040000 depth/1.040000.png\n"
            "2.015000 depth/2.015000.png\n");
  writeText(root / "groundtruth.txt",
            "# timestamp tx ty tz qx qy qz qw\n0.995 1 2 3 0 0 0 1\n"
            "1.030 4 5 6 0 0 0.7071068 0.7071068\n1.500 7 8 9 0 0 0 1\n");
  for (const char* t : {"1.000000", "1.033000", "1.500000", "2.000000"}) {
    writeColor(root / "rgb" / (std::string(t) + ".png"), kSize);
  }
  writeDepth(root / "depth/1.010000.png", kSize, 5000);
  writeDepth(root / "depth/1.040000.png", kSize, 10000);
  writeDepth(root / "depth/2.015000.png", kSize, 15000);
}

// ---------------------------------------------------------------- format names and text matrices

TEST(DatasetFormatNames, ParseAcceptsEveryNameAndToStringRoundTrips) {
  for (const DatasetFormat f : {DatasetFormat::Auto, DatasetFormat::SevenScenes, DatasetFormat::Flat,
                                DatasetFormat::TwelveScenes, DatasetFormat::Tum}) {
    EXPECT_EQ(btrf::parseDatasetFormat(btrf::toString(f)), f);
  }
  EXPECT_EQ(btrf::parseDatasetFormat("7scenes"), DatasetFormat::SevenScenes);
  EXPECT_EQ(btrf::parseDatasetFormat("12scenes"), DatasetFormat::TwelveScenes);
}

TEST(DatasetFormatNames, ParseRejectsUnknownNameNamingIt) {
  EXPECT_TRUE(throwsErrorWith([] { btrf::parseDatasetFormat("7-scenes"); }, {"7-scenes"}));
  EXPECT_TRUE(throwsErrorWith([] { btrf::parseDatasetFormat(""); }, {"format"}));
}

TEST(DatasetMatrixText, ReadMatrix4ReadsSevenScenesPoseWithTabsAndCrlf) {
  ASSERT_TRUE(sharedDataPresent(kSevenScenesStairs));
  const Eigen::Matrix4d m = btrf::readMatrix4(kSevenScenesStairs + "/seq-01/frame-000000.pose.txt");
  EXPECT_DOUBLE_EQ(m(0, 0), 9.3817085e-001);
  EXPECT_DOUBLE_EQ(m(0, 3), -1.4903377e+000);
  EXPECT_DOUBLE_EQ(m(2, 1), -3.3076438e-001);
  EXPECT_DOUBLE_EQ(m(3, 3), 1.0);
}

TEST(DatasetMatrixText, ReadMatrix4WrongValueCountNamesFileAndLine) {
  ScratchDir dir;
  writeText(dir.path() / "pose.txt", "1 0 0 0\n0 1 0\n0 0 1 0\n0 0 0 1\n");
  EXPECT_TRUE(throwsErrorWith([&] { btrf::readMatrix4(dir.str() + "/pose.txt"); }, {"pose.txt", "line 2"}));
}

TEST(DatasetMatrixText, ReadMatrix4NonNumericTokenNamesFileAndLine) {
  ScratchDir dir;
  writeText(dir.path() / "pose.txt", "1 0 0 0\n0 1 0 0\n0 0 one 0\n0 0 0 1\n");
  EXPECT_TRUE(throwsErrorWith([&] { btrf::readMatrix4(dir.str() + "/pose.txt"); }, {"pose.txt", "line 3", "one"}));
}

TEST(DatasetMatrixText, ReadMatrix4TooFewOrTooManyRowsNamesFileAndLine) {
  ScratchDir dir;
  writeText(dir.path() / "short.txt", "1 0 0 0\n0 1 0 0\n0 0 1 0\n");
  writeText(dir.path() / "long.txt", "1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n0 0 0 1\n");
  EXPECT_TRUE(throwsErrorWith([&] { btrf::readMatrix4(dir.str() + "/short.txt"); }, {"short.txt", "line 4"}));
  EXPECT_TRUE(throwsErrorWith([&] { btrf::readMatrix4(dir.str() + "/long.txt"); }, {"long.txt", "line 5"}));
}

TEST(DatasetMatrixText, ReadMatrix3RejectsFourByFourNamingFileAndLine) {
  ScratchDir dir;
  writeText(dir.path() / "K.txt", "585 0 320 0\n0 585 240 0\n0 0 1 0\n0 0 0 1\n");
  EXPECT_TRUE(throwsErrorWith([&] { btrf::readMatrix3(dir.str() + "/K.txt"); }, {"K.txt", "line 1"}));
}

TEST(DatasetMatrixText, ReadMatrix3SkipsBlankLinesAndAcceptsSignsAndExponents) {
  ScratchDir dir;
  writeText(dir.path() / "K.txt", "\n+5.85e2 0 3.2E2\r\n\n0 585 -2.4e+02\n0 0 1");
  const Eigen::Matrix3d k = btrf::readMatrix3(dir.str() + "/K.txt");
  EXPECT_DOUBLE_EQ(k(0, 0), 585.0);
  EXPECT_DOUBLE_EQ(k(0, 2), 320.0);
  EXPECT_DOUBLE_EQ(k(1, 2), -240.0);
}

TEST(DatasetMatrixText, MissingMatrixFileNamesPath) {
  EXPECT_TRUE(throwsErrorWith([] { btrf::readMatrix4("/nonexistent/btrf/pose.txt"); }, {"/nonexistent/btrf/pose.txt"}));
}

// ---------------------------------------------------------------- real 7-Scenes layout fixture

TEST(DatasetSevenScenesFixture, DetectsSevenScenesLayout) {
  ASSERT_TRUE(sharedDataPresent(kSevenScenesStairs));
  EXPECT_EQ(btrf::detectDatasetFormat(kSevenScenesStairs), DatasetFormat::SevenScenes);
}

TEST(DatasetSevenScenesFixture, OpensTwelveFramesSortedBySequenceThenIndex) {
  ASSERT_TRUE(sharedDataPresent(kSevenScenesStairs));
  const Dataset dataset = btrf::openDataset(kSevenScenesStairs);
  EXPECT_EQ(dataset.format, DatasetFormat::SevenScenes);
  ASSERT_EQ(dataset.frames.size(), 12u);
  EXPECT_EQ(dataset.frames[0].name, "seq-01/frame-000000");
  EXPECT_EQ(dataset.frames[2].name, "seq-01/frame-000002");
  EXPECT_EQ(dataset.frames[3].name, "seq-02/frame-000000");
  EXPECT_EQ(dataset.frames[11].name, "seq-04/frame-000002");
  for (const btrf::FrameRecord& record : dataset.frames) {
    EXPECT_TRUE(record.has_pose) << record.name;
    EXPECT_FALSE(record.depth_path.empty()) << record.name;
    EXPECT_DOUBLE_EQ(record.depth_scale_m, btrf::kMillimetre);
  }
}

TEST(DatasetSevenScenesFixture, CameraHasSevenScenesIntrinsicsAndImageSize) {
  ASSERT_TRUE(sharedDataPresent(kSevenScenesStairs));
  const Dataset dataset = btrf::openDataset(kSevenScenesStairs);
  EXPECT_EQ(dataset.camera, (btrf::CameraModel{585.0, 585.0, 320.0, 240.0, 640, 480}));
}

TEST(DatasetSevenScenesFixture, TrainSplitSelectsSequencesTwoAndThree) {
  ASSERT_TRUE(sharedDataPresent(kSevenScenesStairs));
  const Dataset train = btrf::openDataset(kSevenScenesStairs, withSplit(kSevenScenesStairs + "/TrainSplit.txt"));
  ASSERT_EQ(train.frames.size(), 6u);
  EXPECT_EQ(train.frames.front().name, "seq-02/frame-000000");
  EXPECT_EQ(train.frames.back().name, "seq-03/frame-000002");
}

TEST(DatasetSevenScenesFixture, TestSplitRelativeToDatasetSelectsSequencesOneAndFour) {
  ASSERT_TRUE(sharedDataPresent(kSevenScenesStairs));
  const Dataset test = btrf::openDataset(kSevenScenesStairs, withSplit("TestSplit.txt"));
  ASSERT_EQ(test.frames.size(), 6u);
  EXPECT_EQ(test.frames.front().name, "seq-01/frame-000000");
  EXPECT_EQ(test.frames.back().name, "seq-04/frame-000002");
}

TEST(DatasetSevenScenesFixture, SplitFrameEntriesSelectSingleFramesOrAnIndexInEverySequence) {
  ASSERT_TRUE(sharedDataPresent(kSevenScenesStairs));
  ScratchDir dir;
  writeText(dir.path() / "split.txt", "# frames\nseq-02/frame-000001\n\nseq-4\n");
  EXPECT_EQ(namesOf(btrf::openDataset(kSevenScenesStairs, withSplit(dir.str() + "/split.txt"))),
            (std::vector<std::string>{"seq-02/frame-000001", "seq-04/frame-000000", "seq-04/frame-000001",
                                      "seq-04/frame-000002"}));
  writeText(dir.path() / "index.txt", "frame-000002\n");
  EXPECT_EQ(btrf::openDataset(kSevenScenesStairs, withSplit(dir.str() + "/index.txt")).frames.size(), 4u);
}

TEST(DatasetSevenScenesFixture, SplitSequenceMatchingNoFrameNamesFileAndLine) {
  ASSERT_TRUE(sharedDataPresent(kSevenScenesStairs));
  ScratchDir dir;
  writeText(dir.path() / "split.txt", "sequence1\nsequence9\n");
  EXPECT_TRUE(throwsErrorWith([&] { btrf::openDataset(kSevenScenesStairs, withSplit(dir.str() + "/split.txt")); },
                              {"split.txt", "line 2", "sequence9"}));
}

TEST(DatasetSevenScenesFixture, LoadGivesMetricDepthColourAndFilePose) {
  ASSERT_TRUE(sharedDataPresent(kSevenScenesStairs));
  const Dataset dataset = btrf::openDataset(kSevenScenesStairs);
  const btrf::RgbdFrame frame = dataset.load(0);
  EXPECT_NO_THROW(frame.validate());
  EXPECT_EQ(frame.name, "seq-01/frame-000000");
  EXPECT_EQ(frame.color.type(), CV_8UC3);
  EXPECT_EQ(frame.depth.type(), CV_32FC1);
  EXPECT_TRUE(frame.has_pose);
  EXPECT_DOUBLE_EQ(frame.world_from_camera(0, 3), -1.4903377);
  const cv::Mat raw = cv::imread(dataset.frames[0].depth_path, cv::IMREAD_UNCHANGED);
  int checked = 0;
  for (int r = 0; r < raw.rows; r += 7) {
    for (int c = 0; c < raw.cols; c += 7) {
      const uint16_t v = raw.at<uint16_t>(r, c);
      if (v == 0 || v == 65535) {
        EXPECT_TRUE(std::isnan(frame.depth.at<float>(r, c)));
      } else {
        EXPECT_FLOAT_EQ(frame.depth.at<float>(r, c), static_cast<float>(v * 0.001));
        ++checked;
      }
    }
  }
  EXPECT_GT(checked, 100);
}

TEST(DatasetSevenScenesFixture, ExplicitWrongFormatFailsNamingWhatIsMissing) {
  ASSERT_TRUE(sharedDataPresent(kSevenScenesStairs));
  DatasetOptions options;
  options.format = DatasetFormat::Tum;
  EXPECT_TRUE(throwsErrorWith([&] { btrf::openDataset(kSevenScenesStairs, options); }, {"rgb.txt"}));
  options.format = DatasetFormat::TwelveScenes;
  EXPECT_TRUE(throwsErrorWith([&] { btrf::openDataset(kSevenScenesStairs, options); }, {"info.txt"}));
}

// ---------------------------------------------------------------- real redkitchen flat folder

TEST(DatasetRedKitchen, OpensFiveHundredFlatFramesWithPoses) {
  ASSERT_TRUE(sharedDataPresent(kRedKitchen));
  EXPECT_EQ(btrf::detectDatasetFormat(kRedKitchen), DatasetFormat::Flat);
  const Dataset dataset = btrf::openDataset(kRedKitchen);
  EXPECT_EQ(dataset.format, DatasetFormat::Flat);
  ASSERT_EQ(dataset.frames.size(), 500u);
  EXPECT_EQ(dataset.frames[0].name, "frame-000000");
  EXPECT_EQ(dataset.frames[499].name, "frame-000499");
  for (const btrf::FrameRecord& record : dataset.frames) ASSERT_TRUE(record.has_pose) << record.name;
}

TEST(DatasetRedKitchen, IntrinsicsComeFromDepthIntrinsicsFile) {
  ASSERT_TRUE(sharedDataPresent(kRedKitchen));
  const Dataset dataset = btrf::openDataset(kRedKitchen);
  EXPECT_EQ(dataset.camera, (btrf::CameraModel{585.0, 585.0, 320.0, 240.0, 640, 480}));
}

TEST(DatasetRedKitchen, TrainAndTestSplitsHoldAlternatingBlocksOfFifty) {
  ASSERT_TRUE(sharedDataPresent(kRedKitchen));
  const Dataset train = btrf::openDataset(kRedKitchen, withSplit(kRedKitchen + "/train.txt"));
  ASSERT_EQ(train.frames.size(), 250u);
  EXPECT_EQ(train.frames[49].name, "frame-000049");
  EXPECT_EQ(train.frames[50].name, "frame-000100");
  const Dataset test = btrf::openDataset(kRedKitchen, withSplit("test.txt"));
  ASSERT_EQ(test.frames.size(), 250u);
  EXPECT_EQ(test.frames[0].name, "frame-000050");
}

TEST(DatasetRedKitchen, FrameZeroPoseMatchesPoseFile) {
  ASSERT_TRUE(sharedDataPresent(kRedKitchen));
  const Dataset dataset = btrf::openDataset(kRedKitchen);
  const Eigen::Matrix4d& m = dataset.frames[0].world_from_camera;
  EXPECT_DOUBLE_EQ(m(0, 0), 9.093128999999999795e-01);
  EXPECT_DOUBLE_EQ(m(0, 1), 2.726222899999999894e-01);
  EXPECT_DOUBLE_EQ(m(1, 0), -2.724861800000000223e-01);
  EXPECT_DOUBLE_EQ(m(0, 3), -3.404563400000000239e-01);
  EXPECT_DOUBLE_EQ(m(1, 3), 1.646981800000000065e-02);
  EXPECT_DOUBLE_EQ(m(2, 3), 2.965691699999999931e-01);
  EXPECT_DOUBLE_EQ(m(3, 3), 1.0);
}

TEST(DatasetRedKitchen, LoadFrameZeroGivesValidatedImages) {
  ASSERT_TRUE(sharedDataPresent(kRedKitchen));
  const btrf::RgbdFrame frame = btrf::openDataset(kRedKitchen).load(0);
  EXPECT_NO_THROW(frame.validate());
  EXPECT_EQ(frame.color.size(), cv::Size(640, 480));
  int valid = 0;
  for (int r = 0; r < frame.depth.rows; ++r) {
    for (int c = 0; c < frame.depth.cols; ++c) {
      const float d = frame.depth.at<float>(r, c);
      if (!btrf::isValidDepth(d)) continue;
      ++valid;
      ASSERT_GT(d, 0.1f);
      ASSERT_LT(d, 10.f);
    }
  }
  EXPECT_GT(valid, frame.depth.rows * frame.depth.cols / 2);
}

TEST(DatasetRedKitchen, IntrinsicsOverrideReplacesOnlyGivenValues) {
  ASSERT_TRUE(sharedDataPresent(kRedKitchen));
  DatasetOptions options;
  options.intrinsics.fx = 600.0;
  options.intrinsics.cy = 250.0;
  const Dataset dataset = btrf::openDataset(kRedKitchen, options);
  EXPECT_EQ(dataset.camera, (btrf::CameraModel{600.0, 585.0, 320.0, 250.0, 640, 480}));
  EXPECT_EQ(dataset.load(3).camera, dataset.camera);
}

TEST(DatasetRedKitchen, ExplicitSevenScenesFormatFailsSayingWhatItLookedFor) {
  ASSERT_TRUE(sharedDataPresent(kRedKitchen));
  DatasetOptions options;
  options.format = DatasetFormat::SevenScenes;
  EXPECT_TRUE(throwsErrorWith([&] { btrf::openDataset(kRedKitchen, options); }, {kRedKitchen, "seq-*"}));
}

// ---------------------------------------------------------------- synthetic flat folder

TEST(DatasetFlat, DefaultIntrinsicsAndCameraSizeFromFirstFrame) {
  ScratchDir dir;
  for (int i = 0; i < 3; ++i) writeFrame(dir.path(), i);
  const Dataset dataset = btrf::openDataset(dir.str());
  EXPECT_EQ(dataset.format, DatasetFormat::Flat);
  EXPECT_EQ(dataset.root, dir.str());
  EXPECT_EQ(dataset.camera, (btrf::CameraModel{585.0, 585.0, 320.0, 240.0, 64, 48}));
  ASSERT_EQ(dataset.frames.size(), 3u);
  EXPECT_TRUE(dataset.frames[2].has_pose);
  EXPECT_EQ(dataset.frames[2].world_from_camera.col(3), Eigen::Vector4d(2, 4, 6, 1));
}

TEST(DatasetFlat, FramesAreInNumericOrderOfIndex) {
  ScratchDir dir;
  for (const char* stem : {"frame-10", "frame-9", "frame-100"}) {
    writeColor(dir.path() / (std::string(stem) + ".color.png"), kSize);
  }
  EXPECT_EQ(namesOf(btrf::openDataset(dir.str())), (std::vector<std::string>{"frame-9", "frame-10", "frame-100"}));
}

TEST(DatasetFlat, CameraIntrinsicsFileWinsOverDepthIntrinsicsFile) {
  ScratchDir dir;
  writeFrame(dir.path(), 0);
  writeText(dir.path() / "camera-intrinsics.txt", "50 0 31.5\n0 51 23.5\n0 0 1\n");
  writeText(dir.path() / "depth-intrinsics.txt", "585 0 320\n0 585 240\n0 0 1\n");
  EXPECT_EQ(btrf::openDataset(dir.str()).camera, (btrf::CameraModel{50.0, 51.0, 31.5, 23.5, 64, 48}));
}

TEST(DatasetFlat, JpegColourIsUsedWhenThereIsNoPng) {
  ScratchDir dir;
  writeFrame(dir.path(), 0, kSize, "jpg");
  const Dataset dataset = btrf::openDataset(dir.str());
  ASSERT_EQ(dataset.frames.size(), 1u);
  EXPECT_EQ(fs::path(dataset.frames[0].color_path).filename(), "frame-000000.color.jpg");
  EXPECT_EQ(dataset.load(0).color.type(), CV_8UC3);
}

TEST(DatasetFlat, LoadConvertsMillimetresToMetresWithZeroInvalid) {
  ScratchDir dir;
  for (int i = 0; i < 2; ++i) writeFrame(dir.path(), i);
  const btrf::RgbdFrame frame = btrf::openDataset(dir.str()).load(1);
  EXPECT_NO_THROW(frame.validate());
  EXPECT_EQ(frame.name, "frame-000001");
  EXPECT_TRUE(std::isnan(frame.depth.at<float>(0, 0)));
  EXPECT_FLOAT_EQ(frame.depth.at<float>(10, 20), 1.1f);
  EXPECT_EQ(frame.world_from_camera(1, 3), 2.0);
}

TEST(DatasetFlat, FrameWithoutPoseOrDepthFileHasNeither) {
  ScratchDir dir;
  writeFrame(dir.path(), 0);
  writeColor(dir.path() / "frame-000001.color.png", kSize);
  const Dataset dataset = btrf::openDataset(dir.str());
  ASSERT_EQ(dataset.frames.size(), 2u);
  EXPECT_FALSE(dataset.frames[1].has_pose);
  EXPECT_TRUE(dataset.frames[1].depth_path.empty());
  const btrf::RgbdFrame frame = dataset.load(1);
  EXPECT_TRUE(frame.depth.empty());
  EXPECT_FALSE(frame.has_pose);
  EXPECT_EQ(frame.color.size(), kSize);
}

TEST(DatasetFlat, SplitAcceptsNamesNumbersPaddedNumbersAndComments) {
  ScratchDir dir;
  for (int i = 0; i < 15; ++i) writeFrame(dir.path(), i, cv::Size(8, 6));
  writeText(dir.path() / "split.txt", "# a comment\nframe-000012   # trailing comment\n\n3\r\n000007\n3\n");
  EXPECT_EQ(namesOf(btrf::openDataset(dir.str(), withSplit("split.txt"))),
            (std::vector<std::string>{"frame-000003", "frame-000007", "frame-000012"}));
}

TEST(DatasetFlat, SplitEntryMatchingNoFrameNamesFileAndLine) {
  ScratchDir dir;
  writeFrame(dir.path(), 0);
  writeText(dir.path() / "split.txt", "frame-000000\n\nframe-000999\n");
  EXPECT_TRUE(throwsErrorWith([&] { btrf::openDataset(dir.str(), withSplit("split.txt")); },
                              {"split.txt", "line 3", "frame-000999"}));
  writeText(dir.path() / "seq.txt", "sequence1\n");
  EXPECT_TRUE(throwsErrorWith([&] { btrf::openDataset(dir.str(), withSplit("seq.txt")); }, {"seq.txt", "line 1"}));
}

TEST(DatasetFlat, MalformedSplitLinesNameFileAndLine) {
  ScratchDir dir;
  writeFrame(dir.path(), 0);
  writeText(dir.path() / "two.txt", "frame-000000 frame-000001\n");
  writeText(dir.path() / "odd.txt", "0\nkitchen\n");
  writeText(dir.path() / "empty.txt", "# nothing\n\n");
  EXPECT_TRUE(throwsErrorWith([&] { btrf::openDataset(dir.str(), withSplit("two.txt")); }, {"two.txt", "line 1"}));
  EXPECT_TRUE(
      throwsErrorWith([&] { btrf::openDataset(dir.str(), withSplit("odd.txt")); }, {"odd.txt", "line 2", "kitchen"}));
  EXPECT_TRUE(throwsErrorWith([&] { btrf::openDataset(dir.str(), withSplit("empty.txt")); }, {"empty.txt"}));
}

TEST(DatasetFlat, MissingSplitFileNamesIt) {
  ScratchDir dir;
  writeFrame(dir.path(), 0);
  EXPECT_TRUE(
      throwsErrorWith([&] { btrf::openDataset(dir.str(), withSplit("nosuch-split.txt")); }, {"nosuch-split.txt"}));
}

TEST(DatasetFlat, MalformedPoseNamesFileAndLine) {
  ScratchDir dir;
  writeFrame(dir.path(), 0);
  writeFrame(dir.path(), 1);
  writeText(dir.path() / "frame-000001.pose.txt", "1 0 0 0\n0 1 0 0 7\n0 0 1 0\n0 0 0 1\n");
  EXPECT_TRUE(throwsErrorWith([&] { btrf::openDataset(dir.str()); }, {"frame-000001.pose.txt", "line 2"}));
  writeText(dir.path() / "frame-000001.pose.txt", "1 0 0 0\n0 1 0 0\n0 0 1 0x\n0 0 0 1\n");
  EXPECT_TRUE(throwsErrorWith([&] { btrf::openDataset(dir.str()); }, {"frame-000001.pose.txt", "line 3"}));
}

TEST(DatasetFlat, NonFinitePoseMeansNoPose) {
  ScratchDir dir;
  writeFrame(dir.path(), 0);
  writeText(dir.path() / "frame-000000.pose.txt", "nan 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n");
  EXPECT_FALSE(btrf::openDataset(dir.str()).frames[0].has_pose);
}

TEST(DatasetFlat, MalformedIntrinsicsNameFileAndLine) {
  ScratchDir dir;
  writeFrame(dir.path(), 0);
  writeText(dir.path() / "camera-intrinsics.txt", "585 0 320 0\n0 585 240 0\n0 0 1 0\n");
  EXPECT_TRUE(throwsErrorWith([&] { btrf::openDataset(dir.str()); }, {"camera-intrinsics.txt", "line 1"}));
  writeText(dir.path() / "camera-intrinsics.txt", "585 0 320\n0 585 240\n");
  EXPECT_TRUE(throwsErrorWith([&] { btrf::openDataset(dir.str()); }, {"camera-intrinsics.txt", "line 3"}));
  writeText(dir.path() / "camera-intrinsics.txt", "585 0 0\n0 585 0\n320 240 1\n");
  EXPECT_TRUE(throwsErrorWith([&] { btrf::openDataset(dir.str()); }, {"camera-intrinsics.txt", "0 0 1"}));
}

TEST(DatasetFlat, InvalidIntrinsicsOverrideIsRejected) {
  ScratchDir dir;
  writeFrame(dir.path(), 0);
  DatasetOptions options;
  options.intrinsics.fx = -1.0;
  EXPECT_TRUE(throwsErrorWith([&] { btrf::openDataset(dir.str(), options); }, {dir.str(), "fx"}));
}

TEST(DatasetFlat, EightBitOrThreeChannelDepthIsErrorNamingFile) {
  ScratchDir dir;
  writeFrame(dir.path(), 0);
  writeFrame(dir.path(), 1);
  writeFrame(dir.path(), 2);
  ASSERT_TRUE(cv::imwrite((dir.path() / "frame-000001.depth.png").string(), cv::Mat(kSize, CV_8UC1, 7)));
  ASSERT_TRUE(cv::imwrite((dir.path() / "frame-000002.depth.png").string(),
                          cv::Mat(kSize, CV_16UC3, cv::Scalar(1000, 1000, 1000))));
  const Dataset dataset = btrf::openDataset(dir.str());
  EXPECT_TRUE(throwsErrorWith([&] { dataset.load(1); }, {"frame-000001.depth.png", "16-bit"}));
  EXPECT_TRUE(throwsErrorWith([&] { dataset.load(2); }, {"frame-000002.depth.png", "one channel"}));
}

TEST(DatasetFlat, DepthOfOtherSizeThanCameraIsErrorNamingFile) {
  ScratchDir dir;
  writeFrame(dir.path(), 0);
  writeFrame(dir.path(), 1, cv::Size(32, 24));
  const Dataset dataset = btrf::openDataset(dir.str());
  EXPECT_TRUE(throwsErrorWith([&] { dataset.load(1); }, {"frame-000001.depth.png", "32x24", "64x48"}));
}

TEST(DatasetFlat, ColourOfOtherSizeIsResizedToDepthSize) {
  ScratchDir dir;
  writeFrame(dir.path(), 0);
  writeColor(dir.path() / "frame-000000.color.png", cv::Size(128, 96), 80);
  const Dataset dataset = btrf::openDataset(dir.str());
  EXPECT_EQ(dataset.camera.width, 64);
  const btrf::RgbdFrame frame = dataset.load(0);
  EXPECT_EQ(frame.color.size(), kSize);
  EXPECT_EQ(frame.color.at<cv::Vec3b>(5, 5), cv::Vec3b(80, 40, 175));
}

TEST(DatasetFlat, UnreadableImagesAreErrorsNamingFile) {
  ScratchDir dir;
  writeFrame(dir.path(), 0);
  writeText(dir.path() / "frame-000001.color.png", "not a png");
  writeFrame(dir.path(), 2);
  writeText(dir.path() / "frame-000002.depth.png", "not a png either");
  const Dataset dataset = btrf::openDataset(dir.str());
  EXPECT_TRUE(throwsErrorWith([&] { dataset.load(1); }, {"frame-000001.color.png"}));
  EXPECT_TRUE(throwsErrorWith([&] { dataset.load(2); }, {"frame-000002.depth.png"}));
}

TEST(DatasetFlat, LoadOutOfRangeIndexThrows) {
  ScratchDir dir;
  writeFrame(dir.path(), 0);
  const Dataset dataset = btrf::openDataset(dir.str());
  EXPECT_TRUE(throwsErrorWith([&] { dataset.load(1); }, {"out of range"}));
  EXPECT_TRUE(throwsErrorWith([&] { dataset.load(static_cast<size_t>(-1)); }, {"out of range"}));
}

// ---------------------------------------------------------------- synthetic 7-Scenes folder

TEST(DatasetSevenScenes, SequenceFoldersSortNumericallyAndEmptyOnesAreSkipped) {
  ScratchDir dir;
  writeFrame(dir.path() / "seq-10", 0);
  writeFrame(dir.path() / "seq-02", 1);
  fs::create_directories(dir.path() / "seq-03");
  writeText(dir.path() / "TrainSplit.txt", "sequence10\r\n");
  EXPECT_EQ(namesOf(btrf::openDataset(dir.str())),
            (std::vector<std::string>{"seq-02/frame-000001", "seq-10/frame-000000"}));
  EXPECT_EQ(namesOf(btrf::openDataset(dir.str(), withSplit("TrainSplit.txt"))),
            (std::vector<std::string>{"seq-10/frame-000000"}));
}

TEST(DatasetSevenScenes, SequenceFoldersWithoutFramesAreAnError) {
  ScratchDir dir;
  fs::create_directories(dir.path() / "seq-01");
  EXPECT_TRUE(throwsErrorWith([&] { btrf::openDataset(dir.str()); }, {dir.str(), "seq-*"}));
}

// ---------------------------------------------------------------- synthetic 12-Scenes folder

TEST(DatasetTwelveScenes, ReadsDepthIntrinsicSizeAndShiftFromInfo) {
  ScratchDir dir;
  writeTwelveScenes(dir.path());
  const Dataset dataset = btrf::openDataset(dir.str());
  EXPECT_EQ(dataset.format, DatasetFormat::TwelveScenes);
  EXPECT_EQ(dataset.camera, (btrf::CameraModel{57.0, 58.0, 32.5, 24.5, 64, 48}));
  ASSERT_EQ(dataset.frames.size(), 2u);
  EXPECT_DOUBLE_EQ(dataset.frames[0].depth_scale_m, 1.0 / 2000.0);
  EXPECT_TRUE(dataset.frames[0].has_pose);
  EXPECT_EQ(dataset.frames[0].world_from_camera(2, 3), 15.0);
}

TEST(DatasetTwelveScenes, InfinitePoseMeansNoPose) {
  ScratchDir dir;
  writeTwelveScenes(dir.path());
  const Dataset dataset = btrf::openDataset(dir.str());
  EXPECT_FALSE(dataset.frames[1].has_pose);
  EXPECT_TRUE(dataset.frames[1].world_from_camera.allFinite());
  EXPECT_FALSE(dataset.load(1).has_pose);
}

TEST(DatasetTwelveScenes, LoadResizesColourToDepthSizeAndScalesDepthByShift) {
  ScratchDir dir;
  writeTwelveScenes(dir.path());
  const btrf::RgbdFrame frame = btrf::openDataset(dir.str()).load(0);
  EXPECT_NO_THROW(frame.validate());
  EXPECT_EQ(frame.color.size(), kSize);
  EXPECT_FLOAT_EQ(frame.depth.at<float>(3, 3), 1.5f);
}

TEST(DatasetTwelveScenes, FramesBesideInfoTxtAreFound) {
  ScratchDir dir;
  writeTwelveScenes(dir.path(), false);
  EXPECT_EQ(namesOf(btrf::openDataset(dir.str())), (std::vector<std::string>{"frame-000000", "frame-000001"}));
}

TEST(DatasetTwelveScenes, InfoLineWithoutKeyValueNamesFileAndLine) {
  ScratchDir dir;
  writeTwelveScenes(dir.path());
  std::ofstream(dir.path() / "info.txt", std::ios::app) << "\x01\x02 garbage\n";
  EXPECT_TRUE(throwsErrorWith([&] { btrf::openDataset(dir.str()); }, {"info.txt", "line 12"}));
}

TEST(DatasetTwelveScenes, InfoBadValuesNameFileAndLine) {
  ScratchDir dir;
  writeTwelveScenes(dir.path());
  writeText(dir.path() / "info.txt",
            "m_depthWidth = 64\nm_depthHeight = 48\nm_depthShift = 1000\n"
            "m_calibrationDepthIntrinsic = 572 0 zero 0 0 572 240 0 0 0 1 0 0 0 0 1\n");
  EXPECT_TRUE(throwsErrorWith([&] { btrf::openDataset(dir.str()); }, {"info.txt", "line 4", "zero"}));
  writeText(dir.path() / "info.txt",
            "m_depthWidth = 64\nm_depthHeight = 48\nm_depthShift = 1000\n"
            "m_calibrationDepthIntrinsic = 572 0 320 0 0 572 240 0\n");
  EXPECT_TRUE(throwsErrorWith([&] { btrf::openDataset(dir.str()); }, {"info.txt", "line 4", "16"}));
  writeText(dir.path() / "info.txt",
            "m_depthWidth = 64.5\nm_depthHeight = 48\nm_depthShift = 1000\n"
            "m_calibrationDepthIntrinsic = 572 0 320 0 0 572 240 0 0 0 1 0 0 0 0 1\n");
  EXPECT_TRUE(throwsErrorWith([&] { btrf::openDataset(dir.str()); }, {"info.txt", "line 1", "m_depthWidth"}));
  writeText(dir.path() / "info.txt",
            "m_depthWidth = 64\nm_depthHeight = 48\nm_depthShift = 0\n"
            "m_calibrationDepthIntrinsic = 572 0 320 0 0 572 240 0 0 0 1 0 0 0 0 1\n");
  EXPECT_TRUE(throwsErrorWith([&] { btrf::openDataset(dir.str()); }, {"info.txt", "line 3", "m_depthShift"}));
}

TEST(DatasetTwelveScenes, InfoMissingKeyNamesFileAndKey) {
  ScratchDir dir;
  writeTwelveScenes(dir.path());
  writeText(dir.path() / "info.txt", "m_depthWidth = 64\nm_depthHeight = 48\nm_depthShift = 1000\n");
  EXPECT_TRUE(throwsErrorWith([&] { btrf::openDataset(dir.str()); }, {"info.txt", "m_calibrationDepthIntrinsic"}));
}

TEST(DatasetTwelveScenes, DepthOfOtherSizeThanInfoIsErrorNamingFile) {
  ScratchDir dir;
  writeTwelveScenes(dir.path());
  writeDepth(dir.path() / "data/frame-000001.depth.png", cv::Size(32, 24), 1000);
  EXPECT_TRUE(throwsErrorWith([&] { btrf::openDataset(dir.str()).load(1); }, {"frame-000001.depth.png"}));
}

// ---------------------------------------------------------------- synthetic TUM folder

TEST(DatasetTum, AssociatesNearestDepthAndGroundTruthAndDropsUnmatchedRgb) {
  ScratchDir dir;
  writeTum(dir.path());
  const Dataset dataset = btrf::openDataset(dir.str());
  EXPECT_EQ(dataset.format, DatasetFormat::Tum);
  EXPECT_EQ(namesOf(dataset), (std::vector<std::string>{"rgb/1.000000", "rgb/1.033000", "rgb/2.000000"}));
  EXPECT_EQ(fs::path(dataset.frames[0].depth_path).filename(), "1.010000.png");
  EXPECT_EQ(fs::path(dataset.frames[1].depth_path).filename(), "1.040000.png");
  EXPECT_DOUBLE_EQ(dataset.frames[1].timestamp, 1.033);
  EXPECT_TRUE(dataset.frames[0].has_pose);
  EXPECT_EQ(dataset.frames[0].world_from_camera.col(3), Eigen::Vector4d(1, 2, 3, 1));
  EXPECT_FALSE(dataset.frames[2].has_pose);
}

TEST(DatasetTum, GroundTruthQuaternionBecomesRotation) {
  ScratchDir dir;
  writeTum(dir.path());
  const Eigen::Matrix4d m = btrf::openDataset(dir.str()).frames[1].world_from_camera;
  EXPECT_NEAR(m(0, 1), -1.0, 1e-6);  // 90 degrees about z
  EXPECT_NEAR(m(1, 0), 1.0, 1e-6);
  EXPECT_NEAR(m(2, 2), 1.0, 1e-6);
  EXPECT_EQ(m.col(3), Eigen::Vector4d(4, 5, 6, 1));
}

TEST(DatasetTum, CameraIsTumDefaultAndLoadScalesDepthByFiveThousand) {
  ScratchDir dir;
  writeTum(dir.path());
  const Dataset dataset = btrf::openDataset(dir.str());
  EXPECT_EQ(dataset.camera, (btrf::CameraModel{525.0, 525.0, 319.5, 239.5, 64, 48}));
  EXPECT_DOUBLE_EQ(dataset.frames[0].depth_scale_m, 1.0 / 5000.0);
  const btrf::RgbdFrame frame = dataset.load(1);
  EXPECT_NO_THROW(frame.validate());
  EXPECT_FLOAT_EQ(frame.depth.at<float>(4, 4), 2.0f);
}

TEST(DatasetTum, SplitSelectsByTimestampOrName) {
  ScratchDir dir;
  writeTum(dir.path());
  writeText(dir.path() / "split.txt", "# by timestamp and by name\n1.033\nrgb/2.000000\n");
  EXPECT_EQ(namesOf(btrf::openDataset(dir.str(), withSplit("split.txt"))),
            (std::vector<std::string>{"rgb/1.033000", "rgb/2.000000"}));
  writeText(dir.path() / "bad.txt", "1.5\n");
  EXPECT_TRUE(throwsErrorWith([&] { btrf::openDataset(dir.str(), withSplit("bad.txt")); }, {"bad.txt", "line 1"}));
}

TEST(DatasetTum, ListLineWithWrongFieldCountNamesFileAndLine) {
  ScratchDir dir;
  writeTum(dir.path());
  writeText(dir.path() / "depth.txt", "# depth\n1.010000 depth/1.010000.png\n1.040000\n");
  EXPECT_TRUE(throwsErrorWith([&] { btrf::openDataset(dir.str()); }, {"depth.txt", "line 3"}));
  writeText(dir.path() / "depth.txt", "1.010000 depth/1.010000.png extra\n");
  EXPECT_TRUE(throwsErrorWith([&] { btrf::openDataset(dir.str()); }, {"depth.txt", "line 1"}));
  writeText(dir.path() / "depth.txt", "t1 depth/1.010000.png\n");
  EXPECT_TRUE(throwsErrorWith([&] { btrf::openDataset(dir.str()); }, {"depth.txt", "line 1", "t1"}));
}

TEST(DatasetTum, GroundTruthLineWithWrongFieldCountNamesFileAndLine) {
  ScratchDir dir;
  writeTum(dir.path());
  writeText(dir.path() / "groundtruth.txt", "# gt\n0.995 1 2 3 0 0 0 1\n1.030 4 5 6 0 0 0.7071068\n");
  EXPECT_TRUE(throwsErrorWith([&] { btrf::openDataset(dir.str()); }, {"groundtruth.txt", "line 3"}));
  writeText(dir.path() / "groundtruth.txt", "0.995 1 2 3 0 0 0 0\n");
  EXPECT_TRUE(throwsErrorWith([&] { btrf::openDataset(dir.str()); }, {"groundtruth.txt", "line 1"}));
}

TEST(DatasetTum, MissingGroundTruthMeansNoPoses) {
  ScratchDir dir;
  writeTum(dir.path());
  fs::remove(dir.path() / "groundtruth.txt");
  for (const btrf::FrameRecord& record : btrf::openDataset(dir.str()).frames) EXPECT_FALSE(record.has_pose);
}

TEST(DatasetTum, MissingListOrImageFileNamesPath) {
  ScratchDir dir;
  writeTum(dir.path());
  fs::remove(dir.path() / "depth/1.040000.png");
  EXPECT_TRUE(throwsErrorWith([&] { btrf::openDataset(dir.str()); }, {"1.040000.png", "depth.txt", "line 3"}));
  fs::remove(dir.path() / "depth.txt");
  DatasetOptions options;
  options.format = DatasetFormat::Tum;
  EXPECT_TRUE(throwsErrorWith([&] { btrf::openDataset(dir.str(), options); }, {"depth.txt"}));
}

// ---------------------------------------------------------------- detection and opening

TEST(DatasetDetection, RecognisesEveryLayoutAndReturnsAutoOtherwise) {
  ScratchDir dir;
  writeFrame(dir.path() / "flat", 0);
  writeFrame(dir.path() / "seven/seq-01", 0);
  writeTwelveScenes(dir.path() / "twelve");
  writeTum(dir.path() / "tum");
  fs::create_directories(dir.path() / "empty");
  writeText(dir.path() / "other/readme.txt", "nothing here\n");
  EXPECT_EQ(btrf::detectDatasetFormat((dir.path() / "flat").string()), DatasetFormat::Flat);
  EXPECT_EQ(btrf::detectDatasetFormat((dir.path() / "seven").string()), DatasetFormat::SevenScenes);
  EXPECT_EQ(btrf::detectDatasetFormat((dir.path() / "twelve").string()), DatasetFormat::TwelveScenes);
  EXPECT_EQ(btrf::detectDatasetFormat((dir.path() / "tum").string()), DatasetFormat::Tum);
  EXPECT_EQ(btrf::detectDatasetFormat((dir.path() / "empty").string()), DatasetFormat::Auto);
  EXPECT_EQ(btrf::detectDatasetFormat((dir.path() / "other").string()), DatasetFormat::Auto);
  EXPECT_EQ(btrf::detectDatasetFormat((dir.path() / "missing").string()), DatasetFormat::Auto);
}

TEST(DatasetOpen, MissingFolderOrFileInsteadOfFolderNamesPath) {
  ScratchDir dir;
  const std::string missing = dir.str() + "/no-such-dataset";
  EXPECT_TRUE(throwsErrorWith([&] { btrf::openDataset(missing); }, {missing, "does not exist"}));
  writeText(dir.path() / "file.txt", "x\n");
  EXPECT_TRUE(throwsErrorWith([&] { btrf::openDataset(dir.str() + "/file.txt"); }, {"file.txt", "not a folder"}));
}

TEST(DatasetOpen, UndetectableFolderErrorSaysWhatItLookedFor) {
  ScratchDir dir;
  writeText(dir.path() / "readme.txt", "nothing here\n");
  EXPECT_TRUE(throwsErrorWith([&] { btrf::openDataset(dir.str()); },
                              {dir.str(), "info.txt", "rgb.txt", "seq-*", "frame-*.color"}));
}

}  // namespace
