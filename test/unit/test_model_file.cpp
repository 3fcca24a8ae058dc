// Model file: round trip, same seed same bytes, and rejection of bad files.
#include <unistd.h>
#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>

#include <gtest/gtest.h>

#include "btrf/error.h"
#include "btrf/forest/model_file.h"
#include "btrf/forest/trainer.h"
#include "btrf/forest/tree_codec.h"

using namespace btrf;

namespace {

// Small frames of a textured plane at 1.5 m seen from slightly shifted poses.
std::vector<RgbdFrame> planeFrames(int count) {
  std::vector<RgbdFrame> frames;
  std::mt19937_64 rng(4);
  cv::Mat texture(60, 80, CV_8UC3);
  cv::RNG cv_rng(4);  // a local generator: cv::randu would advance OpenCV's global one
  cv_rng.fill(texture, cv::RNG::UNIFORM, 0, 255);
  for (int i = 0; i < count; ++i) {
    RgbdFrame f;
    f.name = "plane-" + std::to_string(i);
    f.camera = CameraModel{70, 70, 40, 30, 80, 60};
    f.color = texture.clone();
    f.depth = cv::Mat(60, 80, CV_32FC1, cv::Scalar(1.5f));
    f.has_pose = true;
    f.world_from_camera = Eigen::Matrix4d::Identity();
    f.world_from_camera(0, 3) = 0.01 * i;
    frames.push_back(f);
  }
  return frames;
}

TrainingOptions smallOptions(int threads) {
  TrainingOptions o;
  o.num_trees = 3;
  o.pixels_per_frame = 300;
  o.max_depth = 10;
  o.min_samples_leaf = 4;
  o.threads = threads;
  return o;
}

Forest smallForest(uint64_t seed = 1, int threads = 1) {
  TrainingOptions o = smallOptions(threads);
  o.seed = seed;
  return trainForest(planeFrames(6), o);
}

std::string tempPath(const std::string& name) {
  return (std::filesystem::temp_directory_path() / ("btrf_model_test_" + std::to_string(::getpid()) + name)).string();
}

void expectRejected(const std::vector<uint8_t>& bytes, const std::string& fragment) {
  try {
    deserializeForest(bytes, "test.btrf");
    FAIL() << "accepted a bad file, expected: " << fragment;
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("test.btrf"), std::string::npos) << e.what();
  }
}

// Re-seals a payload edited in place: recomputes the checksum so that only the structural checks remain.
void reseal(std::vector<uint8_t>* bytes) {
  const uint64_t h = payloadChecksum(bytes->data() + 24, bytes->size() - 32);
  std::memcpy(bytes->data() + bytes->size() - 8, &h, 8);
}

}  // namespace

TEST(ModelFile, RoundTripKeepsEveryByteAndPrediction) {
  const Forest f = smallForest();
  const std::vector<uint8_t> bytes = serializeForest(f);
  const Forest g = deserializeForest(bytes);
  EXPECT_EQ(serializeForest(g), bytes);
  EXPECT_EQ(g.camera(), f.camera());
  EXPECT_EQ(g.trainingOptions().min_samples_leaf, 4);
  const std::string path = tempPath("roundtrip.btrf");
  saveForest(f, path);
  EXPECT_EQ(serializeForest(loadForest(path)), bytes);
  std::filesystem::remove(path);
}

TEST(ModelFile, SameSeedSameBytesWhateverTheThreadCount) {
  const std::vector<uint8_t> a = serializeForest(smallForest(7, 1));
  EXPECT_EQ(serializeForest(smallForest(7, 2)), a);
  EXPECT_EQ(serializeForest(smallForest(7, 1)), a);
  EXPECT_NE(serializeForest(smallForest(8, 1)), a);
}

TEST(ModelFile, RejectsTruncatedFilesAtEveryLength) {
  const std::vector<uint8_t> bytes = serializeForest(smallForest());
  for (size_t len : {size_t(0), size_t(7), size_t(23), size_t(40), bytes.size() / 2, bytes.size() - 1}) {
    std::vector<uint8_t> cut(bytes.begin(), bytes.begin() + len);
    EXPECT_THROW(deserializeForest(cut), Error) << "length " << len;
  }
  expectRejected(std::vector<uint8_t>(bytes.begin(), bytes.end() - 1), "truncated");
}

TEST(ModelFile, RejectsCorruptedBytesAndBadMagic) {
  std::vector<uint8_t> bytes = serializeForest(smallForest());
  std::vector<uint8_t> flipped = bytes;
  flipped[bytes.size() / 2] ^= 0x40;
  expectRejected(flipped, "checksum");
  std::vector<uint8_t> magic = bytes;
  magic[0] = 'X';
  expectRejected(magic, "not a btrf model");
}

