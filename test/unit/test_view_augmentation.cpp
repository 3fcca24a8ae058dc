// Training-time view augmentation (forest/view_augmentation.h): rotated views of a frame about its centre.
#include <cmath>
#include <cstring>

#include <gtest/gtest.h>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "btrf/error.h"
#include "btrf/forest/trainer.h"
#include "btrf/forest/view_augmentation.h"

using namespace btrf;

namespace {

// A textured wall 2 m in front of a camera at (1, 2, 0.5) looking along world +y (z = 2 in the camera).
RgbdFrame wallFrame() {
  RgbdFrame f;
  f.name = "wall";
  f.camera = CameraModel{120, 120, 80, 60, 160, 120};
  f.color = cv::Mat(120, 160, CV_8UC3);
  cv::RNG rng(7);
  rng.fill(f.color, cv::RNG::UNIFORM, 0, 255);
  f.depth = cv::Mat(120, 160, CV_32FC1, cv::Scalar(2.0f));
  f.has_pose = true;
  f.world_from_camera = Eigen::Matrix4d::Identity();
  // camera x -> world x, camera y -> world -z, camera z -> world y
  f.world_from_camera.topLeftCorner<3, 3>() << 1, 0, 0, 0, 0, 1, 0, -1, 0;
  f.world_from_camera.topRightCorner<3, 1>() << 1, 2, 0.5;
  return f;
}

Eigen::Matrix3d someRotation(double roll_deg, double tilt_deg) {
  const double k = M_PI / 180.0;
  return (Eigen::AngleAxisd(roll_deg * k, Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(tilt_deg * k, Eigen::Vector3d::UnitX()) *
          Eigen::AngleAxisd(-0.5 * tilt_deg * k, Eigen::Vector3d::UnitY()))
      .toRotationMatrix();
}

}  // namespace

TEST(ViewAugmentation, RotatedViewSeesTheSameWallFromTheTurnedCamera) {
  const RgbdFrame f = wallFrame();
  const cv::Mat color_before = f.color.clone(), depth_before = f.depth.clone();
  const Eigen::Matrix3d r = someRotation(15.0, 8.0);
  const RgbdFrame v = rotatedView(f, r);
  ASSERT_NO_THROW(v.validate());
  EXPECT_EQ(cv::norm(f.color, color_before, cv::NORM_INF), 0.0) << "the frame's own images are left as they were";
  EXPECT_EQ(cv::norm(f.depth, depth_before, cv::NORM_INF), 0.0);
  // The wall is the world plane y = 4. Each valid pixel of the view, unprojected with its depth and mapped by the
  // view's pose, lies on it; the analytic depth of the plane along the pixel's ray in the rotated camera agrees.
  const Eigen::Vector3d normal_in_view = r.transpose() * Eigen::Vector3d::UnitZ();
  int valid = 0, invalid = 0;
  for (int y = 0; y < v.depth.rows; ++y)
    for (int x = 0; x < v.depth.cols; ++x) {
      const float d = v.depth.at<float>(y, x);
      if (!std::isfinite(d)) {
        ++invalid;
        continue;
      }
      ++valid;
      const Eigen::Vector3d ray((x - f.camera.cx) / f.camera.fx, (y - f.camera.cy) / f.camera.fy, 1.0);
      ASSERT_NEAR(d, 2.0 / normal_in_view.dot(ray), 1e-4) << x << ", " << y;
      const Eigen::Vector4d p = v.world_from_camera * Eigen::Vector4d(ray.x() * d, ray.y() * d, d, 1.0);
      ASSERT_NEAR(p.y(), 4.0, 1e-4) << x << ", " << y;
    }
  EXPECT_GT(valid, 160 * 120 / 2);
  EXPECT_GT(invalid, 0) << "a turned camera sees past the frame's border there";
  // The colour of a pixel is the frame's colour where its ray meets the frame (the centre pixel's ray lands at
  // this source position; bilinear there, so compare with the 4 neighbours' range).
  const Eigen::Vector3d ray = r * Eigen::Vector3d(0.0, 0.0, 1.0);
  const double su = f.camera.fx * ray.x() / ray.z() + f.camera.cx, sv = f.camera.fy * ray.y() / ray.z() + f.camera.cy;
  const int u0 = static_cast<int>(std::floor(su)), v0 = static_cast<int>(std::floor(sv));
  for (int c = 0; c < 3; ++c) {
    int lo = 255, hi = 0;
    for (int dy = 0; dy <= 1; ++dy)
      for (int dx = 0; dx <= 1; ++dx) {
        lo = std::min<int>(lo, f.color.at<cv::Vec3b>(v0 + dy, u0 + dx)[c]);
        hi = std::max<int>(hi, f.color.at<cv::Vec3b>(v0 + dy, u0 + dx)[c]);
      }
    const int got = v.color.at<cv::Vec3b>(static_cast<int>(f.camera.cy), static_cast<int>(f.camera.cx))[c];
    EXPECT_GE(got, lo - 1);
    EXPECT_LE(got, hi + 1);
  }
  // The identity rotation gives the frame back.
  const RgbdFrame same = rotatedView(f, Eigen::Matrix3d::Identity());
  EXPECT_EQ(cv::norm(same.color, f.color, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(same.depth, f.depth, cv::NORM_INF), 0.0);
  EXPECT_TRUE(same.world_from_camera.isApprox(f.world_from_camera));
}

TEST(ViewAugmentation, ViewsAreDrawnFromTheSeedAndDoubleTheTrainingSamples) {
  std::vector<RgbdFrame> frames;
  for (int i = 0; i < 4; ++i) {
    RgbdFrame f = wallFrame();
    f.world_from_camera(0, 3) += 0.05 * i;
    frames.push_back(f);
  }
  ViewAugmentationOptions o;
  EXPECT_EQ(withRotatedViews(frames, o, 1).size(), frames.size()) << "0 views: the frames themselves";
  o.views = 2;
  const std::vector<RgbdFrame> a = withRotatedViews(frames, o, 1), b = withRotatedViews(frames, o, 1),
                               c = withRotatedViews(frames, o, 2);
  ASSERT_EQ(a.size(), 12u);
  for (size_t i = 0; i < frames.size(); ++i) EXPECT_EQ(cv::norm(a[i].color, frames[i].color, cv::NORM_INF), 0.0);
  for (size_t i = frames.size(); i < a.size(); ++i) {
    EXPECT_TRUE(a[i].world_from_camera.isApprox(b[i].world_from_camera)) << "same seed, same view " << i;
    EXPECT_FALSE(a[i].world_from_camera.isApprox(c[i].world_from_camera)) << "another seed, another view " << i;
    // Within the drawn ranges: the view's rotation against its frame's is at most roll + 2 tilts.
    const size_t src = (i - frames.size()) / 2;
    const Eigen::Matrix3d rel = frames[src].world_from_camera.topLeftCorner<3, 3>().transpose() *
                                a[i].world_from_camera.topLeftCorner<3, 3>();
    EXPECT_LE(Eigen::AngleAxisd(rel).angle() * 180.0 / M_PI, o.roll_deg + 2.0 * o.tilt_deg + 1e-9);
    EXPECT_GT(Eigen::AngleAxisd(rel).angle(), 0.0);
  }
  o.views = -1;
  EXPECT_THROW(withRotatedViews(frames, o, 1), Error);
  o.views = 1;
  o.tilt_deg = 90.0;
  EXPECT_THROW(o.validate(), Error);

  TrainingOptions t;
  t.num_trees = 1;
  t.pixels_per_frame = 200;
  t.max_depth = 6;
  t.threads = 1;
  TrainingSummary plain, augmented;
  trainForest(frames, t, {}, &plain);
  t.augmentation.views = 1;
  trainForest(frames, t, {}, &augmented);
  EXPECT_EQ(plain.samples, 4 * 200);
  EXPECT_EQ(augmented.samples, 8 * 200) << "every frame and its rotated view give their pixels";
  t.augmentation.views = 17;
  EXPECT_THROW(trainForest(frames, t), Error);
}
