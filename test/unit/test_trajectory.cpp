// Tests of btrf::Trajectory (include/btrf/dataset/trajectory.h): interpolation at a stamp between samples, gaps,
// extrapolation, and the TUM groundtruth.txt reader.
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "btrf/dataset/trajectory.h"
#include "btrf/error.h"

namespace {

using btrf::TimedPose;
using btrf::Trajectory;

Eigen::Matrix4d pose(double yaw_deg, double x) {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = Eigen::AngleAxisd(yaw_deg * M_PI / 180.0, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  m(0, 3) = x;
  return m;
}

TEST(Trajectory, InterpolatesTranslationLinearlyAndRotationBySlerp) {
  const Trajectory t({{2.0, pose(40, 2.0)}, {1.0, pose(0, 1.0)}, {3.0, pose(40, 4.0)}});  // unsorted on purpose
  Trajectory::Status s;
  const auto quarter = t.at(1.25, 1.5, &s);
  ASSERT_TRUE(quarter);
  EXPECT_EQ(s, Trajectory::Status::Ok);
  EXPECT_NEAR((*quarter)(0, 3), 1.25, 1e-12);
  const double yaw = std::atan2((*quarter)(1, 0), (*quarter)(0, 0)) * 180.0 / M_PI;
  EXPECT_NEAR(yaw, 10.0, 1e-9);
  const auto on_sample = t.at(2.0, 0.0, &s);  // a sample's own pose, whatever max_gap
  ASSERT_TRUE(on_sample);
  EXPECT_TRUE(on_sample->isApprox(pose(40, 2.0)));
  EXPECT_NEAR((*t.at(2.5, 1.5, &s))(0, 3), 3.0, 1e-12);
}

TEST(Trajectory, RefusesGapsAndExtrapolation) {
  const Trajectory t({{1.0, pose(0, 0)}, {1.1, pose(0, 0.1)}, {3.0, pose(0, 2.0)}});
  Trajectory::Status s;
  EXPECT_FALSE(t.at(2.0, 0.25, &s));
  EXPECT_EQ(s, Trajectory::Status::Gap);
  EXPECT_TRUE(t.at(2.0, 2.0, &s));
  EXPECT_FALSE(t.at(0.9, 0.25, &s));
  EXPECT_EQ(s, Trajectory::Status::Extrapolated);
  EXPECT_FALSE(t.at(3.1, 0.25, &s));
  EXPECT_EQ(s, Trajectory::Status::Extrapolated);
  EXPECT_FALSE(Trajectory().at(1.0, 1.0, &s));
  EXPECT_EQ(s, Trajectory::Status::Empty);
  Eigen::Matrix4d bad = Eigen::Matrix4d::Identity();
  bad(0, 3) = NAN;
  EXPECT_THROW(Trajectory({{1.0, bad}}), btrf::Error);
}

TEST(Trajectory, ReadsTumGroundTruthAndNamesTheBadLine) {
  const std::filesystem::path path =
      std::filesystem::path(testing::TempDir()) / ("btrf_trajectory_" + std::to_string(::getpid()) + ".txt");
  {
    std::ofstream out(path);
    out << "# timestamp tx ty tz qx qy qz qw\n"
        << "1305031102.1758 1.0 2.0 3.0 0 0 0 2\n"  // not normalized: normalized on reading
        << "1305031102.2758 1.5 2.0 3.0 0 0 0.7071068 0.7071068\n";
  }
  const Trajectory t = btrf::readTumTrajectory(path.string());
  ASSERT_EQ(t.poses().size(), 2u);
  Trajectory::Status s;
  const auto mid = t.at(1305031102.2258, 0.5, &s);
  ASSERT_TRUE(mid);
  EXPECT_NEAR((*mid)(0, 3), 1.25, 1e-6);
  EXPECT_NEAR(std::atan2((*mid)(1, 0), (*mid)(0, 0)) * 180.0 / M_PI, 45.0, 1e-3);
  {
    std::ofstream out(path);
    out << "1.0 1 2 3 0 0 0 1\n2.0 1 2 3 0 0 0\n";
  }
  try {
    btrf::readTumTrajectory(path.string());
    FAIL() << "a 7-field line was accepted";
  } catch (const btrf::Error& e) {
    EXPECT_NE(std::string(e.what()).find("line 2"), std::string::npos) << e.what();
  }
  std::filesystem::remove(path);
}

}  // namespace