TEST(ModelFile, RejectsFutureVersion) {
  std::vector<uint8_t> bytes = serializeForest(smallForest());
  const uint32_t v = kModelFormatVersion + 1;
  std::memcpy(bytes.data() + 8, &v, 4);
  expectRejected(bytes, "newer");
}

TEST(ModelFile, RejectsBillionNodesBeforeAllocating) {
  std::vector<uint8_t> bytes = serializeForest(smallForest());
  // The first tree's node count follows the options (8 int32, double, float, uint64, 3 floats), the camera
  // (4 doubles, 2 int32), the pose calibration, the registration flag, the keypoint count and the tree count (uint32).
  const size_t at = 24 + 8 * 4 + 8 + 4 + 8 + 8 + 3 * 4 + 4 * 8 + 2 * 4 + kPoseCalibrationBytes + kNoRegistrationBytes +
                    kNoKeypointMapBytes + kMapRefinementFlagBytes + 4;
  const uint32_t billion = 1000000000u;
  std::memcpy(bytes.data() + at, &billion, 4);
  reseal(&bytes);
  expectRejected(bytes, "exceed the file size");
}

TEST(ModelFile, RejectsOutOfRangeChildIndex) {
  std::vector<uint8_t> bytes = serializeForest(smallForest());
  const size_t first_node = 24 + 8 * 4 + 8 + 4 + 8 + 8 + 3 * 4 + 4 * 8 + 2 * 4 + kPoseCalibrationBytes +
                            kNoRegistrationBytes + kNoKeypointMapBytes + kMapRefinementFlagBytes + 4 + 8;
  const int32_t bad = 1 << 30;
  std::memcpy(bytes.data() + first_node + 14, &bad, 4);  // the root's child index
  reseal(&bytes);
  expectRejected(bytes, "child index");
}

TEST(ModelFile, FailedSaveLeavesExistingFileUntouched) {
  const std::string path = tempPath("keep.btrf");
  {
    std::ofstream out(path);
    out << "precious";
  }
  EXPECT_THROW(saveForest(smallForest(), path + "/no/such/dir/x.btrf"), Error);
  std::ifstream in(path);
  std::string s;
  in >> s;
  EXPECT_EQ(s, "precious");
  std::filesystem::remove(path);
  EXPECT_THROW(loadForest(path), Error);  // missing file: a clear error
}

TEST(ModelFile, RejectsAbsurdCameraSize) {
  std::vector<uint8_t> bytes = serializeForest(smallForest());
  const size_t width_at = 24 + 8 * 4 + 8 + 4 + 8 + 8 + 3 * 4 + 4 * 8;  // after the options and fx, fy, cx, cy
  const int32_t huge = 1 << 30;
  std::memcpy(bytes.data() + width_at, &huge, 4);
  reseal(&bytes);
  expectRejected(bytes, "invalid camera model");
}

TEST(ModelFile, VersionOneFloatDescriptorsAreQuantizedOnLoad) {
  // A one-tree forest with known float descriptors, written in the version 1 layout (the current bytes without the
  // pose calibration record and with the int8 descriptor block, the payload's tail, replaced by floats), loads as
  // the current version stores it, with the default calibration.
  TrainingOptions o = smallOptions(1);
  o.num_trees = 1;
  Forest trained = trainForest(planeFrames(4), o);
  Tree tree = trained.trees().front();
  const size_t leaves = tree.leaves.size();
  std::vector<float> values(leaves * kDescriptorSize);
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<float> dc(0.f, 1.f), ac(-0.2f, 0.2f);
  for (size_t l = 0; l < leaves; ++l)
    for (int k = 0; k < kDescriptorSize; ++k) values[l * kDescriptorSize + k] = isDcIndex(k) ? dc(rng) : ac(rng);
  for (size_t l = 0; l < leaves; ++l) tree.setDescriptor(static_cast<int32_t>(l), values.data() + l * kDescriptorSize);
  const Forest forest({tree}, trained.trainingOptions(), trained.camera());
  const std::vector<uint8_t> v2 = serializeForest(forest);
  uint64_t payload_size;
  std::memcpy(&payload_size, v2.data() + 16, 8);
  const size_t int8_block = leaves * kDescriptorSize;
  std::vector<uint8_t> payload(v2.begin() + 24, v2.begin() + 24 + (payload_size - int8_block));
  const size_t header = 8 * 4 + 8 + 4 + 8 + 8 + 3 * 4 + 4 * 8 + 2 * 4;  // options, camera
  payload.erase(payload.begin() + header, payload.begin() + header + kPoseCalibrationBytes + kNoRegistrationBytes +
                                              kNoKeypointMapBytes + kMapRefinementFlagBytes);
  const size_t at = payload.size();
  payload.resize(at + values.size() * sizeof(float));
  std::memcpy(payload.data() + at, values.data(), values.size() * sizeof(float));
  std::vector<uint8_t> v1(v2.begin(), v2.begin() + 24);
  const uint32_t one = 1;
  const uint64_t size = payload.size();
  std::memcpy(v1.data() + 8, &one, 4);
  std::memcpy(v1.data() + 16, &size, 8);
  v1.resize(24 + payload.size());
  std::memcpy(v1.data() + 24, payload.data(), payload.size());
  const uint64_t checksum = payloadChecksum(payload.data(), payload.size());
  v1.resize(v1.size() + 8);
  std::memcpy(v1.data() + v1.size() - 8, &checksum, 8);

  const Forest loaded = deserializeForest(v1, "v1");
  ASSERT_EQ(loaded.numTrees(), 1u);
  const Tree& t = loaded.trees().front();
  ASSERT_EQ(t.descriptors.size(), tree.descriptors.size());
  EXPECT_TRUE(std::equal(t.descriptors.begin(), t.descriptors.end(), tree.descriptors.begin()));
  EXPECT_EQ(serializeForest(loaded), v2) << "a version 1 file re-saved is the current file of the same forest";
  EXPECT_EQ(loaded.poseCalibration().effective_inliers, PoseCalibration::defaultFit().effective_inliers);
  // A NaN among the floats is still rejected.
  std::vector<uint8_t> bad = v1;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  std::memcpy(bad.data() + 24 + at, &nan, 4);
  const uint64_t bad_checksum = payloadChecksum(bad.data() + 24, payload.size());
  std::memcpy(bad.data() + bad.size() - 8, &bad_checksum, 8);
  expectRejected(bad, "non-finite");
}

TEST(ModelFile, DepthRegistrationRoundTripsAndOlderFilesHaveNone) {
  Forest f = smallForest();
  EXPECT_FALSE(deserializeForest(serializeForest(f)).depthRegistration());
  const std::vector<uint8_t> plain = serializeForest(f);
  DepthRegistration g;
  g.depth_camera = CameraModel{85, 85, 40, 30, 80, 60};
  g.colour_camera = f.camera();
  g.colour_from_depth = Eigen::Vector3d(-0.036, -0.001, 0.002);
  f.setDepthRegistration(g);
  const std::vector<uint8_t> bytes = serializeForest(f);
  const Forest back = deserializeForest(bytes);
  ASSERT_TRUE(back.depthRegistration());
  EXPECT_EQ(back.depthRegistration()->depth_camera, g.depth_camera);
  EXPECT_EQ(back.depthRegistration()->colour_camera, f.camera()) << "the colour camera is the forest's";
  EXPECT_EQ(back.depthRegistration()->colour_from_depth, g.colour_from_depth);
  EXPECT_EQ(serializeForest(back), bytes);
  EXPECT_EQ(bytes.size(), plain.size() + 4 * 8 + 2 * 4 + 3 * 8);

  const size_t flag_at = 24 + 8 * 4 + 8 + 4 + 8 + 8 + 3 * 4 + 4 * 8 + 2 * 4 + kPoseCalibrationBytes;
  // A version 5 file: no registration record.
  std::vector<uint8_t> v5 = plain;
  v5.erase(v5.begin() + flag_at,
           v5.begin() + flag_at + kNoRegistrationBytes + kNoKeypointMapBytes + kMapRefinementFlagBytes);
  const uint32_t five = 5;
  const uint64_t size = v5.size() - 32;
  std::memcpy(v5.data() + 8, &five, 4);
  std::memcpy(v5.data() + 16, &size, 8);
  reseal(&v5);
  const Forest old = deserializeForest(v5, "v5.btrf");
  EXPECT_FALSE(old.depthRegistration());
  EXPECT_EQ(old.trees().size(), f.trees().size());

  std::vector<uint8_t> bad_flag = bytes;
  bad_flag[flag_at] = 7;
  reseal(&bad_flag);
  expectRejected(bad_flag, "registration flag");
  std::vector<uint8_t> far = bytes;
  const double metre = 1.0;  // the translation's x: longer than 0.5 m
  std::memcpy(far.data() + flag_at + 1 + 4 * 8 + 2 * 4, &metre, 8);
  reseal(&far);
  expectRejected(far, "depth registration");
  std::vector<uint8_t> nan = bytes;
  const double not_a_number = std::numeric_limits<double>::quiet_NaN();
  std::memcpy(nan.data() + flag_at + 1, &not_a_number, 8);
  reseal(&nan);
  EXPECT_THROW(deserializeForest(nan, "test.btrf"), Error);
}

TEST(ModelFile, KeypointMapRoundTripsAndOlderFilesHaveNone) {
  Forest f = smallForest();
  const std::vector<uint8_t> plain = serializeForest(f);
  EXPECT_FALSE(deserializeForest(plain).hasKeypointMap());
  auto map = std::make_shared<KeypointMap>();
  for (int i = 0; i < 3; ++i) {
    map->positions.emplace_back(0.1f * i, -0.2f, 1.5f + i);
    for (int k = 0; k < kKeypointDescriptorSize; ++k)
      map->descriptors.push_back(static_cast<uint8_t>((i * 37 + k) % 256));
  }
  f.setKeypointMap(map);
  const std::vector<uint8_t> bytes = serializeForest(f);
  EXPECT_EQ(bytes.size(), plain.size() + 3 * (3 * 4 + kKeypointDescriptorSize));
  const Forest back = deserializeForest(bytes);
  ASSERT_TRUE(back.hasKeypointMap());
  EXPECT_EQ(back.keypointMap()->positions, map->positions);
  EXPECT_EQ(back.keypointMap()->descriptors, map->descriptors);
  EXPECT_EQ(serializeForest(back), bytes);

  // The count is checked against the bytes left before anything is allocated.
  const size_t count_at =
      24 + 8 * 4 + 8 + 4 + 8 + 8 + 3 * 4 + 4 * 8 + 2 * 4 + kPoseCalibrationBytes + kNoRegistrationBytes;
  std::vector<uint8_t> huge = bytes;
  const uint32_t billion = 1000000000u;
  std::memcpy(huge.data() + count_at, &billion, 4);
  reseal(&huge);
  expectRejected(huge, "keypoint map");
  // A non-finite position is rejected.
  std::vector<uint8_t> nan = bytes;
  const float bad = std::numeric_limits<float>::quiet_NaN();
  std::memcpy(nan.data() + count_at + 4, &bad, 4);
  reseal(&nan);
  expectRejected(nan, "non-finite");
  // A version 6 file: no keypoint map record.
  std::vector<uint8_t> v6 = plain;
  v6.erase(v6.begin() + count_at, v6.begin() + count_at + kNoKeypointMapBytes + kMapRefinementFlagBytes);
  const uint32_t six = 6;
  const uint64_t size = v6.size() - 32;
  std::memcpy(v6.data() + 8, &six, 4);
  std::memcpy(v6.data() + 16, &size, 8);
  reseal(&v6);
  const Forest old = deserializeForest(v6, "v6.btrf");
  EXPECT_FALSE(old.hasKeypointMap());
  EXPECT_EQ(old.trees().size(), f.trees().size());

  // Format 8's flag after the keypoint map: whether the calibration was fitted on map-refined poses.
  Forest calibrated = smallForest();  // no keypoint map: the flag follows the count
  calibrated.setCalibratedWithMapRefinement(true);
  const std::vector<uint8_t> v8 = serializeForest(calibrated);
  EXPECT_TRUE(deserializeForest(v8).calibratedWithMapRefinement());
  EXPECT_FALSE(deserializeForest(plain).calibratedWithMapRefinement());
  const size_t flag_of_plain = count_at + kNoKeypointMapBytes;
  ASSERT_EQ(v8[flag_of_plain], 1);
  std::vector<uint8_t> bad_flag = v8;
  bad_flag[flag_of_plain] = 2;
  reseal(&bad_flag);
  expectRejected(bad_flag, "map refinement calibration flag");
  // A version 7 file: no flag; its calibration was fitted on unrefined poses.
  std::vector<uint8_t> v7 = v8;
  v7.erase(v7.begin() + flag_of_plain, v7.begin() + flag_of_plain + kMapRefinementFlagBytes);
  const uint32_t seven = 7;
  const uint64_t size7 = v7.size() - 32;
  std::memcpy(v7.data() + 8, &seven, 4);
  std::memcpy(v7.data() + 16, &size7, 8);
  reseal(&v7);
  const Forest older = deserializeForest(v7, "v7.btrf");
  EXPECT_FALSE(older.calibratedWithMapRefinement());
  EXPECT_EQ(older.trees().size(), f.trees().size());
}
